#include "frontend/native/model_io.h"

#include <filesystem>
#include <nlohmann/json.hpp>
#include <set>

#include "frontend/native/safetensors.h"
#include "ir/ops.h"
#include "ir/support.h"
#include "ir/verifier.h"

namespace glider::frontend {

namespace {

using nlohmann::json;

// Field access that names the JSON path on every failure.
class Reader {
 public:
  explicit Reader(std::string source) : source_(std::move(source)) {}

  [[noreturn]] void fail(const std::string& path, const std::string& what) const {
    user_error(source_ + ": field '" + path + "': " + what);
  }

  const json& field(const json& obj, const std::string& path, const char* key) const {
    if (!obj.is_object()) fail(path, "must be an object");
    auto it = obj.find(key);
    if (it == obj.end()) fail(join(path, key), "is missing");
    return *it;
  }
  std::string string(const json& obj, const std::string& path, const char* key) const {
    const json& v = field(obj, path, key);
    if (!v.is_string()) fail(join(path, key), "must be a string");
    return v.get<std::string>();
  }
  std::vector<std::string> strings(const json& obj, const std::string& path, const char* key, bool optional) const {
    std::vector<std::string> out;
    if (optional && (!obj.is_object() || !obj.contains(key))) return out;
    const json& v = field(obj, path, key);
    if (!v.is_array()) fail(join(path, key), "must be an array of strings");
    for (size_t i = 0; i < v.size(); ++i) {
      if (!v[i].is_string()) fail(join(path, key) + "[" + std::to_string(i) + "]", "must be a string");
      out.push_back(v[i].get<std::string>());
    }
    return out;
  }
  std::vector<int64_t> ints(const json& v, const std::string& path) const {
    if (!v.is_array() || v.size() > 8) fail(path, "must be an array of at most 8 integers");
    std::vector<int64_t> out;
    for (size_t i = 0; i < v.size(); ++i) {
      if (!v[i].is_number_integer()) fail(path + "[" + std::to_string(i) + "]", "must be an integer");
      // Integers beyond int64 arrive as unsigned: saturate instead of wrapping to negative,
      // so the verifier reports them as too large, naming the input or node.
      const bool huge = v[i].is_number_unsigned() && v[i].get<uint64_t>() > uint64_t{INT64_MAX};
      out.push_back(huge ? INT64_MAX : v[i].get<int64_t>());
    }
    return out;
  }
  const json& array(const json& obj, const std::string& path, const char* key) const {
    const json& v = field(obj, path, key);
    if (!v.is_array()) fail(join(path, key), "must be an array");
    return v;
  }

  static std::string join(const std::string& path, const char* key) { return path.empty() ? key : path + "." + key; }
  static std::string at(const char* key, size_t i) { return std::string(key) + "[" + std::to_string(i) + "]"; }

 private:
  std::string source_;
};

std::string known_ops() {
  std::string s;
  for (int i = 0; i < ir::kNumOps; ++i) s += std::string(i ? ", " : "") + ir::op_name(static_cast<ir::OpKind>(i));
  return s;
}

// A misspelt key would otherwise be ignored and the error would surface far away.
void check_keys(const Reader& r, const json& obj, const std::string& path, std::initializer_list<const char*> allowed) {
  if (!obj.is_object()) r.fail(path.empty() ? "(top level)" : path, "must be an object");
  for (auto it = obj.begin(); it != obj.end(); ++it) {
    bool ok = false;
    for (const char* a : allowed) ok = ok || it.key() == a;
    if (!ok) {
      std::string list;
      for (const char* a : allowed) list += std::string(list.empty() ? "" : ", ") + a;
      r.fail(Reader::join(path, it.key().c_str()), "unknown key " + quote(it.key()) + "; the keys here are " + list);
    }
  }
}

}  // namespace

ir::Graph parse_model_json(const std::string& json_text, const std::string& source,
                           std::map<std::string, ir::Tensor> weights) {
  json doc;
  try {
    doc = json::parse(json_text);
  } catch (const json::exception& e) {
    user_error(source + ": not valid JSON: " + e.what());
  }
  const Reader r(source);
  if (!doc.is_object() || !doc.contains("format") || doc["format"] != "glider-model") {
    user_error(source + ": not a glider model (expected \"format\": \"glider-model\" at the top level)");
  }
  const json& version = r.field(doc, "", "version");
  if (!version.is_number_integer() || version.get<int64_t>() != 1) {
    user_error(source + ": model format version " + version.dump() +
               " is not supported; this glider reads version 1 (re-export the model with a matching glider)");
  }

  check_keys(r, doc, "", {"format", "version", "name", "weights", "calibration", "inputs", "vocabulary", "instructions",
                          "actions", "nodes", "outputs"});
  if (doc.contains("calibration")) r.string(doc, "", "calibration");
  ir::Graph g;
  g.name = r.string(doc, "", "name");
  g.vocabulary = r.strings(doc, "", "vocabulary", true);
  g.instructions = r.strings(doc, "", "instructions", true);
  g.actions = r.strings(doc, "", "actions", true);

  const json& inputs = r.array(doc, "", "inputs");
  for (size_t i = 0; i < inputs.size(); ++i) {
    const std::string path = Reader::at("inputs", i);
    check_keys(r, inputs[i], path, {"name", "kind", "dtype", "shape", "scale", "pad_id"});
    ir::Input in;
    in.name = r.string(inputs[i], path, "name");
    const std::string kind = r.string(inputs[i], path, "kind");
    const auto k = ir::parse_input_kind(kind);
    if (!k) r.fail(path + ".kind", quote(kind) + " is not an input kind (image, tokens, instruction_id, previous_action)");
    in.kind = *k;
    const std::string dtype = r.string(inputs[i], path, "dtype");
    const auto d = ir::parse_dtype(dtype);
    if (!d) r.fail(path + ".dtype", quote(dtype) + " is not a dtype (u8, i32, i8, f32)");
    in.dtype = *d;
    in.shape = r.ints(r.field(inputs[i], path, "shape"), path + ".shape");
    if (inputs[i].contains("scale")) {
      const json& s = inputs[i]["scale"];
      if (!s.is_number()) r.fail(path + ".scale", "must be a number");
      in.scale = s.get<float>();
    }
    if (inputs[i].contains("pad_id")) {
      const json& p = inputs[i]["pad_id"];
      if (!p.is_number_integer() || p.get<int64_t>() < 0 || p.get<int64_t>() > INT32_MAX)
        r.fail(path + ".pad_id", "must be a word id (an integer >= 0)");
      in.pad_id = static_cast<int32_t>(p.get<int64_t>());
    }
    g.inputs.push_back(std::move(in));
  }

  std::set<std::string> wanted;
  const json& nodes = r.array(doc, "", "nodes");
  for (size_t i = 0; i < nodes.size(); ++i) {
    const std::string path = Reader::at("nodes", i);
    check_keys(r, nodes[i], path, {"name", "op", "inputs", "attrs"});
    ir::Node node;
    node.name = r.string(nodes[i], path, "name");
    const std::string op = r.string(nodes[i], path, "op");
    const auto kind = ir::parse_op(op);
    if (!kind) r.fail(path + ".op", quote(op) + " is not a glider op; known ops: " + known_ops());
    node.op = *kind;
    node.inputs = r.strings(nodes[i], path, "inputs", false);
    if (nodes[i].contains("attrs")) {
      const json& attrs = nodes[i]["attrs"];
      if (!attrs.is_object()) r.fail(path + ".attrs", "must be an object of integer arrays");
      for (auto it = attrs.begin(); it != attrs.end(); ++it) {
        node.attrs[it.key()] = r.ints(it.value(), path + ".attrs." + it.key());
      }
    }
    for (const std::string& in : node.inputs) wanted.insert(in);
    g.nodes.push_back(std::move(node));
  }

  const json& outputs = r.array(doc, "", "outputs");
  for (size_t i = 0; i < outputs.size(); ++i) {
    const std::string path = Reader::at("outputs", i);
    check_keys(r, outputs[i], path, {"name", "role"});
    g.outputs.push_back({r.string(outputs[i], path, "name"), r.string(outputs[i], path, "role")});
  }

  // Constants: the weight tensors that nodes read. Names that are neither weights nor
  // values stay undefined, and the verifier reports them as dangling edges.
  std::set<std::string> values;
  for (const ir::Input& in : g.inputs) values.insert(in.name);
  for (const ir::Node& n : g.nodes) values.insert(n.name);
  for (const std::string& name : wanted) {
    if (values.count(name)) continue;
    auto it = weights.find(name);
    if (it != weights.end()) g.constants.emplace(name, std::move(it->second));
  }

  try {
    ir::infer_types(g);
  } catch (const UserError& e) {
    user_error(source + ": " + e.what());
  }
  return g;
}

namespace {

void check_relative(const std::string& json_path, const char* field, const std::string& file) {
  if (file.empty() || file.find("..") != std::string::npos || file[0] == '/') {
    user_error(json_path + ": field '" + field + "': " + quote(file) +
               " must be a file name relative to the model's folder, without '..'");
  }
}

}  // namespace

ir::Graph read_model(const std::string& json_path, ModelInfo* info) {
  const std::string text = read_text_file(json_path, kMaxModelJsonBytes);
  // The weights path is read first so its errors name the right file.
  std::string weights_file, calibration;
  try {
    const json doc = json::parse(text);
    if (doc.is_object() && doc.contains("weights") && doc["weights"].is_string()) {
      weights_file = doc["weights"].get<std::string>();
    }
    if (doc.is_object() && doc.contains("calibration") && doc["calibration"].is_string()) {
      calibration = doc["calibration"].get<std::string>();
    }
  } catch (const json::exception&) {
    // parse_model_json reports it with the position.
  }
  const std::filesystem::path dir = std::filesystem::path(json_path).parent_path();
  if (info) {
    info->notes.clear();
    info->calibration.clear();
    if (!calibration.empty()) {
      check_relative(json_path, "calibration", calibration);
      info->calibration = (dir / calibration).string();
      if (!std::filesystem::exists(info->calibration)) {
        user_error(json_path + ": field 'calibration': " + info->calibration +
                   " does not exist (copy the model's folder whole, or remove the field and pass --calib)");
      }
    }
  }
  if (weights_file.empty()) return parse_model_json(text, json_path, {});
  check_relative(json_path, "weights", weights_file);
  Safetensors st = read_safetensors((dir / weights_file).string());
  return parse_model_json(text, json_path, std::move(st.tensors));
}

std::string model_json(const ir::Graph& g, const std::string& weights_file, const std::string& calibration) {
  nlohmann::ordered_json doc;
  doc["format"] = "glider-model";
  doc["version"] = 1;
  doc["name"] = g.name;
  doc["weights"] = weights_file;
  if (!calibration.empty()) doc["calibration"] = calibration;
  doc["inputs"] = nlohmann::ordered_json::array();
  for (const ir::Input& in : g.inputs) {
    nlohmann::ordered_json j;
    j["name"] = in.name;
    j["kind"] = ir::input_kind_name(in.kind);
    j["dtype"] = ir::dtype_name(in.dtype);
    j["shape"] = in.shape;
    if (in.kind == ir::InputKind::Image) j["scale"] = in.scale;
    if (in.kind == ir::InputKind::Tokens && in.pad_id >= 0) j["pad_id"] = in.pad_id;
    doc["inputs"].push_back(j);
  }
  doc["vocabulary"] = g.vocabulary;
  doc["instructions"] = g.instructions;
  doc["actions"] = g.actions;
  doc["nodes"] = nlohmann::ordered_json::array();
  for (const ir::Node& n : g.nodes) {
    nlohmann::ordered_json j;
    j["name"] = n.name;
    j["op"] = ir::op_name(n.op);
    j["inputs"] = n.inputs;
    if (!n.attrs.empty()) {
      nlohmann::ordered_json attrs = nlohmann::ordered_json::object();
      for (const auto& [k, v] : n.attrs) attrs[k] = v;
      j["attrs"] = attrs;
    }
    doc["nodes"].push_back(j);
  }
  doc["outputs"] = nlohmann::ordered_json::array();
  for (const ir::Output& o : g.outputs) doc["outputs"].push_back({{"name", o.name}, {"role", o.role}});
  return doc.dump(2) + "\n";
}

void write_model(const ir::Graph& g, const std::string& dir, const std::string& calibration) {
  Safetensors st;
  st.metadata["generator"] = "glider";
  for (const ir::Node& n : g.nodes) {
    for (const std::string& in : n.inputs) {
      if (const ir::Tensor* t = g.find_constant(in)) st.tensors[in] = *t;
    }
  }
  const std::filesystem::path base(dir);
  write_safetensors((base / "model.safetensors").string(), st);
  write_file_atomic((base / "model.json").string(), model_json(g, "model.safetensors", calibration));
}

}  // namespace glider::frontend
