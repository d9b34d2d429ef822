// ONNX models (frontend/onnx): protobuf parsing and the importer. No side file exists at
// the path given, so the metadata must come from the model itself.
#include <vector>

#include "frontend/onnx/onnx_import.h"
#include "fuzz/fuzz_target.h"

GLIDER_FUZZ_TARGET("onnx") { glider::frontend::parse_onnx(std::vector<uint8_t>(data, data + size), "/nonexistent/fuzz.onnx"); }
