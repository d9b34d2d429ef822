// Target descriptions (frontend/target_desc.h), then tiling the tiny model for the target
// read: zero, absurd or inconsistent sizes must be refused before the tiler sees them.
#include <string>

#include "frontend/target_desc.h"
#include "fuzz/fuzz_target.h"
#include "fuzz/tiny_model.h"
#include "passes/pipeline.h"

GLIDER_FUZZ_TARGET("target_desc") {
  const glider::ir::Target t =
      glider::frontend::parse_target(std::string(reinterpret_cast<const char*>(data), size), "fuzz-target.json");
  glider::passes::PipelineOptions o;
  o.tile.target = &t;
  o.tile.tuner = glider::passes::TunerKind::Heuristic;
  glider::passes::run_pipeline(glider::fuzz::tiny_model(), o);
}
