// The whole compile path on a small model: the JSON graph (with the tiny model's weights)
// through every pass -- int8 quantisation on synthetic calibration images, pruning of the
// FC layers, tiling for GAP8 -- and both backends, into memory.
#include <string>
#include <vector>

#include "backends/gap8/gap8_backend.h"
#include "backends/x86/x86_backend.h"
#include "frontend/native/model_io.h"
#include "fuzz/fuzz_target.h"
#include "fuzz/tiny_model.h"
#include "ir/support.h"
#include "passes/pipeline.h"

GLIDER_FUZZ_TARGET("compile") {
  namespace gl = glider;
  const gl::ir::Graph g = gl::frontend::parse_model_json(std::string(reinterpret_cast<const char*>(data), size),
                                                         "fuzz.json", gl::fuzz::tiny_weights());
  const gl::ir::Input* image = g.find_input_of_kind(gl::ir::InputKind::Image);
  if (!image || gl::ir::num_elements(image->shape) > (1 << 16)) return;  // the harness's own allocation
  gl::passes::PipelineOptions o;
  o.quantize.enabled = true;
  for (int i = 0; i < 2; ++i) {
    std::vector<uint8_t> img(static_cast<size_t>(gl::ir::num_elements(image->shape)));
    for (size_t j = 0; j < img.size(); ++j) img[j] = static_cast<uint8_t>((j * 37 + i * 101) & 0xff);
    o.quantize.calibration.push_back(std::move(img));
  }
  o.sparsify.density = 0.5;
  const gl::ir::Graph deployed = gl::passes::run_pipeline(g, o);
  gl::backends::EmitOptions e;
  gl::backends::x86::emit(deployed, e);
  o.tile.target = &gl::fuzz::gap8_target();
  o.tile.tuner = gl::passes::TunerKind::Heuristic;
  const gl::ir::Graph tiled = gl::passes::run_pipeline(g, o);
  e.target = o.tile.target;
  gl::backends::gap8::emit(tiled, e);
}
