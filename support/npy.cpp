#include "support/npy.h"

namespace glider::support {

std::string npy_u8_bytes(const std::vector<int64_t>& shape, const uint8_t* data, size_t size) {
  // Python's tuple repr: (N, H, W, C), or (N,) for one dimension.
  std::string dims = "(";
  for (size_t i = 0; i < shape.size(); ++i) dims += (i ? ", " : "") + std::to_string(shape[i]);
  dims += shape.size() == 1 ? ",)" : ")";
  std::string header = "{'descr': '|u1', 'fortran_order': False, 'shape': " + dims + ", }";
  // Pad so that the data starts at a multiple of 64 bytes, newline-terminated (format 1.0).
  const size_t total = 10 + header.size() + 1;
  header.append((64 - total % 64) % 64, ' ');
  header += '\n';
  std::string out = "\x93NUMPY";
  out += static_cast<char>(1);
  out += static_cast<char>(0);
  out += static_cast<char>(header.size() & 0xff);
  out += static_cast<char>((header.size() >> 8) & 0xff);
  out += header;
  out.append(reinterpret_cast<const char*>(data), size);
  return out;
}

}  // namespace glider::support
