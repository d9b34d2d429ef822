#include "passes/graph_rewrite.h"

namespace glider::passes {

std::string fresh_name(const ir::Graph& graph, const std::string& base) {
  auto taken = [&](const std::string& n) {
    return graph.find_constant(n) || graph.find_node(n) || graph.find_input(n);
  };
  if (!taken(base)) return base;
  for (int i = 1;; ++i) {
    const std::string n = base + "." + std::to_string(i);
    if (!taken(n)) return n;
  }
}

std::set<std::string> input_dependencies(const ir::Graph& graph, const std::string& value) {
  std::set<std::string> deps;
  std::set<std::string> pending = {value};
  for (auto it = graph.nodes.rbegin(); it != graph.nodes.rend(); ++it) {
    if (!pending.count(it->name)) continue;
    for (const std::string& in : it->inputs) pending.insert(in);
  }
  for (const ir::Input& in : graph.inputs) {
    if (pending.count(in.name)) deps.insert(in.name);
  }
  return deps;
}

std::string ensure_instruction_id_input(ir::Graph& graph) {
  if (const ir::Input* in = graph.find_input_of_kind(ir::InputKind::InstructionId)) return in->name;
  const std::string name = fresh_name(graph, "instruction_id");
  graph.inputs.push_back(ir::make_input(name, ir::InputKind::InstructionId, {1}));
  return name;
}

}  // namespace glider::passes
