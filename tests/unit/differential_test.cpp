// Every op on every backend that supports it, against the reference interpreter: a table
// of single-op graphs at edge shapes (1x1, odd sizes, stride > kernel, one channel, a
// 2048-wide dense), each given the minimal policy around it (a u8 image in, a dense head
// to three action logits out), emitted, built and run by `golden` on every golden run of
// every backend (x86 on the host; GAP8 with the host PMSIS, on rv32 under QEMU and in the
// simulator): float within golden's tolerance, int8 bit-exact.
#include <gtest/gtest.h>

#include <map>
#include <sstream>

#include "backends/backend.h"
#include "frontend/image_io.h"
#include "frontend/target_desc.h"
#include "ir/ops.h"
#include "ir/parser.h"
#include "ir/printer.h"
#include "ir/support.h"
#include "passes/pipeline.h"
#include "tests/unit/test_util.h"
#include "tools/glider/golden.h"

namespace glider {
namespace {

// n deterministic values in [-scale, scale], as IR text.
std::string values(int64_t n, uint64_t seed, double scale) {
  std::ostringstream s;
  uint64_t x = seed * 6364136223846793005ULL + 1442695040888963407ULL;
  for (int64_t i = 0; i < n; ++i) {
    x = x * 6364136223846793005ULL + 1442695040888963407ULL;
    const double u = static_cast<double>((x >> 11) & 0xfffff) / static_cast<double>(0xfffff);
    s << (i ? ", " : "") << ir::format_float(static_cast<float>(scale * (2 * u - 1)));
  }
  return s.str();
}

std::string dims(const std::vector<int64_t>& d) {
  std::string s = "[";
  for (size_t i = 0; i < d.size(); ++i) s += (i ? "," : "") + std::to_string(d[i]);
  return s + "]";
}

struct Case {
  const char* name;
  std::vector<int64_t> image;  // HWC
  // The op's lines of IR (constants and nodes) reading `image`, ending in a node `op`
  // of shape `out`; `instruction_id` is declared when `text` is set.
  std::string ir;
  std::vector<int64_t> out;
  bool text = false;                  // the graph has an instruction_id input
  const char* fold = "never";        // fold_vector_map_into_fc policy
  ir::OpKind op = ir::OpKind::Conv2d;  // the op under test (a node of this kind must survive the passes)
  bool everywhere = true;              // every backend supports it (else the native one at least)
};

std::string conv(const std::string& in, int64_t cin, int64_t cout, int64_t k, int64_t stride, int64_t pad,
                 const std::vector<int64_t>& out, bool relu, uint64_t seed, const std::string& name = "op") {
  std::ostringstream s;
  s << "const " << name << ".weight : f32" << dims({cout, k, k, cin}) << " = [" << values(cout * k * k * cin, seed, 0.5)
    << "]\nconst " << name << ".bias : f32" << dims({cout}) << " = [" << values(cout, seed + 1, 0.2) << "]\n"
    << (relu ? name + "_pre" : name) << " = conv2d(" << in << ", " << name << ".weight, " << name << ".bias) {pad=[" << pad << "," << pad << "," << pad
    << "," << pad << "], stride=[" << stride << "," << stride << "]} : f32" << dims(out) << "\n";
  if (relu) s << name << " = relu(" << name << "_pre) : f32" << dims(out) << "\n";
  return s.str();
}

std::string pool(const std::string& in, int64_t k, int64_t stride, int64_t pad, const std::vector<int64_t>& out,
                 const std::string& name = "op") {
  std::ostringstream s;
  s << name << " = maxpool2d(" << in << ") {kernel=[" << k << "," << k << "], pad=[" << pad << "," << pad << "," << pad << ","
    << pad << "], stride=[" << stride << "," << stride << "]} : f32" << dims(out) << "\n";
  return s.str();
}

// image -> 1x1 conv (2 channels) -> flatten, concatenated with a vector-map row, into a dense
// layer of n outputs. (A concat's inputs must be layers it alone reads: quantize gives them
// the concat's quantisation.)
std::string text_branch(const std::vector<int64_t>& image, int64_t hidden, int64_t n, uint64_t seed) {
  const int64_t features = image[0] * image[1] * 2;
  std::ostringstream s;
  s << conv("image", image[2], 2, 1, 1, 0, {image[0], image[1], 2}, true, seed + 3, "cv")
    << "const text.table : f32[2," << hidden << "] = [" << values(2 * hidden, seed, 1.0) << "]\n"
    << "const fc.weight : f32[" << n << "," << features + hidden << "] = [" << values(n * (features + hidden), seed + 1, 0.3)
    << "]\nconst fc.bias : f32[" << n << "] = [" << values(n, seed + 2, 0.1) << "]\n"
    << "flat_in = flatten(cv) : f32[" << features << "]\n"
    << "text = vector_map(instruction_id, text.table) : f32[" << hidden << "]\n"
    << "cat = concat(flat_in, text) : f32[" << features + hidden << "]\n"
    << "op = dense(cat, fc.weight, fc.bias) : f32[" << n << "]\n";
  return s.str();
}

std::vector<Case> cases() {
  std::vector<Case> c;
  c.push_back({"conv3x3_pad1_relu", {6, 5, 3}, conv("image", 3, 4, 3, 1, 1, {6, 5, 4}, true, 11), {6, 5, 4}});
  c.push_back({"conv1x1_one_pixel", {1, 1, 3}, conv("image", 3, 5, 1, 1, 0, {1, 1, 5}, false, 12), {1, 1, 5}});
  c.push_back({"conv1x1_stride2_one_channel_odd", {7, 9, 1}, conv("image", 1, 3, 1, 2, 0, {4, 5, 3}, true, 13), {4, 5, 3}});
  c.push_back({"conv5x5_stride2_pad2", {9, 7, 1}, conv("image", 1, 2, 5, 2, 2, {5, 4, 2}, false, 14), {5, 4, 2}});
  c.push_back({"conv3x3_40ch_odd", {5, 3, 6}, conv("image", 6, 40, 3, 1, 0, {3, 1, 40}, true, 15), {3, 1, 40}});
  Case p2{"maxpool2x2", {6, 6, 2}, pool("image", 2, 2, 0, {3, 3, 2}), {3, 3, 2}};
  p2.op = ir::OpKind::MaxPool2d;
  c.push_back(p2);
  Case p3{"maxpool3x3_stride2_pad1_odd", {7, 5, 3}, pool("image", 3, 2, 1, {4, 3, 3}), {4, 3, 3}};
  p3.op = ir::OpKind::MaxPool2d;
  c.push_back(p3);
  Case p4{"maxpool1x1_stride3", {7, 7, 1}, pool("image", 1, 3, 0, {3, 3, 1}), {3, 3, 1}};
  p4.op = ir::OpKind::MaxPool2d;
  c.push_back(p4);
  Case relu{"relu_after_pool", {4, 4, 2},
            conv("image", 2, 3, 3, 1, 1, {4, 4, 3}, false, 16, "op_conv") + pool("op_conv", 2, 2, 0, {2, 2, 3}, "pooled") +
                "op = relu(pooled) : f32[2,2,3]\n",
            {2, 2, 3}};
  relu.op = ir::OpKind::Relu;
  relu.everywhere = false;  // GAP8 has no standalone ReLU: it runs ReLUs fused into conv / dense layers
  c.push_back(relu);
  Case wide{"dense_2048_relu", {1, 2048, 1},
            "const fc.weight : f32[16,2048] = [" + values(16 * 2048, 17, 0.05) + "]\nconst fc.bias : f32[16] = [" +
                values(16, 18, 0.1) + "]\nflat_in = flatten(image) : f32[2048]\npre = dense(flat_in, fc.weight, fc.bias) : f32[16]\n"
                "op = relu(pre) : f32[16]\n",
            {16}};
  wide.op = ir::OpKind::Dense;
  c.push_back(wide);
  Case one{"dense_one_input", {1, 1, 1},
           "const fc.weight : f32[7,1] = [" + values(7, 19, 1.0) + "]\nconst fc.bias : f32[7] = [" + values(7, 20, 0.1) +
               "]\nflat_in = flatten(image) : f32[1]\nop = dense(flat_in, fc.weight, fc.bias) : f32[7]\n",
           {7}};
  one.op = ir::OpKind::Dense;
  c.push_back(one);
  Case concat{"vector_map_concat", {3, 2, 1}, text_branch({3, 2, 1}, 5, 8, 21), {8}, true, "never", ir::OpKind::Concat};
  c.push_back(concat);
  Case table{"dense_bias_table", {2, 3, 3}, text_branch({2, 3, 3}, 4, 9, 22), {9}, true, "always", ir::OpKind::DenseBiasTable};
  c.push_back(table);
  return c;
}

// The case's whole graph: the op, a flatten and a dense head to three logits.
ir::Graph graph_of(const Case& k) {
  std::ostringstream s;
  int64_t features = 1;
  for (int64_t d : k.out) features *= d;
  s << "graph \"" << k.name << "\"\ninput image : u8" << dims(k.image) << " image scale=0.00390625\n";
  if (k.text) s << "input instruction_id : i32[1] instruction_id\n";
  s << "vocabulary \"<unk>\" \"go\" \"left\" \"right\"\ninstruction \"go left\"\ninstruction \"go right\"\naction \"a\"\naction \"b\"\naction \"c\"\n"
    << k.ir << "const head.weight : f32[3," << features << "] = [" << values(3 * features, 99, 0.4) << "]\n"
    << "const head.bias : f32[3] = [0.1, 0, -0.1]\n";
  if (k.out.size() == 1) {
    s << "logits = dense(op, head.weight, head.bias) : f32[3]\n";
  } else {
    s << "flat = flatten(op) : f32[" << features << "]\nlogits = dense(flat, head.weight, head.bias) : f32[3]\n";
  }
  s << "output logits action_logits\n";
  return ir::parse_graph(s.str(), k.name);
}

class EveryOp : public ::testing::TestWithParam<Case> {};

TEST_P(EveryOp, OnEveryBackendMatchesTheInterpreter) {
  const Case& k = GetParam();
  const ir::Graph g = graph_of(k);
  const ir::Target target =
      frontend::parse_target(read_text_file(testing::source_path("targets/gap8.json"), 1 << 20), "gap8.json");
  int runs = 0;
  bool native_ran = false;
  for (const backends::Backend& b : backends::all_backends()) {
    for (const bool int8 : {false, true}) {
      if (!b.emits(int8 ? backends::kInt8 : backends::kFloat)) continue;
      passes::PipelineOptions p;
      p.fold.policy = std::string(k.fold) == "always" ? passes::FoldPolicy::Always : passes::FoldPolicy::Never;
      p.quantize.enabled = int8;
      for (int i = 0; int8 && i < 4; ++i) p.quantize.calibration.push_back(frontend::random_image(g.inputs[0], 300 + i));
      if (b.needs_target) p.tile.target = &target;
      const ir::Graph deployed = passes::run_pipeline(g, p);
      bool has_op = false, supported = true;
      for (const ir::Node& n : deployed.nodes) {
        has_op = has_op || n.op == k.op;
        const std::string why = b.unsupported(deployed, n);
        if (!why.empty()) {
          supported = false;
          std::cout << k.name << ": " << b.name << " does not support " << n.name << ": " << why << "\n";
        }
      }
      ASSERT_TRUE(has_op) << k.name << ": the passes removed the " << ir::op_name(k.op) << " under test";
      if (!supported) continue;
      native_ran = native_ran || b.native;
      for (const backends::GoldenRun& run : b.runs) {
        SCOPED_TRACE(std::string(k.name) + " on " + run.name + (int8 ? " int8" : " float"));
        tools::GoldenOptions o;
        o.target = run.name;
        o.inputs = 3;
        o.verbose = false;
        o.dir = testing::scratch_dir(std::string("diff-") + k.name + "-" + run.name + (int8 ? "-q8" : "-f32"));
        o.pipeline = p;
        o.emit.target = b.needs_target ? &target : nullptr;
        if (run.mode == backends::RunMode::Simulator) o.max_instructions = 1;
        std::ostringstream out;
        const tools::GoldenResult r = tools::run_golden(g, o, out);
        EXPECT_GT(r.cases, 0) << out.str();
        EXPECT_EQ(r.failures, 0) << out.str();
        ++runs;
      }
    }
  }
  // The native backend runs every op (float and int8); the others may decline an op, with
  // the reason printed above (GAP8: a ReLU it cannot fuse into a conv or dense layer).
  EXPECT_TRUE(native_ran) << k.name << ": the native backend must support every op";
  int all_runs = 0;
  for (const backends::Backend& b : backends::all_backends()) {
    all_runs += static_cast<int>(b.runs.size()) * ((b.emits(backends::kFloat) ? 1 : 0) + (b.emits(backends::kInt8) ? 1 : 0));
  }
  if (k.everywhere) {
    EXPECT_EQ(runs, all_runs) << k.name << " should run on every golden run of every backend";
  }
}

void PrintTo(const Case& c, std::ostream* os) { *os << c.name; }

INSTANTIATE_TEST_SUITE_P(Ops, EveryOp, ::testing::ValuesIn(cases()),
                         [](const ::testing::TestParamInfo<Case>& i) { return std::string(i.param.name); });

// The text encoders are removed by gru_to_vector_map; no backend has a kernel for them.
TEST(EveryBackend, RefusesTextEncodersWithTheReason) {
  const ir::Graph g = testing::small_paper_model();
  for (const backends::Backend& b : backends::all_backends()) {
    for (const ir::Node& n : g.nodes) {
      if (ir::op_traits(n.op).role != ir::OpRole::TextEncoder) continue;
      const std::string why = b.unsupported(g, n);
      EXPECT_NE(why.find("gru_to_vector_map"), std::string::npos) << b.name << " on " << n.name << ": " << why;
    }
  }
}

// Every op kind, on every backend: either the differential cases above run it (a node of
// that kind is in a case's deployed graph, so EveryOp checks it against the interpreter on
// each backend that says it supports it), or every backend refuses it with a reason. A new
// op that has neither fails here, naming the op.
TEST(EveryOpKind, HasADifferentialCaseOrEveryBackendSaysWhyNot) {
  bool tested[ir::kNumOps] = {};
  for (const Case& k : cases()) {
    passes::PipelineOptions p;
    p.fold.policy = std::string(k.fold) == "always" ? passes::FoldPolicy::Always : passes::FoldPolicy::Never;
    for (const ir::Node& n : passes::run_pipeline(graph_of(k), p).nodes) tested[static_cast<int>(n.op)] = true;
  }
  // Ops that no deployed graph keeps: a node of each from a model before the passes.
  std::map<ir::OpKind, std::pair<ir::Graph, std::string>> samples;
  const ir::Graph paper = testing::small_paper_model();
  for (const ir::Node& n : paper.nodes) samples.emplace(n.op, std::make_pair(paper, n.name));
  for (int op = 0; op < ir::kNumOps; ++op) {
    const ir::OpKind kind = static_cast<ir::OpKind>(op);
    if (tested[op]) continue;
    const auto it = samples.find(kind);
    ASSERT_NE(it, samples.end()) << ir::op_name(kind) << " has no differential case and no sample node: add a case to "
                                    "cases() (or, if no backend can run it, a sample here)";
    const ir::Node& n = *it->second.first.find_node(it->second.second);
    for (const backends::Backend& b : backends::all_backends()) {
      const std::string why = b.unsupported(it->second.first, n);
      EXPECT_FALSE(why.empty()) << b.name << " claims " << ir::op_name(kind)
                                << ", which no differential case runs: add a case to cases()";
      std::cout << ir::op_name(kind) << " on " << b.name << ": " << why << "\n";
    }
  }
  // What the cases run, every backend either runs or refuses with a reason (EveryOp prints it).
  int covered = 0;
  for (bool t : tested) covered += t;
  EXPECT_GE(covered, ir::kNumOps - 2) << "only the text encoders should lack a differential case";
}

}  // namespace
}  // namespace glider
