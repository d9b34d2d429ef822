// fuse: folds a ReLU into the conv2d / dense / dense_bias_table that produces its input
// (attribute relu=[1]) when that producer has no other reader and is not an output.
// Users of the ReLU read the producer instead, so the graph keeps its meaning with one
// node fewer; quantize then picks the output range after the ReLU (u8, zero point 0).
#pragma once

#include <string>

#include "ir/graph.h"

namespace glider::passes {

struct FuseOptions {};

// Returns the fused graph; if there is nothing to fuse, sets *why_not and returns the input.
ir::Graph fuse(const ir::Graph& graph, const FuseOptions& options, std::string* why_not = nullptr);

}  // namespace glider::passes
