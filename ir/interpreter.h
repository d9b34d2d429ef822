// The reference interpreter: the oracle every backend is tested against
// (tests/unit/differential_test.cpp). Written for clarity; it evaluates each node with the registry's reference
// evaluator (ir/ops.h), in graph order: the float one for float nodes, the integer one
// (bit-exact int8 semantics, docs/quantisation.md) for quantised nodes.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "ir/graph.h"

namespace glider::ir {

using Values = std::map<std::string, Tensor>;

// Inputs for one inference: the image (HWC u8, exactly the image input's size) and the
// declared instruction `instruction_id`, given as tokens or as an id, whichever form the
// graph takes; and, when the graph reads the previous action (InputKind::PreviousAction),
// `previous_action` (0 at an episode's start). UserError on a wrong image size or an
// undeclared id or action.
Values make_feeds(const Graph& graph, const std::vector<uint8_t>& image, int instruction_id, int previous_action = 0);
// As make_feeds, for free text: needs a graph that still has its tokens input (before
// gru_to_vector_map); every word must be in the vocabulary.
Values make_feeds_text(const Graph& graph, const std::vector<uint8_t>& image, const std::string& text,
                       int previous_action = 0);

// Evaluates the graph on `feeds` and returns the values named in `wanted` (the graph's
// outputs when empty). In a float graph image inputs become pixel * scale before any node
// reads them; a quantised graph reads the pixels as they are.
Values evaluate(const Graph& graph, const Values& feeds, const std::vector<std::string>& wanted = {});

// Index of the largest element (the first one on ties): the action the policy picks.
int argmax(const std::vector<float>& logits);

}  // namespace glider::ir
