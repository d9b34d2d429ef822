#include "tests/unit/test_util.h"

#include <unistd.h>

#include <filesystem>

#include "frontend/architectures.h"

namespace glider::testing {

std::string source_path(const std::string& relative) { return std::string(GLIDER_SOURCE_DIR) + "/" + relative; }

std::string scratch_dir(const std::string& name) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / ("glider-test-" + name + "-" + std::to_string(getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir.string();
}

ir::Graph small_paper_model(uint64_t seed) {
  frontend::ArchOptions o;
  o.arch = "paper";
  o.image_width = 64;
  o.image_height = 48;
  o.text_dim = 16;
  o.seed = seed;
  return frontend::make_model(o);
}

}  // namespace glider::testing
