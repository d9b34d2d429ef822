// What a model file says besides its graph, for the commands that load it.
#pragma once

#include <string>
#include <vector>

namespace glider::frontend {

struct ModelInfo {
  // Defaults the reader applied and conventions it read (e.g. "actions named a0..a5",
  // "instructions right-padded to 8 tokens"); the commands print them.
  std::vector<std::string> notes;
  // The model's own calibration frames (.npy, N x H x W x C uint8), an existing file's
  // path, or empty when the model names none.
  std::string calibration;
};

}  // namespace glider::frontend
