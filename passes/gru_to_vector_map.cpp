#include "passes/gru_to_vector_map.h"

#include <cmath>

#include "ir/interpreter.h"
#include "ir/support.h"
#include "passes/graph_rewrite.h"

namespace glider::passes {

namespace {

// The GRUs whose value is a function of the instruction tokens alone.
std::vector<std::string> text_only_grus(const ir::Graph& graph) {
  const ir::Input* tokens = graph.find_input_of_kind(ir::InputKind::Tokens);
  std::vector<std::string> out;
  if (!tokens) return out;
  for (const ir::Node& n : graph.nodes) {
    if (n.op != ir::OpKind::Gru) continue;
    if (input_dependencies(graph, n.name) == std::set<std::string>{tokens->name}) out.push_back(n.name);
  }
  return out;
}

// Row k = the GRU's final state for declared instruction k.
ir::Tensor evaluate_table(const ir::Graph& graph, const std::string& gru) {
  ir::Graph sub = graph;
  sub.outputs = {{gru, "table"}};
  ir::remove_unused(sub);
  const int64_t rows = static_cast<int64_t>(graph.instructions.size());
  const int64_t width = graph.find_node(gru)->shape[0];
  std::vector<float> table;
  table.reserve(static_cast<size_t>(rows * width));
  for (int64_t k = 0; k < rows; ++k) {
    const ir::Values out = ir::evaluate(sub, ir::make_feeds(sub, {}, static_cast<int>(k)));
    const std::vector<float>& h = out.at(gru).f32;
    for (float v : h) {
      if (!std::isfinite(v)) {
        user_error("gru_to_vector_map: GRU " + quote(gru) + " gives a non-finite state for instruction " +
                   quote(graph.instructions[static_cast<size_t>(k)]) +
                   "; its weights or embedding are out of range (overflow); retrain or re-export the model");
      }
    }
    table.insert(table.end(), h.begin(), h.end());
  }
  return ir::Tensor::from_f32({rows, width}, std::move(table));
}

}  // namespace

ir::Graph gru_to_vector_map(const ir::Graph& graph, const GruToVectorMapOptions&, std::string* why_not) {
  const std::vector<std::string> grus = text_only_grus(graph);
  if (grus.empty()) {
    if (why_not) *why_not = "no GRU that depends on the instruction tokens alone";
    return graph;
  }
  if (graph.instructions.empty()) {
    user_error("gru_to_vector_map: GRU " + quote(grus[0]) +
               " encodes the instruction, but the model declares no instructions to tabulate; list the deployment "
               "instruction set in the model's \"instructions\" (or pass --instructions FILE to init-model)");
  }
  ir::Graph out = graph;
  const std::string id = ensure_instruction_id_input(out);
  for (const std::string& gru : grus) {
    const std::string table = fresh_name(out, gru + ".table");
    out.constants[table] = evaluate_table(graph, gru);
    for (ir::Node& n : out.nodes) {
      if (n.name != gru) continue;
      n.op = ir::OpKind::VectorMap;
      n.inputs = {id, table};
      n.attrs.clear();
    }
  }
  ir::remove_unused(out);
  return out;
}

}  // namespace glider::passes
