// Small helpers shared by the passes' rewrites.
#pragma once

#include <set>
#include <string>

#include "ir/graph.h"

namespace glider::passes {

// A constant or value name not yet used in `graph`: `base`, else `base.1`, `base.2`, ...
std::string fresh_name(const ir::Graph& graph, const std::string& base);

// Names of the graph inputs `value` depends on, transitively.
std::set<std::string> input_dependencies(const ir::Graph& graph, const std::string& value);

// The instruction_id input's name, adding the input if the graph has none.
std::string ensure_instruction_id_input(ir::Graph& graph);

}  // namespace glider::passes
