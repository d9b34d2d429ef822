// The ONNX frontend against the committed PyTorch fixtures (tests/onnx): glider's float
// reference must reproduce PyTorch's logits and values within 1e-5, through the GRU and
// through the vector map; unsupported ops and attributes are clear errors.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <sys/wait.h>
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
#include "frontend/onnx/onnx_import.h"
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

// Each op of the constant evaluator at the integer edges: an overflow is an error that
// names the operation (never a trap, a wrap-around or undefined behaviour), and what fits
// is exact.
Const typed(std::vector<int64_t> shape, std::vector<int64_t> v, frontend::onnx_fold::IntType t) {
  Const c = ints(std::move(shape), std::move(v));
  c.int_type = t;
  return c;
}
onnx::NodeProto cast_to(int to) { return node_of("Cast", {{"to", {to}}}); }

TEST(OnnxConstFoldEdges, AddSubMulOverflowInt64) {
  const Const max = ints({}, {INT64_MAX}), min = ints({}, {INT64_MIN}), one = ints({}, {1}), m1 = ints({}, {-1}),
              two = ints({}, {2});
  expect_user_error([&] { run_fold(node_of("Add"), {&max, &one}); }, {"fold:", "9223372036854775807 + 1 overflows int64"});
  expect_user_error([&] { run_fold(node_of("Add"), {&min, &m1}); }, {"-9223372036854775808 + -1 overflows int64"});
  expect_user_error([&] { run_fold(node_of("Sub"), {&min, &one}); }, {"-9223372036854775808 - 1 overflows int64"});
  expect_user_error([&] { run_fold(node_of("Mul"), {&max, &two}); }, {"9223372036854775807 * 2 overflows int64"});
  expect_user_error([&] { run_fold(node_of("Mul"), {&min, &m1}); }, {"-9223372036854775808 * -1 overflows int64"});
  EXPECT_EQ(run_fold(node_of("Add"), {&max, &m1})[0].i, (std::vector<int64_t>{INT64_MAX - 1}));
  EXPECT_EQ(run_fold(node_of("Mul"), {&min, &one})[0].i, (std::vector<int64_t>{INT64_MIN}));
}

TEST(OnnxConstFoldEdges, DivOfTheMinimumByMinusOneAndByZero) {
  const Const min = ints({1}, {INT64_MIN}), m1 = ints({1}, {-1}), zero = ints({}, {0});
  expect_user_error([&] { run_fold(node_of("Div"), {&min, &m1}); }, {"-9223372036854775808 / -1 overflows int64"});
  expect_user_error([&] { run_fold(node_of("Div"), {&min, &zero}); }, {"integer division by zero"});
  const Const i32min = typed({}, {INT32_MIN}, frontend::onnx_fold::IntType::I32);
  const Const i32m1 = typed({}, {-1}, frontend::onnx_fold::IntType::I32);
  expect_user_error([&] { run_fold(node_of("Div"), {&i32min, &i32m1}); }, {"-2147483648 / -1 = 2147483648 overflows int32"});
  const Const i32max = typed({}, {INT32_MAX}, frontend::onnx_fold::IntType::I32);
  expect_user_error([&] { run_fold(node_of("Add"), {&i32max, &i32max}); }, {"overflows int32"});
  EXPECT_EQ(run_fold(node_of("Div"), {&min, &min})[0].i, (std::vector<int64_t>{1}));
}

TEST(OnnxConstFoldEdges, NegOfTheMinimum) {
  const Const min = ints({2}, {1, INT64_MIN});
  expect_user_error([&] { run_fold(node_of("Neg"), {&min}); }, {"-(-9223372036854775808) overflows int64"});
  const Const i32min = typed({}, {INT32_MIN}, frontend::onnx_fold::IntType::I32);
  expect_user_error([&] { run_fold(node_of("Neg"), {&i32min}); }, {"overflows int32"});
  const Const max = ints({}, {INT64_MAX});
  EXPECT_EQ(run_fold(node_of("Neg"), {&max})[0].i, (std::vector<int64_t>{-INT64_MAX}));
}

TEST(OnnxConstFoldEdges, RangeIsExactAndBounded) {
  const Const min = ints({}, {INT64_MIN}), max = ints({}, {INT64_MAX}), one = ints({}, {1});
  // (2^64 - 1) / (2^63 - 1) rounds to 2 in a double; the range holds 3 values.
  EXPECT_EQ(run_fold(node_of("Range"), {&min, &max, &max})[0].i, (std::vector<int64_t>{INT64_MIN, -1, INT64_MAX - 1}));
  expect_user_error([&] { run_fold(node_of("Range"), {&min, &max, &one}); }, {"too large to fold"});
  const Const m1 = ints({}, {-1});
  expect_user_error([&] { run_fold(node_of("Range"), {&max, &min, &m1}); }, {"too large to fold"});
  const Const fs = floats({}, {0}), fl = floats({}, {3e38f}), fd = floats({}, {1e-38f});
  expect_user_error([&] { run_fold(node_of("Range"), {&fs, &fl, &fd}); }, {"too large to fold"});
  const Const zero = ints({}, {0});
  expect_user_error([&] { run_fold(node_of("Range"), {&one, &max, &zero}); }, {"a delta of 0"});
}

TEST(OnnxConstFoldEdges, CastOfNanInfAndOutOfRangeValues) {
  using T = onnx::TensorProto;
  const Const big = floats({2}, {1, 9.3e18f});
  expect_user_error([&] { run_fold(cast_to(T::INT64), {&big}); }, {"9.3000003e+18", "not an int64 value"});
  const Const three = ints({}, {3});
  const Const zero = floats({}, {0}), fthree = floats({}, {3});
  // A NaN or an infinity cannot be written as an initializer; a fold makes one.
  expect_user_error([&] { run_fold(node_of("Div"), {&zero, &zero}); }, {"NaN or infinite"});
  const Const i64 = ints({2}, {5, int64_t{1} << 31});
  expect_user_error([&] { run_fold(cast_to(T::INT32), {&i64}); }, {"Cast of element 1 = 2147483648 overflows int32"});
  const Const neg = ints({}, {-1});
  expect_user_error([&] { run_fold(cast_to(T::UINT8), {&neg}); }, {"overflows uint8"});
  expect_user_error([&] { run_fold(cast_to(T::UINT64), {&neg}); }, {"overflows uint64"});
  expect_user_error([&] { run_fold(cast_to(T::COMPLEX64), {&neg}); }, {"data type 14 is not supported"});
  const Const f = floats({3}, {-2.75f, 2147483520.0f, -9.2233720e18f});
  EXPECT_EQ(run_fold(cast_to(T::INT64), {&f})[0].i, (std::vector<int64_t>{-2, 2147483520, INT64_MIN}));
  const Const r = run_fold(cast_to(T::INT32), {&three})[0];
  EXPECT_EQ(r.int_type, frontend::onnx_fold::IntType::I32);
  EXPECT_EQ(run_fold(cast_to(T::BOOL), {&fthree})[0].i, (std::vector<int64_t>{1}));
}

TEST(OnnxConstFoldEdges, ShapesFromExtremeIntegers) {
  const Const x = ints({2}, {1, 2});
  // Reshape: a product of the target that overflows, a NaN or huge float as a dimension.
  const Const t1 = ints({2}, {INT64_MAX, 2});
  expect_user_error([&] { run_fold(node_of("Reshape"), {&x, &t1}); }, {"overflows int64"});
  const Const t2 = ints({3}, {int64_t{1} << 32, int64_t{1} << 32, 0});
  expect_user_error([&] { run_fold(node_of("Reshape"), {&x, &t2}); }, {"[4294967296, 4294967296, 0] overflows int64"});
  const Const tf = floats({1}, {9.3e18f});
  expect_user_error([&] { run_fold(node_of("Reshape"), {&x, &tf}); }, {"not an int64 value"});
  // Expand, Tile, ConstantOfShape: huge dimensions, also beside a 0.
  const Const e1 = ints({2}, {INT64_MAX, INT64_MAX});
  expect_user_error([&] { run_fold(node_of("Expand"), {&x, &e1}); }, {"do not broadcast"});
  const Const e2 = ints({3}, {0, int64_t{1} << 40, 2});
  expect_user_error([&] { run_fold(node_of("Expand"), {&x, &e2}); }, {"too large to fold"});
  const Const reps = ints({1}, {INT64_MAX});
  expect_user_error([&] { run_fold(node_of("Tile"), {&x, &reps}); }, {"too large to fold"});
  const Const s1 = ints({3}, {0, INT64_MAX, INT64_MAX});
  expect_user_error([&] { run_fold(node_of("ConstantOfShape"), {&s1}); }, {"too large to fold"});
  const Const s2 = ints({1}, {INT64_MIN});
  expect_user_error([&] { run_fold(node_of("ConstantOfShape"), {&s2}); }, {"negative dimension"});
  // Gather, Squeeze, Unsqueeze, Concat, Transpose: extreme indices and axes.
  const Const gi = ints({}, {INT64_MIN});
  expect_user_error([&] { run_fold(node_of("Gather"), {&x, &gi}); }, {"Gather index -9223372036854775808 is out of range"});
  expect_user_error([&] { run_fold(node_of("Gather", {{"axis", {INT64_MIN}}}), {&x, &gi}); }, {"axis -9223372036854775808 is out of range"});
  const Const ax = ints({1}, {INT64_MAX});
  expect_user_error([&] { run_fold(node_of("Squeeze"), {&x, &ax}); }, {"axis 9223372036854775807 is out of range"});
  expect_user_error([&] { run_fold(node_of("Unsqueeze"), {&x, &ax}); }, {"out of range"});
  const Const many = ints({40}, std::vector<int64_t>(40, 0));
  expect_user_error([&] { run_fold(node_of("Unsqueeze"), {&x, &many}); }, {"rank 41", "limit of 16"});
  expect_user_error([&] { run_fold(node_of("Concat", {{"axis", {INT64_MAX}}}), {&x, &x}); }, {"out of range"});
  expect_user_error([&] { run_fold(node_of("Transpose", {{"perm", {INT64_MIN}}}), {&x}); }, {"not a permutation"});
}

TEST(OnnxConstFoldEdges, SliceWithExtremeStartsEndsAndSteps) {
  const Const x = ints({5}, {0, 1, 2, 3, 4});
  const Const lo = ints({1}, {INT64_MIN}), hi = ints({1}, {INT64_MAX}), ax = ints({1}, {0});
  const Const up = ints({1}, {INT64_MAX}), down = ints({1}, {INT64_MIN}), two = ints({1}, {2});
  // A step near INT64_MAX takes the first element only; INT64_MIN the last.
  EXPECT_EQ(run_fold(node_of("Slice"), {&x, &lo, &hi, &ax, &up})[0].i, (std::vector<int64_t>{0}));
  EXPECT_EQ(run_fold(node_of("Slice"), {&x, &hi, &lo, &ax, &down})[0].i, (std::vector<int64_t>{4}));
  EXPECT_EQ(run_fold(node_of("Slice"), {&x, &lo, &hi, &ax, &two})[0].i, (std::vector<int64_t>{0, 2, 4}));
  const Const m2 = ints({1}, {-2});
  EXPECT_EQ(run_fold(node_of("Slice"), {&x, &hi, &lo, &ax, &m2})[0].i, (std::vector<int64_t>{4, 2, 0}));
}

TEST(OnnxConstFoldEdges, ComparisonsAndConstantOfShapeAreExact) {
  // Equal, Less and Greater on int64 compare exactly (a double has no 2^63 - 2).
  const Const a = ints({}, {INT64_MAX}), b = ints({}, {INT64_MAX - 1});
  EXPECT_EQ(run_fold(node_of("Equal"), {&a, &b})[0].i, (std::vector<int64_t>{0}));
  EXPECT_EQ(run_fold(node_of("Greater"), {&a, &b})[0].i, (std::vector<int64_t>{1}));
  EXPECT_EQ(run_fold(node_of("Less"), {&a, &b})[0].i, (std::vector<int64_t>{0}));
  // ConstantOfShape keeps an int64 fill exact.
  onnx::NodeProto n = node_of("ConstantOfShape");
  auto* v = n.add_attribute();
  v->set_name("value");
  v->set_type(onnx::AttributeProto::TENSOR);
  v->mutable_t()->set_data_type(onnx::TensorProto::INT64);
  v->mutable_t()->add_dims(1);
  v->mutable_t()->add_int64_data(INT64_MAX - 1);
  const Const shape = ints({1}, {2});
  EXPECT_EQ(run_fold(n, {&shape})[0].i, (std::vector<int64_t>{INT64_MAX - 1, INT64_MAX - 1}));
  const Const nz = ints({}, {0});
  EXPECT_EQ(run_fold(node_of("Not"), {&nz})[0].i, (std::vector<int64_t>{1}));
  const Const cond = ints({2}, {1, 0}), p = ints({2}, {INT64_MIN, INT64_MIN}), q = ints({2}, {INT64_MAX, INT64_MAX});
  EXPECT_EQ(run_fold(node_of("Where"), {&cond, &p, &q})[0].i, (std::vector<int64_t>{INT64_MIN, INT64_MAX}));
  EXPECT_EQ(run_fold(node_of("Identity"), {&p})[0].i, p.i);
}

// The attack as a user meets it: Div(INT64_MIN, -1) injected into a valid policy export.
// glider inspect used to die of SIGFPE; now it exits 2 naming the node and the overflow.
TEST(OnnxConstFoldEdges, TheInjectedDivIsAnErrorOfTheCommandLine) {
  onnx::ModelProto m;
  const std::vector<uint8_t> bytes = read_file(source_path("tests/onnx/maxtokens_timemajor_ylast_op14.onnx"), 1 << 20);
  ASSERT_TRUE(m.ParseFromArray(bytes.data(), static_cast<int>(bytes.size())));
  for (auto [name, v] : {std::pair<const char*, int64_t>{"attack_a", INT64_MIN}, {"attack_b", -1}}) {
    auto* t = m.mutable_graph()->add_initializer();
    t->set_name(name);
    t->set_data_type(onnx::TensorProto::INT64);
    t->add_dims(1);
    t->add_int64_data(v);
  }
  auto* n = m.mutable_graph()->add_node();
  n->set_op_type("Div");
  n->set_name("attack/Div");
  n->add_input("attack_a");
  n->add_input("attack_b");
  n->add_output("attack_q");
  m.mutable_graph()->mutable_node()->SwapElements(0, m.graph().node_size() - 1);
  const std::string dir = ::testing::TempDir() + "/onnx_div_attack";
  std::filesystem::create_directories(dir);
  std::string out;
  m.SerializeToString(&out);
  write_file_atomic(dir + "/attack.onnx", out);
  const std::string err = dir + "/stderr.txt";
  const int rc = std::system((std::string("'") + GLIDER_BINARY + "' inspect '" + dir + "/attack.onnx' >/dev/null 2>'" + err + "'").c_str());
  ASSERT_TRUE(WIFEXITED(rc)) << "glider inspect died of a signal";
  EXPECT_EQ(WEXITSTATUS(rc), 2);
  const std::string msg = read_text_file(err, 1 << 20);
  EXPECT_NE(msg.find("attack/Div"), std::string::npos) << msg;
  EXPECT_NE(msg.find("-9223372036854775808 / -1 overflows int64"), std::string::npos) << msg;
}

// Many large folds together are refused too (a fuzz finding: chains of 2^24-element
// constants took seconds under ASan): at most 2^24 folded elements per model in all.
TEST(OnnxConstFoldEdges, TheModelsFoldsTogetherAreBounded) {
  onnx::ModelProto m;
  const std::vector<uint8_t> bytes = read_file(source_path("tests/onnx/maxtokens_timemajor_ylast_op14.onnx"), 1 << 20);
  ASSERT_TRUE(m.ParseFromArray(bytes.data(), static_cast<int>(bytes.size())));
  auto* shape = m.mutable_graph()->add_initializer();
  shape->set_name("big_shape");
  shape->set_data_type(onnx::TensorProto::INT64);
  shape->add_dims(1);
  shape->add_int64_data(int64_t{1} << 24);
  const int before = m.graph().node_size();
  for (int k = 0; k < 2; ++k) {
    auto* n = m.mutable_graph()->add_node();
    n->set_op_type("ConstantOfShape");
    n->set_name("big/" + std::to_string(k));
    n->add_input("big_shape");
    n->add_output("big_" + std::to_string(k));
  }
  for (int k = 0; k < 2; ++k)  // in front of the policy's own nodes
    for (int j = before + k; j > k; --j) m.mutable_graph()->mutable_node()->SwapElements(j, j - 1);
  std::string out;
  m.SerializeToString(&out);
  expect_user_error([&] { frontend::parse_onnx(std::vector<uint8_t>(out.begin(), out.end()), "big.onnx"); },
                    {"big.onnx", "big/1", "more than 2^24 elements in all"});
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
