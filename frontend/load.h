// One entry point for every model file a command accepts, chosen by extension.
#pragma once

#include <string>

#include "frontend/model_info.h"
#include "ir/graph.h"

namespace glider::frontend {

// `.json`: the native format (docs/model-format.md); `.onnx`: ONNX (docs/onnx.md); `.ir`:
// IR text (ir/printer.h), verified.
// UserError for anything else.
// `info` (optional) receives the reader's notes and the model's calibration file.
ir::Graph load_model(const std::string& path, ModelInfo* info = nullptr);

}  // namespace glider::frontend
