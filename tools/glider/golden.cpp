#include "tools/glider/golden.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <ostream>
#include <sstream>

#include "frontend/image_io.h"
#include "ir/interpreter.h"
#include "ir/support.h"
#include "runtime/embedded.h"
#include "tools/glider/process.h"

namespace glider::tools {

namespace {

namespace fs = std::filesystem;

// Reads images from argv[1] (raw HWC frames back to back), writes for each image and each
// instruction the action (int32) and the logits (float32) to argv[2].
std::string harness_source(const std::string& prefix, bool external) {
  std::string P = prefix, PU = prefix;
  for (char& c : PU) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  std::string s =
      "/* glider golden harness -- generated; do not edit. */\n"
      "#include <stdint.h>\n#include <stdio.h>\n#include <stdlib.h>\n\n#include \"" + P + ".h\"\n\n"
      "int main(int argc, char **argv) {\n"
      "  static uint8_t image[" + PU + "_IMAGE_BYTES];\n"
      "#ifdef " + PU + "_QUANTIZED\n  int32_t logits[" + PU + "_NUM_ACTIONS];\n#else\n"
      "  float logits[" + PU + "_NUM_ACTIONS];\n#endif\n"
      "  FILE *in, *out;\n  int k;\n"
      "#ifdef GOLDEN_INPUTS /* no command line under QEMU semihosting: the paths are built in */\n"
      "  const char *in_path = GOLDEN_INPUTS, *out_path = GOLDEN_OUTPUTS;\n  (void)argc;\n  (void)argv;\n"
      "#else\n  const char *in_path = argc > 1 ? argv[1] : \"\", *out_path = argc > 2 ? argv[2] : \"\";\n#endif\n";
  s += external ? "  if (argc < 4 || " + P + "_init_from_file(argv[3]) != 0) {\n    fprintf(stderr, \"cannot load weights\\n\");\n    return 3;\n  }\n"
                : "  if (" + P + "_init() != 0) return 3;\n";
  s += "  in = fopen(in_path, \"rb\");\n  out = fopen(out_path, \"wb\");\n"
       "  if (in == NULL || out == NULL) return 4;\n"
       "  while (fread(image, 1, sizeof image, in) == sizeof image) {\n"
       "    for (k = 0; k < " + PU + "_NUM_INSTRUCTIONS; ++k) {\n"
       "      int32_t action = " + P + "_run(image, k, logits);\n"
       "      fwrite(&action, sizeof action, 1, out);\n"
       "      fwrite(logits, sizeof logits[0], " + PU + "_NUM_ACTIONS, out);\n"
       "    }\n  }\n"
       "  fclose(in);\n"
       "  /* exit(), not return: under QEMU semihosting only exit() ends the machine. */\n"
       "  exit(fclose(out) == 0 ? 0 : 5);\n}\n";
  return s;
}

// FNV-1a 32 of a layer's output bytes, as the emitted GLIDER_DEBUG_CHECKSUMS code computes.
uint32_t fnv1a32(const ir::Tensor& t) {
  const auto* p = static_cast<const uint8_t*>(t.raw());
  uint32_t h = 2166136261u;
  for (size_t i = 0; i < t.byte_size(); ++i) h = (h ^ p[i]) * 16777619u;
  return h;
}

// Matches the program's "glider checksum LAYER HEX" lines, in run order, with the
// interpreter's; returns the number of mismatching cases.
int check_checksums(const ir::Graph& q, const std::vector<std::vector<uint8_t>>& images, const std::string& printed,
                    std::ostream& out) {
  std::vector<std::string> layers;
  for (const ir::Node& n : q.nodes) {
    if (n.op != ir::OpKind::Flatten) layers.push_back(n.name);
  }
  std::istringstream lines(read_text_file(printed, uint64_t{1} << 30));
  std::string line;
  int failures = 0, checked = 0;
  for (size_t i = 0; i < images.size(); ++i) {
    for (size_t k = 0; k < q.instructions.size(); ++k) {
      const ir::Values ref = ir::evaluate(q, ir::make_feeds(q, images[i], static_cast<int>(k)), layers);
      bool ok = true;
      for (const std::string& layer : layers) {
        if (!std::getline(lines, line)) user_error("golden --checksums: the program printed too few checksums (" + printed + ")");
        char want[64];
        std::snprintf(want, sizeof want, "glider checksum %s %08x", layer.c_str(), fnv1a32(ref.at(layer)));
        if (line != want) {
          out << "FAIL checksum image " << i << " instruction " << k << ": got \"" << line << "\", reference \"" << want << "\"\n";
          ok = false;
        }
        ++checked;
      }
      failures += !ok;
    }
  }
  out << "golden: " << checked << " per-layer checksums compared with the reference interpreter, "
      << (failures ? "with mismatches" : "all equal") << "\n";
  return failures;
}

}  // namespace

GoldenResult run_golden(const ir::Graph& source, const GoldenOptions& opt, std::ostream& out) {
  if (opt.inputs < 1 || opt.inputs > 100000) user_error("--inputs must be in 1..100000");
  if (opt.target != "x86" && opt.target != "gap8" && opt.target != "rv32") {
    user_error("golden: target " + quote(opt.target) + " is not one of x86, gap8 (host build), rv32 (QEMU)");
  }
  const bool tiled = opt.target != "x86";
  if (tiled && !opt.emit.target) user_error("golden --target " + opt.target + " needs --target-desc (targets/gap8.json)");
  if (opt.no_emit && opt.dir.empty()) user_error("golden: --no-emit needs --dir DIR holding emitted code");
  const ir::Input* image_in = source.find_input_of_kind(ir::InputKind::Image);
  if (!image_in) user_error("golden: the model has no image input");
  if (source.instructions.empty()) user_error("golden: the model declares no instructions to test");

  GoldenResult result;
  result.dir = opt.dir.empty() ? make_temp_dir("glider-golden") : opt.dir;
  const fs::path dir(result.dir);
  const ir::Graph deployed = passes::run_pipeline(source, opt.pipeline);
  if (!opt.no_emit) {
    const backends::Backend& backend = backends::find_backend(tiled ? "gap8" : "x86");
    backends::write_emitted(backend.emit(deployed, opt.emit), result.dir);
  }
  const std::string P = opt.emit.prefix;
  const bool external = fs::exists(dir / (P + "_weights.bin"));
  if (!fs::exists(dir / (P + ".h"))) user_error("golden: " + (dir / (P + ".h")).string() + " does not exist");

  // Inputs: `inputs` seeded random frames.
  const fs::path work = dir / ".golden";
  std::vector<std::vector<uint8_t>> images;
  std::string raw;
  for (int i = 0; i < opt.inputs; ++i) {
    images.push_back(frontend::random_image(*image_in, opt.seed * 1000003ULL + static_cast<uint64_t>(i)));
    raw.append(reinterpret_cast<const char*>(images.back().data()), images.back().size());
  }
  const std::string inputs = fs::absolute(work / "inputs.bin").string(), outputs = fs::absolute(work / "outputs.bin").string();
  write_file_atomic(inputs, raw);
  std::error_code ec;
  fs::remove(outputs, ec);

  // Build: every .c in the directory plus the harness, as strictly as DESIGN.md promises;
  // the tiled targets also get glider's host PMSIS.
  write_file_atomic((work / "golden_main.c").string(), harness_source(P, external));
  std::vector<std::string> sources;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.path().extension() == ".c") sources.push_back(entry.path().string());
  }
  std::sort(sources.begin(), sources.end());
  sources.push_back((work / "golden_main.c").string());
  if (tiled) {
    for (const char* f : {"pmsis.h", "pmsis_host.c"}) {
      write_file_atomic((work / "pmsis_host" / f).string(), std::string(runtime::embedded_file(f)));
    }
    sources.push_back((work / "pmsis_host" / "pmsis_host.c").string());
  }
  const std::string exe = (work / (opt.target == "rv32" ? "golden.elf" : "golden")).string();
  std::vector<std::string> build;
  if (opt.target == "rv32") {
    // 32-bit RISC-V without an FPU, picolibc with semihosting; QEMU virt's RAM at 0x80000000.
    build = {"riscv64-unknown-elf-gcc", "-march=rv32imac", "-mabi=ilp32", "-specs=picolibc.specs", "--oslib=semihost",
             "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-DGOLDEN_INPUTS=\"" + inputs + "\"",
             "-DGOLDEN_OUTPUTS=\"" + outputs + "\"", "-Wl,--defsym=__flash=0x80000000", "-Wl,--defsym=__flash_size=0x04000000",
             "-Wl,--defsym=__ram=0x84000000", "-Wl,--defsym=__ram_size=0x02000000"};
  } else {
    std::string cc = opt.cc;
    if (cc.empty()) cc = std::getenv("CC") && *std::getenv("CC") ? std::getenv("CC") : "cc";
    build = {cc, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror"};
    // GAP8 addresses are 32-bit: the host build keeps its static buffers below 4 GB.
    if (tiled) build.push_back("-no-pie");
    if (opt.sanitize) build.insert(build.end(), {"-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-g"});
  }
  build.insert(build.end(), {"-I", dir.string()});
  if (tiled) build.insert(build.end(), {"-I", (work / "pmsis_host").string()});
  if (opt.checksums) {
    if (!tiled) user_error("golden --checksums checks the GAP8 code's per-layer checksums: use --target gap8 or rv32");
    build.push_back("-DGLIDER_DEBUG_CHECKSUMS");
  }
  build.insert(build.end(), sources.begin(), sources.end());
  build.insert(build.end(), {"-o", exe});
  if (opt.target != "rv32") build.push_back("-lm");
  if (run_process(build) != 0) user_error("golden: building the emitted code failed: " + join_command(build));

  std::vector<std::string> run;
  if (opt.target == "rv32") {
    std::vector<std::string> size = {"riscv64-unknown-elf-size", exe};
    out << "golden: rv32 build sizes (bytes):\n" << std::flush;
    run_process(size);
    run = {"qemu-system-riscv32", "-machine", "virt", "-bios", "none", "-m", "256M", "-nographic", "-monitor", "none",
           "-serial", "none", "-semihosting-config", "enable=on,target=native", "-kernel", exe};
  } else {
    run = {exe, inputs, outputs};
    if (external) run.push_back((dir / (P + "_weights.bin")).string());
  }
  const std::string printed = (work / "stdout.txt").string();
  // QEMU's semihosting console is its stderr; a host program prints to stdout.
  const int status = run_process(run, printed, opt.target == "rv32" ? 2 : 1);
  if (status != 0) {
    const std::string text = read_text_file(printed, uint64_t{1} << 24);
    std::cerr << text.substr(text.size() > 4000 ? text.size() - 4000 : 0);
  }
  if (status != 0) {
    user_error("golden: the emitted program failed (" +
               (status < 0 ? std::string("killed by a signal or could not start") : "exit status " + std::to_string(status)) +
               "): " + join_command(run));
  }

  const size_t num_instr = source.instructions.size();
  const ir::Output* logits_out = nullptr;
  for (const ir::Output& o : source.outputs) {
    if (o.role == "action_logits") logits_out = &o;
  }
  if (!logits_out) user_error("golden: the model has no action_logits output");
  const size_t actions = static_cast<size_t>(ir::num_elements(ir::value_type(source, logits_out->name)->shape));
  const size_t record = 4 * (1 + actions);
  const std::vector<uint8_t> got = read_file((work / "outputs.bin").string(), uint64_t{1} << 32);
  if (got.size() != record * num_instr * images.size()) {
    user_error("golden: the emitted program wrote " + std::to_string(got.size()) + " bytes, expected " +
               std::to_string(record * num_instr * images.size()) + " (instruction or action count mismatch)");
  }

  const bool q8 = ir::is_quantized(deployed);
  for (size_t i = 0; i < images.size(); ++i) {
    for (size_t k = 0; k < num_instr; ++k) {
      const uint8_t* rec = got.data() + (i * num_instr + k) * record;
      int32_t action = 0;
      std::memcpy(&action, rec, 4);
      bool pass = false;
      double diff = 0, tol = 0;
      int ref_action = 0;
      if (q8) {
        // Bit-exact against the integer reference interpreter.
        const std::string name = deployed.outputs[0].name;
        const std::vector<int32_t> ref =
            ir::evaluate(deployed, ir::make_feeds(deployed, images[i], static_cast<int>(k)), {name}).at(name).i32;
        std::vector<int32_t> logits(actions);
        std::memcpy(logits.data(), rec + 4, 4 * actions);
        ref_action = static_cast<int>(std::max_element(ref.begin(), ref.end()) - ref.begin());
        for (size_t a = 0; a < actions; ++a) diff = std::max(diff, std::fabs(double(logits[a]) - double(ref[a])));
        pass = logits == ref && action == ref_action;
      } else {
        const ir::Values ref_values =
            ir::evaluate(source, ir::make_feeds(source, images[i], static_cast<int>(k)), {logits_out->name});
        const std::vector<float>& ref = ref_values.at(logits_out->name).f32;
        std::vector<float> logits(actions);
        std::memcpy(logits.data(), rec + 4, 4 * actions);
        double scale = 1;
        for (size_t a = 0; a < actions; ++a) {
          diff = std::max(diff, std::fabs(static_cast<double>(logits[a]) - ref[a]));
          scale = std::max(scale, std::fabs(static_cast<double>(ref[a])));
        }
        tol = opt.tolerance * scale;
        // The action must match unless the reference's top two logits are within tolerance.
        ref_action = ir::argmax(ref);
        std::vector<float> sorted = ref;
        std::sort(sorted.begin(), sorted.end(), std::greater<float>());
        const bool near_tie = sorted.size() > 1 && sorted[0] - sorted[1] <= tol;
        pass = diff <= tol && (action == ref_action || near_tie) && !std::isnan(diff);
      }
      result.cases++;
      result.failures += !pass;
      result.max_diff = std::max(result.max_diff, std::isnan(diff) ? INFINITY : diff);
      if (opt.verbose || !pass) {
        char line[160];
        std::snprintf(line, sizeof line, "%s image %zu instruction %zu: action %d (reference %d) max|diff| %.3g (%s) ",
                      pass ? "PASS" : "FAIL", i, k, action, ref_action, diff,
                      q8 ? "bit-exact required" : ("tolerance " + std::to_string(tol)).c_str());
        out << line << quote(source.instructions[k]) << "\n";
      }
    }
  }
  if (opt.checksums) result.failures += check_checksums(deployed, images, printed, out);
  if (q8 && opt.compare_float) {
    passes::PipelineOptions float_only = opt.pipeline;
    float_only.quantize.enabled = false;
    float_only.log = nullptr;
    out << format_accuracy(compare_float_int8(passes::run_pipeline(source, float_only), deployed, images));
  }
  out << "golden: " << (result.cases - result.failures) << "/" << result.cases << " cases pass (target " << opt.target
      << ", quant " << (q8 ? "int8, bit-exact" : "float") << ", " << opt.inputs << " images x " << num_instr << " instructions, max|diff| " << result.max_diff
      << ")" << (result.failures ? " -- FAILED" : "") << "\n";
  if (opt.dir.empty() && !opt.keep) {
    std::error_code ec;
    fs::remove_all(dir, ec);
  } else {
    out << "golden: code and harness in " << result.dir << "\n";
  }
  return result;
}

AccuracyReport compare_float_int8(const ir::Graph& fg, const ir::Graph& qg, const std::vector<std::vector<uint8_t>>& images) {
  std::vector<std::string> names;
  for (const ir::Node& n : qg.nodes) {
    if (fg.find_node(n.name)) names.push_back(n.name);
  }
  std::vector<double> signal(names.size()), noise(names.size());
  const std::string logits = qg.outputs[0].name;
  AccuracyReport r;
  for (const std::vector<uint8_t>& image : images) {
    for (int k = 0; k < static_cast<int>(qg.instructions.size()); ++k) {
      const ir::Values fv = ir::evaluate(fg, ir::make_feeds(fg, image, k), names);
      const ir::Values qv = ir::evaluate(qg, ir::make_feeds(qg, image, k), names);
      for (size_t i = 0; i < names.size(); ++i) {
        const ir::Tensor& x = fv.at(names[i]);
        const ir::Tensor& q = qv.at(names[i]);
        const ir::QuantInfo& qi = *qg.find_node(names[i])->quant;
        for (size_t j = 0; j < x.f32.size(); ++j) {
          const double real = qi.scale * ((q.dtype == ir::DType::U8 ? double(q.u8[j]) : double(q.i32[j])) - qi.zero_point);
          signal[i] += double(x.f32[j]) * x.f32[j];
          noise[i] += (x.f32[j] - real) * (x.f32[j] - real);
        }
      }
      const auto& fl = fv.at(logits).f32;
      const auto& ql = qv.at(logits).i32;
      r.agree += ir::argmax(fl) == static_cast<int>(std::max_element(ql.begin(), ql.end()) - ql.begin());
      r.cases++;
    }
  }
  for (size_t i = 0; i < names.size(); ++i) {
    const double db = noise[i] > 0 ? 10.0 * std::log10(signal[i] / noise[i]) : INFINITY;
    r.layers.push_back({names[i], db});
    if (names[i] == logits) r.logits_sqnr_db = db;
  }
  return r;
}

std::string format_accuracy(const AccuracyReport& r) {
  std::string s = "int8 vs float, per layer (SQNR = 10 log10(sum x^2 / sum (x - dequantised)^2)):\n";
  char line[160];
  for (const AccuracyReport::Layer& l : r.layers) {
    std::snprintf(line, sizeof line, "  %-20s %8.2f dB\n", l.name.c_str(), l.sqnr_db);
    s += line;
  }
  std::snprintf(line, sizeof line, "logits SQNR %.2f dB; action agreement %d/%d (%.1f%%)\n", r.logits_sqnr_db, r.agree,
                r.cases, r.cases ? 100.0 * r.agree / r.cases : 0.0);
  return s + line;
}

}  // namespace glider::tools
