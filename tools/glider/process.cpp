#include "tools/glider/process.h"

#include <cerrno>
#include <cstdlib>
#include <cstring>

#include "ir/support.h"

namespace glider::tools {

std::string make_temp_dir(const std::string& stem) {
  const char* base = std::getenv("TMPDIR");
  std::string templ = std::string(base && *base ? base : "/tmp") + "/" + stem + "-XXXXXX";
  if (!mkdtemp(templ.data())) user_error("cannot create a temporary directory in " + templ + ": " + std::strerror(errno));
  return templ;
}

}  // namespace glider::tools
