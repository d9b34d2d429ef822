// glider: compile a trained language-guided policy to C. This file only parses the
// command line; the commands live in commands.cpp.
#include <CLI/CLI.hpp>
#include <iostream>

#include "ir/support.h"
#include "tools/glider/commands.h"
#include "tools/glider/process.h"

namespace {

using namespace glider;

// The options every command that reads a model shares.
void add_common(CLI::App* cmd, tools::CommonOptions& c) {
  cmd->add_option("model", c.model, "Model file (.json with its .safetensors)")->required();
  cmd->add_flag("--print-after-all", c.pipeline.print_after_all, "Print the IR after each pass that changed it");
  cmd->add_option("--print-after", c.pipeline.print_after, "Print the IR after the named pass")->delimiter(',');
  cmd->add_flag("--time-passes", c.pipeline.time_passes, "Report each pass's time");
  cmd->add_option("--fold", c.fold, "Fold the vector map into FC1: cost (default), always, never")
      ->check(CLI::IsMember({"cost", "always", "never"}));
  cmd->add_option("--fc-density", c.fc_density,
                  "Prune FC layers to this density before quantising (0.25, or fc1=0.25,dense2=0.5); x86 stores them compressed");
  cmd->add_option("--print-limit", c.pipeline.print.inline_limit,
                  "Constants with more elements print as a hash (default 16)");
  cmd->add_option("--quant", c.quant, "float (default) or int8");
  cmd->add_option("--calib", c.calib, "int8: calibration images, .npy of N x H x W x C uint8");
  cmd->add_option("--calib-percentile", c.calib_percentile,
                  "int8: activation range from the [100-P, P] percentiles (default 100: min/max)");
  cmd->add_option("--calib-synthetic", c.calib_synthetic,
                  "int8 without --calib: number of synthetic calibration images (default 16)");
  cmd->add_option("--target-desc", c.target_desc, "Target description (targets/gap8.json) for tiling");
  cmd->add_option("--tiles", c.tiles, "Tiles file from `glider tune -o` to reuse");
  cmd->add_option("--dma", c.dma, "blocking or double_buffered: overrides the target description's dma.overlap")
      ->check(CLI::IsMember({"blocking", "double_buffered"}));
  cmd->add_option("--tuner", c.tuner, "Tile-size search: nlopt (default), exhaustive, heuristic")
      ->check(CLI::IsMember({"nlopt", "exhaustive", "heuristic"}));
}

// Every value the command line sets, and the commands, in one place: the options are
// registered by the add_* functions below and read by run_command.
struct Cli {
  tools::CommonOptions common;
  // init-model
  frontend::ArchOptions arch;
  std::string image_size = "64x48", instructions_file, out_dir;  // out_dir: compile's too
  // opt
  std::string opt_passes, opt_out;
  // run
  std::string instruction, image_file;
  bool any_instruction = false;
  std::string previous_action;
  // compile
  std::string target;
  backends::EmitOptions emit;
  uint64_t embed_limit_mb = 16;  // golden's too
  bool project = false;
  // golden
  tools::GoldenOptions golden;
  // tune
  std::string tiles_out;
  // sim
  std::string sim_report, sim_trace;
  bool sim_baseline = false;
  // sweep
  std::string sweep_images = "324x244,259x195,194x146,129x97,64x48", sweep_texts = "256,128,64,32", sweep_out;
  // make-image
  std::string model_for_image, png_out;
  uint64_t image_seed = 1;
  int image_count = 1;

  CLI::App *init = nullptr, *inspect = nullptr, *optc = nullptr, *run = nullptr, *compile = nullptr, *gold = nullptr,
           *tune = nullptr, *simc = nullptr, *sweep = nullptr, *mk = nullptr;
};

// init-model, inspect, opt and run: the commands that make or read a model.
void add_model_commands(CLI::App& app, Cli& c) {
  // init-model
  auto* init = c.init = app.add_subcommand("init-model", "Write a randomly initialised model of a reference architecture");
  init->add_option("--arch", c.arch.arch, "paper or minigrid")->check(CLI::IsMember({"paper", "minigrid"}));
  init->add_option("--image", c.image_size, "Image size WIDTHxHEIGHT (default 64x48)");
  init->add_option("--text-dim", c.arch.text_dim, "Instruction-embedding (GRU hidden) width (default 128)");
  init->add_option("--word-dim", c.arch.word_dim, "Word-embedding width (default 32)");
  init->add_option("--channels", c.arch.channels, "Image channels (default 3)");
  init->add_option("--instructions", c.instructions_file, "File of declared instructions, one per line");
  init->add_option("--actions", c.arch.actions, "Number of actions (default: the architecture's action set)");
  init->add_option("--seed", c.arch.seed, "Seed of the random weights (default 0)");
  init->add_option("-o,--output", c.out_dir, "Output directory (model.json + model.safetensors)")->required();

  // inspect
  c.inspect = app.add_subcommand("inspect", "Per-layer table before and after the passes");
  add_common(c.inspect, c.common);

  // opt
  auto* optc = c.optc = app.add_subcommand("opt", "Run chosen passes on a model or IR text (.ir) and print the IR");
  add_common(optc, c.common);
  optc->add_option("--passes", c.opt_passes, "Comma-separated passes in the order to run (default: the whole pipeline)");
  optc->add_option("-o,--output", c.opt_out, "Write the IR here instead of stdout");

  // run
  auto* run = c.run = app.add_subcommand("run", "Run the reference interpreter on one image and instruction");
  add_common(run, c.common);
  run->add_option("--instruction", c.instruction, "Instruction text (a declared one)")->required();
  run->add_option("--image", c.image_file, "PNG image of the model's input size")->required();
  run->add_flag("--any-instruction", c.any_instruction, "Allow undeclared text: evaluate it through the GRU");
  run->add_option("--previous-action", c.previous_action,
                  "A model that reads its previous action: that action, by name or index (default 0, an episode's start)");
}

// compile and golden: the commands that emit code (golden also builds and checks it).
void add_code_commands(CLI::App& app, Cli& c) {
  // compile
  c.target = backends::default_backend().name;
  auto* compile = c.compile = app.add_subcommand("compile", "Compile a model to C for a target");
  add_common(compile, c.common);
  compile->add_option("--target", c.target, "The backend: " + backends::backend_list() + " (default " + c.target + ")");
  compile->add_option("--prefix", c.emit.prefix, "File and symbol prefix (default policy)");
  compile->add_option("--embed-limit-mb", c.embed_limit_mb,
                      "Weights above this size go to an external blob instead of const arrays (default 16)");
  compile->add_option("-o,--output", c.out_dir, "Output directory")->required();
  compile->add_flag("--project", c.project,
                    "gap8: also write a GAP SDK application into the output directory (Makefile, main.c, test_image.h; "
                    "docs/gap8.md)");

  // golden
  tools::GoldenOptions& golden = c.golden;
  auto* gold = c.gold = app.add_subcommand("golden", "Build the emitted code, run it, compare with the interpreter");
  add_common(gold, c.common);
  gold->add_option("--target", golden.target, "Where the emitted code runs: " + backends::golden_target_list());
  gold->add_flag("--sanitize", golden.sanitize, "Host builds with AddressSanitizer and UndefinedBehaviorSanitizer");
  gold->add_flag("--checksums", golden.checksums, "gap8/rv32: match every layer's debug checksum with the interpreter's");
  gold->add_flag("--compare-float", golden.compare_float, "int8: per-layer SQNR and action agreement vs float");
  gold->add_option("--inputs", golden.inputs, "Random images, each run for every declared instruction (default 10)");
  gold->add_option("--seed", golden.seed, "Seed of the random images (default 1)");
  gold->add_option("--dir", golden.dir, "Emit and build here (kept); default a temporary directory");
  gold->add_flag("--no-emit", golden.no_emit, "Test the code already in --dir instead of emitting it");
  gold->add_flag("--keep", golden.keep, "Keep the temporary directory");
  gold->add_option("--cc", golden.cc, "Host C compiler (default $CC or cc)");
  gold->add_option("--cflags", golden.cflags,
                   "Extra host compiler flags, e.g. \"-O3 -march=native\" (picks the x86 kernel variant: "
                   "runtime/int8/glider_q8_x86.h)");
  gold->add_option("--tolerance", golden.tolerance, "Relative tolerance for float logits (default 1e-4)");
  gold->add_flag("--quiet", [&golden](std::int64_t) { golden.verbose = false; }, "Print failures and the summary only");
  gold->add_option("--embed-limit-mb", c.embed_limit_mb, "As for compile");
}

// tune, sim, sweep and make-image: tiling and simulating for a target, and test images.
void add_target_commands(CLI::App& app, Cli& c) {
  // tune
  auto* tune = c.tune = app.add_subcommand("tune", "Choose every layer's L2/L1 tiles for a target (int8 by default)");
  add_common(tune, c.common);
  tune->add_option("-o,--output", c.tiles_out, "Write the tiles file here");

  // sim
  auto* simc = c.simc = app.add_subcommand("sim", "Simulate the GAP8 code: cycles, traffic, energy per layer (int8)");
  add_common(simc, c.common);
  simc->add_option("--report", c.sim_report, "Write the JSON report here");
  simc->add_option("--trace", c.sim_trace, "Write the VCD trace here");
  simc->add_flag("--compare-baseline", c.sim_baseline,
                 "Also simulate the paper's deployment (no fold, heuristic tiles) and print both with the ratio");

  // sweep
  auto* sweep = c.sweep = app.add_subcommand("sweep", "Tune and simulate the paper's 20 models: latency, energy, L3 traffic");
  sweep->add_option("--images", c.sweep_images, "Image sizes, comma-separated (default the paper's five)");
  sweep->add_option("--text-dims", c.sweep_texts, "Text widths, comma-separated (default 256,128,64,32)");
  sweep->add_option("--target-desc", c.common.target_desc, "Target description (default targets/gap8.json)");
  sweep->add_option("--dma", c.common.dma, "blocking or double_buffered: overrides the target description's dma.overlap")
      ->check(CLI::IsMember({"blocking", "double_buffered"}));
  sweep->add_option("--tuner", c.common.tuner, "nlopt (default), exhaustive, heuristic");
  sweep->add_option("--calib-synthetic", c.common.calib_synthetic, "Synthetic calibration images per model (default 16)");
  sweep->add_option("-o,--output", c.sweep_out, "Output directory")->required();

  // make-image
  auto* mk = c.mk = app.add_subcommand("make-image",
                                       "Write a random PNG of a model's input size (for `run`), or N of them as .npy (--calib)");
  mk->add_option("model", c.model_for_image, "Model file")->required();
  mk->add_option("--seed", c.image_seed, "Seed (default 1)");
  mk->add_option("--count", c.image_count, "Images in a .npy output (default 1)");
  mk->add_option("-o,--output", c.png_out, "PNG file")->required();
}

// CLI11 would only say "A subcommand is required" for a misspelt command: false (after
// saying which commands there are) when argv[1] names none.
bool known_command(CLI::App& app, int argc, char** argv) {
  if (argc > 1 && argv[1][0] != '-') {
    bool known = false;
    std::string names;
    for (const CLI::App* sub : app.get_subcommands({})) {
      known = known || sub->get_name() == argv[1];
      names += (names.empty() ? "" : ", ") + sub->get_name();
    }
    if (!known) {
      std::cerr << "glider: error: unknown command " << quote(argv[1]) << "; the commands are " << names
                << " (glider --help)\n";
      return false;
    }
  }
  return true;
}

// Runs the parsed command; its exit code, or the driver's for the errors it reports.
int run_command(Cli& c) {
  tools::CommonOptions& common = c.common;
  // Tiled backends default to the code they emit (int8 where they emit no float: GAP8's
  // cluster has no FPU) and to glider's own GAP8 description.
  auto tiled_defaults = [&](CLI::App* cmd, const backends::Backend* backend) {
    if (backend && !backend->needs_target) return;
    if (cmd->get_option("--quant")->count() == 0 && (!backend || !backend->emits(backends::kFloat))) common.quant = "int8";
    if (common.target_desc.empty()) common.target_desc = tools::default_target_desc();
  };

  try {
    if (*c.init) return tools::cmd_init_model(c.arch, c.image_size, c.instructions_file, c.out_dir, std::cout);
    if (*c.inspect) return tools::cmd_inspect(common, std::cout);
    if (*c.optc) return tools::cmd_opt(common, c.opt_passes, c.opt_out, std::cout);
    if (*c.run) return tools::cmd_run(common, c.instruction, c.image_file, c.any_instruction, std::cout, c.previous_action);
    if (*c.compile) {
      tiled_defaults(c.compile, &backends::find_backend(c.target));
      c.emit.embed_limit_bytes = c.embed_limit_mb << 20;
      return tools::cmd_compile(common, c.target, c.out_dir, c.emit, std::cout, c.project);
    }
    if (*c.gold) {
      tiled_defaults(c.gold, backends::find_golden_target(c.golden.target).backend);
      c.golden.emit.embed_limit_bytes = c.embed_limit_mb << 20;
      return tools::cmd_golden(common, c.golden, std::cout);
    }
    if (*c.tune) {
      tiled_defaults(c.tune, nullptr);
      return tools::cmd_tune(common, c.tiles_out, std::cout);
    }
    if (*c.simc) {
      tiled_defaults(c.simc, nullptr);
      if (c.sim_baseline) return tools::cmd_sim_baseline(common, std::cout);
      return tools::cmd_sim(common, c.sim_report, c.sim_trace, std::cout);
    }
    if (*c.sweep && common.target_desc.empty()) common.target_desc = tools::default_target_desc();
    if (*c.sweep) return tools::cmd_sweep(common, c.sweep_images, c.sweep_texts, c.sweep_out, std::cout);
    if (*c.mk) return tools::cmd_make_image(c.model_for_image, c.png_out, c.image_seed, c.image_count, std::cout);
  } catch (const UserError& e) {
    std::cerr << "glider: error: " << e.what() << "\n";
    return 2;
  } catch (const InternalError& e) {
    std::cerr << "glider: " << e.what() << "\n";
    return 3;
  } catch (const std::bad_alloc&) {
    std::cerr << "glider: error: out of memory\n";
    return 3;
  }
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"glider: compile language-guided RL policies to tiled C for nano-drones"};
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string("glider ") + GLIDER_VERSION);

  Cli c;
  std::vector<std::string> args(argv, argv + argc);
  args[0] = "glider";
  c.common.command_line = tools::join_command(args);
  add_model_commands(app, c);
  add_code_commands(app, c);
  add_target_commands(app, c);
  if (!known_command(app, argc, argv)) return 2;

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  }
  return run_command(c);
}
