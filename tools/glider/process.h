// Running host programs (the C compiler, emitted test harnesses) without a shell.
#pragma once

#include <string>
#include <vector>

namespace glider::tools {

// Runs argv[0] (searched on PATH) with the arguments; returns its exit status, or -1 if it
// could not be started or was killed by a signal. Its output goes to our stdout/stderr.
int run_process(const std::vector<std::string>& argv);
// As run_process, with the program's file descriptor `fd` (1: stdout, 2: stderr) written
// to `path`.
int run_process(const std::vector<std::string>& argv, const std::string& path, int fd = 1);

// A fresh private directory under $TMPDIR (or /tmp).
std::string make_temp_dir(const std::string& stem);

// Shell-style rendering of argv, for logs and generated headers.
std::string join_command(const std::vector<std::string>& argv);

}  // namespace glider::tools
