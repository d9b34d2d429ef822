// Tiles files (tools/glider/tiles_file.h) applied to the tiny model on GAP8: tiles that do
// not fit, or do not match the layer, are user errors.
#include <string>

#include "fuzz/fuzz_target.h"
#include "fuzz/tiny_model.h"
#include "passes/pipeline.h"
#include "tools/glider/tiles_file.h"

GLIDER_FUZZ_TARGET("tiles") {
  static const glider::ir::Graph deployed = glider::passes::run_pipeline(glider::fuzz::tiny_model(), {});
  glider::passes::PipelineOptions o;
  o.tile.target = &glider::fuzz::gap8_target();
  o.tile.tuner = glider::passes::TunerKind::Heuristic;
  o.tile.fixed = glider::tools::parse_tiles(std::string(reinterpret_cast<const char*>(data), size), "fuzz-tiles.json", deployed);
  glider::passes::run_pipeline(glider::fuzz::tiny_model(), o);
}
