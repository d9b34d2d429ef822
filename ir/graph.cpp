#include "ir/graph.h"

#include <cctype>
#include <set>
#include <sstream>

#include "ir/support.h"

namespace glider::ir {

const char* dtype_name(DType dtype) {
  switch (dtype) {
    case DType::F32: return "f32";
    case DType::I32: return "i32";
    case DType::I8: return "i8";
    case DType::U8: return "u8";
  }
  return "?";
}

std::optional<DType> parse_dtype(std::string_view name) {
  if (name == "f32") return DType::F32;
  if (name == "i32") return DType::I32;
  if (name == "i8") return DType::I8;
  if (name == "u8") return DType::U8;
  return std::nullopt;
}

size_t dtype_size(DType dtype) {
  switch (dtype) {
    case DType::F32: return 4;
    case DType::I32: return 4;
    case DType::I8: return 1;
    case DType::U8: return 1;
  }
  return 0;
}

bool is_static(const Shape& shape) {
  for (int64_t d : shape) {
    if (d < 0) return false;
  }
  return true;
}

int64_t num_elements(const Shape& shape) {
  int64_t n = 1;
  for (int64_t d : shape) {
    GLIDER_INTERNAL_CHECK(d >= 0, "num_elements of a dynamic shape " + shape_str(shape));
    n *= d;
  }
  return n;
}

std::string shape_str(const Shape& shape) {
  std::string s = "[";
  for (size_t i = 0; i < shape.size(); ++i) {
    if (i) s += ",";
    s += shape[i] == kDynamic ? std::string("?") : std::to_string(shape[i]);
  }
  return s + "]";
}

Tensor Tensor::zeros(DType dtype, const Shape& shape) {
  Tensor t;
  t.dtype = dtype;
  t.shape = shape;
  const size_t n = static_cast<size_t>(num_elements(shape));
  switch (dtype) {
    case DType::F32: t.f32.assign(n, 0.0f); break;
    case DType::I32: t.i32.assign(n, 0); break;
    case DType::I8: t.i8.assign(n, 0); break;
    case DType::U8: t.u8.assign(n, 0); break;
  }
  return t;
}

Tensor Tensor::from_f32(const Shape& shape, std::vector<float> data) {
  GLIDER_INTERNAL_CHECK(static_cast<int64_t>(data.size()) == num_elements(shape),
                        "Tensor::from_f32: data size does not match " + shape_str(shape));
  Tensor t;
  t.dtype = DType::F32;
  t.shape = shape;
  t.f32 = std::move(data);
  return t;
}

Tensor Tensor::from_i32(const Shape& shape, std::vector<int32_t> data) {
  GLIDER_INTERNAL_CHECK(static_cast<int64_t>(data.size()) == num_elements(shape),
                        "Tensor::from_i32: data size does not match " + shape_str(shape));
  Tensor t;
  t.dtype = DType::I32;
  t.shape = shape;
  t.i32 = std::move(data);
  return t;
}

const void* Tensor::raw() const {
  switch (dtype) {
    case DType::F32: return f32.data();
    case DType::I32: return i32.data();
    case DType::I8: return i8.data();
    case DType::U8: return u8.data();
  }
  return nullptr;
}

const char* input_kind_name(InputKind kind) {
  switch (kind) {
    case InputKind::Image: return "image";
    case InputKind::Tokens: return "tokens";
    case InputKind::InstructionId: return "instruction_id";
    case InputKind::PreviousAction: return "previous_action";
  }
  return "?";
}

std::optional<InputKind> parse_input_kind(std::string_view name) {
  if (name == "image") return InputKind::Image;
  if (name == "tokens") return InputKind::Tokens;
  if (name == "instruction_id") return InputKind::InstructionId;
  if (name == "previous_action") return InputKind::PreviousAction;
  return std::nullopt;
}

const Input* Graph::find_input(std::string_view name) const {
  for (const Input& in : inputs) {
    if (in.name == name) return &in;
  }
  return nullptr;
}

const Node* Graph::find_node(std::string_view name) const {
  for (const Node& n : nodes) {
    if (n.name == name) return &n;
  }
  return nullptr;
}

const Tensor* Graph::find_constant(std::string_view name) const {
  auto it = constants.find(std::string(name));
  return it == constants.end() ? nullptr : &it->second;
}

const Input* Graph::find_input_of_kind(InputKind kind) const {
  for (const Input& in : inputs) {
    if (in.kind == kind) return &in;
  }
  return nullptr;
}

std::vector<const Node*> Graph::users(std::string_view value) const {
  std::vector<const Node*> out;
  for (const Node& n : nodes) {
    for (const std::string& in : n.inputs) {
      if (in == value) {
        out.push_back(&n);
        break;
      }
    }
  }
  return out;
}

std::optional<ValueType> value_type(const Graph& graph, std::string_view name) {
  if (const Input* in = graph.find_input(name)) {
    // The float graph computes on pixel * scale: an image input denotes an f32 value,
    // unless the graph is quantised and computes on the pixels themselves.
    const bool as_float = in->kind == InputKind::Image && !in->quant;
    return ValueType{as_float ? DType::F32 : in->dtype, in->shape};
  }
  if (const Tensor* t = graph.find_constant(name)) return ValueType{t->dtype, t->shape};
  if (const Node* n = graph.find_node(name)) return ValueType{n->dtype, n->shape};
  return std::nullopt;
}

const QuantInfo* value_quant(const Graph& graph, std::string_view name) {
  if (const Input* in = graph.find_input(name)) return in->quant ? &*in->quant : nullptr;
  if (const Node* n = graph.find_node(name)) return n->quant ? &*n->quant : nullptr;
  return nullptr;
}

bool is_quantized(const Graph& graph) {
  const Input* image = graph.find_input_of_kind(InputKind::Image);
  return image && image->quant.has_value();
}

Node make_node(std::string name, OpKind op, std::vector<std::string> inputs, Attrs attrs) {
  Node n;
  n.name = std::move(name);
  n.op = op;
  n.inputs = std::move(inputs);
  n.attrs = std::move(attrs);
  return n;
}

Input make_input(std::string name, InputKind kind, Shape shape, float scale) {
  Input in;
  in.name = std::move(name);
  in.kind = kind;
  in.dtype = kind == InputKind::Image ? DType::U8 : DType::I32;
  in.shape = std::move(shape);
  in.scale = scale;
  return in;
}

bool is_valid_name(std::string_view name) {
  if (name.empty() || name.size() > 200) return false;
  const auto c0 = static_cast<unsigned char>(name[0]);
  if (!(std::isalpha(c0) || c0 == '_')) return false;
  for (unsigned char c : name) {
    if (!(std::isalnum(c) || c == '_' || c == '.' || c == '-')) return false;
  }
  return true;
}

namespace {

std::vector<std::string> split_words(std::string_view text) {
  std::vector<std::string> words;
  std::string cur;
  for (unsigned char c : text) {
    if (std::isspace(c)) {
      if (!cur.empty()) words.push_back(std::move(cur));
      cur.clear();
    } else {
      cur += static_cast<char>(c < 0x80 ? std::tolower(c) : c);
    }
  }
  if (!cur.empty()) words.push_back(std::move(cur));
  return words;
}

std::string join_quoted(const std::vector<std::string>& items, size_t limit) {
  std::string s;
  for (size_t i = 0; i < items.size() && i < limit; ++i) {
    if (i) s += ", ";
    s += quote(items[i]);
  }
  if (items.size() > limit) s += ", ... (" + std::to_string(items.size()) + " in all)";
  return s;
}

}  // namespace

std::string normalize_instruction(std::string_view text) {
  std::string s;
  for (const std::string& w : split_words(text)) {
    if (!s.empty()) s += ' ';
    s += w;
  }
  return s;
}

std::vector<int32_t> tokenize(const Graph& graph, std::string_view instruction) {
  std::vector<int32_t> ids;
  const std::vector<std::string> words = split_words(instruction);
  if (words.empty()) user_error("instruction " + quote(instruction) + " has no words");
  for (const std::string& w : words) {
    int32_t id = -1;
    for (size_t i = 0; i < graph.vocabulary.size(); ++i) {
      if (graph.vocabulary[i] == w) {
        id = static_cast<int32_t>(i);
        break;
      }
    }
    if (id < 0) {
      user_error("instruction " + quote(instruction) + ": unknown word " + quote(w) +
                 "; the model's vocabulary is " + join_quoted(graph.vocabulary, 40) +
                 " (rephrase with these words, or retrain with a larger vocabulary)");
    }
    ids.push_back(id);
  }
  const Input* tokens = graph.find_input_of_kind(InputKind::Tokens);
  if (tokens && tokens->shape.size() == 1 && tokens->shape[0] != kDynamic) {
    const int64_t t = tokens->shape[0];
    if (static_cast<int64_t>(ids.size()) > t) {
      user_error("instruction " + quote(instruction) + " has " + std::to_string(ids.size()) +
                 " words, but the model takes exactly " + std::to_string(t) +
                 " tokens (it was exported with a static token length); shorten the instruction or re-export "
                 "with a larger length");
    }
    ids.resize(static_cast<size_t>(t), tokens->pad_id);
  }
  return ids;
}

int instruction_index(const Graph& graph, std::string_view text) {
  const std::string want = normalize_instruction(text);
  for (size_t i = 0; i < graph.instructions.size(); ++i) {
    if (normalize_instruction(graph.instructions[i]) == want) return static_cast<int>(i);
  }
  if (graph.instructions.empty()) {
    user_error("instruction " + quote(text) + " is not declared: the model declares no instructions");
  }
  user_error("instruction " + quote(text) + " is not declared; the declared instructions are " +
             join_quoted(graph.instructions, 40));
}

}  // namespace glider::ir

namespace glider::ir {

void remove_unused(Graph& graph) {
  std::set<std::string> live;
  for (const Output& out : graph.outputs) live.insert(out.name);
  for (auto it = graph.nodes.rbegin(); it != graph.nodes.rend(); ++it) {
    if (live.count(it->name)) live.insert(it->inputs.begin(), it->inputs.end());
  }
  std::vector<Node> kept;
  for (Node& n : graph.nodes) {
    if (live.count(n.name)) kept.push_back(std::move(n));
  }
  graph.nodes = std::move(kept);
  for (auto it = graph.constants.begin(); it != graph.constants.end();) {
    it = live.count(it->first) ? std::next(it) : graph.constants.erase(it);
  }
  std::vector<Input> inputs;
  for (Input& in : graph.inputs) {
    if (live.count(in.name)) inputs.push_back(std::move(in));
  }
  graph.inputs = std::move(inputs);
}

}  // namespace glider::ir
