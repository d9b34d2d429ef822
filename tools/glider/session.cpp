#include "tools/glider/session.h"

#include <ostream>

#include "frontend/image_io.h"
#include "frontend/load.h"
#include "frontend/npy.h"
#include "frontend/target_desc.h"
#include "ir/support.h"
#include "tools/glider/tiles_file.h"

namespace glider::tools {

std::vector<std::string> split_commas(const std::string& list) {
  std::vector<std::string> items;
  std::string cur;
  for (char ch : list + ",") {
    if (ch == ',') {
      if (!cur.empty()) items.push_back(cur);
      cur.clear();
    } else if (ch != ' ') {
      cur += ch;
    }
  }
  return items;
}

namespace {

void apply_fold(CommonOptions& c) {
  if (c.fold == "cost") c.pipeline.fold.policy = passes::FoldPolicy::Cost;
  else if (c.fold == "always") c.pipeline.fold.policy = passes::FoldPolicy::Always;
  else if (c.fold == "never") c.pipeline.fold.policy = passes::FoldPolicy::Never;
  else user_error("--fold must be cost, always or never, not " + quote(c.fold));
  if (!c.fc_density.empty()) c.pipeline.sparsify = passes::parse_fc_density(c.fc_density);
}

// Validates --quant and, for int8, loads the calibration images into the pipeline options
// (or the documented synthetic fallback, saying so on `log`).
// Returns true when it fell back to synthetic images.
bool configure_quant(CommonOptions& c, const ir::Graph& g, const frontend::ModelInfo& info, std::ostream& log) {
  if (c.quant == "float") {
    if (!c.calib.empty()) user_error("--calib is for --quant int8");
    return false;
  }
  if (c.quant != "int8") user_error("--quant " + quote(c.quant) + " is not a quantisation; use --quant float or int8");
  const ir::Input* image = g.find_input_of_kind(ir::InputKind::Image);
  if (!image) user_error(c.model + ": the model has no image input to calibrate");
  passes::QuantizeOptions& q = c.pipeline.quantize;
  q.enabled = true;
  q.percentile = c.calib_percentile;
  if (!c.calib.empty()) {
    q.calibration = frontend::images_of(frontend::read_npy_u8(c.calib), *image, c.calib);
    return false;
  }
  if (!info.calibration.empty()) {
    // The recorded frames that travel with the model (model.json "calibration").
    q.calibration = frontend::images_of(frontend::read_npy_u8(info.calibration), *image, info.calibration);
    log << "quantize: calibrating on the model's own " << q.calibration.size() << " recorded frames ("
        << info.calibration << "); --calib FILE.npy overrides them\n";
    return false;
  }
  if (c.calib_synthetic < 1 || c.calib_synthetic > 4096) user_error("--calib-synthetic must be in 1..4096");
  log << "quantize: WARNING: no calibration frames: the model names none and no --calib was given, so glider "
         "calibrates on " << c.calib_synthetic << " synthetic uniform-random images (seed " << kSyntheticCalibSeed
      << "). Their activation ranges are not those of real camera frames, and the int8 policy can act quite "
         "differently from the float one: record frames from the environment (glider-rl record) and pass "
         "--calib FILE.npy, or export the model with its calibration (glider-rl export)\n";
  for (int i = 0; i < c.calib_synthetic; ++i) {
    q.calibration.push_back(frontend::random_image(*image, kSyntheticCalibSeed + static_cast<uint64_t>(i)));
  }
  return true;
}

// --target-desc and --tiles: the target and the tiles to apply (tune applies its own).
// Returns the target (kept alive by the caller) or nullptr.
std::unique_ptr<ir::Target> configure_tiles(CommonOptions& c, const ir::Graph& source) {
  if (c.target_desc.empty()) {
    if (!c.tiles.empty()) user_error("--tiles needs --target-desc (the target the tiles were tuned for)");
    if (!c.dma.empty()) user_error("--dma needs a target description (--target-desc)");
    return nullptr;
  }
  auto target = std::make_unique<ir::Target>(frontend::read_target(c.target_desc));
  if (!c.dma.empty()) target->dma_blocking = c.dma == "blocking";
  c.pipeline.tile.target = target.get();
  c.pipeline.tile.tuner = passes::parse_tuner(c.tuner);
  if (!c.tiles.empty()) {
    passes::PipelineOptions untiled = c.pipeline;
    untiled.tile.target = nullptr;
    untiled.log = nullptr;
    c.pipeline.tile.fixed = read_tiles(c.tiles, passes::run_pipeline(source, untiled));
  }
  return target;
}

}  // namespace

Session::Session(CommonOptions c, std::ostream& log, const char* needs_target, bool use_target) : options(std::move(c)) {
  apply_fold(options);
  if (needs_target && options.target_desc.empty()) {
    user_error(std::string(needs_target) + " needs --target-desc FILE (e.g. targets/gap8.json)");
  }
  model = frontend::load_model(options.model, &info);
  for (const std::string& note : info.notes) log << "model: " << note << "\n";
  synthetic_calibration = configure_quant(options, model, info, log);
  if (use_target) target = configure_tiles(options, model);
  options.pipeline.tile.report = &tuning;
  options.pipeline.tile.plan = &plan;
  options.pipeline.lowered = &lowered;
}

const ir::Graph& Session::run(std::ostream* log, const std::vector<std::string>* passes) {
  passes::PipelineOptions p = options.pipeline;
  p.log = log;
  records.clear();
  deployed = passes ? passes::run_passes(model, *passes, p, &records) : passes::run_pipeline(model, p, &records);
  return deployed;
}

bool wants_ir_dumps(const CommonOptions& c) {
  return c.pipeline.print_after_all || !c.pipeline.print_after.empty() || c.pipeline.time_passes;
}

}  // namespace glider::tools
