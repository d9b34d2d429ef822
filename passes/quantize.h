// quantize: the deployed float graph -> an integer-only graph (docs/quantisation.md).
// Weights become i8, symmetric per output channel in [-127, 127]; biases and FC1's bias
// table i32 in the accumulator's scale; activations u8 per tensor with a zero point
// (0 after a fused ReLU); the action logits i32. Every requantising node gets one
// (multiplier, shift) per output channel. Activation ranges come from running the float
// graph on the calibration images for every declared instruction.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "ir/graph.h"

namespace glider::passes {

struct QuantizeOptions {
  bool enabled = false;                            // the pipeline runs it for --quant int8 only
  std::vector<std::vector<uint8_t>> calibration;  // HWC u8 images of the model's input size
  double percentile = 100.0;                      // range = [100-p, p] percentiles; 100: min/max
};

// Returns the quantised graph (verified types). UserError if the graph holds an op
// without an integer form, if no calibration image is given, or if a layer's int32
// accumulator could overflow. If !options.enabled, sets *why_not and returns the input.
ir::Graph quantize(const ir::Graph& graph, const QuantizeOptions& options, std::string* why_not = nullptr);

// M (> 0) as multiplier * 2^-shift with multiplier in [2^30, 2^31) when it fits, shift in
// 0..62; tiny M lose precision, M below 2^-63 become (0, 0). UserError if M >= 2^31.
void quantize_multiplier(double m, int32_t* multiplier, int32_t* shift);

}  // namespace glider::passes
