#include "models/rl/export.h"

#include "support/file.h"

#include <cstdio>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <stdexcept>

namespace glider::rl {
namespace {

using nlohmann::json;

// A float tensor as glider stores it: shape and row-major data.
struct Blob {
  std::vector<int64_t> shape;
  std::vector<float> data;
};

Blob blob_of(const torch::Tensor& t) {
  const torch::Tensor c = t.detach().to(torch::kFloat32).contiguous();
  Blob b;
  b.shape = c.sizes().vec();
  b.data.assign(c.data_ptr<float>(), c.data_ptr<float>() + c.numel());
  return b;
}

std::string safetensors_bytes(const std::map<std::string, Blob>& tensors) {
  json header = json::object();
  size_t offset = 0;
  for (const auto& [name, b] : tensors) {  // std::map: sorted by name, so reproducible
    const size_t bytes = b.data.size() * sizeof(float);
    header[name] = {{"dtype", "F32"}, {"shape", b.shape}, {"data_offsets", {offset, offset + bytes}}};
    offset += bytes;
  }
  std::string h = header.dump();
  h.append((8 - h.size() % 8) % 8, ' ');  // align the data to 8 bytes
  std::string out(8, '\0');
  const uint64_t n = h.size();
  for (int i = 0; i < 8; ++i) out[i] = static_cast<char>((n >> (8 * i)) & 0xff);
  out += h;
  for (const auto& [name, b] : tensors)
    out.append(reinterpret_cast<const char*>(b.data.data()), b.data.size() * sizeof(float));
  return out;
}

}  // namespace

void write_file_atomic(const std::string& path, const std::string& bytes) {
  std::string error;
  if (!support::write_file_atomic(path, bytes.data(), bytes.size(), &error)) throw std::runtime_error(path + ": " + error);
}

void export_model(PolicyNet& net, const ExportInfo& info, const std::string& dir) {
  const NetConfig& c = net->config();
  std::map<std::string, Blob> t;
  json nodes = json::array();
  auto node = [&](const std::string& name, const std::string& op, std::vector<std::string> inputs, json attrs = nullptr) {
    json n = {{"name", name}, {"op", op}, {"inputs", inputs}};
    if (!attrs.is_null()) n["attrs"] = attrs;
    nodes.push_back(n);
  };

  // Text branch. Without language the GRU is still written (the compiler folds it away) and
  // FC1's text columns are zero, so the deployed policy ignores the instruction exactly as
  // the trained one did.
  t["embed.weight"] = blob_of(net->embed->weight);
  t["gru.w_ih"] = blob_of(net->gru->named_parameters()["weight_ih_l0"]);
  t["gru.w_hh"] = blob_of(net->gru->named_parameters()["weight_hh_l0"]);
  t["gru.b_ih"] = blob_of(net->gru->named_parameters()["bias_ih_l0"]);
  t["gru.b_hh"] = blob_of(net->gru->named_parameters()["bias_hh_l0"]);
  node("embed", "embedding", {"tokens", "embed.weight"});
  node("gru", "gru", {"embed", "gru.w_ih", "gru.w_hh", "gru.b_ih", "gru.b_hh"});

  // Image branch: libtorch's [Cout, Cin, Kh, Kw] becomes glider's [Cout, Kh, Kw, Cin].
  std::string x = "image";
  for (size_t i = 0; i < net->convs.size(); ++i) {
    const std::string k = std::to_string(i + 1);
    t["conv" + k + ".weight"] = blob_of(net->convs[i]->weight.permute({0, 2, 3, 1}));
    t["conv" + k + ".bias"] = blob_of(net->convs[i]->bias);
    const int s = c.convs[i].stride;
    node("conv" + k, "conv2d", {x, "conv" + k + ".weight", "conv" + k + ".bias"},
         {{"stride", {s, s}}, {"pad", {0, 0, 0, 0}}});
    node("relu" + k, "relu", {"conv" + k});
    x = "relu" + k;
    if (c.convs[i].pool) {
      node("pool" + k, "maxpool2d", {x}, {{"kernel", {2, 2}}, {"stride", {2, 2}}});
      x = "pool" + k;
    }
  }
  node("flatten", "flatten", {x});
  if (c.previous_action) {
    // One step of memory: the one-hot of the previous action, as a vector_map over an
    // identity table (glider folds it into FC1's bias table with the instruction's).
    t["previous_action.table"] = blob_of(torch::eye(c.actions));
    node("previous_action_map", "vector_map", {"previous_action", "previous_action.table"});
    node("concat", "concat", {"flatten", "gru", "previous_action_map"});
  } else {
    node("concat", "concat", {"flatten", "gru"});
  }
  torch::Tensor fc1_w = net->fc1->weight.detach().clone();
  if (!c.language) fc1_w.narrow(1, net->image_features(), c.text_dim).zero_();
  t["fc1.weight"] = blob_of(fc1_w);
  t["fc1.bias"] = blob_of(net->fc1->bias);
  node("fc1", "dense", {"concat", "fc1.weight", "fc1.bias"});
  node("fc1_relu", "relu", {"fc1"});
  t["logits.weight"] = blob_of(net->actor->weight);
  t["logits.bias"] = blob_of(net->actor->bias);
  t["value.weight"] = blob_of(net->critic->weight);
  t["value.bias"] = blob_of(net->critic->bias);
  node("logits", "dense", {"fc1_relu", "logits.weight", "logits.bias"});
  node("value", "dense", {"fc1_relu", "value.weight", "value.bias"});

  std::vector<std::string> vocab = info.vocabulary;
  if (!vocab.empty()) vocab[0] = "<unk>";
  json inputs = {{{"name", "image"}, {"kind", "image"}, {"dtype", "u8"}, {"shape", {c.height, c.width, c.channels}},
                  {"scale", c.input_scale}},
                 {{"name", "tokens"}, {"kind", "tokens"}, {"dtype", "i32"}, {"shape", {-1}}}};
  if (c.previous_action)
    inputs.push_back({{"name", "previous_action"}, {"kind", "previous_action"}, {"dtype", "i32"}, {"shape", {1}}});
  json model = {
      {"format", "glider-model"},
      {"version", 1},
      {"name", info.name},
      {"weights", "model.safetensors"},
      {"inputs", inputs},
      {"vocabulary", vocab},
      {"instructions", info.instructions},
      {"actions", info.actions},
      {"nodes", nodes},
      {"outputs", {{{"name", "logits"}, {"role", "action_logits"}}, {{"name", "value"}, {"role", "value"}}}},
  };
  // Calibration frames recorded for this model (glider-rl export) stay named when a later
  // checkpoint rewrites the model: the observations do not change with the weights.
  if (std::ifstream(dir + "/calibration.npy").good()) model["calibration"] = "calibration.npy";
  write_file_atomic(dir + "/model.safetensors", safetensors_bytes(t));
  write_file_atomic(dir + "/model.json", model.dump(2) + "\n");
}

void import_weights(PolicyNet& net, const std::map<std::string, torch::Tensor>& tensors, const std::string& source) {
  torch::NoGradGuard no_grad;
  auto shape_text = [](c10::IntArrayRef s) {
    std::string t = "[";
    for (size_t i = 0; i < s.size(); ++i) t += (i ? ", " : "") + std::to_string(s[i]);
    return t + "]";
  };
  // glider's name, the parameter, and whether glider's layout differs (convolutions).
  auto set = [&](const std::string& name, torch::Tensor param, bool conv) {
    const auto it = tensors.find(name);
    if (it == tensors.end())
      throw std::invalid_argument(source + ": no tensor \"" + name + "\" (not a model glider-rl exported?)");
    torch::Tensor v = it->second.to(torch::kFloat32);
    if (conv && v.dim() == 4) v = v.permute({0, 3, 1, 2});  // [Cout, Kh, Kw, Cin] -> [Cout, Cin, Kh, Kw]
    if (v.sizes() != param.sizes())
      throw std::invalid_argument(source + ": tensor \"" + name + "\" is " + shape_text(v.sizes()) + ", this network's is " +
                                  shape_text(param.sizes()) + " (same --env, --image, --text-dim, --word-dim needed)");
    param.copy_(v);
  };
  set("embed.weight", net->embed->weight, false);
  auto gru = net->gru->named_parameters();
  set("gru.w_ih", gru["weight_ih_l0"], false);
  set("gru.w_hh", gru["weight_hh_l0"], false);
  set("gru.b_ih", gru["bias_ih_l0"], false);
  set("gru.b_hh", gru["bias_hh_l0"], false);
  for (size_t i = 0; i < net->convs.size(); ++i) {
    const std::string k = std::to_string(i + 1);
    set("conv" + k + ".weight", net->convs[i]->weight, true);
    set("conv" + k + ".bias", net->convs[i]->bias, false);
  }
  if (tensors.count("conv" + std::to_string(net->convs.size() + 1) + ".weight"))
    throw std::invalid_argument(source + ": it has more convolutions than this network's " +
                                std::to_string(net->convs.size()) + " (same --env and --image needed)");
  // A previous-action network from one without: FC1's last `actions` columns start at zero.
  const auto fc1_it = tensors.find("fc1.weight");
  const int64_t memory = net->config().previous_action ? net->config().actions : 0;
  if (memory > 0 && fc1_it != tensors.end() && fc1_it->second.dim() == 2 &&
      fc1_it->second.size(0) == net->fc1->weight.size(0) && fc1_it->second.size(1) + memory == net->fc1->weight.size(1)) {
    net->fc1->weight.zero_();
    net->fc1->weight.narrow(1, 0, fc1_it->second.size(1)).copy_(fc1_it->second.to(torch::kFloat32));
  } else {
    set("fc1.weight", net->fc1->weight, false);
  }
  set("fc1.bias", net->fc1->bias, false);
  set("logits.weight", net->actor->weight, false);
  set("logits.bias", net->actor->bias, false);
  set("value.weight", net->critic->weight, false);
  set("value.bias", net->critic->bias, false);
}

}  // namespace glider::rl
