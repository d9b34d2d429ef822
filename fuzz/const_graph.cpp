// Constant subgraphs for the ONNX importer's constant evaluator, built from the fuzzer's
// bytes by the structure-aware generator (const_graph_gen.h) and injected into a valid
// policy: the ops of the evaluator's table with extreme integers, edge dimensions and
// floats near the int64 boundary, which byte mutation of a protobuf rarely produces.
#include "fuzz/const_graph_gen.h"
#include "fuzz/fuzz_target.h"

GLIDER_FUZZ_TARGET("const_graph") {
  glider::fuzz::Choices choices(data, size);
  glider::fuzz::import_with_injected_constants(choices, nullptr);
}
