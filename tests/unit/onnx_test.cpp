// The ONNX frontend against the committed PyTorch fixtures (tests/onnx): glider's float
// reference must reproduce PyTorch's logits and values within 1e-5, through the GRU and
// through the vector map; unsupported ops and attributes are clear errors.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>

#include "frontend/load.h"
#include "frontend/npy.h"
#include "ir/interpreter.h"
#include "ir/support.h"
#include "passes/pipeline.h"
#include "tests/unit/test_util.h"

namespace glider {
namespace {

using testing::expect_user_error;
using testing::source_path;

class OnnxFixture : public ::testing::TestWithParam<const char*> {};

TEST_P(OnnxFixture, FloatReferenceMatchesPyTorch) {
  const std::string stem = source_path(std::string("tests/onnx/") + GetParam());
  std::ifstream f(stem + ".ref.json");
  ASSERT_TRUE(f) << stem << ".ref.json missing; regenerate with /usr/bin/python3 tests/onnx/make_policies.py";
  const nlohmann::json ref = nlohmann::json::parse(f);
  ASSERT_EQ(ref.at("format"), "glider-onnx-fixture");
  ASSERT_EQ(ref.at("version"), 1) << "fixture version changed; regenerate with " << ref.value("regenerate", "");
  const ir::Graph g = frontend::load_model(stem + ".onnx");
  const ir::Graph deployed = passes::run_pipeline(g, passes::PipelineOptions{});
  for (const ir::Node& n : deployed.nodes) EXPECT_NE(n.op, ir::OpKind::Gru) << "the vector-map passes left a GRU";
  const ir::Input* image = g.find_input_of_kind(ir::InputKind::Image);
  ASSERT_NE(image, nullptr);
  const auto images = frontend::images_of(frontend::read_npy_u8(stem + ".images.npy"), *image, stem);
  const std::string logits = g.outputs[0].name, value = g.outputs[1].name;
  const std::string deployed_logits = deployed.outputs[0].name;
  double worst = 0;
  int cases = 0;
  for (const auto& c : ref.at("cases")) {
    const std::vector<uint8_t>& img = images.at(c.at("image").get<size_t>());
    const std::string text = c.at("instruction");
    const auto out = ir::evaluate(g, ir::make_feeds_text(g, img, text), {logits, value});
    const auto expect = c.at("logits").get<std::vector<float>>();
    ASSERT_EQ(out.at(logits).f32.size(), expect.size());
    for (size_t a = 0; a < expect.size(); ++a) worst = std::max(worst, std::fabs(double(out.at(logits).f32[a]) - expect[a]));
    worst = std::max(worst, std::fabs(double(out.at(value).f32[0]) - c.at("value").get<double>()));
    const int id = ir::instruction_index(g, text);
    const auto dep = ir::evaluate(deployed, ir::make_feeds(deployed, img, id), {deployed_logits}).at(deployed_logits);
    for (size_t a = 0; a < expect.size(); ++a) worst = std::max(worst, std::fabs(double(dep.f32[a]) - expect[a]));
    ++cases;
  }
  std::printf("%s: %d cases, max |glider - PyTorch| = %.3g\n", GetParam(), cases, worst);
  EXPECT_GT(cases, 0);
  EXPECT_LT(worst, 1e-5);
}

INSTANTIATE_TEST_SUITE_P(Fixtures, OnnxFixture,
                         ::testing::Values("pool_pad_op13", "odd_channels_op14", "paper_like_op17", "matmul_fc_op13"));

TEST(OnnxErrors, UnsupportedOpNamesTheOpTheNodeAndTheSupportedSet) {
  expect_user_error([] { frontend::load_model(source_path("tests/onnx/unsupported_leakyrelu.onnx")); },
                    {"unsupported_leakyrelu.onnx", "(LeakyRelu)", "operator LeakyRelu is not supported",
                     "supported: Gather, GRU, Conv"});
}

TEST(OnnxErrors, BidirectionalGruIsRefusedWithTheNodeName) {
  expect_user_error([] { frontend::load_model(source_path("tests/onnx/bidirectional_gru.onnx")); },
                    {"bidirectional_gru.onnx", "(GRU)", "direction \"bidirectional\" is not supported"});
}

TEST(OnnxErrors, NotAnOnnxFile) {
  const std::string dir = testing::scratch_dir("onnx_garbage");
  write_file_atomic(dir + "/x.onnx", std::string("this is not a protobuf \x01\x02\x03", 27));
  expect_user_error([&] { frontend::load_model(dir + "/x.onnx"); }, {"x.onnx", "not a readable ONNX model"});
  write_file_atomic(dir + "/empty.onnx", std::string());
  expect_user_error([&] { frontend::load_model(dir + "/empty.onnx"); }, {"empty.onnx"});
}

}  // namespace
}  // namespace glider
