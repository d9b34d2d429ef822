// The small fixed model the graph-level fuzz targets start from: a minigrid policy on a
// symbolic 7x7 view with a 16-wide GRU (frontend/architectures.h), its weights, and the
// GAP8 target description, built once per process.
#pragma once

#include <map>
#include <string>

#include "ir/graph.h"
#include "ir/target.h"

namespace glider::fuzz {

const ir::Graph& tiny_model();
const std::map<std::string, ir::Tensor>& tiny_weights();
const ir::Target& gap8_target();

}  // namespace glider::fuzz
