// The .npy format (NumPy format 1.0) for uint8 arrays: header and data as one string.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace glider::support {

// `size` bytes of C-order uint8 data of `shape` (e.g. N x H x W x C), as a .npy file's bytes:
// the data starts at a multiple of 64 bytes.
std::string npy_u8_bytes(const std::vector<int64_t>& shape, const uint8_t* data, size_t size);

}  // namespace glider::support
