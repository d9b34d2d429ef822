#include "frontend/load.h"

#include <filesystem>

#include "frontend/native/model_io.h"
#include "frontend/onnx/onnx_import.h"
#include "ir/parser.h"
#include "ir/verifier.h"
#include "ir/support.h"

namespace glider::frontend {

ir::Graph load_model(const std::string& path, ModelInfo* info) {
  if (info) *info = ModelInfo{};
  const std::string ext = std::filesystem::path(path).extension().string();
  if (ext == ".json") return read_model(path, info);
  if (ext == ".onnx") return read_onnx(path, info);
  if (ext == ".ir") {
    // IR text (ir/printer.h), as --print-after prints it; verified like any model.
    ir::Graph g = ir::parse_graph(read_text_file(path, uint64_t{1} << 30), path);
    ir::verify(g);
    return g;
  }
  user_error(path + ": unrecognised model file extension " + quote(ext) +
             "; glider reads native models (.json + .safetensors), ONNX (.onnx) and IR text (.ir)");
}

}  // namespace glider::frontend
