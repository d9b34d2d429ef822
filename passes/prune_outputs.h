// prune_outputs: keeps only the outputs that are deployed (by default those with role
// "action_logits"; the PPO value head is dropped) and removes every node, weight and
// input that only the dropped outputs needed.
#pragma once

#include <string>
#include <vector>

#include "ir/graph.h"

namespace glider::passes {

struct PruneOutputsOptions {
  std::vector<std::string> keep_roles = {"action_logits"};
};

// Returns the pruned graph. If nothing is dropped, sets *why_not and returns the input.
// UserError if no output has a kept role.
ir::Graph prune_outputs(const ir::Graph& graph, const PruneOutputsOptions& options, std::string* why_not = nullptr);

}  // namespace glider::passes
