// The glider commands, callable without the argument parser (main.cpp is only that).
// Each returns the process exit code: 0 success, 1 a check failed (golden), and throws
// UserError / InternalError for the driver to report (exit 2 / 3).
#pragma once

#include <cstdint>
#include <iosfwd>
#include <string>
#include <vector>

#include "frontend/architectures.h"
#include "tools/glider/golden.h"

namespace glider::tools {

struct CommonOptions {
  std::string model;                 // model file
  std::string command_line;          // recorded in emitted headers
  passes::PipelineOptions pipeline;  // --print-after-all, --fold, ...
  std::string fold = "cost";
  std::string fc_density;            // --fc-density 0.25 | fc1=0.25,...: the sparsify pass
  std::string quant = "float";       // float | int8
  std::string calib;                 // --calib FILE.npy (N x H x W x C uint8)
  double calib_percentile = 100.0;   // --calib-percentile
  int calib_synthetic = 16;          // images in the synthetic fallback
  std::string target_desc;           // --target-desc FILE (tune; compile with --tiles)
  std::string dma;                   // --dma blocking|double_buffered: overrides the target's dma.overlap
  std::string tiles;                 // --tiles FILE: reuse a tuning
  std::string tuner = "nlopt";       // --tuner nlopt|exhaustive|heuristic
};

// The graph `compile` would emit for `common` (fold, quantisation with its calibration):
// the model loaded and run through the pass pipeline. Log lines (calibration notes) go to `log`.
ir::Graph deploy_graph(CommonOptions common, std::ostream& log);

int cmd_init_model(const frontend::ArchOptions& arch, const std::string& image, const std::string& instructions_file,
                   const std::string& out_dir, std::ostream& out);
int cmd_inspect(CommonOptions common, std::ostream& out);
// Runs the comma-separated passes (all, in pipeline order, if empty) on a model or IR text
// and prints the result (the lowered IR if the last pass is lower), after the passes'
// notes as `;` comments; writes it to `out_file` instead when set.
int cmd_opt(CommonOptions common, const std::string& passes, const std::string& out_file, std::ostream& out);
int cmd_run(CommonOptions common, const std::string& instruction, const std::string& image_file, bool any_instruction,
            std::ostream& out, const std::string& previous_action = "");
// Emits the code for `target` into `out_dir`; with `project` (gap8 only) also a GAP SDK
// application there: Makefile, main.c and test_image.h (backends/gap8/gap8_project.h).
int cmd_compile(CommonOptions common, const std::string& target, const std::string& out_dir, backends::EmitOptions emit,
                std::ostream& out, bool project = false);
int cmd_golden(CommonOptions common, GoldenOptions golden, std::ostream& out);
// Tiles every layer for --target-desc with --tuner, prints the per-layer table and the
// memory plan, and writes the tiles file when `out_file` is set.
int cmd_tune(CommonOptions common, const std::string& out_file, std::ostream& out);
// Builds the GAP8 code with the simulator, runs one inference, prints per-layer cycles,
// bytes, utilisation against the cost model, and the latency, energy and memory totals;
// writes the report (JSON) and the VCD trace when asked.
int cmd_sim(CommonOptions common, const std::string& report, const std::string& trace, std::ostream& out);
// The same model simulated with the paper's deployment (the vector-map table kept as FC1's
// input vector: --fold never; heuristic tiles; blocking DMA) and with glider's pipeline,
// side by side with the ratios and the paper's measured GAP8 figures.
int cmd_sim_baseline(CommonOptions common, std::ostream& out);

// The paper's Figure 4(c): `init-model --arch paper` at every image size x text width,
// tuned and simulated; writes sweep.csv, sweep.txt (the table and, per model, what lives
// outside L2 and how busy each DMA engine is) and energy.png (gnuplot) under `out_dir`.
int cmd_sweep(CommonOptions common, const std::string& images, const std::string& text_dims, const std::string& out_dir,
              std::ostream& out);
// A random PNG (FILE.png) or a calibration set of `count` images (FILE.npy).
int cmd_make_image(const std::string& model, const std::string& out_file, uint64_t seed, int count, std::ostream& out);

// Seed of the synthetic calibration images used without --calib (documented in
// docs/quantisation.md; distinct from golden's default image seeds).
constexpr uint64_t kSyntheticCalibSeed = 51739;

// targets/gap8.json of this glider's source tree, else of the current directory;
// UserError if neither exists (pass --target-desc).
std::string default_target_desc();

// "259x195" -> width 259, height 195; UserError naming the option otherwise.
void parse_image_size(const std::string& text, int64_t* width, int64_t* height);

// Content hash of a graph (structure + every constant's data), for emitted headers.
std::string graph_hash(const ir::Graph& graph);

}  // namespace glider::tools
