// The native model format (docs/model-format.md): NAME.json (graph) + NAME.safetensors
// (weights). The reader returns a verified float graph with every node's type inferred.
#pragma once

#include <string>

#include "ir/graph.h"

namespace glider::frontend {

constexpr uint64_t kMaxModelJsonBytes = uint64_t{16} << 20;

// Reads and verifies a model. UserError names the file and the field, node or tensor.
ir::Graph read_model(const std::string& json_path);

// Parses the JSON text of a model whose weights are given; `source` names it in errors.
// The weights file named inside the JSON is not opened.
ir::Graph parse_model_json(const std::string& json_text, const std::string& source,
                           std::map<std::string, ir::Tensor> weights);

// Writes DIR/model.json and DIR/model.safetensors (each atomically). Only the constants
// the graph's nodes read are written. Identical graphs give byte-identical files.
void write_model(const ir::Graph& graph, const std::string& dir);

// The model's JSON text (weights file name given), as write_model writes it.
std::string model_json(const ir::Graph& graph, const std::string& weights_file);

}  // namespace glider::frontend
