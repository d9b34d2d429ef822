// Reader and writer of the safetensors weight file (docs/model-format.md): an 8-byte
// little-endian header length, a JSON header, then the tensor data.
//
// The reader validates everything before using it: the header length against the file
// size, offsets against the data, overlap between tensors, dtype sizes, element-count
// overflow and non-finite floats. Errors name the file and the tensor.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "ir/graph.h"

namespace glider::frontend {

struct Safetensors {
  std::map<std::string, ir::Tensor> tensors;
  std::map<std::string, std::string> metadata;
};

// Limits a hostile file runs into before it can make us allocate much.
constexpr uint64_t kMaxSafetensorsHeaderBytes = uint64_t{64} << 20;
constexpr uint64_t kMaxSafetensorsFileBytes = uint64_t{4} << 30;

Safetensors read_safetensors(const std::string& path);
// Parses an in-memory file; `source` names it in errors.
Safetensors parse_safetensors(const std::vector<uint8_t>& bytes, const std::string& source);

// Tensors in name order, contiguous, header padded to 8 bytes: identical input gives
// byte-identical output.
std::string encode_safetensors(const Safetensors& file);
void write_safetensors(const std::string& path, const Safetensors& file);

}  // namespace glider::frontend
