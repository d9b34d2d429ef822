// Per-layer cost figures of a graph: parameters, MACs, weight and activation bytes, and
// how many MACs depend on the instruction alone (the "text branch").
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "ir/graph.h"

namespace glider::ir {

struct LayerStats {
  std::string name;
  OpKind op = OpKind::Relu;
  Shape shape;
  int64_t params = 0;            // elements of the constants the node reads
  int64_t macs = 0;              // per inference
  int64_t text_macs = 0;         // of which depend on the instruction alone
  int64_t weight_bytes = 0;
  int64_t activation_bytes = 0;  // output bytes
};

struct GraphStats {
  std::vector<LayerStats> layers;
  int64_t params = 0, macs = 0, text_macs = 0, weight_bytes = 0, activation_bytes = 0;
  int64_t seq_len = 0;  // token count used for dynamic-length layers (longest instruction)
};

GraphStats analyze(const Graph& graph);

// A fixed-width table of the stats, with totals, for `glider inspect`.
std::string format_stats(const GraphStats& stats);

}  // namespace glider::ir
