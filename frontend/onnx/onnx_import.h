// The ONNX frontend: reads a language-guided policy exported from PyTorch (opsets 13..17)
// and maps it onto glider's graph IR.
//
// Supported: Gather (embedding), GRU (forward, one layer, linear_before_reset = 1, as
// PyTorch exports nn.GRU; h0 zero), Conv, Relu, MaxPool, Flatten / Reshape, Concat, Gemm,
// MatMul + Add, and the glue PyTorch emits around them (Constant, Shape, Gather, Slice,
// Squeeze, Unsqueeze, Transpose, Concat, ConstantOfShape, Expand, Cast, Identity on shapes
// and on the GRU's state), which is evaluated at import time. Activations are converted from
// NCHW to glider's HWC: convolution weights are permuted, and the columns of the dense layer
// after a flatten are reordered so that glider's HWC flatten feeds it the same values.
//
// The instruction vocabulary, the declared instructions, the action names and the image
// scale come from the model's metadata_props (keys glider.vocabulary, glider.instructions,
// glider.actions: JSON arrays of strings; glider.image_scale: a number, default 1/255), or
// from a side file MODEL.glider.json next to MODEL.onnx holding the same keys (without the
// "glider." prefix). docs/onnx.md has the details.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "frontend/model_info.h"
#include "ir/graph.h"

namespace glider::frontend {

// Throws UserError naming the file, the node and the fix on anything unsupported.
// `info` (optional) receives the notes of defaults applied and the calibration file:
// metadata glider.calibration (relative to the model), else MODEL.calibration.npy beside it.
ir::Graph read_onnx(const std::string& path, ModelInfo* info = nullptr);

// The same from the file's bytes; `path` names it in errors and locates the side file
// PATH.glider.json when the metadata is not in the model.
ir::Graph parse_onnx(const std::vector<uint8_t>& bytes, const std::string& path, ModelInfo* info = nullptr);

}  // namespace glider::frontend
