#include "fuzz/tiny_model.h"

#include "frontend/architectures.h"
#include "frontend/target_desc.h"

namespace glider::fuzz {

const ir::Graph& tiny_model() {
  static const ir::Graph g = [] {
    frontend::ArchOptions o;
    o.arch = "minigrid";
    o.image_width = 7;
    o.image_height = 7;
    o.text_dim = 16;
    o.word_dim = 8;
    o.seed = 1;
    return frontend::make_model(o);
  }();
  return g;
}

const std::map<std::string, ir::Tensor>& tiny_weights() { return tiny_model().constants; }

const ir::Target& gap8_target() {
  static const ir::Target t = frontend::read_target(GLIDER_SOURCE_DIR "/targets/gap8.json");
  return t;
}

}  // namespace glider::fuzz
