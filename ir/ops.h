// The op registry: one table row per OpKind (never a switch per op) holding the op's name,
// arity, attributes (and which pass writes each), type inference, float and integer
// reference evaluators, MAC count and traits (tiled kind, view/copy, requantising, fused
// ReLU). Backends
// keep their own per-op tables indexed by OpKind, with the same static_assert on size.
#pragma once

#include <cstdint>
#include <optional>
#include <string_view>
#include <vector>

#include "ir/graph.h"

namespace glider::ir {

// How the tile pass cuts an op into tiles (passes/layer_shape.h), or None if it is not tiled.
enum class TiledKind : uint8_t { None, Conv, Pool, Dense };

// What an op is to a backend.
enum class OpRole : uint8_t {
  Compute,      // a kernel computes it
  View,         // its output is its input's bytes with another shape: no code, no buffer
  Copy,         // bytes copied between layers (a vector map row, a concat)
  TextEncoder,  // reads the instruction's tokens at run time: removed by gru_to_vector_map
};

// The traits passes and backends query instead of testing op kinds one by one.
struct OpTraits {
  TiledKind tiled = TiledKind::None;
  OpRole role = OpRole::Compute;
  bool requantises = false;  // int8: the output is requantised per channel (multiplier, shift; passes/quantize.h)
  bool fused_relu = false;   // takes a fused ReLU (relu=[1], written by passes/fuse.h)
  // int8: the output has its input's scale and zero point (the op moves or compares values,
  // never rescales them); the verifier checks it.
  bool keeps_input_quant = false;
};

struct OpInfo {
  OpKind kind;
  const char* name;
  int min_inputs;
  int max_inputs;  // -1: unbounded
  // Attributes the op accepts, each with its required length; nullptr-terminated.
  struct AttrSpec {
    const char* name;
    int length;
    const char* written_by;  // the pass that sets it; nullptr: the model (frontend) does
  };
  const AttrSpec* attrs;
  // Output type from the input types. Throws UserError naming the node on mismatch.
  ValueType (*infer)(const Node& node, const std::vector<ValueType>& inputs);
  // Float reference semantics (the oracle). Inputs are already type-checked.
  void (*eval)(const Node& node, const std::vector<const Tensor*>& inputs, Tensor& out);
  // Integer reference semantics of the quantised op (docs/quantisation.md), or nullptr if
  // the op has none and must be removed before quantize. `quant[i]` is input i's
  // quantisation (nullptr for constants).
  void (*eval_q)(const Node& node, const std::vector<const Tensor*>& inputs,
                 const std::vector<const QuantInfo*>& quant, Tensor& out);
  // Multiply-accumulates per inference; `seq_len` stands in for a dynamic token count.
  int64_t (*macs)(const Node& node, const std::vector<ValueType>& inputs, const ValueType& out,
                  int64_t seq_len);
  OpTraits traits;
};

constexpr int kNumOps = static_cast<int>(OpKind::kCount);

const OpInfo& op_info(OpKind kind);
std::optional<OpKind> parse_op(std::string_view name);
inline const char* op_name(OpKind kind) { return op_info(kind).name; }
inline const OpTraits& op_traits(OpKind kind) { return op_info(kind).traits; }
// The pass that may write attribute `attr` on an op of this kind, or nullptr if the op has
// no such attribute or the model sets it.
const char* attr_writer(OpKind kind, std::string_view attr);
// Sets attribute `attr` on `node` from pass `pass`: an internal error unless the op table
// says that pass writes it.
void set_pass_attr(Node& node, const char* attr, std::vector<int64_t> value, const char* pass);

// A window op's geometry with its defaults applied: kernel, stride, padding (top, left,
// bottom, right). Conv2d takes its kernel from the weight [Cout, Kh, Kw, Cin] and strides
// 1; max pooling's stride defaults to its kernel. The one place those defaults live.
struct Window {
  int64_t kh, kw, sh, sw, pt, pl, pb, pr;
};
Window conv_window(const Node& node, const Shape& weight);
Window pool_window(const Node& node);

// Attribute value with a default, for ops whose attributes are optional.
std::vector<int64_t> attr_or(const Node& node, const char* name, std::vector<int64_t> fallback);
// True if the node carries a fused ReLU (attribute relu=[1], set by the fuse pass).
bool has_relu(const Node& node);

// The one requantisation step: (acc * multiplier + 2^(shift-1)) >> shift, 64-bit product,
// arithmetic shift, shift in 0..62 (0: no rounding). Saturation is the caller's.
int64_t requantize(int64_t acc, int32_t multiplier, int32_t shift);

}  // namespace glider::ir
