// One entry point for every model file a command accepts, chosen by extension.
#pragma once

#include <string>

#include "ir/graph.h"

namespace glider::frontend {

// `.json`: the native format (docs/model-format.md); `.onnx`: ONNX (docs/onnx.md); `.ir`:
// IR text (ir/printer.h), verified.
// UserError for anything else.
ir::Graph load_model(const std::string& path);

}  // namespace glider::frontend
