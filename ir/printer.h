// Deterministic text form of the graph IR, read back by ir/parser.h (pass tests are IR text
// in, IR text out).
//
//   graph "name"
//   input image : u8[12,16,3] image scale=0.003921569
//   vocabulary "<unk>" "go" "to"
//   instruction "go to the red door"
//   action "left"
//   const conv1.bias : f32[4] = [0.1, -0.25, 0, 1]
//   const fc1.weight : f32[16,26] = elided "fnv1a64:..."
//   conv1 = conv2d(image, conv1.weight, conv1.bias) {pad=[1,1,1,1], stride=[2,2]} : f32[6,8,4]
//   output logits action_logits
//
// Quantised graphs add the quantisation after a value's type, and per-channel scales to
// i8 weights:
//   input image : u8[12,16,3] image scale=0.003921569 quant(scale=0.003921569, zp=0)
//   const conv1.weight : i8[4,3,3,3] scales=[0.0021, 0.0019, ...] = [...]
//   conv1 = conv2d(...) {relu=[1], ...} : u8[6,8,4] quant(scale=0.02, zp=0, multiplier=[...], shift=[...])
//
// Floats print in the shortest form that reads back to the same float, so print -> parse
// -> print is the identity. Constants are printed in name order, nodes in graph order.
#pragma once

#include <cstdint>
#include <string>

#include "ir/graph.h"

namespace glider::ir {

struct PrintOptions {
  // Constants with more elements than this print as `elided` with a content hash.
  int64_t inline_limit = 16;
};

std::string print_graph(const Graph& graph, const PrintOptions& options = {});

// Shortest round-trip text of a float ("0.1", "-3", "1e-07").
std::string format_float(float value);

}  // namespace glider::ir
