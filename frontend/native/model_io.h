// The native model format (docs/model-format.md): NAME.json (graph) + NAME.safetensors
// (weights). The reader returns a verified float graph with every node's type inferred.
#pragma once

#include <string>

#include "frontend/model_info.h"
#include "ir/graph.h"

namespace glider::frontend {

constexpr uint64_t kMaxModelJsonBytes = uint64_t{16} << 20;

// Reads and verifies a model. UserError names the file and the field, node or tensor.
// `info` (optional) receives the calibration file the model names ("calibration", a file
// in the model's folder; its existence is checked).
ir::Graph read_model(const std::string& json_path, ModelInfo* info = nullptr);

// Parses the JSON text of a model whose weights are given; `source` names it in errors.
// The weights file named inside the JSON is not opened.
ir::Graph parse_model_json(const std::string& json_text, const std::string& source,
                           std::map<std::string, ir::Tensor> weights);

// Writes DIR/model.json and DIR/model.safetensors (each atomically). Only the constants
// the graph's nodes read are written. Identical graphs give byte-identical files.
// `calibration`: the name of a calibration .npy the caller writes into DIR (empty: none).
void write_model(const ir::Graph& graph, const std::string& dir, const std::string& calibration = "");

// The model's JSON text (weights file name given), as write_model writes it.
std::string model_json(const ir::Graph& graph, const std::string& weights_file, const std::string& calibration = "");

}  // namespace glider::frontend
