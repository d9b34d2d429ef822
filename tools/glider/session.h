// A compile session: what every command that reads a model sets up, once. The model is
// loaded; --fold, --fc-density, --quant (with its calibration, or the synthetic fallback,
// said on the log), --target-desc and --tiles configure the pipeline; run() runs it and
// keeps the deployed graph, the tile pass's report, the memory plan and the lowered IR.
#pragma once

#include <iosfwd>
#include <memory>
#include <string>
#include <vector>

#include "frontend/model_info.h"
#include "ir/graph.h"
#include "ir/target.h"
#include "passes/lowered.h"
#include "passes/pipeline.h"
#include "tools/glider/commands.h"

namespace glider::tools {

class Session {
 public:
  // `needs_target`: the command that requires --target-desc (its name, for the error), or
  // nullptr if a target is optional; `use_target` false ignores --target-desc (a backend
  // that does not tile). Calibration notes go to `log`.
  Session(CommonOptions options, std::ostream& log, const char* needs_target = nullptr, bool use_target = true);
  Session(const Session&) = delete;  // the pipeline options point into it
  Session& operator=(const Session&) = delete;

  // Runs the pipeline, or the named passes in that order (`glider opt`); the passes log
  // (dumps, timings, reasons a pass did not apply) to `log` when it is set.
  const ir::Graph& run(std::ostream* log = nullptr, const std::vector<std::string>* passes = nullptr);

  CommonOptions options;                    // as configured; options.pipeline points into this session
  ir::Graph model;                          // as loaded
  frontend::ModelInfo info;                 // the loader's notes and the model's calibration file
  bool synthetic_calibration = false;       // int8 calibrated on synthetic images (no frames anywhere)
  std::unique_ptr<ir::Target> target;       // --target-desc, or null
  ir::Graph deployed;                       // after run()
  std::vector<passes::PassRecord> records;  // after run()
  std::vector<passes::LayerTuning> tuning;  // the tile pass's report (with a target)
  passes::MemoryPlan plan;                  // the memory plan (with a target)
  passes::LoweredGraph lowered;             // the lowered IR (with a target)
};

// "a, b,c" -> {"a", "b", "c"}: spaces dropped, empty items skipped.
std::vector<std::string> split_commas(const std::string& list);

// Whether the options ask for IR dumps or pass timings (--print-after*, --time-passes).
bool wants_ir_dumps(const CommonOptions& options);

}  // namespace glider::tools
