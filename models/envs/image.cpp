#include "models/envs/image.h"

#include "support/file.h"
#include "support/png.h"

#include <cstdio>
#include <stdexcept>

namespace glider::envs {

uint64_t checksum(const Image& image) {
  uint64_t h = 0xcbf29ce484222325ull;
  auto mix = [&h](uint8_t b) {
    h ^= b;
    h *= 0x100000001b3ull;
  };
  for (int v : {image.width, image.height, image.channels})
    for (int i = 0; i < 4; ++i) mix(static_cast<uint8_t>(v >> (8 * i)));
  for (uint8_t b : image.pixels) mix(b);
  return h;
}

Image upscale(const Image& image, int factor) {
  if (factor <= 1) return image;
  Image out;
  out.resize(image.width * factor, image.height * factor, image.channels);
  for (int y = 0; y < out.height; ++y)
    for (int x = 0; x < out.width; ++x) {
      const uint8_t* src = image.at(x / factor, y / factor);
      uint8_t* dst = out.at(x, y);
      for (int c = 0; c < image.channels; ++c) dst[c] = src[c];
    }
  return out;
}

void write_png(const std::string& path, const Image& image) {
  if (image.empty() || (image.channels != 3 && image.channels != 1))
    throw std::runtime_error(path + ": cannot write an empty or non-RGB/grey image as PNG");
  std::string png, error;
  if (!support::encode_png(image.width, image.height, image.channels, image.pixels.data(), &png, &error)) {
    throw std::runtime_error(path + ": cannot write PNG (" + error + ")");
  }
  if (!support::write_file_atomic(path, png.data(), png.size(), &error)) throw std::runtime_error(path + ": " + error);
}

}  // namespace glider::envs
