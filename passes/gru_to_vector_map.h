// gru_to_vector_map: on the drone the instruction set is fixed, so the GRU's final state
// for each declared instruction is a constant. This pass evaluates Embedding + GRU once
// per declared instruction with the reference interpreter and replaces the GRU by a
// `vector_map` node reading row `instruction_id` of a [I, H] table. The token input and
// the embedding become dead and are removed; an `instruction_id` input is added.
#pragma once

#include <string>

#include "ir/graph.h"

namespace glider::passes {

struct GruToVectorMapOptions {};

// Returns the rewritten graph; if it has no GRU that depends on the tokens alone, sets
// *why_not and returns the input. UserError if there is such a GRU but no declared
// instruction.
ir::Graph gru_to_vector_map(const ir::Graph& graph, const GruToVectorMapOptions& options,
                            std::string* why_not = nullptr);

}  // namespace glider::passes
