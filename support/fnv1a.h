// FNV-1a hashes (http://www.isthe.com/chongo/tech/comp/fnv/): fast, stable content hashes.
// 64 bit for model identity in generated headers and blobs; 32 bit for the per-layer
// checksums the emitted debug code prints.
#pragma once

#include <cstddef>
#include <cstdint>

namespace glider::support {

inline uint64_t fnv1a64(const void* data, size_t size, uint64_t seed = 0xcbf29ce484222325ULL) {
  const auto* p = static_cast<const uint8_t*>(data);
  uint64_t h = seed;
  for (size_t i = 0; i < size; ++i) h = (h ^ p[i]) * 0x100000001b3ULL;
  return h;
}

inline uint32_t fnv1a32(const void* data, size_t size, uint32_t seed = 2166136261u) {
  const auto* p = static_cast<const uint8_t*>(data);
  uint32_t h = seed;
  for (size_t i = 0; i < size; ++i) h = (h ^ p[i]) * 16777619u;
  return h;
}

}  // namespace glider::support
