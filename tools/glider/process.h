// Running host programs (support/process.h) and temporary directories for the tools.
#pragma once

#include <string>
#include <vector>

#include "support/process.h"

namespace glider::tools {

using support::join_command;
using support::run_process;

// A fresh private directory under $TMPDIR (or /tmp); UserError naming it if it cannot be made.
std::string make_temp_dir(const std::string& stem);

}  // namespace glider::tools
