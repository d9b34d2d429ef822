#include "support/gnuplot.h"

#include <cstdio>

#include "support/process.h"

namespace glider::support {

bool plot_png(const std::string& script, const std::string& png) {
  const std::string tmp = png + ".tmp";
  if (run_process({"gnuplot", script}) == 0 && std::rename(tmp.c_str(), png.c_str()) == 0) return true;
  std::remove(tmp.c_str());
  return false;
}

}  // namespace glider::support
