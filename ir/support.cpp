#include "ir/support.h"

#include "support/file.h"
#include "support/fnv1a.h"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <sys/stat.h>
#include <unistd.h>

namespace glider {

void user_error(const std::string& message) { throw UserError(message); }

void internal_error(const char* file, int line, const std::string& message) {
  std::ostringstream os;
  os << "internal compiler error at " << file << ":" << line << ": " << message
     << " (this is a glider bug; please report it with the model that triggered it)";
  throw InternalError(os.str());
}

std::vector<uint8_t> read_file(const std::string& path, uint64_t max_bytes) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    user_error(path + ": no such file (or not a regular file)");
  }
  const uint64_t size = std::filesystem::file_size(path, ec);
  if (ec) user_error(path + ": cannot read its size: " + ec.message());
  if (size > max_bytes) {
    user_error(path + ": file is " + std::to_string(size) + " bytes, more than the limit of " +
               std::to_string(max_bytes) + " bytes for this kind of file");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) user_error(path + ": cannot open: " + std::strerror(errno));
  std::vector<uint8_t> bytes(static_cast<size_t>(size));
  if (size > 0 && !in.read(reinterpret_cast<char*>(bytes.data()), static_cast<std::streamsize>(size))) {
    user_error(path + ": read failed");
  }
  return bytes;
}

std::string read_text_file(const std::string& path, uint64_t max_bytes) {
  std::vector<uint8_t> bytes = read_file(path, max_bytes);
  return std::string(bytes.begin(), bytes.end());
}

void write_file_atomic(const std::string& path, const void* data, size_t size) {
  std::string error;
  if (!support::write_file_atomic(path, data, size, &error)) user_error(path + ": " + error);
}

void write_file_atomic(const std::string& path, std::string_view contents) {
  write_file_atomic(path, contents.data(), contents.size());
}

uint64_t fnv1a64(const void* data, size_t size, uint64_t seed) { return support::fnv1a64(data, size, seed); }

std::string hex64(uint64_t value) {
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(value));
  return buf;
}

std::string quote(std::string_view text) {
  std::string out = "\"";
  for (unsigned char c : text) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += static_cast<char>(c);
    } else if (c < 0x20 || c >= 0x7f) {
      char buf[5];
      std::snprintf(buf, sizeof buf, "\\x%02x", c);
      out += buf;
    } else {
      out += static_cast<char>(c);
    }
  }
  out += '"';
  return out;
}

}  // namespace glider
