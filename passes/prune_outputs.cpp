#include "passes/prune_outputs.h"

#include <algorithm>

#include "ir/support.h"

namespace glider::passes {

ir::Graph prune_outputs(const ir::Graph& graph, const PruneOutputsOptions& options, std::string* why_not) {
  ir::Graph out = graph;
  out.outputs.clear();
  for (const ir::Output& o : graph.outputs) {
    const auto& roles = options.keep_roles;
    if (std::find(roles.begin(), roles.end(), o.role) != roles.end()) out.outputs.push_back(o);
  }
  if (out.outputs.empty()) {
    std::string roles;
    for (const std::string& r : options.keep_roles) roles += (roles.empty() ? "" : ", ") + r;
    user_error("prune_outputs: no output has a deployed role (" + roles +
               "); mark the action head's output with \"role\": \"action_logits\"");
  }
  const size_t before = graph.nodes.size() + graph.constants.size() + graph.inputs.size();
  ir::remove_unused(out);
  if (out.outputs.size() == graph.outputs.size() &&
      out.nodes.size() + out.constants.size() + out.inputs.size() == before) {
    if (why_not) *why_not = "every output is deployed";
    return graph;
  }
  return out;
}

}  // namespace glider::passes
