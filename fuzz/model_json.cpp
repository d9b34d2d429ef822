// The native model's JSON graph (frontend/native/model_io.h) with the tiny model's weights.
#include <string>

#include "frontend/native/model_io.h"
#include "fuzz/fuzz_target.h"
#include "fuzz/tiny_model.h"

GLIDER_FUZZ_TARGET("model_json") {
  glider::frontend::parse_model_json(std::string(reinterpret_cast<const char*>(data), size), "fuzz.json",
                                     glider::fuzz::tiny_weights());
}
