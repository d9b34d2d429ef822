// Errors, file I/O and hashing shared by every layer of the compiler.
//
// Two kinds of failure: UserError for bad models, files and options
// (the message names the file, node or field and the fix); InternalError for compiler
// bugs, raised through GLIDER_INTERNAL_CHECK.
#pragma once

#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace glider {

class UserError : public std::runtime_error {
 public:
  explicit UserError(const std::string& message) : std::runtime_error(message) {}
};

class InternalError : public std::runtime_error {
 public:
  explicit InternalError(const std::string& message) : std::runtime_error(message) {}
};

[[noreturn]] void user_error(const std::string& message);
[[noreturn]] void internal_error(const char* file, int line, const std::string& message);

#define GLIDER_INTERNAL_CHECK(cond, message)                                  \
  do {                                                                        \
    if (!(cond)) ::glider::internal_error(__FILE__, __LINE__, (message));     \
  } while (0)

// Reads a whole file. Fails with a UserError (naming the file) if it cannot be opened or
// is larger than max_bytes, so a hostile path cannot make us allocate without bound.
std::vector<uint8_t> read_file(const std::string& path, uint64_t max_bytes);
std::string read_text_file(const std::string& path, uint64_t max_bytes);

// Writes via a temporary file in the same directory and a rename, so a reader never sees
// a half-written file and an interrupted run leaves the previous file intact.
void write_file_atomic(const std::string& path, std::string_view contents);
void write_file_atomic(const std::string& path, const void* data, size_t size);

// FNV-1a, 64 bit: a fast, stable content hash for model identity in generated headers.
// Not cryptographic.
uint64_t fnv1a64(const void* data, size_t size, uint64_t seed = 0xcbf29ce484222325ULL);
std::string hex64(uint64_t value);

// A printable rendering of arbitrary bytes for error messages (non-UTF-8 input included).
std::string quote(std::string_view text);

}  // namespace glider
