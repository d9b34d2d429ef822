// NumPy .npy files of uint8 images: calibration sets (`--calib FILE.npy`), shape
// (N, H, W, C) or (H, W, C), dtype uint8 ('|u1'), C order. Format versions 1.0-3.0.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "ir/graph.h"

namespace glider::frontend {

struct NpyArray {
  std::vector<int64_t> shape;
  std::vector<uint8_t> data;
};

// Validates magic, version, header, dtype, order, shape and the data size against the
// file. UserError naming the file and the field otherwise.
NpyArray read_npy_u8(const std::string& path);
NpyArray parse_npy_u8(const std::vector<uint8_t>& bytes, const std::string& source);
void write_npy_u8(const std::string& path, const NpyArray& array);

// Splits a (N, H, W, C) or (H, W, C) array into images of the model's input shape.
std::vector<std::vector<uint8_t>> images_of(const NpyArray& array, const ir::Input& input, const std::string& source);

}  // namespace glider::frontend
