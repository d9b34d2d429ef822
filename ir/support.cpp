#include "ir/support.h"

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
  namespace fs = std::filesystem;
  const fs::path target(path);
  const fs::path dir = target.has_parent_path() ? target.parent_path() : fs::path(".");
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) user_error(path + ": cannot create directory " + dir.string() + ": " + ec.message());

  std::string tmp = (dir / ("." + target.filename().string() + ".tmp.XXXXXX")).string();
  const int fd = mkstemp(tmp.data());
  if (fd < 0) user_error(path + ": cannot create a temporary file: " + std::strerror(errno));
  const char* p = static_cast<const char*>(data);
  size_t left = size;
  while (left > 0) {
    const ssize_t n = ::write(fd, p, left);
    if (n < 0) {
      if (errno == EINTR) continue;
      const std::string why = std::strerror(errno);
      ::close(fd);
      ::unlink(tmp.c_str());
      user_error(path + ": write failed: " + why);
    }
    p += n;
    left -= static_cast<size_t>(n);
  }
  if (::fsync(fd) != 0 || ::close(fd) != 0) {
    ::unlink(tmp.c_str());
    user_error(path + ": cannot flush the file to disk");
  }
  // mkstemp creates 0600; give the output ordinary permissions.
  ::chmod(tmp.c_str(), 0644);
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string why = std::strerror(errno);
    ::unlink(tmp.c_str());
    user_error(path + ": cannot rename the temporary file into place: " + why);
  }
}

void write_file_atomic(const std::string& path, std::string_view contents) {
  write_file_atomic(path, contents.data(), contents.size());
}

uint64_t fnv1a64(const void* data, size_t size, uint64_t seed) {
  const auto* p = static_cast<const uint8_t*>(data);
  uint64_t h = seed;
  for (size_t i = 0; i < size; ++i) {
    h ^= p[i];
    h *= 0x100000001b3ULL;
  }
  return h;
}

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
