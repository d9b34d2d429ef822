#include "ir/interpreter.h"

#include <set>

#include "ir/ops.h"
#include "ir/support.h"

namespace glider::ir {

namespace {

Tensor image_tensor(const Input& in, const std::vector<uint8_t>& image) {
  const int64_t n = num_elements(in.shape);
  if (static_cast<int64_t>(image.size()) != n) {
    user_error("image has " + std::to_string(image.size()) + " bytes but input " + quote(in.name) + " expects " +
               shape_str(in.shape) + " = " + std::to_string(n) + " (HWC, uint8)");
  }
  Tensor t;
  t.dtype = DType::U8;
  t.shape = in.shape;
  t.u8 = image;
  return t;
}

Tensor previous_action_tensor(const Graph& graph, int previous_action) {
  if (previous_action < 0 || previous_action >= static_cast<int>(graph.actions.size())) {
    user_error("previous action " + std::to_string(previous_action) + " is not one of the model's " +
               std::to_string(graph.actions.size()) + " actions");
  }
  return Tensor::from_i32({1}, {previous_action});
}

}  // namespace

Values make_feeds(const Graph& graph, const std::vector<uint8_t>& image, int instruction_id, int previous_action) {
  if (instruction_id < 0 || instruction_id >= static_cast<int>(graph.instructions.size())) {
    user_error("instruction id " + std::to_string(instruction_id) + " is not declared (the model declares " +
               std::to_string(graph.instructions.size()) + " instructions)");
  }
  Values feeds;
  for (const Input& in : graph.inputs) {
    switch (in.kind) {
      case InputKind::Image: feeds[in.name] = image_tensor(in, image); break;
      case InputKind::Tokens: {
        std::vector<int32_t> ids = tokenize(graph, graph.instructions[static_cast<size_t>(instruction_id)]);
        const int64_t len = static_cast<int64_t>(ids.size());
        feeds[in.name] = Tensor::from_i32({len}, std::move(ids));
        break;
      }
      case InputKind::InstructionId: feeds[in.name] = Tensor::from_i32({1}, {instruction_id}); break;
      case InputKind::PreviousAction: feeds[in.name] = previous_action_tensor(graph, previous_action); break;
    }
  }
  return feeds;
}

Values make_feeds_text(const Graph& graph, const std::vector<uint8_t>& image, const std::string& text,
                       int previous_action) {
  Values feeds;
  for (const Input& in : graph.inputs) {
    switch (in.kind) {
      case InputKind::Image: feeds[in.name] = image_tensor(in, image); break;
      case InputKind::Tokens: {
        std::vector<int32_t> ids = tokenize(graph, text);
        const int64_t len = static_cast<int64_t>(ids.size());
        feeds[in.name] = Tensor::from_i32({len}, std::move(ids));
        break;
      }
      case InputKind::InstructionId:
        user_error("this graph takes an instruction id (its GRU was replaced by a vector map), so free text "
                   "cannot be evaluated; pass one of the declared instructions instead");
      case InputKind::PreviousAction: feeds[in.name] = previous_action_tensor(graph, previous_action); break;
    }
  }
  return feeds;
}

Values evaluate(const Graph& graph, const Values& feeds, const std::vector<std::string>& wanted) {
  Values env;
  for (const Input& in : graph.inputs) {
    auto it = feeds.find(in.name);
    if (it == feeds.end()) user_error("no value given for graph input " + quote(in.name));
    const Tensor& given = it->second;
    if (in.kind == InputKind::Image && in.quant) {
      GLIDER_INTERNAL_CHECK(given.dtype == DType::U8 && given.shape == in.shape, "image feed type");
      env[in.name] = given;  // the quantised graph computes on the pixels themselves
    } else if (in.kind == InputKind::Image) {
      GLIDER_INTERNAL_CHECK(given.dtype == DType::U8 && given.shape == in.shape, "image feed type");
      std::vector<float> pixels(given.u8.size());
      for (size_t i = 0; i < pixels.size(); ++i) pixels[i] = static_cast<float>(given.u8[i]) * in.scale;
      env[in.name] = Tensor::from_f32(in.shape, std::move(pixels));
    } else {
      GLIDER_INTERNAL_CHECK(given.dtype == DType::I32, "integer feed for " + in.name);
      env[in.name] = given;
    }
  }

  std::vector<const Tensor*> args;
  for (const Node& node : graph.nodes) {
    args.clear();
    for (const std::string& name : node.inputs) {
      auto it = env.find(name);
      if (it != env.end()) {
        args.push_back(&it->second);
        continue;
      }
      const Tensor* c = graph.find_constant(name);
      GLIDER_INTERNAL_CHECK(c != nullptr, "evaluate: " + name + " is undefined (the graph was not verified)");
      if (c->elided) {
        user_error("constant " + quote(name) + " was elided in the IR text it came from; its data is unknown, so "
                   "node " + quote(node.name) + " cannot be evaluated");
      }
      args.push_back(c);
    }
    Tensor out;
    const OpInfo& info = op_info(node.op);
    if (node.quant) {
      GLIDER_INTERNAL_CHECK(info.eval_q != nullptr, std::string("op ") + info.name + " has no integer semantics");
      std::vector<const QuantInfo*> quant;
      for (const std::string& name : node.inputs) quant.push_back(value_quant(graph, name));
      info.eval_q(node, args, quant, out);
    } else {
      info.eval(node, args, out);
    }
    env[node.name] = std::move(out);
  }

  Values result;
  std::vector<std::string> names = wanted;
  if (names.empty()) {
    for (const Output& out : graph.outputs) names.push_back(out.name);
  }
  for (const std::string& name : names) {
    auto it = env.find(name);
    if (it == env.end()) user_error("evaluate: " + quote(name) + " is not a value of the graph");
    result[name] = it->second;
  }
  return result;
}

int argmax(const std::vector<float>& logits) {
  int best = 0;
  for (size_t i = 1; i < logits.size(); ++i) {
    if (logits[i] > logits[static_cast<size_t>(best)]) best = static_cast<int>(i);
  }
  return best;
}

}  // namespace glider::ir
