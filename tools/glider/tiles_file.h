// The tiles file `glider tune -o` writes and `glider compile --tiles` reads:
//   {"format": "glider-tiles", "version": 1, "target": TARGET_NAME, "tuner": "nlopt",
//    "model": NAME, "model_hash": HASH,
//    "layers": [{"name": "conv1", "tile": [rows, cols, channels], "order": "weights_outer",
//                "l1_bytes": ..., "predicted_cycles": ...}, ...]}
#pragma once

#include <map>
#include <string>
#include <vector>

#include "passes/tile.h"

namespace glider::tools {

void write_tiles(const std::string& path, const std::vector<passes::LayerTuning>& rows, const std::string& target,
                 const std::string& tuner, const std::string& model, const std::string& model_hash);

// Layer -> tiling. UserError naming the file and the field on anything malformed; layers
// the graph does not have are an error naming them.
std::map<std::string, passes::Tiling> read_tiles(const std::string& path, const ir::Graph& deployed);
// The same from the file's text; `path` names it in errors.
std::map<std::string, passes::Tiling> parse_tiles(const std::string& text, const std::string& path,
                                                  const ir::Graph& deployed);

}  // namespace glider::tools
