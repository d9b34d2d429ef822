// The op registry: one table row per OpKind (STYLE.md item 5) holding the op's name,
// arity, attributes, type inference, float reference evaluator and MAC count. Backends
// keep their own per-op tables indexed by OpKind, with the same static_assert on size.
#pragma once

#include <cstdint>
#include <optional>
#include <string_view>
#include <vector>

#include "ir/graph.h"

namespace glider::ir {

struct OpInfo {
  OpKind kind;
  const char* name;
  int min_inputs;
  int max_inputs;  // -1: unbounded
  // Attributes the op accepts, each with its required length; nullptr-terminated.
  struct AttrSpec {
    const char* name;
    int length;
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
};

constexpr int kNumOps = static_cast<int>(OpKind::kCount);

const OpInfo& op_info(OpKind kind);
std::optional<OpKind> parse_op(std::string_view name);
inline const char* op_name(OpKind kind) { return op_info(kind).name; }

// Attribute value with a default, for ops whose attributes are optional.
std::vector<int64_t> attr_or(const Node& node, const char* name, std::vector<int64_t> fallback);
// True if the node carries a fused ReLU (attribute relu=[1], set by the fuse pass).
bool has_relu(const Node& node);

// The one requantisation step: (acc * multiplier + 2^(shift-1)) >> shift, 64-bit product,
// arithmetic shift, shift in 0..62 (0: no rounding). Saturation is the caller's.
int64_t requantize(int64_t acc, int32_t multiplier, int32_t shift);

}  // namespace glider::ir
