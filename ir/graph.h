// glider's graph IR: plain structs with public fields.
//
// Layout and semantics (docs/model-format.md is the full statement):
//  - activations are HWC, row-major; a 1-D vector is [N];
//  - conv weights are [Cout, Kh, Kw, Cin]; dense weights are [N, K] (out, in);
//  - every node has exactly one output value, named like the node;
//  - nodes are kept in topological order: a node's inputs are graph inputs, constants or
//    earlier nodes. The verifier (ir/verifier.h) enforces all of this.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace glider::ir {

enum class DType : uint8_t { F32, I32, I8, U8 };
const char* dtype_name(DType dtype);  // "f32", "i32", "i8", "u8"
std::optional<DType> parse_dtype(std::string_view name);
size_t dtype_size(DType dtype);

// A shape; kDynamic marks a dimension known only at run time (the token count).
using Shape = std::vector<int64_t>;
constexpr int64_t kDynamic = -1;
bool is_static(const Shape& shape);
// Number of elements of a static shape (internal_check on dynamic ones).
int64_t num_elements(const Shape& shape);
std::string shape_str(const Shape& shape);  // "[195,259,3]", dynamic dims as "?"

// Affine quantisation of a value (docs/quantisation.md): real = scale * (q - zero_point).
// 8-bit activations are stored as u8 (zero point 0..255); the action logits as i32
// (zero point 0). Nodes that requantise an int32 accumulator (conv2d, dense,
// dense_bias_table) carry one (multiplier, shift) per output channel:
//   q = saturate(zero_point + ((acc * multiplier + 2^(shift-1)) >> shift))
// with a 64-bit product and one rounding step (ties toward +infinity; shift 0: no
// rounding). `scale` is informational for integer code: nothing on the target reads it.
struct QuantInfo {
  DType dtype = DType::U8;  // the stored type: u8 or i32
  float scale = 1.0f;
  int32_t zero_point = 0;
  std::vector<int32_t> multiplier;  // per output channel (requantising ops only)
  std::vector<int32_t> shift;       // per output channel, 0..63

  bool operator==(const QuantInfo& o) const {
    return dtype == o.dtype && scale == o.scale && zero_point == o.zero_point;
  }
};

// A tensor: constants in the graph and values in the interpreter. Exactly one data
// vector, the one matching dtype, is filled. `elided` marks a constant read from IR text
// whose data was not printed; it may be inspected but not evaluated.
struct Tensor {
  DType dtype = DType::F32;
  Shape shape;
  std::vector<float> f32;
  std::vector<int32_t> i32;
  std::vector<int8_t> i8;
  std::vector<uint8_t> u8;
  bool elided = false;
  // Quantised weights (i8): the per-output-channel scale, real = scales[c] * q.
  std::vector<float> scales;

  static Tensor zeros(DType dtype, const Shape& shape);
  static Tensor from_f32(const Shape& shape, std::vector<float> data);
  static Tensor from_i32(const Shape& shape, std::vector<int32_t> data);
  int64_t size() const { return num_elements(shape); }
  size_t byte_size() const { return static_cast<size_t>(size()) * dtype_size(dtype); }
  const void* raw() const;
};

enum class InputKind : uint8_t {
  Image,          // u8 [H, W, C]; the network sees pixel * scale
  Tokens,         // i32 [?]; word ids of the instruction
  InstructionId,  // i32 [1]; index into Graph::instructions
  PreviousAction, // i32 [1]; the action the policy took at the previous step (0 at an episode's
                  // start), an index into Graph::actions: one step of memory
};
const char* input_kind_name(InputKind kind);
std::optional<InputKind> parse_input_kind(std::string_view name);

struct Input {
  std::string name;
  InputKind kind = InputKind::Image;
  DType dtype = DType::U8;
  Shape shape;
  float scale = 1.0f / 255.0f;  // images only
  // Tokens only. shape [?] (kDynamic): the instruction's words, unpadded. shape [T] with
  // pad_id >= 0: the model was trained on instructions right-padded with pad_id to exactly T
  // tokens; tokenize() pads the same way and refuses an instruction longer than T.
  int32_t pad_id = -1;
  // Set by the quantize pass on the image: the graph then computes on the raw pixels
  // (u8, zero point 0, this scale) instead of on pixel * scale in float.
  std::optional<QuantInfo> quant;
};

enum class OpKind : uint8_t {
  Embedding,
  Gru,
  Conv2d,
  Relu,
  MaxPool2d,
  Flatten,
  Concat,
  Dense,
  VectorMap,
  DenseBiasTable,
  kCount,
};

using Attrs = std::map<std::string, std::vector<int64_t>>;

struct Node {
  std::string name;                 // also the name of its output value
  OpKind op = OpKind::Relu;
  std::vector<std::string> inputs;  // graph inputs, constants or earlier nodes
  Attrs attrs;                      // integer-list attributes (stride, pad, kernel, relu)
  DType dtype = DType::F32;         // output type, set by infer_types()
  Shape shape;                      // output shape, set by infer_types()
  std::optional<QuantInfo> quant;   // set on every node of a quantised graph
};

struct Output {
  std::string name;
  std::string role;  // "action_logits" is deployed; others ("value") may be pruned
};

struct Graph {
  std::string name;
  std::vector<Input> inputs;
  std::vector<std::string> vocabulary;    // word id -> word
  std::vector<std::string> instructions;  // declared instruction set, id order
  std::vector<std::string> actions;       // action names, logits order
  std::map<std::string, Tensor> constants;
  std::vector<Node> nodes;
  std::vector<Output> outputs;

  const Input* find_input(std::string_view name) const;
  const Node* find_node(std::string_view name) const;
  const Tensor* find_constant(std::string_view name) const;
  const Input* find_input_of_kind(InputKind kind) const;
  // Nodes that read `value`.
  std::vector<const Node*> users(std::string_view value) const;
};

// The type of a named value: a graph input, a constant or a node output. An image input
// is stored as u8 pixels but denotes the f32 value pixel * scale, so its value type is f32.
struct ValueType {
  DType dtype = DType::F32;
  Shape shape;
};
std::optional<ValueType> value_type(const Graph& graph, std::string_view name);

// Quantisation of a value: a quantised image input or node; nullptr for float values.
const QuantInfo* value_quant(const Graph& graph, std::string_view name);
// True once the quantize pass has run (the image input carries quantisation).
bool is_quantized(const Graph& graph);

// Constructors for passes and builders; types are filled in by infer_types().
Node make_node(std::string name, OpKind op, std::vector<std::string> inputs, Attrs attrs = {});
// The dtype follows the kind: u8 images, i32 tokens and instruction ids.
Input make_input(std::string name, InputKind kind, Shape shape, float scale = 1.0f / 255.0f);

// Names in the IR: [A-Za-z_][A-Za-z0-9_.-]*, so the text form needs no quoting.
bool is_valid_name(std::string_view name);

// Lower-cases and splits on white space, then maps words through the vocabulary. A word
// that is not in it raises a UserError naming the word and listing the vocabulary. When
// the graph's tokens input has a static length T (a padded export), the ids are padded
// on the right with its pad_id to T; an instruction of more than T words is a UserError.
std::vector<int32_t> tokenize(const Graph& graph, std::string_view instruction);
// Lower-cases and collapses white space: the form instructions are compared in.
std::string normalize_instruction(std::string_view text);
// Index of a declared instruction, or a UserError listing the declared ones.
int instruction_index(const Graph& graph, std::string_view text);

}  // namespace glider::ir

namespace glider::ir {

// Drops nodes no output depends on, then constants and inputs nothing reads. Passes call
// it after rewiring, so the graph never carries dead weights into a backend.
void remove_unused(Graph& graph);

}  // namespace glider::ir
