#include "tools/glider/tiles_file.h"

#include <nlohmann/json.hpp>

#include "ir/support.h"

namespace glider::tools {

void write_tiles(const std::string& path, const std::vector<passes::LayerTuning>& rows, const std::string& target,
                 const std::string& tuner, const std::string& model, const std::string& model_hash) {
  nlohmann::ordered_json doc;
  doc["format"] = "glider-tiles";
  doc["version"] = 1;
  doc["target"] = target;
  doc["tuner"] = tuner;
  doc["model"] = model;
  doc["model_hash"] = model_hash;
  doc["layers"] = nlohmann::ordered_json::array();
  for (const passes::LayerTuning& r : rows) {
    const passes::Tiling& t = r.result.tiling;
    nlohmann::ordered_json j;
    j["name"] = r.layer.name;
    j["tile"] = {t.rows, t.cols, t.channels};
    j["order"] = t.order == passes::LoopOrder::WeightsOuter ? "weights_outer" : "inputs_outer";
    j["l1_bytes"] = r.result.cost.l1_bytes;
    j["predicted_cycles"] = static_cast<int64_t>(r.result.cost.total_cycles);
    doc["layers"].push_back(j);
  }
  write_file_atomic(path, doc.dump(2) + "\n");
}

std::map<std::string, passes::Tiling> read_tiles(const std::string& path, const ir::Graph& g) {
  return parse_tiles(read_text_file(path, 16 << 20), path, g);
}

std::map<std::string, passes::Tiling> parse_tiles(const std::string& text, const std::string& path, const ir::Graph& g) {
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    user_error(path + ": not valid JSON: " + e.what());
  }
  if (!doc.is_object() || !doc.contains("format") || doc["format"] != "glider-tiles") {
    user_error(path + ": not a glider tiles file (expected \"format\": \"glider-tiles\"; write one with glider tune -o)");
  }
  if (!doc.contains("version") || doc["version"] != 1) user_error(path + ": tiles file version must be 1");
  if (!doc.contains("layers") || !doc["layers"].is_array()) user_error(path + ": field 'layers' must be an array");
  std::map<std::string, passes::Tiling> out;
  for (size_t i = 0; i < doc["layers"].size(); ++i) {
    const nlohmann::json& l = doc["layers"][i];
    const std::string where = path + ": field 'layers[" + std::to_string(i) + "]'";
    if (!l.is_object() || !l.contains("name") || !l["name"].is_string()) user_error(where + ": needs a \"name\"");
    const std::string name = l["name"].get<std::string>();
    if (!g.find_node(name)) user_error(where + ": the model has no layer " + quote(name));
    if (!l.contains("tile") || !l["tile"].is_array() || l["tile"].size() != 3) {
      user_error(where + ".tile: must be [rows, cols, channels]");
    }
    int64_t v[3];
    for (size_t k = 0; k < 3; ++k) {
      if (!l["tile"][k].is_number_integer() || l["tile"][k].get<int64_t>() < 1 || l["tile"][k].get<int64_t>() > (1 << 20)) {
        user_error(where + ".tile[" + std::to_string(k) + "]: must be an integer in 1..2^20");
      }
      v[k] = l["tile"][k].get<int64_t>();
    }
    passes::Tiling t;
    t.rows = v[0];
    t.cols = v[1];
    t.channels = v[2];
    if (l.contains("order") && !l["order"].is_string()) user_error(where + ".order: must be a string");
    const std::string order = l.value("order", "weights_outer");
    if (order != "weights_outer" && order != "inputs_outer") {
      user_error(where + ".order: must be weights_outer or inputs_outer, not " + quote(order));
    }
    t.order = order == "weights_outer" ? passes::LoopOrder::WeightsOuter : passes::LoopOrder::InputsOuter;
    if (!out.emplace(name, t).second) user_error(where + ": layer " + quote(name) + " is listed twice");
  }
  return out;
}

}  // namespace glider::tools
