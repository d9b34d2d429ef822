// Calibration images (.npy of N x H x W x C uint8, frontend/npy.h) for the tiny model.
#include <vector>

#include "frontend/npy.h"
#include "fuzz/fuzz_target.h"
#include "fuzz/tiny_model.h"

GLIDER_FUZZ_TARGET("npy") {
  const glider::frontend::NpyArray a = glider::frontend::parse_npy_u8(std::vector<uint8_t>(data, data + size), "fuzz.npy");
  glider::frontend::images_of(a, *glider::fuzz::tiny_model().find_input_of_kind(glider::ir::InputKind::Image), "fuzz.npy");
}
