#include "backends/backend.h"

#include <filesystem>

#include "backends/gap8/gap8_backend.h"
#include "backends/x86/x86_backend.h"
#include "ir/support.h"

namespace glider::backends {

const std::vector<Backend>& all_backends() {
  static const std::vector<Backend> list = {
      {"x86", "portable C99 for a host CPU (float or int8)", x86::emit},
      {"gap8", "PMSIS-style tiled int8 C for the GAP8 cluster", gap8::emit},
  };
  return list;
}

const Backend& find_backend(const std::string& name) {
  std::string known;
  for (const Backend& b : all_backends()) {
    if (name == b.name) return b;
    known += (known.empty() ? "" : ", ") + std::string(b.name);
  }
  user_error("unknown target " + quote(name) + "; the targets are " + known);
}

void write_emitted(const std::vector<EmittedFile>& files, const std::string& dir) {
  for (const EmittedFile& f : files) write_file_atomic((std::filesystem::path(dir) / f.name).string(), f.contents);
}

const char* glider_version() { return GLIDER_VERSION; }

}  // namespace glider::backends
