// The ONNX importer's constant evaluator: one table of the operators glider evaluates at
// import time when every input of a node is a constant (an initializer, a Constant, or the
// result of an earlier fold). PyTorch's exporter builds shapes, zero states and index
// arithmetic out of these; folding them whatever their pattern removes them from the graph.
//
// Values are float32 or integer (held as int64, with the ONNX integer type they stand for:
// an int32 result outside int32 is an error, not a wrapped value). Every result is limited
// to kMaxFoldedElements elements and rank kMaxFoldedRank; broadcasting follows ONNX (numpy)
// rules. Integer arithmetic is checked: an overflow, a zero divisor, INT64_MIN / -1, or a
// NaN, infinite or out-of-range float turned into an integer is an error naming the
// operation, never undefined behaviour.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace onnx {
class NodeProto;
}

namespace glider::frontend::onnx_fold {

constexpr int64_t kMaxFoldedElements = int64_t{1} << 24;
// The elements all of a model's folds may produce together (the importer counts them), so
// that many large folds cannot stall an import either: one maximal fold, or many of the
// few-hundred-element shape computations PyTorch exports.
constexpr int64_t kMaxFoldedTotal = int64_t{1} << 24;
constexpr size_t kMaxFoldedRank = 16;

// The ONNX integer type an integer constant stands for.
enum class IntType : uint8_t { I64, I32, I16, I8, U64, U32, U16, U8, Bool };
const char* int_type_name(IntType t);
// True when `v` is a value of type `t`.
bool int_fits(IntType t, int64_t v);

struct Const {
  std::vector<int64_t> shape;  // -1 marks a dimension unknown until run time (activations only)
  bool is_int = false;         // integer data in `i`, else float data in `f`
  std::vector<float> f;
  std::vector<int64_t> i;
  IntType int_type = IntType::I64;  // what `i` stands for
};

// Reports an error about the node being folded (never returns).
using Fail = std::function<void(const std::string&)>;

// True when `op_type` is in the table.
bool foldable(const std::string& op_type);
// The ops of the table, comma-separated (for error messages and docs).
const char* foldable_ops();

// Evaluates `node` on constant inputs (nullptr for an absent optional input); returns its
// outputs in order. Calls `fail` (which throws) on a malformed node or a result too large.
std::vector<Const> fold(const onnx::NodeProto& node, const std::vector<const Const*>& inputs, const Fail& fail);

}  // namespace glider::frontend::onnx_fold
