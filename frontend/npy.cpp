#include "frontend/npy.h"

#include "support/npy.h"

#include <cctype>
#include <cstring>

#include "ir/support.h"

namespace glider::frontend {

namespace {

// The value text of 'key' in the header's Python dict literal.
std::string dict_value(const std::string& header, const std::string& key, const std::string& source) {
  const std::string pattern = "'" + key + "'";
  const size_t k = header.find(pattern);
  if (k == std::string::npos) user_error(source + ": .npy header lacks '" + key + "'");
  size_t p = header.find(':', k + pattern.size());
  if (p == std::string::npos) user_error(source + ": .npy header: no value for '" + key + "'");
  ++p;
  while (p < header.size() && header[p] == ' ') ++p;
  size_t end = p;
  if (p < header.size() && header[p] == '(') {
    end = header.find(')', p);
    if (end == std::string::npos) user_error(source + ": .npy header: unterminated shape tuple");
    return header.substr(p, end - p + 1);
  }
  while (end < header.size() && header[end] != ',' && header[end] != '}') ++end;
  std::string v = header.substr(p, end - p);
  while (!v.empty() && v.back() == ' ') v.pop_back();
  return v;
}

}  // namespace

NpyArray parse_npy_u8(const std::vector<uint8_t>& bytes, const std::string& source) {
  static const char kMagic[] = "\x93NUMPY";
  if (bytes.size() < 10 || std::memcmp(bytes.data(), kMagic, 6) != 0) {
    user_error(source + ": not a NumPy .npy file (bad magic); save with numpy.save(path, array)");
  }
  const int major = bytes[6];
  size_t header_len = 0, offset = 0;
  if (major == 1) {
    header_len = bytes[8] | (bytes[9] << 8);
    offset = 10;
  } else if (major == 2 || major == 3) {
    if (bytes.size() < 12) user_error(source + ": truncated .npy header");
    header_len = bytes[8] | (bytes[9] << 8) | (bytes[10] << 16) | (static_cast<size_t>(bytes[11]) << 24);
    offset = 12;
  } else {
    user_error(source + ": .npy format version " + std::to_string(major) + " is not supported (1, 2 or 3)");
  }
  if (header_len > bytes.size() - offset || header_len > (1u << 20)) {
    user_error(source + ": .npy header length " + std::to_string(header_len) + " runs past the end of the file");
  }
  const std::string header(bytes.begin() + static_cast<std::ptrdiff_t>(offset),
                           bytes.begin() + static_cast<std::ptrdiff_t>(offset + header_len));
  const std::string descr = dict_value(header, "descr", source);
  if (descr != "'|u1'" && descr != "'u1'" && descr != "'<u1'" && descr != "'>u1'") {
    user_error(source + ": dtype " + descr + " is not uint8; save the images as numpy.uint8");
  }
  if (dict_value(header, "fortran_order", source) != "False") {
    user_error(source + ": the array is in Fortran order; save a C-ordered array (numpy.ascontiguousarray)");
  }
  const std::string shape_text = dict_value(header, "shape", source);
  if (shape_text.empty() || shape_text[0] != '(') user_error(source + ": .npy header: 'shape' must be a tuple, not " + quote(shape_text));
  NpyArray out;
  uint64_t count = 1;
  std::string digits;
  for (char c : shape_text.substr(1)) {
    if (std::isdigit(static_cast<unsigned char>(c))) {
      digits += c;
      if (digits.size() > 12) user_error(source + ": .npy shape " + shape_text + " has an absurd dimension");
    } else if (c == ',' || c == ')') {
      if (digits.empty()) continue;
      const uint64_t d = std::stoull(digits);
      digits.clear();
      if (d != 0 && count > (uint64_t{1} << 40) / d) user_error(source + ": .npy shape " + shape_text + " is too large");
      count *= d;
      out.shape.push_back(static_cast<int64_t>(d));
    } else if (c != ' ') {
      user_error(source + ": cannot read the .npy shape " + shape_text);
    }
  }
  const size_t data_at = offset + header_len;
  if (bytes.size() - data_at != count) {
    user_error(source + ": shape " + shape_text + " needs " + std::to_string(count) + " bytes of data, the file has " +
               std::to_string(bytes.size() - data_at) + " (truncated or not uint8)");
  }
  out.data.assign(bytes.begin() + static_cast<std::ptrdiff_t>(data_at), bytes.end());
  return out;
}

NpyArray read_npy_u8(const std::string& path) { return parse_npy_u8(read_file(path, uint64_t{8} << 30), path); }

void write_npy_u8(const std::string& path, const NpyArray& a) {
  write_file_atomic(path, support::npy_u8_bytes(a.shape, a.data.data(), a.data.size()));
}

std::vector<std::vector<uint8_t>> images_of(const NpyArray& a, const ir::Input& input, const std::string& source) {
  std::vector<int64_t> shape = a.shape;
  if (shape.size() == 3) shape.insert(shape.begin(), 1);
  const ir::Shape& want = input.shape;
  if (shape.size() != 4 || shape[1] != want[0] || shape[2] != want[1] || shape[3] != want[2]) {
    std::string got;
    for (size_t i = 0; i < a.shape.size(); ++i) got += (i ? ", " : "") + std::to_string(a.shape[i]);
    user_error(source + ": calibration array has shape (" + got + "); the model's input needs (N, " +
               std::to_string(want[0]) + ", " + std::to_string(want[1]) + ", " + std::to_string(want[2]) + ") (N x H x W x C uint8)");
  }
  if (shape[0] < 1) user_error(source + ": the calibration array holds no images");
  const size_t frame = static_cast<size_t>(want[0] * want[1] * want[2]);
  std::vector<std::vector<uint8_t>> out;
  for (int64_t i = 0; i < shape[0]; ++i) {
    out.emplace_back(a.data.begin() + static_cast<std::ptrdiff_t>(i * frame),
                     a.data.begin() + static_cast<std::ptrdiff_t>((i + 1) * frame));
  }
  return out;
}

}  // namespace glider::frontend
