// PNG encoding (libpng's simplified API) of 8-bit images, 1 to 4 channels, HWC.
#pragma once

#include <cstdint>
#include <string>

namespace glider::support {

// The PNG file's bytes, or false with the reason in `error` (channels outside 1..4, an
// empty image, or libpng's message).
bool encode_png(int64_t width, int64_t height, int channels, const uint8_t* pixels, std::string* png, std::string* error);

}  // namespace glider::support
