// `glider golden`: builds the emitted C with the host compiler, runs it on random images
// for every declared instruction, and compares against the reference interpreter run on
// the source model (before any pass), so both the passes and the backend are checked.
#pragma once

#include <cstdint>
#include <iosfwd>
#include <string>

#include "backends/backend.h"
#include "ir/graph.h"
#include "passes/pipeline.h"

namespace glider::tools {

struct GoldenOptions {
  std::string target = "x86";
  int inputs = 10;               // random images; each is run for every declared instruction
  uint64_t seed = 1;             // of the random images
  std::string dir;               // where to emit and build; empty: a temporary directory
  bool no_emit = false;          // test the C already in `dir` (e.g. after editing it)
  bool keep = false;             // keep the temporary directory
  std::string cc;                // C compiler; empty: $CC, else "cc"
  double tolerance = 1e-4;       // float: max |diff| <= tolerance * max(1, max |reference|)
  bool verbose = true;           // one line per case
  passes::PipelineOptions pipeline;
  backends::EmitOptions emit;
};

struct GoldenResult {
  int cases = 0;
  int failures = 0;
  double max_diff = 0;
  std::string dir;  // where the code was built
};

// Throws UserError if the code cannot be emitted, built or run.
GoldenResult run_golden(const ir::Graph& source, const GoldenOptions& options, std::ostream& out);

}  // namespace glider::tools
