// The interface every backend implements: a deployed graph in, a set
// of files out. Backends never see model files; the reference interpreter is their oracle.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "ir/graph.h"
#include "ir/target.h"

namespace glider::passes {
struct LoweredGraph;
}

namespace glider::backends {

struct EmitOptions {
  std::string prefix = "policy";  // file names and C symbols: policy.h, policy_run, ...
  std::string command_line;       // recorded in the generated header
  std::string model_hash;         // of the source model, recorded in the header
  const ir::Target* target = nullptr;  // gap8: the target the graph was tiled for
  // The graph lowered for `target` (passes/lower.h); null: the backend lowers it itself.
  const passes::LoweredGraph* lowered = nullptr;
  // Weights above this many bytes go to an external blob (PREFIX_weights.bin) instead of
  // const arrays: compilers crawl through hundred-megabyte initialisers.
  uint64_t embed_limit_bytes = uint64_t{16} << 20;
};

struct EmittedFile {
  std::string name;      // relative to the output directory
  std::string contents;  // text, or bytes for a blob
};

// Quantisations a backend emits (bitmask).
enum Quantisation : unsigned { kFloat = 1u, kInt8 = 2u };

// How `glider golden` builds and runs a backend's output on this machine.
enum class RunMode {
  Host,       // the host C compiler, run natively
  HostPmsis,  // the host C compiler with glider's host PMSIS (runtime/pmsis_host)
  Rv32Qemu,   // riscv64-unknown-elf-gcc for rv32imac with picolibc, run under qemu-system-riscv32
  Simulator,  // as HostPmsis, with the simulator's accounting (runtime/sim): cycles, traffic, trace
};

struct GoldenRun {
  const char* name;  // golden --target NAME
  RunMode mode;
  const char* description;
};

// What an emission produced, beside the files: what tools need without reading them back.
struct EmitResult {
  std::vector<EmittedFile> files;
  int64_t l3_bytes = 0;                   // the L3 image the code loads at init (0: none)
  std::string external_weights;           // a file the program reads at run time ("" if none)
  std::vector<std::string> entry_points;  // the C API: PREFIX_init, PREFIX_run, ...
  double logit_scale = 0;                 // int8 code: real logit = int32 logit * this; float code: 0
};

struct Backend {
  const char* name;
  const char* description;
  unsigned quantisations;  // Quantisation bits
  bool needs_target;       // needs a target description and tiles (--target-desc)
  bool native;             // its output builds and runs with this machine's C compiler
  // "" if the backend has a kernel for the node of this deployed graph, else why not.
  std::string (*unsupported)(const ir::Graph& deployed, const ir::Node& node);
  // The runtime files it ships beside the generated ones, for a float or int8 graph.
  std::vector<const char*> (*runtime_files)(bool int8);
  EmitResult (*emit)(const ir::Graph& deployed, const EmitOptions& options);
  std::vector<GoldenRun> runs;  // how golden runs its output (the first is the default)

  bool emits(Quantisation q) const { return (quantisations & q) != 0; }
};

// The registered backends (backends/backend.cpp: one line each), the first the default.
// find_backend fails with the list of known ones.
const std::vector<Backend>& all_backends();
const Backend& find_backend(const std::string& name);
const Backend& default_backend();
// The backend whose output runs on this machine (the closed-loop evaluation compiles for it).
const Backend& native_backend();

// golden's targets: a backend and one of its runs, by the run's name.
struct GoldenTarget {
  const Backend* backend;
  const GoldenRun* run;
};
GoldenTarget find_golden_target(const std::string& name);
// The first run of any backend in `mode` (e.g. the simulator for `glider sim`).
GoldenTarget golden_target_for(RunMode mode);
// "x86, gap8 (...), ..." for help texts and errors.
std::string golden_target_list();
std::string backend_list();

// Writes every file under `dir` (each atomically) and a manifest, glider_manifest.json,
// with the metadata of `result` (so `golden --no-emit` needs no emitted header parsed).
void write_emitted(const EmitResult& result, const std::string& backend, const std::string& dir);
// The metadata of code emitted into `dir` for `backend`; UserError naming the file if the
// manifest is missing, malformed or for another backend.
EmitResult read_manifest(const std::string& dir, const std::string& backend);

// The version string emitted code names.
const char* glider_version();

}  // namespace glider::backends
