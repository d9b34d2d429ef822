// A structure-aware generator of constant subgraphs for the ONNX importer's constant
// evaluator (frontend/onnx/const_fold.h). Byte-level fuzzing rarely writes an exact
// INT64_MIN into a protobuf; this builds small, well-formed chains of the evaluator's ops
// with random attributes and extreme constants (0, +-1, INT32 and INT64 min/max, 2^31,
// 2^62, huge dimensions, floats near the int64 edge), injects them in front of a valid
// policy's nodes, and imports the result.
//
// Used twice: as a property test in the default suite (tests/unit/fold_property_test.cpp,
// choices from a seeded generator) and as the libFuzzer target const_graph (choices from
// the fuzzer's bytes).
#pragma once

#include <cstddef>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

namespace onnx {
class ModelProto;
}

namespace glider::fuzz {

// Where the generator's choices come from: a seeded PRNG, or a fuzzer's bytes (read in
// order; once they run out every choice is 0, so a short input still builds a graph).
class Choices {
 public:
  explicit Choices(uint64_t seed) : rng_(seed), from_bytes_(false) {}
  Choices(const uint8_t* data, size_t size) : data_(data), size_(size), from_bytes_(true) {}
  // A value in [0, n) (n >= 1).
  uint64_t below(uint64_t n);
  // A raw 64-bit value.
  uint64_t bits();

 private:
  std::mt19937_64 rng_;
  const uint8_t* data_ = nullptr;
  size_t size_ = 0, pos_ = 0;
  bool from_bytes_;
};

// What one injected node was: its op and the description of its inputs, for a failure
// message that says how to reproduce it.
struct Injected {
  std::vector<std::string> nodes;  // "Add(c0, c3)", ...
};

// Adds up to `max_nodes` constant nodes (and the initializers they read) in front of the
// nodes of `model`'s graph. Every injected value is a constant, so the importer folds each
// node; none feeds the policy, so a model that imports still imports to the same graph.
Injected inject_constant_nodes(onnx::ModelProto& model, Choices& choices, int max_nodes);

// The base model: a small valid ONNX policy export from tests/onnx.
const onnx::ModelProto& base_policy();

// Builds one model from `choices` and imports it. Returns true when the import succeeds,
// false when it fails with a UserError (which goes to *error); anything else escapes (the
// property test and the fuzz target treat that as a finding). `what` receives the
// injected nodes.
bool import_with_injected_constants(Choices& choices, Injected* what, std::string* error = nullptr);

}  // namespace glider::fuzz
