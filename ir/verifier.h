// The IR verifier, run after every pass: names, definitions before uses, arity, attributes,
// dtypes and shapes, constants' data, the instruction set and the outputs.
#pragma once

#include "ir/graph.h"

namespace glider::ir {

// Infers every node's output dtype and shape in order, and checks the whole graph.
// Throws UserError naming the node, tensor or field at fault and what would fix it.
void infer_types(Graph& graph);

// Checks a graph whose types are already set (after a pass): as infer_types, and also that
// each node's recorded type equals the inferred one. Throws UserError.
void verify(const Graph& graph);

}  // namespace glider::ir
