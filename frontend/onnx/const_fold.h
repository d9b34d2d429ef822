// The ONNX importer's constant evaluator: one table of the operators glider evaluates at
// import time when every input of a node is a constant (an initializer, a Constant, or the
// result of an earlier fold). PyTorch's exporter builds shapes, zero states and index
// arithmetic out of these; folding them whatever their pattern removes them from the graph.
//
// Values are float32 or integer (int64; bools and int32 are held as int64). Every result is
// limited to kMaxFoldedElements elements; broadcasting follows ONNX (numpy) rules.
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

struct Const {
  std::vector<int64_t> shape;  // -1 marks a dimension unknown until run time (activations only)
  bool is_int = false;         // integer data in `i`, else float data in `f`
  std::vector<float> f;
  std::vector<int64_t> i;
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
