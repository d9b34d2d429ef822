// Writing a file atomically: a temporary file beside it, flushed to disk, then renamed, so a
// failed or interrupted write never leaves a half-written file behind.
#pragma once

#include <cstddef>
#include <string>

namespace glider::support {

// Creates the parent directories as needed. Returns false with the reason in `error`.
bool write_file_atomic(const std::string& path, const void* data, size_t size, std::string* error);

}  // namespace glider::support
