#include "tools/glider/commands.h"

#include <algorithm>
#include <charconv>
#include <cstdlib>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <ostream>

#include "backends/backend.h"
#include "backends/gap8/gap8_project.h"
#include "frontend/image_io.h"
#include "frontend/load.h"
#include "frontend/native/model_io.h"
#include "frontend/npy.h"
#include "frontend/target_desc.h"
#include "ir/analysis.h"
#include "ir/interpreter.h"
#include "ir/printer.h"
#include "ir/ops.h"
#include "ir/support.h"
#include "support/gnuplot.h"
#include "tools/glider/golden.h"
#include "tools/glider/process.h"
#include "tools/glider/session.h"
#include "tools/glider/sim_report.h"
#include "tools/glider/tiles_file.h"

namespace glider::tools {

namespace {

void print_logits(std::ostream& out, const ir::Graph& g, const std::vector<float>& logits) {
  for (size_t a = 0; a < logits.size(); ++a) {
    char line[96];
    const std::string name = a < g.actions.size() ? g.actions[a] : "action" + std::to_string(a);
    std::snprintf(line, sizeof line, "  %2zu %-12s %12.6f\n", a, name.c_str(), static_cast<double>(logits[a]));
    out << line;
  }
}

}  // namespace

std::string default_target_desc() {
  for (const std::string& path : {std::string(GLIDER_SOURCE_DIR) + "/targets/gap8.json", std::string("targets/gap8.json")}) {
    std::error_code ec;
    if (std::filesystem::is_regular_file(path, ec)) return path;
  }
  user_error("no target description given and targets/gap8.json not found; pass --target-desc FILE");
}

void parse_image_size(const std::string& text, int64_t* width, int64_t* height) {
  const size_t x = text.find('x');
  auto parse = [&](std::string_view s, int64_t* v) {
    const auto res = std::from_chars(s.data(), s.data() + s.size(), *v);
    return res.ec == std::errc() && res.ptr == s.data() + s.size() && *v > 0;
  };
  if (x == std::string::npos || !parse(std::string_view(text).substr(0, x), width) ||
      !parse(std::string_view(text).substr(x + 1), height)) {
    user_error("--image " + quote(text) + ": expected WIDTHxHEIGHT, e.g. 259x195");
  }
}

std::string graph_hash(const ir::Graph& g) {
  ir::PrintOptions p;
  p.inline_limit = 0;  // every constant prints as its content hash
  const std::string text = ir::print_graph(g, p);
  return "fnv1a64:" + hex64(fnv1a64(text.data(), text.size()));
}

int cmd_init_model(const frontend::ArchOptions& arch_in, const std::string& image, const std::string& instructions_file,
                   const std::string& out_dir, std::ostream& out) {
  frontend::ArchOptions arch = arch_in;
  parse_image_size(image, &arch.image_width, &arch.image_height);
  if (!instructions_file.empty()) arch.instructions = frontend::read_instruction_file(instructions_file);
  const ir::Graph g = frontend::make_model(arch);
  frontend::write_model(g, out_dir);
  const ir::GraphStats st = ir::analyze(g);
  out << "wrote " << (std::filesystem::path(out_dir) / "model.json").string() << " and model.safetensors: " << g.name
      << ", " << st.params << " parameters, " << g.instructions.size() << " instructions, " << g.actions.size()
      << " actions (seed " << arch.seed << ", randomly initialised)\n";
  return 0;
}

int cmd_inspect(CommonOptions c, std::ostream& out) {
  Session s(c, out);
  const ir::Graph& g = s.model;
  const ir::GraphStats before = ir::analyze(g);
  out << "model " << quote(g.name) << " (" << c.model << ")\n";
  for (const ir::Input& in : g.inputs) {
    out << "  input " << in.name << ": " << ir::input_kind_name(in.kind) << " " << ir::dtype_name(in.dtype)
        << ir::shape_str(in.shape);
    if (in.kind == ir::InputKind::Tokens) {
      if (in.pad_id >= 0) {
        out << " (padded: every instruction right-padded with id " << in.pad_id << " "
            << quote(in.pad_id < static_cast<int32_t>(g.vocabulary.size()) ? g.vocabulary[static_cast<size_t>(in.pad_id)] : "?")
            << " to " << in.shape[0] << " tokens, as in training)";
      } else {
        out << " (dynamic length: the instruction's words, unpadded)";
      }
    }
    out << "\n";
  }
  out << "  " << g.instructions.size() << " declared instructions, vocabulary of " << g.vocabulary.size()
      << " words, " << g.actions.size() << " actions\n";
  out << "  calibration: " << (s.info.calibration.empty() ? "none (int8 needs --calib FILE.npy)" : s.info.calibration)
      << "\n\n";
  const ir::Input* tok = g.find_input_of_kind(ir::InputKind::Tokens);
  const bool padded = tok && tok->pad_id >= 0;
  out << "== as trained (GRU layers counted for " << (padded ? "the padded length, " : "the longest declared instruction, ")
      << before.seq_len << (padded ? " tokens" : " words") << ") ==\n"
      << ir::format_stats(before) << "\n";
  const ir::Graph& deployed = s.run(&out);
  out << "== passes ==\n";
  for (const passes::PassRecord& r : s.records) {
    out << "  " << r.name << ": " << (r.changed ? "applied" : "not applied (" + r.why_not + ")") << "\n";
  }
  const ir::GraphStats after = ir::analyze(deployed);
  out << "\n== deployed (after the passes) ==\n" << ir::format_stats(after) << "\n";
  out << "text-branch MACs per inference: " << before.text_macs << " as trained, " << after.text_macs
      << " deployed; total MACs " << before.macs << " -> " << after.macs << "\n";
  return 0;
}

int cmd_opt(CommonOptions c, const std::string& pass_list, const std::string& out_file, std::ostream& out) {
  if (std::filesystem::path(c.model).extension() == ".lowered") {
    // Lowered IR text: parsed and printed back (the round trip of --print-after lower).
    if (!pass_list.empty()) user_error("--passes runs graph passes; " + c.model + " is lowered IR, which they do not take");
    const std::string text = passes::print_lowered(passes::parse_lowered(read_text_file(c.model, uint64_t{1} << 30), c.model));
    if (out_file.empty()) out << text;
    else write_file_atomic(out_file, text);
    return 0;
  }
  std::ostringstream notes;
  Session s(c, notes);
  std::vector<std::string> names = split_commas(pass_list);
  if (names.empty()) names = passes::pass_names();
  const ir::Graph& result = s.run(&notes, &names);
  const std::vector<passes::PassRecord>& records = s.records;
  const passes::LoweredGraph& lowered = s.lowered;
  // Notes (calibration, passes that did not apply) as comments, then the IR: the lowered
  // form if the last pass was lower and applied.
  std::string text;
  std::istringstream lines(notes.str());
  for (std::string line; std::getline(lines, line);) text += (line.rfind(";", 0) == 0 ? "" : "; ") + line + "\n";
  const bool show_lowered = records.back().name == "lower" && records.back().changed;
  const std::string ir = show_lowered ? passes::print_lowered(lowered) : ir::print_graph(result, c.pipeline.print);
  if (out_file.empty()) {
    out << text << ir;
  } else {
    write_file_atomic(out_file, ir);
    out << text << "wrote " << out_file << "\n";
  }
  return 0;
}

ir::Graph deploy_graph(CommonOptions c, std::ostream& log) {
  Session s(c, log);
  return s.run();
}

int cmd_run(CommonOptions c, const std::string& instruction, const std::string& image_file, bool any_instruction,
            std::ostream& out, const std::string& previous_action) {
  Session s(c, out);
  const ir::Graph& g = s.model;
  const bool reads_previous = g.find_input_of_kind(ir::InputKind::PreviousAction) != nullptr;
  int prev = 0;
  if (!previous_action.empty()) {
    if (!reads_previous) user_error("--previous-action: " + c.model + " does not read its previous action");
    const auto named = std::find(g.actions.begin(), g.actions.end(), previous_action);
    if (named != g.actions.end()) {
      prev = static_cast<int>(named - g.actions.begin());
    } else {
      std::string names;
      for (const std::string& a : g.actions) names += (names.empty() ? "" : ", ") + a;
      char* end = nullptr;
      const long v = std::strtol(previous_action.c_str(), &end, 10);
      if (end == previous_action.c_str() || *end != '\0' || v < 0 || v >= static_cast<long>(g.actions.size()))
        user_error("--previous-action " + quote(previous_action) + ": not an action of " + c.model + " (" + names +
                   ", or an index 0.." + std::to_string(g.actions.size() - 1) + ")");
      prev = static_cast<int>(v);
    }
  }
  const ir::Input* image_in = g.find_input_of_kind(ir::InputKind::Image);
  if (!image_in) user_error(c.model + ": the model has no image input");
  const std::vector<uint8_t> image =
      frontend::to_model_input(frontend::read_png(image_file), *image_in, image_file);

  const ir::Output* logits_out = nullptr;
  for (const ir::Output& o : g.outputs) {
    if (o.role == "action_logits") logits_out = &o;
  }
  if (!logits_out) user_error(c.model + ": no output has role action_logits");

  std::vector<float> logits;
  std::string how;
  bool declared = false;
  for (const std::string& text : g.instructions) declared = declared || ir::normalize_instruction(text) == ir::normalize_instruction(instruction);
  if (declared || !any_instruction) {
    const int id = ir::instruction_index(g, instruction);  // lists the declared ones if not declared
    const ir::Graph& deployed = s.run();
    const std::string name = deployed.outputs[0].name;
    const ir::Tensor t = ir::evaluate(deployed, ir::make_feeds(deployed, image, id, prev), {name}).at(name);
    if (const ir::QuantInfo* q = ir::value_quant(deployed, name)) {
      for (int32_t v : t.i32) logits.push_back(q->scale * static_cast<float>(v - q->zero_point));  // dequantised for display
      how = "declared instruction " + std::to_string(id) + ", int8 graph";
    } else {
      logits = t.f32;
      how = "declared instruction " + std::to_string(id) + ", deployed graph";
    }
  } else {
    if (c.quant != "float") user_error("--any-instruction runs the float GRU; drop --quant int8");
    // Free text runs through the GRU of the graph as trained.
    logits = ir::evaluate(g, ir::make_feeds_text(g, image, instruction, prev), {logits_out->name}).at(logits_out->name).f32;
    how = "free text through the GRU";
  }
  const int action = ir::argmax(logits);
  const std::string name = static_cast<size_t>(action) < g.actions.size() ? g.actions[static_cast<size_t>(action)]
                                                                           : "action" + std::to_string(action);
  if (reads_previous) how += ", previous action " + std::to_string(prev);
  out << "action " << action << " (" << name << ") for " << quote(instruction) << " [" << how << "]\nlogits:\n";
  print_logits(out, g, logits);
  return 0;
}

int cmd_compile(CommonOptions c, const std::string& target, const std::string& out_dir, backends::EmitOptions emit,
                std::ostream& out, bool project) {
  const backends::Backend& backend = backends::find_backend(target);
  if (project && std::string(backend.name) != "gap8") {
    user_error("--project writes a GAP SDK application around GAP8 code: use it with --target gap8, not --target " + target);
  }
  if (c.quant == "float" && !backend.emits(backends::kFloat)) {
    user_error("--target " + target + " compiles integer-only code: add --quant int8");
  }
  if (c.quant == "int8" && !backend.emits(backends::kInt8)) user_error("--target " + target + " emits float code only: use --quant float");
  if (backend.needs_target && c.target_desc.empty()) {
    user_error("--target " + target + " needs --target-desc (e.g. targets/gap8.json) and --tiles from glider tune, or it tunes");
  }
  Session s(c, out);
  const ir::Graph& g = s.model;
  emit.target = s.target.get();
  if (s.target && !backend.needs_target) {
    out << "compile: tiles checked against " << s.target->name << "; the " << backend.name
        << " backend runs whole layers and does not use them\n";
  }
  const ir::Graph& deployed = s.run(wants_ir_dumps(c) ? &out : nullptr);
  if (s.synthetic_calibration) {
    // Say what the synthetic calibration costs, measured on the only inputs there are.
    passes::PipelineOptions float_only = s.options.pipeline;
    float_only.quantize.enabled = false;
    float_only.tile.target = nullptr;
    float_only.tile.report = nullptr;
    float_only.tile.plan = nullptr;
    float_only.lowered = nullptr;
    float_only.log = nullptr;
    const AccuracyReport acc = compare_float_int8(passes::run_pipeline(g, float_only), deployed,
                                                  s.options.pipeline.quantize.calibration);
    out << "compile: int8 vs float action agreement on the " << s.options.pipeline.quantize.calibration.size()
        << " synthetic calibration images x " << g.instructions.size() << " instructions: " << acc.agree << "/"
        << acc.cases << " (" << (acc.cases ? 100.0 * acc.agree / acc.cases : 0.0)
        << "%). Synthetic images say little about camera frames: calibrate on real frames (--calib FILE.npy) "
           "before trusting this policy\n";
  }
  if (s.target) emit.lowered = &s.lowered;
  emit.command_line = c.command_line;
  emit.model_hash = graph_hash(g);
  backends::EmitResult result = backend.emit(deployed, emit);
  if (project) {
    // main.c generates the test frame into the policy's own image buffer: no L2 of its own.
    backends::gap8::ProjectOptions p;
    p.image = backends::gap8::project_test_frame(ir::num_elements(g.find_input_of_kind(ir::InputKind::Image)->shape));
    p.image_origin = "xorshift32, seed " + std::to_string(backends::gap8::kTestFrameSeed);
    for (backends::EmittedFile& f : backends::gap8::project_files(deployed, emit, result, p)) result.files.push_back(std::move(f));
  }
  const std::vector<backends::EmittedFile>& files = result.files;
  backends::write_emitted(result, backend.name, out_dir);
  uint64_t bytes = 0;
  for (const backends::EmittedFile& f : files) bytes += f.contents.size();
  out << "compiled " << quote(g.name) << " for " << target << " (" << c.quant << ") into " << out_dir << ": ";
  for (size_t i = 0; i < files.size(); ++i) out << (i ? ", " : "") << files[i].name;
  out << " (" << bytes << " bytes)\n";
  return 0;
}

int cmd_golden(CommonOptions c, GoldenOptions golden, std::ostream& out) {
  const backends::GoldenTarget target = backends::find_golden_target(golden.target);
  if (target.backend->needs_target && c.target_desc.empty()) {
    user_error("golden --target " + golden.target + " needs --target-desc (e.g. targets/gap8.json)");
  }
  if (c.quant == "float" && !target.backend->emits(backends::kFloat)) {
    user_error("golden --target " + golden.target + " runs integer-only code: add --quant int8");
  }
  if (golden.compare_float && c.quant != "int8") user_error("--compare-float compares int8 with float: add --quant int8");
  Session s(c, out, nullptr, target.backend->needs_target);
  golden.emit.target = s.target.get();
  golden.pipeline = s.options.pipeline;
  golden.pipeline.lowered = nullptr;  // run_golden lowers into its own
  golden.emit.command_line = c.command_line;
  golden.emit.model_hash = graph_hash(s.model);
  const GoldenResult r = run_golden(s.model, golden, out);
  return r.failures == 0 ? 0 : 1;
}

int cmd_tune(CommonOptions c, const std::string& out_file, std::ostream& out) {
  Session session(c, out, "glider tune");
  const ir::Graph& g = session.model;
  const std::unique_ptr<ir::Target>& target = session.target;
  const std::vector<passes::LayerTuning>& rows = session.tuning;
  const passes::MemoryPlan& plan = session.plan;
  const ir::Graph& tiled = session.run(wants_ir_dumps(c) ? &out : nullptr);
  passes::verify_tiling(tiled, *target);
  double seconds = 0;
  for (const passes::LayerTuning& r : rows) seconds += r.result.seconds;
  out << "tuned " << quote(g.name) << " (" << c.quant << ") for " << target->name << " with " << c.tuner << " in "
      << seconds << " s\n"
      << passes::format_tuning(rows, *target) << passes::format_budgets(*target, static_cast<int64_t>(rows.size()))
      << passes::format_plan(session.lowered.layers.empty() ? plan : session.lowered.plan);
  if (!out_file.empty()) {
    write_tiles(out_file, rows, target->name, c.tuner, g.name, graph_hash(g));
    out << "wrote " << out_file << "\n";
  }
  if (!c.fc_density.empty()) {
    // The pruned layers against the dense model, as the cost model predicts them.
    CommonOptions d = c;
    d.fc_density.clear();
    d.pipeline.sparsify = passes::SparsifyOptions{};
    d.tiles.clear();
    std::ostringstream quiet;
    Session dense(d, quiet, "glider tune");
    dense.run();
    out << "pruned (--fc-density " << c.fc_density << ") against dense, predicted:\n";
    double t0 = 0, t1 = 0;
    for (const passes::LayerTuning& r : dense.tuning) t0 += r.result.cost.total_cycles;
    for (const passes::LayerTuning& r : rows) {
      t1 += r.result.cost.total_cycles;
      if (r.layer.mac_fraction >= 1.0) continue;
      for (const passes::LayerTuning& q : dense.tuning) {
        if (q.layer.name != r.layer.name) continue;
        char line[300];
        std::snprintf(line, sizeof line, "  %s: weights %lld -> %lld B (x%.3f), MACs %lld -> %lld, cycles %.0f -> %.0f (x%.3f)\n",
                      r.layer.name.c_str(), static_cast<long long>(q.layer.weight_bytes()),
                      static_cast<long long>(r.layer.weight_bytes()),
                      static_cast<double>(r.layer.weight_bytes()) / static_cast<double>(q.layer.weight_bytes()),
                      static_cast<long long>(q.layer.macs()), static_cast<long long>(r.layer.macs()),
                      q.result.cost.total_cycles, r.result.cost.total_cycles,
                      r.result.cost.total_cycles / q.result.cost.total_cycles);
        out << line;
      }
    }
    char total[160];
    std::snprintf(total, sizeof total, "  all layers: %.0f -> %.0f cycles (x%.3f)\n", t0, t1, t0 > 0 ? t1 / t0 : 0.0);
    out << total;
  }
  return 0;
}

int cmd_sim(CommonOptions c, const std::string& report, const std::string& trace, std::ostream& out) {
  const SimRun run = simulate(c, trace, out);
  const nlohmann::ordered_json& doc = run.doc;
  out << run.table;
  char line[400];
  if (!report.empty()) {
    write_file_atomic(report, doc.dump(2) + "\n");
    out << "wrote " << report << "\n";
  }
  if (!trace.empty()) out << "wrote " << trace << " (GTKWave: per-core busy, cluster and L3 DMA busy, layer, tile)\n";
  if (!c.fc_density.empty()) {
    // A pruned model: simulate the dense one on the same target and print the ratios.
    CommonOptions d = c;
    d.fc_density.clear();
    d.pipeline.sparsify = passes::SparsifyOptions{};
    d.tiles.clear();
    std::ostringstream dense_log;
    const nlohmann::ordered_json dense = simulate(d, "", dense_log).doc;
    out << "pruned (--fc-density " << c.fc_density << ") against dense, same target and tuner:\n";
    for (const auto& l : doc["layers"]) {
      const std::string name = l["name"].get<std::string>();
      for (const auto& dl : dense["layers"]) {
        // The layers pruning changed: their weight traffic differs.
        if (dl["name"].get<std::string>() != name ||
            (dl["l3_to_l2_bytes"].get<int64_t>() == l["l3_to_l2_bytes"].get<int64_t>() &&
             dl["l2_to_l1_bytes"].get<int64_t>() == l["l2_to_l1_bytes"].get<int64_t>()))
          continue;
        const double b0 = dl["l3_to_l2_bytes"].get<double>(), b1 = l["l3_to_l2_bytes"].get<double>();
        const double c0 = dl["cycles"].get<double>(), c1 = l["cycles"].get<double>();
        const double m0 = dl["l2_to_l1_bytes"].get<double>(), m1 = l["l2_to_l1_bytes"].get<double>();
        std::snprintf(line, sizeof line,
                      "  %s: L3->L2 %.0f -> %.0f B (x%.3f), L2->L1 %.0f -> %.0f B (x%.3f), cycles %.0f -> %.0f (x%.3f)\n",
                      name.c_str(), b0, b1, b0 > 0 ? b1 / b0 : 0.0, m0, m1, m0 > 0 ? m1 / m0 : 0.0, c0, c1, c0 > 0 ? c1 / c0 : 0.0);
        out << line;
      }
    }
    const double lat0 = dense["latency_ms"].get<double>(), e0 = dense["energy_mj"].get<double>();
    const double lat1 = doc["latency_ms"].get<double>(), e1 = doc["energy_mj"].get<double>();
    std::snprintf(line, sizeof line, "  latency %.3f -> %.3f ms (x%.3f), energy %.3f -> %.3f mJ (x%.3f)\n", lat0, lat1,
                  lat1 / lat0, e0, e1, e1 / e0);
    out << line;
  }
  return 0;
}

int cmd_sim_baseline(CommonOptions c, std::ostream& out) {
  struct Run {
    const char* label;
    std::string fold, tuner;
    nlohmann::ordered_json report;
  };
  std::vector<Run> runs = {{"paper's deployment (no fold, heuristic tiles)", "never", "heuristic", {}},
                           {"glider (vector map folded into FC1, nlopt tiles)", c.fold, c.tuner, {}}};
  for (size_t i = 0; i < runs.size(); ++i) {
    CommonOptions o = c;
    o.fold = runs[i].fold;
    o.tuner = runs[i].tuner;
    o.tiles.clear();
    std::ostringstream log;
    SimRun sim = simulate(o, "", log);
    out << "== " << runs[i].label << " ==\n" << log.str() << sim.table;
    runs[i].report = std::move(sim.doc);
  }
  const nlohmann::ordered_json& b = runs[0].report;
  const nlohmann::ordered_json& g = runs[1].report;
  char line[256];
  out << "\n== side by side (simulated, " << g["target"].get<std::string>() << ") ==\n";
  std::snprintf(line, sizeof line, "%-34s %12s %12s %8s\n", "", "paper deploy", "glider", "ratio");
  out << line;
  for (const char* key : {"latency_ms", "energy_mj", "average_power_w"}) {
    std::snprintf(line, sizeof line, "%-34s %12.3f %12.3f %7.2fx\n", key, b[key].get<double>(), g[key].get<double>(),
                  b[key].get<double>() / g[key].get<double>());
    out << line;
  }
  out << "The paper's measured figures for its 259x195 / text-128 model on a GAP8 board: 550 ms, 1.8 inferences/s, "
         "0.36 W, 198 mJ (Table 2). The two columns above are simulated from targets/gap8.json, not measured.\n";
  return 0;
}

int cmd_sweep(CommonOptions base, const std::string& images, const std::string& text_dims, const std::string& out_dir,
              std::ostream& out) {
  if (base.target_desc.empty()) user_error("sweep needs --target-desc FILE (e.g. targets/gap8.json)");
  if (out_dir.empty()) user_error("sweep needs -o DIR");
  const std::vector<std::string> sizes = split_commas(images), texts = split_commas(text_dims);
  if (sizes.empty() || texts.empty()) user_error("sweep: --images and --text-dims need at least one value each");
  std::vector<int64_t> dims;
  for (const std::string& t : texts) {
    int64_t d = 0;
    const auto res = std::from_chars(t.data(), t.data() + t.size(), d);
    if (res.ec != std::errc() || res.ptr != t.data() + t.size() || d < 1 || d > 4096) {
      user_error("--text-dims: " + quote(t) + " is not a width in 1..4096");
    }
    dims.push_back(d);
  }
  namespace fs = std::filesystem;
  std::ostringstream csv, table, explain, chart;
  csv << "image,text_dim,latency_ms,inferences_per_s,energy_mj,average_power_w,total_cycles,cluster_dma_busy_pct,"
         "l3_busy_pct,l2_peak_bytes,l3_hyperram_bytes,l3_flash_bytes,not_in_l2\n";
  char line[512];
  std::snprintf(line, sizeof line, "%-9s %5s %11s %8s %11s %8s %6s %6s %11s %12s\n", "image", "text", "latency ms", "inf/s",
                "energy mJ", "power W", "DMA", "L3", "L2 B", "L3 B");
  table << line;
  chart << "# image";
  for (int64_t d : dims) chart << " t" << d;
  chart << "\n";
  for (const std::string& size : sizes) {
    chart << size;
    for (int64_t d : dims) {
      frontend::ArchOptions arch;
      arch.arch = "paper";
      arch.text_dim = d;
      parse_image_size(size, &arch.image_width, &arch.image_height);
      const ir::Graph model = frontend::make_model(arch);
      const std::string name = model.name;
      const fs::path dir = fs::path(out_dir) / "models" / name;
      frontend::write_model(model, dir.string());
      CommonOptions c = base;
      c.model = (dir / "model.json").string();
      c.quant = "int8";
      std::ostringstream log;
      const std::string report = (fs::path(out_dir) / (name + ".sim.json")).string();
      const SimRun sim = simulate(c, "", log);
      write_file_atomic(report, sim.doc.dump(2) + "\n");
      write_file_atomic((fs::path(out_dir) / (name + ".sim.txt")).string(), log.str() + sim.table);
      const nlohmann::ordered_json& r = sim.doc;
      const double total = r["total_cycles"].get<double>();
      const double dma = 100 * r["dma_busy_cycles"].get<double>() / total, l3 = 100 * r["l3_busy_cycles"].get<double>() / total;
      std::string spills;
      for (const auto& t : r["not_in_l2"]) {
        spills += (spills.empty() ? "" : "; ") + t["tensor"].get<std::string>() + " " + t["level"].get<std::string>() + " " +
                  std::to_string(t["bytes"].get<int64_t>()) + " B";
      }
      csv << size << "," << d << "," << r["latency_ms"].get<double>() << "," << r["inferences_per_s"].get<double>() << ","
          << r["energy_mj"].get<double>() << "," << r["average_power_w"].get<double>() << "," << total << "," << dma << ","
          << l3 << "," << r["peak_l2_bytes"].get<int64_t>() << "," << r["l3_bytes"].get<int64_t>() << ","
          << r["flash_bytes"].get<int64_t>() << ",\"" << spills << "\"\n";
      std::snprintf(line, sizeof line, "%-9s %5lld %11.3f %8.2f %11.3f %8.3f %5.0f%% %5.0f%% %11lld %12lld\n", size.c_str(),
                    static_cast<long long>(d), r["latency_ms"].get<double>(), r["inferences_per_s"].get<double>(),
                    r["energy_mj"].get<double>(), r["average_power_w"].get<double>(), dma, l3,
                    static_cast<long long>(r["peak_l2_bytes"].get<int64_t>()),
                    static_cast<long long>(r["l3_bytes"].get<int64_t>() + r["flash_bytes"].get<int64_t>()));
      table << line;
      explain << name << ": " << (spills.empty() ? "everything in L2" : "outside L2: " + spills) << "; cluster DMA busy "
              << static_cast<int>(dma + 0.5) << "% and HyperBus busy " << static_cast<int>(l3 + 0.5) << "% of "
              << r["latency_ms"].get<double>() << " ms\n";
      chart << " " << r["energy_mj"].get<double>();
      out << "sweep: " << name << " " << r["latency_ms"].get<double>() << " ms, " << r["energy_mj"].get<double>() << " mJ\n"
          << std::flush;
    }
    chart << "\n";
  }
  const fs::path dir(out_dir);
  write_file_atomic((dir / "sweep.csv").string(), csv.str());
  write_file_atomic((dir / "sweep.txt").string(), table.str() + "\n" + explain.str());
  write_file_atomic((dir / "energy.dat").string(), chart.str());
  std::ostringstream gp;
  gp << "set terminal pngcairo size 1000,500 noenhanced\nset output '" << (dir / "energy.png.tmp").string() << "'\n"
     << "set title 'Simulated energy per inference on GAP8 (glider sim; init-model paper models)'\n"
     << "set ylabel 'energy per inference (mJ)'\nset xlabel 'image size'\nset style data histograms\n"
     << "set style histogram clustered gap 1\nset style fill solid 0.8 border -1\nset key top right title 'text dim'\n"
     << "set grid ytics\nplot ";
  for (size_t i = 0; i < dims.size(); ++i) {
    gp << (i ? ", " : "") << "'" << (dir / "energy.dat").string() << "' using " << i + 2 << (i == 0 ? ":xtic(1)" : "")
       << " title '" << dims[i] << "'";
  }
  gp << "\n";
  write_file_atomic((dir / "energy.gp").string(), gp.str());
  if (!support::plot_png((dir / "energy.gp").string(), (dir / "energy.png").string())) {
    user_error("sweep: gnuplot failed or is missing (Debian package gnuplot-nox; scripts/setup.sh installs it)");
  }
  out << table.str() << "\n" << explain.str() << "wrote " << (dir / "sweep.csv").string() << ", "
      << (dir / "sweep.txt").string() << ", " << (dir / "energy.png").string() << " (simulated figures)\n";
  return 0;
}

int cmd_make_image(const std::string& model, const std::string& out_file, uint64_t seed, int count, std::ostream& out) {
  const ir::Graph g = frontend::load_model(model);
  const ir::Input* in = g.find_input_of_kind(ir::InputKind::Image);
  if (!in) user_error(model + ": the model has no image input");
  if (count < 1 || count > 100000) user_error("--count must be in 1..100000");
  if (std::filesystem::path(out_file).extension() == ".npy") {
    frontend::NpyArray a;
    a.shape = {count, in->shape[0], in->shape[1], in->shape[2]};
    for (int i = 0; i < count; ++i) {
      const std::vector<uint8_t> img = frontend::random_image(*in, seed + static_cast<uint64_t>(i));
      a.data.insert(a.data.end(), img.begin(), img.end());
    }
    frontend::write_npy_u8(out_file, a);
    out << "wrote " << out_file << " (" << count << " random images, " << in->shape[1] << "x" << in->shape[0] << "x"
        << in->shape[2] << " uint8, seeds " << seed << ".." << seed + static_cast<uint64_t>(count) - 1 << ")\n";
    return 0;
  }
  if (count != 1) user_error("--count needs a .npy output; a PNG holds one image");
  frontend::Image img;
  img.height = in->shape[0];
  img.width = in->shape[1];
  img.channels = in->shape[2];
  if (img.channels != 1 && img.channels != 3) user_error("make-image: PNG output needs a 1- or 3-channel input");
  img.pixels = frontend::random_image(*in, seed);
  frontend::write_png(out_file, img);
  out << "wrote " << out_file << " (" << img.width << "x" << img.height << ", random, seed " << seed << ")\n";
  return 0;
}

}  // namespace glider::tools
