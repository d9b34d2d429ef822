// `glider sim`'s run and report: the GAP8 code built with the simulator's accounting
// (runtime/sim), one inference, and its per-layer cycles, traffic and utilisation set
// beside the cost model's prediction; latency, energy and memory totals. The energy model
// lives here, not in the command.
#pragma once

#include <iosfwd>
#include <nlohmann/json.hpp>
#include <string>

#include "ir/target.h"
#include "tools/glider/commands.h"

namespace glider::tools {

struct SimRun {
  nlohmann::ordered_json doc;  // the report: format glider-sim-report, version 1 (docs/sim.md)
  std::string table;           // the per-layer table and the totals, as `glider sim` prints them
};

// Simulates one inference of `common`'s model (int8, --target-desc required); writes the
// VCD trace to `trace` when set. Calibration notes go to `log`.
SimRun simulate(const CommonOptions& common, const std::string& trace, std::ostream& log);

// Energy of one inference in joules: each resource's busy cycles at its power (cluster
// computing, cluster waiting on its DMA, HyperBus transfers), plus the idle floor over the
// whole run (target description power_w.*).
double inference_energy_j(const ir::Target& target, double compute_cycles, double dma_busy_cycles,
                          double l3_busy_cycles, double total_cycles);

}  // namespace glider::tools
