#include "backends/gap8/gap8_project.h"

#include <algorithm>
#include <cstring>
#include <sstream>

#include "backends/c_emit.h"
#include "ir/interpreter.h"
#include "ir/printer.h"
#include "ir/support.h"

namespace glider::backends::gap8 {

namespace {

// What the reference interpreter answers for the test frame and one instruction.
struct Expected {
  int action = 0;
  std::vector<int32_t> logits;
};

std::vector<Expected> reference_answers(const ir::Graph& g, const std::vector<uint8_t>& image) {
  const std::string out = g.outputs[0].name;
  std::vector<Expected> answers;
  for (size_t k = 0; k < g.instructions.size(); ++k) {
    Expected e;
    // Instruction k reads previous action k mod A (main.c sets it): every row of a
    // previous-action model's table is checked.
    const int prev = static_cast<int>(k % std::max<size_t>(1, g.actions.size()));
    e.logits = ir::evaluate(g, ir::make_feeds(g, image, static_cast<int>(k), prev), {out}).at(out).i32;
    // The first of equal maxima, as the emitted PREFIX_run's argmax takes.
    e.action = static_cast<int>(std::max_element(e.logits.begin(), e.logits.end()) - e.logits.begin());
    answers.push_back(std::move(e));
  }
  return answers;
}

// The generated-file header (c_emit's) as make comments.
std::string make_header(const ir::Graph& g, const EmitOptions& emit, const std::string& target) {
  std::istringstream lines(file_header(g, emit, "Makefile", target));
  std::string out;
  for (std::string line; std::getline(lines, line);) {
    if (line == " */") continue;
    out += "# " + line.substr(3) + "\n";  // after "/* " or " * "
  }
  return out;
}

std::string makefile(const ir::Graph& g, const EmitOptions& emit, const EmitResult& emitted, const std::string& target) {
  const std::string P = emit.prefix, weights_file = P + "_l3.bin";
  std::string sources;
  for (const EmittedFile& f : emitted.files) {
    if (f.name.size() > 2 && f.name.compare(f.name.size() - 2, 2, ".c") == 0) sources += f.name + " ";
  }
  std::ostringstream m;
  m << make_header(g, emit, target)
    << "#\n"
    << "# A GAP SDK application (the SDK's conventions: examples/gap8/basic/helloworld/Makefile):\n"
    << "# main.c runs the policy on the frame in test_image.h for every declared instruction\n"
    << "# and prints each action and logits beside glider's reference (docs/gap8.md, \"A GAP SDK\n"
    << "# project\"). With the SDK's environment set (source gap_sdk/configs/ai_deck.sh):\n"
    << "#\n"
    << "#   make clean all run platform=gvsoc   on GVSoC, the SDK's simulator\n"
    << "#   make clean all run platform=board   on the board (the SDK's default platform); prints\n"
    << "#                                       through the debug bridge (io=host, the default) or io=uart\n"
    << "#   GLIDER_DEBUG_CHECKSUMS=1            also print each layer's checksum (FNV-1a of its output)\n"
    << "#   GLIDER_LAYER_CYCLES=0               without the per-layer and per-inference cycle counts\n"
    << "\n"
    << "APP = " << P << "_project\n"
    << "APP_SRCS += " << sources << "main.c\n"
    << "APP_INC += .\n"
    << "# The cluster kernels take the Xpulp builtins under __pulp__, which the SDK's rules define.\n"
    << "APP_CFLAGS += -O3 -g\n"
    << "\n"
    << "GLIDER_LAYER_CYCLES ?= 1\n"
    << "GLIDER_DEBUG_CHECKSUMS ?= 0\n"
    << "ifeq ($(GLIDER_LAYER_CYCLES), 1)\n"
    << "APP_CFLAGS += -DGLIDER_LAYER_CYCLES\n"
    << "endif\n"
    << "ifeq ($(GLIDER_DEBUG_CHECKSUMS), 1)\n"
    << "APP_CFLAGS += -DGLIDER_DEBUG_CHECKSUMS\n"
    << "endif\n"
    << "\n";
  if (emitted.l3_bytes > 0) {
    GLIDER_INTERNAL_CHECK(std::any_of(emitted.files.begin(), emitted.files.end(),
                                      [&](const EmittedFile& f) { return f.name == weights_file; }),
                          "gap8 project: the code has an L3 image but no " + weights_file);
    m << "# The weights file (" << emitted.l3_bytes << " bytes: the weights the memory plan keeps outside L2) goes\n"
      << "# into the read-only file system of the flash image (`make all` builds and flashes it);\n"
      << "# " << P << "_init opens it by name (and copies its first " << upper(P) << "_HYPERRAM_BYTES to HyperRAM).\n"
      << "READFS_FILES := " << weights_file << "\n\n";
  }
  m << "# pulp-os, the SDK's default for GAP8; PMSIS_OS=freertos builds the same code.\n"
    << "PMSIS_OS ?= pulpos\n"
    << "\n"
    << "include $(RULES_DIR)/pmsis_rules.mk\n";
  return m.str();
}

std::string test_image_header(const ir::Graph& g, const EmitOptions& emit, const EmitResult& emitted,
                              const ProjectOptions& opt, const std::vector<Expected>& answers, const std::string& target) {
  const std::string P = emit.prefix, PU = upper(P);
  const ir::Input& in = *g.find_input_of_kind(ir::InputKind::Image);
  std::ostringstream h;
  h << file_header(g, emit, "test_image.h", target)
    << "/* The test frame main.c runs the policy on (HWC uint8, " << in.shape[1] << "x" << in.shape[0] << "x" << in.shape[2]
    << "; " << comment_safe(opt.image_origin) << ")\n"
    << " * and what glider's int8 reference interpreter computes for it per declared instruction:\n"
    << " * the action and the int32 logits (real = logit * " << ir::format_float(static_cast<float>(emitted.logit_scale))
    << "). Include after pmsis.h and " << P << ".h. */\n"
    << "#ifndef " << PU << "_TEST_IMAGE_H\n#define " << PU << "_TEST_IMAGE_H\n\n"
    << "#define " << PU << "_TEST_MODEL " << c_string(g.name) << "\n"
    << "#define " << PU << "_TEST_IMAGE_ORIGIN " << c_string(opt.image_origin) << "\n"
    << "#define " << PU << "_TEST_LOGIT_SCALE \"" << ir::format_float(static_cast<float>(emitted.logit_scale)) << "\"\n\n"
    << "/* Writes the test frame into `image` (" << PU << "_IMAGE_BYTES bytes): xorshift32 from seed " << kTestFrameSeed
    << ",\n * the top byte of each state. main.c writes it into " << P << "_image_buffer(), so the frame takes no L2 of\n"
    << " * its own. */\nstatic void " << P << "_test_image(uint8_t *image) {\n  uint32_t s = " << kTestFrameSeed
    << "u, i;\n  for (i = 0; i < " << PU << "_IMAGE_BYTES; ++i) {\n    s ^= s << 13;\n    s ^= s >> 17;\n    s ^= s << 5;\n"
    << "    image[i] = (uint8_t)(s >> 24);\n  }\n}\n\n"
    << "static const int " << P << "_expected_action[" << PU << "_NUM_INSTRUCTIONS] = {";
  for (size_t k = 0; k < answers.size(); ++k) h << (k ? ", " : "") << answers[k].action;
  h << "};\n\n"
    << "static const int32_t " << P << "_expected_logits[" << PU << "_NUM_INSTRUCTIONS][" << PU << "_NUM_ACTIONS] = {\n";
  for (size_t k = 0; k < answers.size(); ++k) {
    h << "  {";
    for (size_t a = 0; a < answers[k].logits.size(); ++a) {
      // INT32_MIN has no literal form in C.
      const int32_t v = answers[k].logits[a];
      h << (a ? ", " : "") << (v == INT32_MIN ? std::string("(-2147483647 - 1)") : std::to_string(v));
    }
    h << "}, /* " << k << ": " << comment_safe(g.instructions[k]) << " */\n";
  }
  h << "};\n\n#endif /* " << PU << "_TEST_IMAGE_H */\n";
  return h.str();
}

// main.c with PREFIX / PU placeholders; the prefix's names replace them.
const char* kMain = R"C(/* A GAP SDK application around the policy: PREFIX_init, then PREFIX_run on the frame in
 * test_image.h for every declared instruction, each action and logits printed beside what
 * glider's int8 reference interpreter computed for the same frame at compile time. The last
 * line is "glider project: N/M instructions match". Exit status: 0 if every instruction
 * matches, 1 if one does not, 2 if PREFIX_init fails, 3 if PREFIX_run fails.
 *
 * -DGLIDER_LAYER_CYCLES: PREFIX.c prints "glider layer cycles LAYER N" per layer (cluster
 * cycles) and this file the fabric controller's cycles per PREFIX_run; -DGLIDER_DEBUG_CHECKSUMS:
 * PREFIX.c prints "glider checksum LAYER HEX" per layer. Builds with the GAP SDK (Makefile)
 * and with glider's host PMSIS (a plain main, GLIDER_PMSIS_HOST). */
#include <stdint.h>
#include <stdio.h>

#include "pmsis.h"
#include "PREFIX.h"
#include "test_image.h"

/* PREFIX_init's error codes (PREFIX.h). */
static const char *init_error(int err) {
  switch (err) {
    case -1: return "the cluster did not open";
    case -4: return "L1 has no room for the tiles";
    case -5: return "the flash, its read-only file system or the weights file did not open, or the file has the wrong size (is it in READFS_FILES, and was the flash image written?)";
    case -6: return "the HyperRAM did not open or has no room for the weights";
    default: return "unknown error";
  }
}

/* PREFIX_run's error codes (PREFIX.h). */
static const char *run_error(int err) {
  switch (err) {
    case -1: return "bad argument";
    case -2: return "called before PREFIX_init";
    case -3: return "the cluster task could not be sent (its stacks did not fit L1?)";
    case -7: return "a read of the weights file failed";
    default: return "unknown error";
  }
}

static void print_answer(const char *what, int k, int action, const int32_t *logits) {
  int a;
  const char *name = PREFIX_action_name(action);
  printf("  %-8s %d: action %d (%s) logits", what, k, action, name != NULL ? name : "?");
  for (a = 0; a < PU_NUM_ACTIONS; ++a) printf(" %ld", (long)logits[a]);
}

static int glider_project(void) {
  int32_t logits[PU_NUM_ACTIONS];
  int k, a, err, matches = 0;
  printf("glider project: %s, %d instructions, test image %dx%dx%d (%s); logits int32, real = logit * %s\n",
         PU_TEST_MODEL, PU_NUM_INSTRUCTIONS, PU_IMAGE_WIDTH, PU_IMAGE_HEIGHT, PU_IMAGE_CHANNELS,
         PU_TEST_IMAGE_ORIGIN, PU_TEST_LOGIT_SCALE);
  err = PREFIX_init();
  if (err != 0) {
    printf("glider project: PREFIX_init failed: %d: %s\n", err, init_error(err));
    return 2;
  }
  for (k = 0; k < PU_NUM_INSTRUCTIONS; ++k) {
    int action, match;
    printf("instruction %d \"%s\"\n", k, PREFIX_instruction(k));
#ifdef GLIDER_LAYER_CYCLES
    pi_perf_conf(1 << PI_PERF_CYCLES);
    pi_perf_reset();
    pi_perf_start();
#endif
    PREFIX_test_image(PREFIX_image_buffer()); /* later layers reuse the buffer: every run */
    PREFIX_set_previous_action(k % PU_NUM_ACTIONS);
    action = PREFIX_run(PREFIX_image_buffer(), k, logits);
#ifdef GLIDER_LAYER_CYCLES
    pi_perf_stop();
    printf("  PREFIX_run: %lu fabric-controller cycles\n", (unsigned long)pi_perf_read(PI_PERF_CYCLES));
#endif
    if (action < 0) {
      printf("glider project: PREFIX_run failed for instruction %d: %d: %s\n", k, action, run_error(action));
      return 3;
    }
    match = action == PREFIX_expected_action[k];
    for (a = 0; a < PU_NUM_ACTIONS; ++a) match = match && logits[a] == PREFIX_expected_logits[k][a];
    print_answer("got", k, action, logits);
    printf("\n");
    print_answer("expected", k, PREFIX_expected_action[k], PREFIX_expected_logits[k]);
    printf("  %s\n", match ? "match" : "MISMATCH");
    matches += match;
  }
  printf("glider project: %d/%d instructions match\n", matches, PU_NUM_INSTRUCTIONS);
  return matches == PU_NUM_INSTRUCTIONS ? 0 : 1;
}

#ifdef GLIDER_PMSIS_HOST
int main(void) { return glider_project(); }
#else
/* The SDK's entry: pmsis_kickoff runs the application on the fabric controller (pulp-os
 * calls it; FreeRTOS starts it as a task), pmsis_exit ends it with the status. */
static void glider_project_main(void) { pmsis_exit(glider_project()); }

int main(void) { return pmsis_kickoff((void *)glider_project_main); }
#endif
)C";

// kMain with its placeholders replaced in one pass (a prefix may itself contain one).
std::string main_source(const std::string& prefix) {
  const std::string PU = upper(prefix) + "_";
  std::string out;
  for (const char* p = kMain; *p;) {
    if (std::strncmp(p, "PREFIX", 6) == 0) {
      out += prefix;
      p += 6;
    } else if (std::strncmp(p, "PU_", 3) == 0) {
      out += PU;
      p += 3;
    } else {
      out += *p++;
    }
  }
  return out;
}

}  // namespace

std::vector<uint8_t> project_test_frame(int64_t bytes) {
  std::vector<uint8_t> out(static_cast<size_t>(bytes));
  uint32_t x = kTestFrameSeed;
  for (uint8_t& v : out) {
    x ^= x << 13;
    x ^= x >> 17;
    x ^= x << 5;
    v = static_cast<uint8_t>(x >> 24);
  }
  return out;
}

std::vector<EmittedFile> project_files(const ir::Graph& g, const EmitOptions& emit, const EmitResult& emitted,
                                       const ProjectOptions& opt) {
  if (!ir::is_quantized(g)) user_error("--project: the GAP8 code is int8; compile with --quant int8");
  if (g.instructions.empty()) user_error("--project runs the policy for every declared instruction; the model declares none");
  const ir::Input* in = g.find_input_of_kind(ir::InputKind::Image);
  GLIDER_INTERNAL_CHECK(in && static_cast<int64_t>(opt.image.size()) == ir::num_elements(in->shape),
                        "gap8 project: the test image is not of the model's input size");
  GLIDER_INTERNAL_CHECK(emit.target != nullptr, "gap8 project: no target");
  const std::string target = "gap8 (" + emit.target->name + "), GAP SDK project";
  const std::vector<Expected> answers = reference_answers(g, opt.image);
  return {{"Makefile", makefile(g, emit, emitted, target)},
          {"main.c", file_header(g, emit, "main.c", target) + main_source(emit.prefix)},
          {"test_image.h", test_image_header(g, emit, emitted, opt, answers, target)}};
}

}  // namespace glider::backends::gap8
