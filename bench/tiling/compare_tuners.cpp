// Benchmark (not a test): for every layer of the paper's models at the five image sizes
// and four text widths, the cost the nlopt tuner finds, the exhaustive optimum and the
// DORY-like heuristic's cost, with tuning times. Prints a table and writes a CSV.
//
//   build/bin/glider_bench_tuners [--target targets/gap8.json] [--csv out.csv] [--quick] [--no-l3]
//
// --quick runs the 64x48 and 129x97 models only; --no-l3 tunes every layer as if its
// tensors were in L2 (the L2<->L1 problem alone, without the memory plan's L3 streaming,
// which adds the same cycles to every tiling of a dense layer).
#include <algorithm>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include "frontend/architectures.h"
#include "frontend/image_io.h"
#include "frontend/target_desc.h"
#include "passes/pipeline.h"
#include "passes/tile.h"
#include "passes/tuners.h"

using namespace glider;

int main(int argc, char** argv) {
  std::string target_path = std::string(GLIDER_SOURCE_DIR) + "/targets/gap8.json", csv_path = "tuners.csv";
  bool quick = false, no_l3 = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--target" && i + 1 < argc) target_path = argv[++i];
    else if (a == "--csv" && i + 1 < argc) csv_path = argv[++i];
    else if (a == "--quick") quick = true;
    else if (a == "--no-l3") no_l3 = true;
    else {
      std::fprintf(stderr, "usage: %s [--target FILE] [--csv FILE] [--quick] [--no-l3]\n", argv[0]);
      return 2;
    }
  }
  const ir::Target target = frontend::read_target(target_path);
  std::vector<std::pair<int, int>> sizes = {{324, 244}, {259, 195}, {194, 146}, {129, 97}, {64, 48}};
  if (quick) sizes = {{129, 97}, {64, 48}};
  std::ofstream csv(csv_path);
  csv << "model,layer,nlopt_cycles,exhaustive_cycles,heuristic_cycles,nlopt_gap_pct,heuristic_over_nlopt,"
         "nlopt_s,exhaustive_s,heuristic_s,nlopt_evals,exhaustive_evals\n";
  std::printf("%-22s %-7s %14s %14s %14s %9s %10s %9s %9s %9s\n", "model", "layer", "nlopt cyc", "exhaustive cyc",
              "heuristic cyc", "gap %", "heur/nlopt", "nlopt s", "exh s", "heur s");
  double worst_gap = 0, sum_ratio = 0, best_ratio = 0;
  int layers = 0;
  for (const auto& [w, h] : sizes) {
    for (int text : {256, 128, 64, 32}) {
      frontend::ArchOptions o;
      o.arch = "paper";
      o.image_width = w;
      o.image_height = h;
      o.text_dim = text;
      const ir::Graph g = frontend::make_model(o);
      passes::PipelineOptions p;
      p.quantize.enabled = true;
      for (int i = 0; i < 2; ++i) p.quantize.calibration.push_back(frontend::random_image(g.inputs[0], 51739 + i));
      const ir::Graph q = passes::run_pipeline(g, p);
      const passes::MemoryPlan plan = passes::plan_memory(q, target);
      for (const ir::Node& n : q.nodes) {
        // L3 streaming included, as glider tune does (unless --no-l3).
        const auto layer = no_l3 ? passes::layer_shape(q, n) : passes::placed_layer(q, n, plan);
        if (!layer) continue;
        const auto nl = passes::tune_layer(*layer, target, passes::TunerKind::NLopt);
        const auto ex = passes::tune_layer(*layer, target, passes::TunerKind::Exhaustive);
        const auto he = passes::tune_layer(*layer, target, passes::TunerKind::Heuristic);
        const double gap = 100.0 * (nl.cost.total_cycles / ex.cost.total_cycles - 1.0);
        const double ratio = he.cost.total_cycles / nl.cost.total_cycles;
        worst_gap = std::max(worst_gap, gap);
        sum_ratio += ratio;
        best_ratio = std::max(best_ratio, ratio);
        ++layers;
        std::printf("%-22s %-7s %14.0f %14.0f %14.0f %9.3f %10.3f %9.4f %9.3f %9.4f\n", g.name.c_str(), n.name.c_str(),
                    nl.cost.total_cycles, ex.cost.total_cycles, he.cost.total_cycles, gap, ratio, nl.seconds, ex.seconds,
                    he.seconds);
        std::fflush(stdout);
        csv << g.name << "," << n.name << "," << nl.cost.total_cycles << "," << ex.cost.total_cycles << ","
            << he.cost.total_cycles << "," << gap << "," << ratio << "," << nl.seconds << "," << ex.seconds << ","
            << he.seconds << "," << nl.evaluations << "," << ex.evaluations << "\n";
      }
    }
  }
  std::printf("%d layers: nlopt is at most %.3f%% above the exhaustive optimum; the heuristic costs %.3fx nlopt on "
              "average (up to %.3fx); CSV in %s\n",
              layers, worst_gap, sum_ratio / layers, best_ratio, csv_path.c_str());
  return worst_gap <= 2.0 ? 0 : 1;
}
