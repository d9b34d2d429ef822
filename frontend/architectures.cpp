#include "frontend/architectures.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <set>
#include <sstream>

#include "ir/support.h"
#include "ir/verifier.h"

namespace glider::frontend {

namespace {

using ir::Graph;
using ir::Node;
using ir::OpKind;
using ir::Tensor;

// PyTorch's default init for Linear/Conv/GRU: U(-1/sqrt(fan_in), 1/sqrt(fan_in)), drawn
// from 53-bit integers so the weights do not depend on the standard library's
// distributions.
class Init {
 public:
  explicit Init(uint64_t seed) : rng_(seed) {}
  Tensor uniform(const ir::Shape& shape, double bound) {
    std::vector<float> data(static_cast<size_t>(ir::num_elements(shape)));
    for (float& v : data) {
      const double u = static_cast<double>(rng_() >> 11) * (1.0 / 9007199254740992.0);
      v = static_cast<float>((2.0 * u - 1.0) * bound);
    }
    return Tensor::from_f32(shape, std::move(data));
  }
  Tensor fan_in(const ir::Shape& shape, int64_t fan) { return uniform(shape, 1.0 / std::sqrt(static_cast<double>(fan))); }

 private:
  std::mt19937_64 rng_;
};

class Builder {
 public:
  Builder(Graph& g, uint64_t seed) : g_(g), init_(seed) {}

  std::string conv(const std::string& name, const std::string& x, int64_t cin, int64_t cout, int64_t kh, int64_t kw,
                   int64_t sh, int64_t sw) {
    const int64_t fan = cin * kh * kw;
    g_.constants[name + ".weight"] = init_.fan_in({cout, kh, kw, cin}, fan);
    g_.constants[name + ".bias"] = init_.fan_in({cout}, fan);
    g_.nodes.push_back(ir::make_node(name, OpKind::Conv2d, {x, name + ".weight", name + ".bias"},
                                     {{"stride", {sh, sw}}, {"pad", {0, 0, 0, 0}}}));
    return name;
  }
  std::string dense(const std::string& name, const std::string& x, int64_t k, int64_t n) {
    g_.constants[name + ".weight"] = init_.fan_in({n, k}, k);
    g_.constants[name + ".bias"] = init_.fan_in({n}, k);
    g_.nodes.push_back(ir::make_node(name, OpKind::Dense, {x, name + ".weight", name + ".bias"}));
    return name;
  }
  std::string unary(const std::string& name, OpKind op, const std::string& x, ir::Attrs attrs = {}) {
    g_.nodes.push_back(ir::make_node(name, op, {x}, std::move(attrs)));
    return name;
  }
  std::string text_encoder(int64_t vocab, int64_t word_dim, int64_t hidden) {
    g_.constants["embed.weight"] = init_.uniform({vocab, word_dim}, 1.0);  // nn.Embedding: N(0,1); uniform here
    g_.nodes.push_back(ir::make_node("embed", OpKind::Embedding, {"tokens", "embed.weight"}));
    g_.constants["gru.w_ih"] = init_.fan_in({3 * hidden, word_dim}, hidden);
    g_.constants["gru.w_hh"] = init_.fan_in({3 * hidden, hidden}, hidden);
    g_.constants["gru.b_ih"] = init_.fan_in({3 * hidden}, hidden);
    g_.constants["gru.b_hh"] = init_.fan_in({3 * hidden}, hidden);
    g_.nodes.push_back(ir::make_node("gru", OpKind::Gru, {"embed", "gru.w_ih", "gru.w_hh", "gru.b_ih", "gru.b_hh"}));
    return "gru";
  }
  // Output width of the last node (types are inferred as we go).
  int64_t width_of(const std::string& name) {
    Graph partial = g_;  // not yet complete: give it an output so it verifies
    partial.outputs = {{name, "partial"}};
    ir::infer_types(partial);
    return ir::num_elements(partial.find_node(name)->shape);
  }

 private:
  Graph& g_;
  Init init_;
};

std::vector<std::string> vocabulary_of(const std::vector<std::string>& instructions) {
  std::set<std::string> words;
  for (const std::string& text : instructions) {
    std::istringstream is(ir::normalize_instruction(text));
    std::string w;
    while (is >> w) words.insert(w);
  }
  std::vector<std::string> vocab = {"<unk>"};  // id 0 reserved, as in the training module
  vocab.insert(vocab.end(), words.begin(), words.end());
  return vocab;
}

std::vector<std::string> default_actions(const std::string& arch) {
  // Mini-Grid's action set; the drone's is assumed until its environment fixes one.
  if (arch == "minigrid") return {"left", "right", "forward", "pickup", "drop", "toggle", "done"};
  return {"forward", "turn_left", "turn_right", "up", "down", "stop"};
}

}  // namespace

std::vector<std::string> default_instructions(const std::string& arch) {
  if (arch == "minigrid") {
    // Table 1's Mini-Grid phrasings over Minigrid's six colours ("grey", as Minigrid spells it).
    std::vector<std::string> out;
    for (const char* c : {"red", "green", "blue", "purple", "yellow", "grey"}) {
      out.push_back(std::string("go to the ") + c + " door");
    }
    out.push_back("use the red door");
    out.push_back("go through the blue door");
    out.push_back("open the grey door");
    return out;
  }
  return {"fly to the red sphere", "fly to the green sphere", "fly to the blue sphere",
          "aviate towards the red sphere"};
}

std::vector<std::string> read_instruction_file(const std::string& path) {
  const std::string text = read_text_file(path, 1 << 20);
  std::vector<std::string> out;
  std::istringstream is(text);
  std::string line;
  while (std::getline(is, line)) {
    const std::string norm = ir::normalize_instruction(line);
    if (norm.empty() || norm[0] == '#') continue;
    out.push_back(line);
  }
  if (out.empty()) user_error(path + ": no instructions (one per line; '#' starts a comment)");
  return out;
}

ir::Graph make_model(const ArchOptions& o) {
  if (o.arch != "paper" && o.arch != "minigrid") {
    user_error("unknown architecture " + quote(o.arch) + " (use paper or minigrid)");
  }
  if (o.image_width < 1 || o.image_height < 1 || o.image_width > 4096 || o.image_height > 4096) {
    user_error("image size " + std::to_string(o.image_width) + "x" + std::to_string(o.image_height) +
               " is out of range (1..4096 per side)");
  }
  if (o.channels < 1 || o.channels > 16) user_error("channels must be in 1..16");
  if (o.text_dim < 1 || o.text_dim > 4096) user_error("--text-dim must be in 1..4096");
  if (o.word_dim < 1 || o.word_dim > 4096) user_error("--word-dim must be in 1..4096");
  if (o.actions < 0 || o.actions > 1024) user_error("--actions must be in 1..1024");

  Graph g;
  std::ostringstream name;
  name << o.arch << "-" << o.image_width << "x" << o.image_height << "-t" << o.text_dim;
  g.name = name.str();
  g.instructions = o.instructions.empty() ? default_instructions(o.arch) : o.instructions;
  g.vocabulary = vocabulary_of(g.instructions);
  g.actions = default_actions(o.arch);
  if (o.actions > 0 && o.actions != static_cast<int64_t>(g.actions.size())) {
    g.actions.clear();
    for (int64_t i = 0; i < o.actions; ++i) g.actions.push_back("action" + std::to_string(i));
  }
  g.inputs.push_back(ir::make_input("image", ir::InputKind::Image, {o.image_height, o.image_width, o.channels}));
  g.inputs.push_back(ir::make_input("tokens", ir::InputKind::Tokens, {ir::kDynamic}));

  Builder b(g, o.seed);
  const std::string text = b.text_encoder(static_cast<int64_t>(g.vocabulary.size()), o.word_dim, o.text_dim);
  std::string x;
  int64_t hidden = 0;
  if (o.arch == "paper") {
    x = b.unary("relu1", OpKind::Relu, b.conv("conv1", "image", o.channels, 32, 8, 8, 4, 4));
    x = b.unary("relu2", OpKind::Relu, b.conv("conv2", x, 32, 64, 4, 4, 2, 2));
    x = b.unary("relu3", OpKind::Relu, b.conv("conv3", x, 64, 64, 3, 3, 1, 1));
    hidden = 512;
  } else {
    const bool symbolic = o.image_width == 7 && o.image_height == 7;
    if (o.image_width < 7 || o.image_height < 7) {
      user_error("the minigrid architecture needs an image of at least 7x7 (a symbolic view, or an RGB view of 7x7 "
                 "tiles such as 56x56); got " + std::to_string(o.image_width) + "x" + std::to_string(o.image_height));
    }
    x = "image";
    int64_t cin = o.channels;
    if (!symbolic) {
      const int64_t th = o.image_height / 7, tw = o.image_width / 7;
      x = b.unary("relu0", OpKind::Relu, b.conv("conv0", x, cin, 16, th, tw, th, tw));
      cin = 16;
    }
    x = b.unary("relu1", OpKind::Relu, b.conv("conv1", x, cin, 16, 2, 2, 1, 1));
    x = b.unary("pool1", OpKind::MaxPool2d, x, {{"kernel", {2, 2}}, {"stride", {2, 2}}});
    x = b.unary("relu2", OpKind::Relu, b.conv("conv2", x, 16, 32, 2, 2, 1, 1));
    x = b.unary("relu3", OpKind::Relu, b.conv("conv3", x, 32, 64, 2, 2, 1, 1));
    hidden = 64;
  }
  x = b.unary("flatten", OpKind::Flatten, x);
  const int64_t features = b.width_of(x);
  // FC1 dominates the model; refuse before allocating it rather than after.
  constexpr int64_t kMaxFc1Elements = int64_t{1} << 28;
  if ((features + o.text_dim) * hidden > kMaxFc1Elements) {
    user_error("image " + std::to_string(o.image_width) + "x" + std::to_string(o.image_height) + " gives fc1 a [" +
               std::to_string(hidden) + ", " + std::to_string(features + o.text_dim) +
               "] weight, above init-model's limit of 2^28 elements (1 GiB in float); use a smaller image");
  }
  g.nodes.push_back(ir::make_node("concat", OpKind::Concat, {x, text}));
  x = b.unary("fc1_relu", OpKind::Relu, b.dense("fc1", "concat", features + o.text_dim, hidden));
  b.dense("logits", x, hidden, static_cast<int64_t>(g.actions.size()));
  b.dense("value", x, hidden, 1);
  g.outputs = {{"logits", "action_logits"}, {"value", "value"}};
  ir::infer_types(g);
  return g;
}

}  // namespace glider::frontend
