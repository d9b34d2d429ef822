#include "frontend/image_io.h"

#include "support/png.h"

#include <png.h>

#include <cstdio>
#include <memory>
#include <random>

#include "ir/support.h"

namespace glider::frontend {

Image read_png(const std::string& path) {
  const std::vector<uint8_t> bytes = read_file(path, uint64_t{256} << 20);
  png_image png{};
  png.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_memory(&png, bytes.data(), bytes.size())) {
    user_error(path + ": not a readable PNG file (" + png.message + ")");
  }
  const bool alpha = png.format & PNG_FORMAT_FLAG_ALPHA;
  const bool color = png.format & PNG_FORMAT_FLAG_COLOR;
  png.format = color ? (alpha ? PNG_FORMAT_RGBA : PNG_FORMAT_RGB) : (alpha ? PNG_FORMAT_GA : PNG_FORMAT_GRAY);
  if (png.width == 0 || png.height == 0 || png.width > 16384 || png.height > 16384) {
    png_image_free(&png);
    user_error(path + ": image size " + std::to_string(png.width) + "x" + std::to_string(png.height) +
               " is outside 1..16384 per side");
  }
  Image img;
  img.width = png.width;
  img.height = png.height;
  img.channels = PNG_IMAGE_SAMPLE_CHANNELS(png.format);
  img.pixels.resize(PNG_IMAGE_SIZE(png));
  if (!png_image_finish_read(&png, nullptr, img.pixels.data(), 0, nullptr)) {
    const std::string why = png.message;
    png_image_free(&png);
    user_error(path + ": PNG decoding failed (" + why + ")");
  }
  return img;
}

void write_png(const std::string& path, const Image& image) {
  std::string png, error;
  if (!support::encode_png(image.width, image.height, image.channels, image.pixels.data(), &png, &error)) {
    user_error(path + ": " + error);
  }
  write_file_atomic(path, png);
}

std::vector<uint8_t> to_model_input(const Image& image, const ir::Input& input, const std::string& source) {
  const int64_t h = input.shape[0], w = input.shape[1], c = input.shape[2];
  if (image.height != h || image.width != w) {
    user_error(source + ": image is " + std::to_string(image.width) + "x" + std::to_string(image.height) +
               " but the model's input " + quote(input.name) + " is " + std::to_string(w) + "x" + std::to_string(h) +
               " (width x height); resize the image to match");
  }
  const int64_t ic = image.channels;
  const bool in_gray = ic <= 2;
  std::vector<uint8_t> out(static_cast<size_t>(h * w * c));
  for (int64_t p = 0; p < h * w; ++p) {
    const uint8_t* px = image.pixels.data() + p * ic;
    for (int64_t ch = 0; ch < c; ++ch) {
      uint8_t v;
      if (c == 1 && !in_gray) {
        v = static_cast<uint8_t>((299 * px[0] + 587 * px[1] + 114 * px[2] + 500) / 1000);  // ITU-R BT.601 luma
      } else if (in_gray) {
        v = px[0];
      } else if (ch < 3) {
        v = px[ch];
      } else {
        user_error(source + ": the model wants " + std::to_string(c) + " channels; PNG gives at most RGB");
      }
      out[static_cast<size_t>(p * c + ch)] = v;
    }
  }
  return out;
}

std::vector<uint8_t> random_image(const ir::Input& input, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::vector<uint8_t> out(static_cast<size_t>(ir::num_elements(input.shape)));
  for (uint8_t& v : out) v = static_cast<uint8_t>(rng() >> 56);
  return out;
}

}  // namespace glider::frontend
