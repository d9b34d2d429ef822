// The interface every backend implements (STYLE.md item 8): a deployed graph in, a set
// of files out. Backends never see model files; the reference interpreter is their oracle.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "ir/graph.h"
#include "ir/target.h"

namespace glider::backends {

struct EmitOptions {
  std::string prefix = "policy";  // file names and C symbols: policy.h, policy_run, ...
  std::string command_line;       // recorded in the generated header
  std::string model_hash;         // of the source model, recorded in the header
  const ir::Target* target = nullptr;  // gap8: the target the graph was tiled for
  // Weights above this many bytes go to an external blob (PREFIX_weights.bin) instead of
  // const arrays: compilers crawl through hundred-megabyte initialisers.
  uint64_t embed_limit_bytes = uint64_t{16} << 20;
};

struct EmittedFile {
  std::string name;      // relative to the output directory
  std::string contents;  // text, or bytes for a blob
};

struct Backend {
  const char* name;
  const char* description;
  std::vector<EmittedFile> (*emit)(const ir::Graph& deployed, const EmitOptions& options);
};

// The registered backends; find_backend fails with the list of known ones.
const std::vector<Backend>& all_backends();
const Backend& find_backend(const std::string& name);

// Writes every file under `dir` (each atomically).
void write_emitted(const std::vector<EmittedFile>& files, const std::string& dir);

// The version string emitted code names.
const char* glider_version();

}  // namespace glider::backends
