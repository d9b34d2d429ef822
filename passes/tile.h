// tile: chooses each conv2d / maxpool2d / dense / dense_bias_table layer's L2<->L1 tiles
// for a target with a tuner (passes/tuners.h), after deciding from the memory plan which
// tensors stream from L3; writes them into the graph as attributes
//   tile = [rows, cols, channels, loop order (0 weights outer, 1 inputs outer),
//           core split (0 rows, 1 channels)]     mem = [weights, input, output in L3]
// so later passes and backends use them. Fixed tilings (a tiles file) are checked and
// kept instead of tuned.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "ir/graph.h"
#include "ir/target.h"
#include "passes/cost_model.h"
#include "passes/plan_memory.h"
#include "passes/tuners.h"

namespace glider::passes {

struct LayerTuning {
  LayerShape layer;
  TuneResult result;
  bool fixed = false;  // from a tiles file
};

struct TileOptions {
  const ir::Target* target = nullptr;  // null: the pass does not run
  TunerKind tuner = TunerKind::NLopt;
  std::map<std::string, Tiling> fixed;  // layer -> tiling to use as is
  std::vector<LayerTuning>* report = nullptr;  // filled with one row per tiled layer
  MemoryPlan* plan = nullptr;                  // filled with the memory plan
};

// UserError if a layer cannot be tiled into the target (the layer, its smallest
// footprint and the budget), or a fixed tiling is out of range or does not fit.
ir::Graph tile(const ir::Graph& graph, const TileOptions& options, std::string* why_not = nullptr);

// The node's tiling problem with what the plan streams from L3 marked (nullopt for nodes
// that are not tiled).
std::optional<LayerShape> placed_layer(const ir::Graph& graph, const ir::Node& node, const MemoryPlan& plan);

// The tiling recorded on a node by the tile pass, if any.
std::optional<Tiling> tiling_of(const ir::Node& node);

// Checks a tiled graph: every tile's buffers (double buffers included) fit L1; the tiles
// cover every output element exactly once; each tile's input window holds exactly the
// inputs its outputs read (halos included, padding excluded). UserError naming the layer.
void verify_tiling(const ir::Graph& graph, const ir::Target& target);

// The per-layer table `glider tune` prints, with totals and the latency in ms.
std::string format_tuning(const std::vector<LayerTuning>& rows, const ir::Target& target);

}  // namespace glider::passes
