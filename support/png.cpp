#include "support/png.h"

#include <png.h>

namespace glider::support {

bool encode_png(int64_t width, int64_t height, int channels, const uint8_t* pixels, std::string* out, std::string* error) {
  png_image png{};
  png.version = PNG_IMAGE_VERSION;
  png.width = static_cast<png_uint_32>(width);
  png.height = static_cast<png_uint_32>(height);
  switch (channels) {
    case 1: png.format = PNG_FORMAT_GRAY; break;
    case 2: png.format = PNG_FORMAT_GA; break;
    case 3: png.format = PNG_FORMAT_RGB; break;
    case 4: png.format = PNG_FORMAT_RGBA; break;
    default:
      *error = "PNG needs 1 to 4 channels, the image has " + std::to_string(channels);
      return false;
  }
  if (width < 1 || height < 1 || !pixels) {
    *error = "the image is empty";
    return false;
  }
  png_alloc_size_t size = 0;
  if (!png_image_write_to_memory(&png, nullptr, &size, 0, pixels, 0, nullptr)) {
    *error = std::string("PNG encoding failed (") + png.message + ")";
    return false;
  }
  out->resize(size);
  if (!png_image_write_to_memory(&png, out->data(), &size, 0, pixels, 0, nullptr)) {
    *error = std::string("PNG encoding failed (") + png.message + ")";
    return false;
  }
  out->resize(size);
  return true;
}

}  // namespace glider::support
