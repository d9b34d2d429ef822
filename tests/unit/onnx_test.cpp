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

// ---- mutated copies of a fixture: metadata, opset, attributes ----
#include <onnx/onnx_pb.h>

namespace glider {
namespace {

onnx::ModelProto load_proto(const std::string& path) {
  const std::vector<uint8_t> bytes = read_file(path, 1 << 26);
  onnx::ModelProto m;
  EXPECT_TRUE(m.ParseFromArray(bytes.data(), static_cast<int>(bytes.size())));
  return m;
}

std::string save_proto(const onnx::ModelProto& m, const std::string& name) {
  const std::string path = testing::scratch_dir("onnx_mutated_" + name) + "/" + name + ".onnx";
  write_file_atomic(path, m.SerializeAsString());
  return path;
}

onnx::NodeProto* first_node(onnx::ModelProto& m, const std::string& op) {
  for (auto& n : *m.mutable_graph()->mutable_node())
    if (n.op_type() == op) return &n;
  return nullptr;
}

void set_int_attr(onnx::NodeProto* n, const std::string& name, int64_t v) {
  for (auto& a : *n->mutable_attribute())
    if (a.name() == name) {
      a.set_i(v);
      return;
    }
  auto* a = n->add_attribute();
  a->set_name(name);
  a->set_type(onnx::AttributeProto::INT);
  a->set_i(v);
}

const char* kFixture = "tests/onnx/pool_pad_op13.onnx";

TEST(OnnxMetadata, SideFileReplacesMissingMetadataProps) {
  onnx::ModelProto m = load_proto(source_path(kFixture));
  m.clear_metadata_props();
  const std::string path = save_proto(m, "nometa");
  expect_user_error([&] { frontend::load_model(path); }, {"nometa.onnx", "no vocabulary", "glider.vocabulary", "nometa.glider.json"});
  const ir::Graph original = frontend::load_model(source_path(kFixture));
  nlohmann::json side = {{"vocabulary", original.vocabulary}, {"instructions", original.instructions},
                         {"actions", original.actions}, {"image_scale", 1.0 / 255}};
  write_file_atomic(path.substr(0, path.size() - 5) + ".glider.json", side.dump());
  const ir::Graph g = frontend::load_model(path);
  EXPECT_EQ(g.instructions, original.instructions);
  EXPECT_EQ(g.vocabulary, original.vocabulary);
  write_file_atomic(path.substr(0, path.size() - 5) + ".glider.json", R"({"vocabulary": "fly", "instructions": [], "actions": []})");
  expect_user_error([&] { frontend::load_model(path); }, {"vocabulary", "must be a JSON array of strings"});
}

TEST(OnnxMetadata, VocabularyMustMatchTheEmbedding) {
  onnx::ModelProto m = load_proto(source_path(kFixture));
  for (auto& p : *m.mutable_metadata_props())
    if (p.key() == "glider.vocabulary") p.set_value(R"(["<unk>", "fly"])");
  expect_user_error([&] { frontend::load_model(save_proto(m, "vocab")); },
                    {"(Gather)", "the embedding has 12 rows but the vocabulary 2 words"});
}

TEST(OnnxErrors, OpsetOutsideTheSupportedRange) {
  onnx::ModelProto m = load_proto(source_path(kFixture));
  for (auto& o : *m.mutable_opset_import())
    if (o.domain().empty()) o.set_version(11);
  expect_user_error([&] { frontend::load_model(save_proto(m, "opset11")); },
                    {"opset 11 is not supported", "opsets 13..17", "opset_version"});
}

TEST(OnnxErrors, UnsupportedAttributeValuesNameTheNode) {
  struct Case {
    const char* op;
    const char* attr;
    int64_t value;
    const char* message;
  };
  const Case cases[] = {
      {"Conv", "group", 2, "group = 2 (grouped or depthwise convolution) is not supported"},
      {"GRU", "linear_before_reset", 0, "linear_before_reset = 0 is not supported"},
      {"MaxPool", "ceil_mode", 1, "ceil_mode = 1 is not supported"},
      {"Gemm", "transA", 1, "transA = 1 is not supported"},
  };
  for (const Case& c : cases) {
    onnx::ModelProto m = load_proto(source_path(kFixture));
    onnx::NodeProto* n = first_node(m, c.op);
    ASSERT_NE(n, nullptr) << c.op;
    set_int_attr(n, c.attr, c.value);
    const std::string label = "node \"" + n->name() + "\" (" + c.op + ")";
    expect_user_error([&] { frontend::load_model(save_proto(m, std::string("attr_") + c.attr)); },
                      {label.c_str(), c.message});
  }
  // Dilations and auto_pad modes.
  onnx::ModelProto m = load_proto(source_path(kFixture));
  onnx::NodeProto* conv = first_node(m, "Conv");
  for (auto& a : *conv->mutable_attribute())
    if (a.name() == "dilations") {
      a.clear_ints();
      a.add_ints(2);
      a.add_ints(2);
    }
  expect_user_error([&] { frontend::load_model(save_proto(m, "dilations")); }, {"(Conv)", "dilations other than 1"});
  m = load_proto(source_path(kFixture));
  conv = first_node(m, "Conv");
  auto* a = conv->add_attribute();
  a->set_name("auto_pad");
  a->set_type(onnx::AttributeProto::STRING);
  a->set_s("SAME_UPPER");
  expect_user_error([&] { frontend::load_model(save_proto(m, "autopad")); }, {"(Conv)", "auto_pad SAME_UPPER is not supported"});
}

TEST(OnnxErrors, ExternalDataAndCorruptInitializers) {
  onnx::ModelProto m = load_proto(source_path(kFixture));
  onnx::TensorProto* t = m.mutable_graph()->mutable_initializer(0);
  t->mutable_raw_data()->resize(t->raw_data().size() / 2);
  expect_user_error([&] { frontend::load_model(save_proto(m, "short")); }, {"initializer", "bytes of data, its shape needs"});
  m = load_proto(source_path(kFixture));
  m.mutable_graph()->mutable_initializer(0)->set_data_location(onnx::TensorProto::EXTERNAL);
  expect_user_error([&] { frontend::load_model(save_proto(m, "external")); }, {"external file"});
}

}  // namespace
}  // namespace glider
