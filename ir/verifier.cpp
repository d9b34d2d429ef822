#include "ir/verifier.h"

#include <cmath>
#include <set>

#include "ir/ops.h"
#include "ir/support.h"

namespace glider::ir {

namespace {

// Caps that keep a hostile model from asking for absurd work (docs/model-format.md).
constexpr int64_t kMaxElements = int64_t{1} << 31;
constexpr size_t kMaxNodes = 10000;
constexpr size_t kMaxInstructions = 4096;

void check_shape(const std::string& what, const Shape& shape, bool allow_dynamic_first) {
  if (shape.size() > 8) user_error(what + ": rank " + std::to_string(shape.size()) + " is above the limit of 8");
  int64_t n = 1;
  for (size_t i = 0; i < shape.size(); ++i) {
    const int64_t d = shape[i];
    if (d == kDynamic && allow_dynamic_first && i == 0) continue;
    if (d < 0) user_error(what + ": dimension " + std::to_string(i) + " is negative (" + std::to_string(d) + ")");
    if (d > kMaxElements || (d != 0 && n > kMaxElements / d)) {
      user_error(what + ": shape " + shape_str(shape) + " has more than 2^31 elements");
    }
    n *= d;
  }
}

void check_input(const Input& in) {
  const std::string what = "input " + quote(in.name);
  switch (in.kind) {
    case InputKind::Image:
      if (in.quant && (in.quant->dtype != DType::U8 || in.quant->zero_point != 0 || in.quant->scale != in.scale)) {
        user_error(what + ": a quantised image is u8 with zero point 0 and the input's scale");
      }
      if (in.dtype != DType::U8 || in.shape.size() != 3) {
        user_error(what + ": an image input must be u8 [H, W, C], got " + dtype_name(in.dtype) + shape_str(in.shape));
      }
      check_shape(what, in.shape, false);
      for (int64_t d : in.shape) {
        if (d < 1) user_error(what + ": image dimensions must be >= 1, got " + shape_str(in.shape));
      }
      if (!std::isfinite(in.scale) || in.scale <= 0.0f) {
        user_error(what + ": scale must be a positive finite number (1/255 for 8-bit pixels)");
      }
      break;
    case InputKind::Tokens: {
      const bool dynamic = in.shape == Shape{kDynamic};
      const bool padded = in.shape.size() == 1 && in.shape[0] >= 1 && in.shape[0] <= 4096;
      if (in.dtype != DType::I32 || !(dynamic || padded)) {
        user_error(what + ": a tokens input must be i32 [?] (shape [-1] in JSON: unpadded) or i32 [T] with T in "
                   "1..4096 (padded to T), got " + dtype_name(in.dtype) + shape_str(in.shape));
      }
      if (dynamic && in.pad_id >= 0) {
        user_error(what + ": pad_id " + std::to_string(in.pad_id) +
                   " is given but the token length is dynamic [?]; a padded model declares its length T as shape [T]");
      }
      if (padded && in.pad_id < 0) {
        user_error(what + ": a static token length " + shape_str(in.shape) +
                   " means instructions are padded to it; give the pad id (\"pad_id\" in JSON, the vocabulary index "
                   "the model was trained with)");
      }
      break;
    }
    case InputKind::InstructionId:
      if (in.dtype != DType::I32 || in.shape != Shape{1}) {
        user_error(what + ": an instruction_id input must be i32 [1], got " + dtype_name(in.dtype) +
                   shape_str(in.shape));
      }
      break;
    case InputKind::PreviousAction:
      if (in.dtype != DType::I32 || in.shape != Shape{1}) {
        user_error(what + ": a previous_action input must be i32 [1], got " + dtype_name(in.dtype) +
                   shape_str(in.shape));
      }
      break;
  }
}

void check_constant(const std::string& name, const Tensor& t) {
  const std::string what = "constant " + quote(name);
  check_shape(what, t.shape, false);
  if (!t.scales.empty()) {
    if (t.dtype != DType::I8 || t.shape.empty() || static_cast<int64_t>(t.scales.size()) != t.shape[0]) {
      user_error(what + ": per-channel scales belong to i8 weights, one per output channel (dimension 0)");
    }
    for (float sc : t.scales) {
      if (!std::isfinite(sc) || sc <= 0) user_error(what + ": scales must be positive and finite");
    }
  }
  if (t.elided) return;
  const size_t n = static_cast<size_t>(num_elements(t.shape));
  size_t have = 0;
  switch (t.dtype) {
    case DType::F32: have = t.f32.size(); break;
    case DType::I32: have = t.i32.size(); break;
    case DType::I8: have = t.i8.size(); break;
    case DType::U8: have = t.u8.size(); break;
  }
  GLIDER_INTERNAL_CHECK(have == n, what + ": data size does not match its shape");
  for (size_t i = 0; i < t.f32.size(); ++i) {
    if (!std::isfinite(t.f32[i])) {
      user_error(what + ": element " + std::to_string(i) + " is " + (std::isnan(t.f32[i]) ? "NaN" : "infinite") +
                 "; the weights are corrupt or training diverged (retrain or re-export the model)");
    }
  }
}

void check_attrs(const Node& node) {
  const OpInfo& info = op_info(node.op);
  for (const auto& [key, values] : node.attrs) {
    const OpInfo::AttrSpec* spec = info.attrs;
    while (spec->name && key != spec->name) ++spec;
    if (!spec->name) {
      std::string allowed;
      for (const OpInfo::AttrSpec* s = info.attrs; s->name; ++s) allowed += std::string(allowed.empty() ? "" : ", ") + s->name;
      user_error("node " + quote(node.name) + " (" + info.name + "): unknown attribute " + quote(key) +
                 (allowed.empty() ? std::string("; this op takes none") : "; it takes " + allowed));
    }
    if (static_cast<int>(values.size()) != spec->length) {
      user_error("node " + quote(node.name) + " (" + info.name + "): attribute " + quote(key) + " needs " +
                 std::to_string(spec->length) + " values, got " + std::to_string(values.size()));
    }
    for (int64_t v : values) {
      if (v < 0 || v > (1 << 20)) {
        user_error("node " + quote(node.name) + ": attribute " + quote(key) + " value " + std::to_string(v) +
                   " is out of range [0, 2^20]");
      }
    }
  }
}

// Shared walk of infer_types and verify: `update` decides whether types are written or
// compared.
// The vocabulary's words, the pad id and the declared instructions.
void check_vocabulary(const Graph& graph) {
  std::set<std::string> seen_words;
  for (const std::string& w : graph.vocabulary) {
    if (w.empty() || normalize_instruction(w) != w || w.find(' ') != std::string::npos) {
      user_error("vocabulary word " + quote(w) + " must be a single lower-case word without white space");
    }
    if (!seen_words.insert(w).second) user_error("vocabulary word " + quote(w) + " appears twice");
  }
  if (const Input* tokens = graph.find_input_of_kind(InputKind::Tokens);
      tokens && tokens->pad_id >= 0 && !graph.vocabulary.empty() &&
      tokens->pad_id >= static_cast<int64_t>(graph.vocabulary.size())) {
    user_error("input " + quote(tokens->name) + ": pad_id " + std::to_string(tokens->pad_id) +
               " is not a word id of the vocabulary (" + std::to_string(graph.vocabulary.size()) + " words)");
  }
  for (const std::string& text : graph.instructions) tokenize(graph, text);
  std::set<std::string> seen_instr;
  for (const std::string& text : graph.instructions) {
    if (!seen_instr.insert(normalize_instruction(text)).second) {
      user_error("instruction " + quote(text) + " is declared twice");
    }
  }

}

// What an op's inputs must agree on beyond their types: tables with one row per
// instruction or action, an embedding as large as the vocabulary, quantisation kept.
void check_node_semantics(const Graph& graph, const Node& node, const std::vector<ValueType>& types) {
  if (node.op == OpKind::Embedding) {
    const Input* tokens = graph.find_input(node.inputs[0]);
    const int64_t rows = types[1].shape[0];
    if (tokens && tokens->kind == InputKind::Tokens && rows < static_cast<int64_t>(graph.vocabulary.size())) {
      user_error("node " + quote(node.name) + " (embedding): its weight has " + std::to_string(rows) +
                 " rows but the vocabulary has " + std::to_string(graph.vocabulary.size()) +
                 " words; the weights do not belong to this vocabulary (re-export the model)");
    }
  }
  const Input* id_in = node.op == OpKind::VectorMap        ? graph.find_input(node.inputs[0])
                       : node.op == OpKind::DenseBiasTable ? graph.find_input(node.inputs[3])
                                                           : nullptr;
  if (node.op == OpKind::DenseBiasTable && id_in && id_in->kind == InputKind::PreviousAction) {
    user_error("node " + quote(node.name) + " (dense_bias_table): its row index must be the instruction id, not " +
               quote(id_in->name) + " (the previous action)");
  }
  if (node.op == OpKind::VectorMap && id_in && id_in->kind == InputKind::PreviousAction) {
    const int64_t rows = types[1].shape[0];
    if (rows != static_cast<int64_t>(graph.actions.size())) {
      user_error("node " + quote(node.name) + ": it reads the previous action, so its table needs one row per action (" +
                 std::to_string(graph.actions.size()) + "), but it has " + std::to_string(rows));
    }
  } else if (node.op == OpKind::VectorMap || node.op == OpKind::DenseBiasTable) {
    const Shape& table = types[node.op == OpKind::VectorMap ? 1 : 2].shape;
    if (table[0] != static_cast<int64_t>(graph.instructions.size())) {
      user_error("node " + quote(node.name) + ": its table has " + std::to_string(table[0]) +
                 " rows but the model declares " + std::to_string(graph.instructions.size()) + " instructions");
    }
  }
  if (node.op == OpKind::Concat && node.quant) {
    for (const std::string& in : node.inputs) {
      const QuantInfo* src = value_quant(graph, in);
      if (!src || !(*src == *node.quant)) {
        user_error("node " + quote(node.name) + " (concat): input " + quote(in) +
                   " must have the concat's quantisation (same scale and zero point)");
      }
    }
  }
  if (op_traits(node.op).keeps_input_quant) {
    const QuantInfo* src = value_quant(graph, node.inputs[0]);
    if (src && !(*src == *node.quant)) {
      user_error("node " + quote(node.name) + " (" + op_info(node.op).name +
                 ") must keep its input's quantisation (same scale and zero point)");
    }
  }
}

// Outputs: each names a value once, with a role; the action logits match the actions.
void check_outputs(const Graph& graph) {
  std::set<std::string> out_names;
  for (const Output& out : graph.outputs) {
    if (!graph.find_node(out.name) && !graph.find_input(out.name)) {
      user_error("output " + quote(out.name) + " names no node of the graph");
    }
    if (!out_names.insert(out.name).second) user_error("output " + quote(out.name) + " is listed twice");
    if (out.role.empty() || !is_valid_name(out.role)) user_error("output " + quote(out.name) + " needs a role");
    if (out.role == "action_logits" && !graph.actions.empty()) {
      const Shape shape = value_type(graph, out.name)->shape;
      if (shape.size() != 1 || shape[0] != static_cast<int64_t>(graph.actions.size())) {
        user_error("output " + quote(out.name) + " has shape " + shape_str(shape) + " but the model names " +
                   std::to_string(graph.actions.size()) + " actions");
      }
    }
  }
}

void walk(Graph& graph, bool update) {
  if (graph.inputs.empty()) user_error("the graph has no inputs");
  if (graph.nodes.empty()) user_error("the graph has no nodes");
  if (graph.outputs.empty()) user_error("the graph has no outputs");
  if (graph.nodes.size() > kMaxNodes) {
    user_error("the graph has " + std::to_string(graph.nodes.size()) + " nodes, above the limit of " +
               std::to_string(kMaxNodes));
  }
  if (graph.instructions.size() > kMaxInstructions) {
    user_error("the model declares " + std::to_string(graph.instructions.size()) + " instructions, above the limit of " +
               std::to_string(kMaxInstructions));
  }

  std::set<std::string> defined;  // names usable by later nodes
  std::set<std::string> all_names;
  auto claim = [&](const std::string& name, const char* what) {
    if (!is_valid_name(name)) {
      user_error(std::string(what) + " name " + quote(name) +
                 " is not a valid IR name (letters, digits, '_', '.', '-'; not starting with a digit)");
    }
    if (!all_names.insert(name).second) user_error(std::string(what) + " name " + quote(name) + " is defined twice");
  };
  for (const Input& in : graph.inputs) {
    claim(in.name, "input");
    check_input(in);
    defined.insert(in.name);
  }
  for (const auto& [name, t] : graph.constants) {
    claim(name, "constant");
    check_constant(name, t);
    defined.insert(name);
  }
  for (const Node& node : graph.nodes) claim(node.name, "node");
  if (const Input* prev = graph.find_input_of_kind(InputKind::PreviousAction); prev && graph.actions.empty()) {
    user_error("input " + quote(prev->name) + " is the previous action, but the model declares no actions; list them in "
               "the model's \"actions\"");
  }

  check_vocabulary(graph);

  for (Node& node : graph.nodes) {
    const OpInfo& info = op_info(node.op);
    const int n = static_cast<int>(node.inputs.size());
    if (n < info.min_inputs || (info.max_inputs >= 0 && n > info.max_inputs)) {
      user_error("node " + quote(node.name) + " (" + info.name + ") has " + std::to_string(n) + " inputs; it takes " +
                 std::to_string(info.min_inputs) +
                 (info.max_inputs == info.min_inputs ? std::string()
                                                     : " to " + (info.max_inputs < 0 ? std::string("any number")
                                                                                     : std::to_string(info.max_inputs))));
    }
    check_attrs(node);
    std::vector<ValueType> types;
    for (const std::string& in : node.inputs) {
      if (!defined.count(in)) {
        if (all_names.count(in)) {
          user_error("node " + quote(node.name) + " reads " + quote(in) +
                     " before it is computed: the graph has a cycle or its nodes are out of order (list nodes in "
                     "topological order)");
        }
        user_error("node " + quote(node.name) + " reads " + quote(in) +
                   ", which is not a graph input, a weight tensor or a node (dangling edge: fix the name or add the "
                   "tensor to the weights file)");
      }
      types.push_back(*value_type(graph, in));
    }
    const ValueType out = info.infer(node, types);
    check_shape("node " + quote(node.name) + " output", out.shape, true);
    check_node_semantics(graph, node, types);
    if (is_quantized(graph) && !node.quant) {
      user_error("node " + quote(node.name) + " has no quantisation in a quantised graph");
    }
    if (update) {
      node.dtype = out.dtype;
      node.shape = out.shape;
    } else if (node.dtype != out.dtype || node.shape != out.shape) {
      user_error("node " + quote(node.name) + ": recorded type " + dtype_name(node.dtype) + shape_str(node.shape) +
                 " differs from the inferred " + dtype_name(out.dtype) + shape_str(out.shape));
    }
    defined.insert(node.name);
  }

  check_outputs(graph);
}

}  // namespace

void infer_types(Graph& graph) { walk(graph, true); }

void verify(const Graph& graph) { walk(const_cast<Graph&>(graph), false); }

}  // namespace glider::ir
