// The pass pipeline (docs/architecture.md), in one place: each pass runs in order, the
// verifier checks its result, and the IR is logged after each pass that changed it
// when asked (--print-after-all, --print-after=NAME). With a target (tile.target) the
// graph is finally lowered (passes/lower.h); `lowered` receives that form.
#pragma once

#include <iosfwd>
#include <set>
#include <string>
#include <vector>

#include "ir/graph.h"
#include "ir/printer.h"
#include "passes/fold_vector_map_into_fc.h"
#include "passes/fuse.h"
#include "passes/gru_to_vector_map.h"
#include "passes/lowered.h"
#include "passes/prune_outputs.h"
#include "passes/quantize.h"
#include "passes/sparsify.h"
#include "passes/tile.h"

namespace glider::passes {

struct PipelineOptions {
  PruneOutputsOptions prune;
  GruToVectorMapOptions vector_map;
  FoldVectorMapOptions fold;
  FuseOptions fuse;
  SparsifyOptions sparsify;
  QuantizeOptions quantize;
  TileOptions tile;
  bool print_after_all = false;
  std::set<std::string> print_after;  // pass names
  bool time_passes = false;
  ir::PrintOptions print;
  std::ostream* log = nullptr;  // where IR dumps, timings and skip reasons go; null: nowhere
  LoweredGraph* lowered = nullptr;  // receives the lowered IR when a target is set
};

struct PassRecord {
  std::string name;
  bool changed = false;
  std::string why_not;  // when unchanged
  double milliseconds = 0;
};

// The names of the passes, in pipeline order.
const std::vector<std::string>& pass_names();

// Runs the pipeline. Throws UserError for bad input, InternalError if a pass
// produced a graph the verifier rejects.
ir::Graph run_pipeline(const ir::Graph& graph, const PipelineOptions& options, std::vector<PassRecord>* records = nullptr);

// The passes named, in the order given (`glider opt --passes`); each is verified and logged
// as in run_pipeline. UserError naming an unknown pass.
ir::Graph run_passes(const ir::Graph& graph, const std::vector<std::string>& names, const PipelineOptions& options,
                     std::vector<PassRecord>* records = nullptr);

}  // namespace glider::passes
