// The quantize pass: IR text in/out, what it refuses, calibration options, the printed
// form of a quantised graph, .npy calibration files.
#include <gtest/gtest.h>

#include <cmath>

#include "frontend/image_io.h"
#include "frontend/npy.h"
#include "ir/interpreter.h"
#include "ir/ops.h"
#include "ir/parser.h"
#include "ir/printer.h"
#include "ir/support.h"
#include "ir/verifier.h"
#include "passes/pipeline.h"
#include "tests/unit/test_util.h"
#include "tools/glider/golden.h"

namespace glider {
namespace {

std::vector<std::vector<uint8_t>> calibration(const ir::Graph& g, int n, uint64_t seed) {
  std::vector<std::vector<uint8_t>> out;
  for (int i = 0; i < n; ++i) out.push_back(frontend::random_image(*g.find_input_of_kind(ir::InputKind::Image), seed + i));
  return out;
}

passes::QuantizeOptions int8(const ir::Graph& g, int n = 4, uint64_t seed = 1) {
  passes::QuantizeOptions q;
  q.enabled = true;
  q.calibration = calibration(g, n, seed);
  return q;
}

TEST(Quantize, TextInTextOut) {
  const std::string in = testing::source_path("tests/passes/tiny.fuse.ir");
  const ir::Graph g = ir::parse_graph(read_text_file(in, 1 << 20), in);
  const ir::Graph q = passes::quantize(g, int8(g));
  ir::verify(q);
  ir::PrintOptions p;
  p.inline_limit = 64;
  const std::string got = ir::print_graph(q, p);
  const std::string path = testing::source_path("tests/passes/tiny.quantize.ir");
  if (std::getenv("GLIDER_UPDATE_EXPECTED")) write_file_atomic(path, got);
  EXPECT_EQ(got, read_text_file(path, 1 << 20)) << "GLIDER_UPDATE_EXPECTED=1 rewrites tests/passes/tiny.quantize.ir";
  // The printed form is complete: parsing it back evaluates bit for bit the same.
  const ir::Graph back = ir::parse_graph(got, "printed");
  EXPECT_EQ(ir::print_graph(back, p), got);
  const std::vector<uint8_t> image = {0, 50, 100, 150, 200, 250, 30, 60, 90};
  for (int k = 0; k < 2; ++k) {
    EXPECT_EQ(ir::evaluate(q, ir::make_feeds(q, image, k)).at("logits").i32,
              ir::evaluate(back, ir::make_feeds(back, image, k)).at("logits").i32);
  }
}

TEST(Quantize, ProducesTheDocumentedTypes) {
  const ir::Graph d = passes::run_pipeline(testing::small_paper_model(), {});
  const ir::Graph q = passes::quantize(d, int8(d));
  EXPECT_TRUE(ir::is_quantized(q));
  for (const ir::Node& n : q.nodes) {
    ASSERT_TRUE(n.quant.has_value()) << n.name;
    EXPECT_EQ(n.dtype, n.name == "logits" ? ir::DType::I32 : ir::DType::U8) << n.name;
    if (ir::has_relu(n)) {
      EXPECT_EQ(n.quant->zero_point, 0) << n.name;
    }
  }
  const ir::Tensor& w = *q.find_constant("conv1.weight");
  EXPECT_EQ(w.dtype, ir::DType::I8);
  EXPECT_EQ(w.scales.size(), 32u);
  int peak = 0;
  for (int8_t v : w.i8) peak = std::max(peak, std::abs(int(v)));
  EXPECT_EQ(peak, 127);  // symmetric per channel: the largest weight maps to +-127
  EXPECT_EQ(q.find_constant("fc1.bias_table")->dtype, ir::DType::I32);
  EXPECT_EQ(q.find_constant("fc1.bias_table")->shape, (ir::Shape{4, 512}));
}

TEST(Quantize, PercentileNarrowsTheRange) {
  const ir::Graph d = passes::run_pipeline(testing::small_paper_model(), {});
  passes::QuantizeOptions o = int8(d);
  const float full = passes::quantize(d, o).find_node("conv1")->quant->scale;
  o.percentile = 99.0;
  const float clipped = passes::quantize(d, o).find_node("conv1")->quant->scale;
  EXPECT_LT(clipped, full);
  o.percentile = 40;
  testing::expect_user_error([&] { passes::quantize(d, o); }, {"--calib-percentile"});
}

TEST(Quantize, RefusesWhatHasNoIntegerForm) {
  const ir::Graph raw = testing::small_paper_model();
  testing::expect_user_error([&] { passes::quantize(raw, int8(raw)); }, {"no integer form", "embed"});
  passes::QuantizeOptions empty;
  empty.enabled = true;
  const ir::Graph ok = passes::run_pipeline(testing::small_paper_model(), {});
  testing::expect_user_error([&] { passes::quantize(ok, empty); }, {"no calibration images"});
}

// --fold never: the concat of the image features and the table row shares one
// quantisation, imposed on both producers; the result still matches float closely.
TEST(Quantize, KeptVectorMapSharesTheConcatQuantisation) {
  passes::PipelineOptions no_fold;
  no_fold.fold.policy = passes::FoldPolicy::Never;
  const ir::Graph d = passes::run_pipeline(testing::small_paper_model(), no_fold);
  const ir::Graph q = passes::quantize(d, int8(d, 8, 700));
  const ir::Node* cat = q.find_node("concat");
  ASSERT_NE(cat, nullptr);
  EXPECT_TRUE(*q.find_node("conv3")->quant == *cat->quant);
  EXPECT_TRUE(*q.find_node("gru")->quant == *cat->quant);
  EXPECT_EQ(q.find_constant("gru.table")->dtype, ir::DType::U8);
  const tools::AccuracyReport r = tools::compare_float_int8(d, q, calibration(d, 10, 1));
  EXPECT_GE(r.logits_sqnr_db, 25.0) << tools::format_accuracy(r);
}

// Calibration from the same distribution as the test inputs, on different images.
TEST(Quantize, MeetsTheAccuracyFloors) {
  const ir::Graph d = passes::run_pipeline(testing::small_paper_model(11), {});
  const ir::Graph q = passes::quantize(d, int8(d, 16, 5000));
  const tools::AccuracyReport r = tools::compare_float_int8(d, q, calibration(d, 25, 1));
  EXPECT_GE(r.logits_sqnr_db, 25.0) << tools::format_accuracy(r);
  EXPECT_GE(r.agree, 0.95 * r.cases) << tools::format_accuracy(r);
  EXPECT_EQ(r.cases, 100);
}

TEST(Npy, RoundTripsAndSplitsIntoImages) {
  const std::string path = testing::scratch_dir("npy") + "/calib.npy";
  frontend::NpyArray a;
  a.shape = {2, 3, 4, 1};
  for (int i = 0; i < 24; ++i) a.data.push_back(static_cast<uint8_t>(i * 10));
  frontend::write_npy_u8(path, a);
  const frontend::NpyArray b = frontend::read_npy_u8(path);
  EXPECT_EQ(b.shape, a.shape);
  EXPECT_EQ(b.data, a.data);
  const ir::Input in = ir::make_input("image", ir::InputKind::Image, {3, 4, 1});
  const auto images = frontend::images_of(b, in, path);
  ASSERT_EQ(images.size(), 2u);
  EXPECT_EQ(images[1][0], 120);
  const ir::Input other = ir::make_input("image", ir::InputKind::Image, {4, 3, 1});
  testing::expect_user_error([&] { frontend::images_of(b, other, path); }, {"calib.npy", "(2, 3, 4, 1)", "(N, 4, 3, 1)"});
}

std::vector<uint8_t> npy_bytes(const std::string& header, size_t data) {
  std::string bytes = "\x93NUMPY";
  bytes += '\x01';
  bytes += '\x00';
  bytes += static_cast<char>(header.size());
  bytes += '\x00';
  bytes += header;
  bytes.append(data, '\x07');
  return std::vector<uint8_t>(bytes.begin(), bytes.end());
}

TEST(Npy, BadFilesGetClearErrors) {
  testing::expect_user_error([] { frontend::parse_npy_u8({1, 2, 3}, "x.npy"); }, {"x.npy", "not a NumPy"});
  testing::expect_user_error(
      [] { frontend::parse_npy_u8(npy_bytes("{'descr': '<f4', 'fortran_order': False, 'shape': (2, 2), }", 16), "x.npy"); },
      {"x.npy", "'<f4'", "uint8"});
  testing::expect_user_error(
      [] { frontend::parse_npy_u8(npy_bytes("{'descr': '|u1', 'fortran_order': True, 'shape': (2, 2), }", 4), "x.npy"); },
      {"Fortran"});
  testing::expect_user_error(
      [] { frontend::parse_npy_u8(npy_bytes("{'descr': '|u1', 'fortran_order': False, 'shape': (2, 2, 3), }", 5), "x.npy"); },
      {"x.npy", "needs 12 bytes", "has 5"});
  testing::expect_user_error(
      [] {
        frontend::parse_npy_u8(npy_bytes("{'descr': '|u1', 'fortran_order': False, 'shape': (99999999999, 99999999999), }", 1),
                               "x.npy");
      },
      {"too large"});
  std::vector<uint8_t> lying = npy_bytes("{'descr': '|u1', 'fortran_order': False, 'shape': (1,), }", 1);
  lying[8] = 0xff;
  lying[9] = 0x7f;
  testing::expect_user_error([&] { frontend::parse_npy_u8(lying, "x.npy"); }, {"runs past the end"});
}

}  // namespace
}  // namespace glider
