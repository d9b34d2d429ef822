// Camera frames as files: PNG in and out (libpng), converted to a model's HWC uint8 input.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "ir/graph.h"

namespace glider::frontend {

struct Image {
  int64_t height = 0, width = 0, channels = 0;
  std::vector<uint8_t> pixels;  // HWC
};

// Reads an 8- or 16-bit PNG (gray, gray+alpha, RGB, RGBA, palette) as 8-bit HWC.
Image read_png(const std::string& path);
void write_png(const std::string& path, const Image& image);

// Converts to the model's image input: same height and width required (the error says
// what to resize to); channels converted (RGB <-> gray, alpha dropped).
std::vector<uint8_t> to_model_input(const Image& image, const ir::Input& input, const std::string& source);

// A deterministic pseudo-random image of the input's shape.
std::vector<uint8_t> random_image(const ir::Input& input, uint64_t seed);

}  // namespace glider::frontend
