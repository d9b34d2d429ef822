// The ONNX frontend against the committed PyTorch fixtures (tests/onnx): glider's float
// reference must reproduce PyTorch's logits and values within 1e-5, through the GRU and
// through the vector map; unsupported ops and attributes are clear errors.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <set>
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
                         ::testing::Values("pool_pad_op13", "odd_channels_op14", "paper_like_op17", "matmul_fc_op13",
                                           // the export matrix (tests/onnx/README.md)
                                           "static_pad_paper_op13", "static_timemajor_nofold_op15",
                                           "dynamic_ylast_matmul_op16", "maxtokens_timemajor_ylast_op14",
                                           "static_matmul_nofold_op17"));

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

// ---- issue 27: the constant evaluator, padded exports, defaults, calibration ----
#include "frontend/native/model_io.h"
#include "frontend/onnx/const_fold.h"
#include "ir/parser.h"
#include "ir/printer.h"
#include "ir/verifier.h"

namespace glider {
namespace {

using frontend::onnx_fold::Const;

Const ints(std::vector<int64_t> shape, std::vector<int64_t> v) {
  Const c;
  c.shape = std::move(shape);
  c.is_int = true;
  c.i = std::move(v);
  return c;
}
Const floats(std::vector<int64_t> shape, std::vector<float> v) {
  Const c;
  c.shape = std::move(shape);
  c.f = std::move(v);
  return c;
}
onnx::NodeProto node_of(const std::string& op, std::map<std::string, std::vector<int64_t>> attrs = {}) {
  onnx::NodeProto n;
  n.set_op_type(op);
  n.set_name("/t/" + op);
  for (const auto& [k, v] : attrs) {
    auto* a = n.add_attribute();
    a->set_name(k);
    if (v.size() == 1 && k != "perm" && k != "axes") {
      a->set_type(onnx::AttributeProto::INT);
      a->set_i(v[0]);
    } else {
      a->set_type(onnx::AttributeProto::INTS);
      for (int64_t x : v) a->add_ints(x);
    }
  }
  return n;
}
std::vector<Const> run_fold(const onnx::NodeProto& n, std::vector<const Const*> in) {
  return frontend::onnx_fold::fold(n, in, [](const std::string& what) { user_error("fold: " + what); });
}

TEST(OnnxConstFold, BroadcastingSlicingAndShapes) {
  // Expand of a [1, 1, 3] zero state to [2, 1, 3] (what a static-length export builds as h0).
  const Const h = floats({1, 1, 3}, {1, 2, 3});
  const Const to = ints({3}, {2, 1, 3});
  Const e = run_fold(node_of("Expand"), {&h, &to})[0];
  EXPECT_EQ(e.shape, (std::vector<int64_t>{2, 1, 3}));
  EXPECT_EQ(e.f, (std::vector<float>{1, 2, 3, 1, 2, 3}));
  // Slice with a negative step and negative starts: x[::-1] of a 2x3, along axis 1.
  const Const x = ints({2, 3}, {1, 2, 3, 4, 5, 6});
  const Const st = ints({1}, {-1}), en = ints({1}, {INT64_MIN}), ax = ints({1}, {1}), sp = ints({1}, {-1});
  Const s = run_fold(node_of("Slice"), {&x, &st, &en, &ax, &sp})[0];
  EXPECT_EQ(s.shape, (std::vector<int64_t>{2, 3}));
  EXPECT_EQ(s.i, (std::vector<int64_t>{3, 2, 1, 6, 5, 4}));
  // Concat on axis 1, Transpose, Tile.
  Const c = run_fold(node_of("Concat", {{"axis", {1}}}), {&x, &x})[0];
  EXPECT_EQ(c.shape, (std::vector<int64_t>{2, 6}));
  EXPECT_EQ(c.i, (std::vector<int64_t>{1, 2, 3, 1, 2, 3, 4, 5, 6, 4, 5, 6}));
  Const t = run_fold(node_of("Transpose", {{"perm", {1, 0}}}), {&x})[0];
  EXPECT_EQ(t.i, (std::vector<int64_t>{1, 4, 2, 5, 3, 6}));
  const Const reps = ints({2}, {1, 2});
  EXPECT_EQ(run_fold(node_of("Tile"), {&x, &reps})[0].i, (std::vector<int64_t>{1, 2, 3, 1, 2, 3, 4, 5, 6, 4, 5, 6}));
  // Where(Equal(shape, -1), 1, shape): the exporter's way of resolving -1 in Expand shapes.
  const Const shape = ints({3}, {-1, 4, 5}), minus1 = ints({}, {-1}), one = ints({}, {1});
  const Const eq = run_fold(node_of("Equal"), {&shape, &minus1})[0];
  EXPECT_EQ(eq.i, (std::vector<int64_t>{1, 0, 0}));
  EXPECT_EQ(run_fold(node_of("Where"), {&eq, &one, &shape})[0].i, (std::vector<int64_t>{1, 4, 5}));
  // Range, integer Div truncating toward zero, Mul broadcasting a scalar, Cast to float.
  const Const r0 = ints({}, {0}), r1 = ints({}, {7}), r2 = ints({}, {3});
  EXPECT_EQ(run_fold(node_of("Range"), {&r0, &r1, &r2})[0].i, (std::vector<int64_t>{0, 3, 6}));
  const Const num = ints({2}, {-7, 7}), den = ints({}, {2});
  EXPECT_EQ(run_fold(node_of("Div"), {&num, &den})[0].i, (std::vector<int64_t>{-3, 3}));
  EXPECT_EQ(run_fold(node_of("Mul"), {&x, &den})[0].i, (std::vector<int64_t>{2, 4, 6, 8, 10, 12}));
  Const f = run_fold(node_of("Cast", {{"to", {onnx::TensorProto::FLOAT}}}), {&x})[0];
  EXPECT_FALSE(f.is_int);
  EXPECT_EQ(f.f, (std::vector<float>{1, 2, 3, 4, 5, 6}));
}

TEST(OnnxConstFold, LimitsAndMalformedNodesAreClearErrors) {
  const Const one = floats({1}, {0});
  const Const huge = ints({2}, {1 << 16, 1 << 16});
  expect_user_error([&] { run_fold(node_of("Expand"), {&one, &huge}); }, {"fold:", "too large to fold", "2^24"});
  const Const a = ints({2}, {1, 2}), b = ints({3}, {1, 2, 3});
  expect_user_error([&] { run_fold(node_of("Add"), {&a, &b}); }, {"do not broadcast"});
  const Const zero = ints({}, {0});
  expect_user_error([&] { run_fold(node_of("Div"), {&a, &zero}); }, {"integer division by zero"});
  const Const bad = ints({2}, {3, -2});
  expect_user_error([&] { run_fold(node_of("Reshape"), {&a, &bad}); }, {"negative entry -2"});
  expect_user_error([&] { run_fold(node_of("Range"), {&zero, &a, &zero}); }, {"must be scalars"});
}

const char* kStatic = "tests/onnx/static_pad_paper_op13.onnx";

void remove_meta(onnx::ModelProto& m, const std::set<std::string>& keys) {
  auto* props = m.mutable_metadata_props();
  for (int k = props->size() - 1; k >= 0; --k)
    if (keys.count(props->Get(k).key())) props->DeleteSubrange(k, 1);
}

TEST(OnnxPadding, StaticLengthExportsArePaddedAsTrained) {
  const ir::Graph g = frontend::load_model(source_path(kStatic));
  const ir::Input* tokens = g.find_input_of_kind(ir::InputKind::Tokens);
  ASSERT_NE(tokens, nullptr);
  EXPECT_EQ(tokens->shape, (ir::Shape{8}));
  EXPECT_EQ(tokens->pad_id, 0);
  EXPECT_EQ(ir::tokenize(g, "fly to the red sphere").size(), 8u);
  // The padding changes the answer: without it the GRU sees other inputs than in training
  // (the error of the issue: up to 5e-2), so the fixture test could not pass by accident.
  std::ifstream f(source_path("tests/onnx/static_pad_paper_op13.ref.json"));
  const nlohmann::json ref = nlohmann::json::parse(f);
  const auto images = frontend::images_of(frontend::read_npy_u8(source_path("tests/onnx/static_pad_paper_op13.images.npy")),
                                          *g.find_input_of_kind(ir::InputKind::Image), "ref");
  ir::Graph unpadded = g;
  for (ir::Input& in : unpadded.inputs)
    if (in.kind == ir::InputKind::Tokens) {
      in.shape = {ir::kDynamic};
      in.pad_id = -1;
    }
  ir::infer_types(unpadded);
  double worst = 0;
  int other_action = 0, cases = 0;
  for (const auto& c : ref.at("cases")) {
    const auto& img = images.at(c.at("image").get<size_t>());
    const auto out = ir::evaluate(unpadded, ir::make_feeds_text(unpadded, img, c.at("instruction")), {g.outputs[0].name});
    const auto expect = c.at("logits").get<std::vector<float>>();
    const auto& got = out.at(g.outputs[0].name).f32;
    for (size_t a = 0; a < expect.size(); ++a) worst = std::max(worst, std::fabs(double(got[a]) - expect[a]));
    other_action += ir::argmax(got) != ir::argmax(expect);
    ++cases;
  }
  std::printf("unpadded GRU: max |glider - PyTorch| = %.3g, another action in %d of %d cases\n", worst, other_action, cases);
  EXPECT_GT(worst, 1e-3) << "padding made no difference: the fixture would not catch an unpadded GRU";
  // Too long for the static length: named, with the fix.
  expect_user_error([&] { ir::tokenize(g, "fly to the red sphere to the blue sphere"); },
                    {"has 9 words", "exactly 8 tokens", "static token length"});
}

TEST(OnnxPadding, PadIdFromMetadataOrAPadWordOrAClearError) {
  onnx::ModelProto m = load_proto(source_path(kStatic));
  remove_meta(m, {"glider.pad_id", "glider.max_tokens"});
  expect_user_error([&] { frontend::load_model(save_proto(m, "nopad")); },
                    {"nopad.onnx", "static length of 8", "glider.pad_id", "<pad>"});
  // A vocabulary word <pad> is taken as the pad id.
  for (auto& p : *m.mutable_metadata_props())
    if (p.key() == "glider.vocabulary") {
      nlohmann::json v = nlohmann::json::parse(p.value());
      ASSERT_EQ(v[4], "cylinder");
      v[4] = "<pad>";
      p.set_value(v.dump());
    } else if (p.key() == "glider.instructions") {  // drop the one instruction that says "cylinder"
      p.set_value(R"(["fly to the red sphere", "fly to the blue sphere", "go to the green box"])");
    }
  const ir::Graph g = frontend::load_model(save_proto(m, "padword"));
  EXPECT_EQ(g.find_input_of_kind(ir::InputKind::Tokens)->pad_id, 4);
  // glider.max_tokens disagreeing with the static length.
  onnx::ModelProto m2 = load_proto(source_path(kStatic));
  for (auto& p : *m2.mutable_metadata_props())
    if (p.key() == "glider.max_tokens") p.set_value("6");
  expect_user_error([&] { frontend::load_model(save_proto(m2, "maxtok")); },
                    {"static length 8", "glider.max_tokens says 6"});
  for (auto& p : *m2.mutable_metadata_props())
    if (p.key() == "glider.max_tokens") p.set_value("8");
  for (auto& p : *m2.mutable_metadata_props())
    if (p.key() == "glider.pad_id") p.set_value("99");
  expect_user_error([&] { frontend::load_model(save_proto(m2, "padrange")); }, {"glider.pad_id 99", "14-word vocabulary"});
}

TEST(OnnxDefaults, ActionsDefaultAndAMissingVocabularyShowsTheSideFile) {
  onnx::ModelProto m = load_proto(source_path(kStatic));
  remove_meta(m, {"glider.actions"});
  frontend::ModelInfo info;
  const ir::Graph g = frontend::load_model(save_proto(m, "noactions"), &info);
  EXPECT_EQ(g.actions, (std::vector<std::string>{"a0", "a1", "a2", "a3", "a4", "a5", "a6", "a7"}));
  bool noted = false;
  for (const std::string& n : info.notes) noted = noted || n.find("a0..a7") != std::string::npos;
  EXPECT_TRUE(noted);
  remove_meta(m, {"glider.vocabulary", "glider.instructions"});
  const std::string msg = expect_user_error([&] { frontend::load_model(save_proto(m, "novocab")); },
                                            {"no vocabulary", "novocab.glider.json", "embedding has 14 rows",
                                             "\"vocabulary\"", "\"actions\"", "\"a7\"", "\"pad_id\": 0"});
  EXPECT_NE(msg.find("\"image_scale\""), std::string::npos);
}

TEST(NativePadding, PadIdRoundTripsThroughTheFormatAndTheIrText) {
  ir::Graph g = frontend::load_model(source_path(kStatic));
  const std::string dir = testing::scratch_dir("native_pad");
  frontend::write_model(g, dir);
  const ir::Graph back = frontend::load_model(dir + "/model.json");
  EXPECT_EQ(back.find_input_of_kind(ir::InputKind::Tokens)->pad_id, 0);
  EXPECT_EQ(back.find_input_of_kind(ir::InputKind::Tokens)->shape, (ir::Shape{8}));
  const std::string text = ir::print_graph(back);
  EXPECT_NE(text.find("tokens pad_id=0"), std::string::npos);
  const ir::Graph parsed = ir::parse_graph(text, "pad.ir");
  EXPECT_EQ(parsed.find_input_of_kind(ir::InputKind::Tokens)->pad_id, 0);
  // A static length without a pad id, and a pad id on a dynamic length, are refused.
  ir::Graph bad = back;
  for (ir::Input& in : bad.inputs)
    if (in.kind == ir::InputKind::Tokens) in.pad_id = -1;
  expect_user_error([&] { ir::verify(bad); }, {"static token length", "pad_id"});
  for (ir::Input& in : bad.inputs)
    if (in.kind == ir::InputKind::Tokens) {
      in.pad_id = 0;
      in.shape = {ir::kDynamic};
    }
  expect_user_error([&] { ir::verify(bad); }, {"pad_id 0 is given but the token length is dynamic"});
}

TEST(NativeCalibration, TheModelNamesItsFramesAndAMissingFileIsAnError) {
  const std::string dir = testing::scratch_dir("native_calib");
  const ir::Graph g = frontend::load_model(source_path("models/zoo/gotodoor-7x7-t128/model.json"));
  frontend::write_model(g, dir, "calibration.npy");
  expect_user_error([&] {
    frontend::ModelInfo info;
    frontend::load_model(dir + "/model.json", &info);
  }, {"field 'calibration'", "calibration.npy does not exist"});
  write_file_atomic(dir + "/calibration.npy", std::string(read_text_file(source_path("models/zoo/gotodoor-7x7-t128/calibration.npy"), 1 << 24)));
  frontend::ModelInfo info;
  frontend::load_model(dir + "/model.json", &info);
  EXPECT_EQ(info.calibration, dir + "/calibration.npy");
  frontend::ModelInfo zoo;
  frontend::load_model(source_path("models/zoo/gotodoor-7x7-t128/model.json"), &zoo);
  EXPECT_FALSE(zoo.calibration.empty()) << "the default model ships its calibration frames";
}

}  // namespace
}  // namespace glider

namespace glider {
namespace {

TEST(OnnxCalibration, BesideTheModelOrNamedInTheMetadata) {
  onnx::ModelProto m = load_proto(source_path(kFixture));
  const std::string path = save_proto(m, "calib_beside");
  frontend::ModelInfo info;
  frontend::load_model(path, &info);
  EXPECT_TRUE(info.calibration.empty());
  const std::string frames = path.substr(0, path.size() - 5) + ".calibration.npy";
  write_file_atomic(frames, std::string(read_text_file(source_path("tests/onnx/pool_pad_op13.images.npy"), 1 << 24)));
  frontend::load_model(path, &info);
  EXPECT_EQ(info.calibration, frames);
  auto* p = m.add_metadata_props();
  p->set_key("glider.calibration");
  p->set_value("missing.npy");
  expect_user_error([&] {
    frontend::ModelInfo i;
    frontend::load_model(save_proto(m, "calib_named"), &i);
  }, {"glider.calibration names", "missing.npy", "does not exist"});
}

}  // namespace
}  // namespace glider
