#include "frontend/load.h"

#include <filesystem>

#include "frontend/native/model_io.h"
#include "ir/support.h"

namespace glider::frontend {

ir::Graph load_model(const std::string& path) {
  const std::string ext = std::filesystem::path(path).extension().string();
  if (ext == ".json") return read_model(path);
  user_error(path + ": unrecognised model file extension " + quote(ext) +
             "; glider reads native models (.json + .safetensors)");
}

}  // namespace glider::frontend
