// Reads the text form written by ir/printer.h back into a Graph, then infers and checks
// types (ir/verifier.h). Errors name the source, the line and what was expected.
#pragma once

#include <string>
#include <string_view>

#include "ir/graph.h"

namespace glider::ir {

// `source` names the text in error messages (a file name, or "<string>").
Graph parse_graph(std::string_view text, const std::string& source = "<string>");

}  // namespace glider::ir
