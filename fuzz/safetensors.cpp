// The safetensors weights file (frontend/native/safetensors.h).
#include <vector>

#include "frontend/native/safetensors.h"
#include "fuzz/fuzz_target.h"

GLIDER_FUZZ_TARGET("safetensors") {
  glider::frontend::parse_safetensors(std::vector<uint8_t>(data, data + size), "fuzz.safetensors");
}
