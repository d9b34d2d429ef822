#include "frontend/load.h"

#include <filesystem>

#include "frontend/native/model_io.h"
#include "frontend/onnx/onnx_import.h"
#include "ir/support.h"

namespace glider::frontend {

ir::Graph load_model(const std::string& path) {
  const std::string ext = std::filesystem::path(path).extension().string();
  if (ext == ".json") return read_model(path);
  if (ext == ".onnx") return read_onnx(path);
  user_error(path + ": unrecognised model file extension " + quote(ext) +
             "; glider reads native models (.json + .safetensors) and ONNX (.onnx)");
}

}  // namespace glider::frontend
