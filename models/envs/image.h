// An 8-bit image, height x width x channels, row-major; and the PNG writer people use to
// look at environments.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace glider::envs {

struct Rgb {
  uint8_t r = 0, g = 0, b = 0;
};

struct Image {
  int width = 0, height = 0, channels = 0;
  std::vector<uint8_t> pixels;

  void resize(int w, int h, int c) {
    width = w;
    height = h;
    channels = c;
    pixels.assign(static_cast<size_t>(w) * h * c, 0);
  }
  bool empty() const { return pixels.empty(); }
  uint8_t* at(int x, int y) { return &pixels[(static_cast<size_t>(y) * width + x) * channels]; }
  const uint8_t* at(int x, int y) const { return &pixels[(static_cast<size_t>(y) * width + x) * channels]; }
  void set(int x, int y, Rgb c) {
    uint8_t* p = at(x, y);
    p[0] = c.r;
    p[1] = c.g;
    p[2] = c.b;
  }
};

// 64-bit FNV-1a of the pixels and the shape: the renderers' golden checksums.
uint64_t checksum(const Image& image);

// Nearest-neighbour enlargement by an integer factor (small observations are hard to see).
Image upscale(const Image& image, int factor);

// Writes an RGB (3-channel) or grey (1-channel) image as PNG, atomically (temp + rename).
// Throws std::runtime_error naming the path on failure.
void write_png(const std::string& path, const Image& image);

}  // namespace glider::envs
