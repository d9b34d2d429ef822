// Drawing a PNG with gnuplot (Debian gnuplot-nox).
#pragma once

#include <string>

namespace glider::support {

// Runs gnuplot on `script`, which must write the picture to `png` + ".tmp"; on success the
// file is renamed to `png` (so a failed run never leaves a half-written picture). Returns
// false, with the temporary file removed, if gnuplot fails or is missing.
bool plot_png(const std::string& script, const std::string& png);

}  // namespace glider::support
