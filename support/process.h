// Running host programs (the C compiler, emitted test harnesses, gnuplot) without a shell.
#pragma once

#include <string>
#include <vector>

namespace glider::support {

// Runs argv[0] (searched on PATH) with the arguments; returns its exit status, or -1 if it
// could not be started or was killed by a signal. Its output goes to our stdout/stderr,
// or, with `path`, the program's file descriptor `fd` (1: stdout, 2: stderr) to that file.
int run_process(const std::vector<std::string>& argv, const std::string& path = "", int fd = 1);

// Shell-style rendering of argv, for logs and generated headers.
std::string join_command(const std::vector<std::string>& argv);

}  // namespace glider::support
