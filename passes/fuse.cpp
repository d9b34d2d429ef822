#include "passes/fuse.h"

#include <map>

#include "ir/ops.h"

namespace glider::passes {

namespace {

bool fusable(ir::OpKind op) { return ir::op_traits(op).fused_relu; }

bool is_output(const ir::Graph& g, const std::string& name) {
  for (const ir::Output& o : g.outputs) {
    if (o.name == name) return true;
  }
  return false;
}

}  // namespace

ir::Graph fuse(const ir::Graph& graph, const FuseOptions&, std::string* why_not) {
  ir::Graph out = graph;
  std::map<std::string, std::string> renamed;  // fused relu -> its producer
  for (const ir::Node& relu : graph.nodes) {
    if (relu.op != ir::OpKind::Relu || relu.quant) continue;
    const ir::Node* src = graph.find_node(relu.inputs[0]);
    if (!src || !fusable(src->op) || ir::has_relu(*src) || graph.users(src->name).size() != 1 ||
        is_output(graph, src->name)) {
      continue;
    }
    renamed[relu.name] = src->name;
  }
  if (renamed.empty()) {
    if (why_not) *why_not = "no ReLU follows a conv2d or dense layer that only it reads";
    return graph;
  }
  std::vector<ir::Node> nodes;
  for (ir::Node& n : out.nodes) {
    if (renamed.count(n.name)) continue;
    for (const auto& [relu, src] : renamed) {
      if (n.name == src) ir::set_pass_attr(n, "relu", {1}, "fuse");
    }
    for (std::string& in : n.inputs) {
      auto it = renamed.find(in);
      if (it != renamed.end()) in = it->second;
    }
    nodes.push_back(std::move(n));
  }
  out.nodes = std::move(nodes);
  for (ir::Output& o : out.outputs) {
    auto it = renamed.find(o.name);
    if (it != renamed.end()) o.name = it->second;
  }
  return out;
}

}  // namespace glider::passes
