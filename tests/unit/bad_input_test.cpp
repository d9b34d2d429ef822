// Bad input: every malformed model, weights file, option or instruction gets a UserError
// (exit status 2 from the CLI) whose message names the file, tensor, node or field at
// fault and says what is wrong or how to fix it -- never a crash or a huge allocation.
//
// Each bad case is one change away from a valid baseline (small_paper_model() written
// with write_model), so the test shows that exactly that change is what gets reported.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "frontend/architectures.h"
#include "frontend/image_io.h"
#include "frontend/load.h"
#include "frontend/native/model_io.h"
#include "frontend/native/safetensors.h"
#include "ir/graph.h"
#include "ir/interpreter.h"
#include "ir/support.h"
#include "tests/unit/test_util.h"

namespace glider {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using testing::expect_user_error;
using testing::scratch_dir;
using testing::small_paper_model;
using Weights = std::map<std::string, ir::Tensor>;

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr float kInf = std::numeric_limits<float>::infinity();

// ---------------------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------------------

// A safetensors file: 8-byte little-endian `length`, then `header`, then `data`. The length
// is normally header.size(); a different one makes a lying header length.
std::vector<uint8_t> st_bytes(uint64_t length, const std::string& header, const std::vector<uint8_t>& data = {}) {
  std::vector<uint8_t> out(8 + header.size() + data.size());
  for (int i = 0; i < 8; ++i) out[static_cast<size_t>(i)] = static_cast<uint8_t>((length >> (8 * i)) & 0xff);
  std::copy(header.begin(), header.end(), out.begin() + 8);
  std::copy(data.begin(), data.end(), out.begin() + 8 + static_cast<std::ptrdiff_t>(header.size()));
  return out;
}
std::vector<uint8_t> st_bytes(const std::string& header, const std::vector<uint8_t>& data = {}) {
  return st_bytes(header.size(), header, data);
}

std::vector<uint8_t> f32_bytes(const std::vector<float>& values) {
  std::vector<uint8_t> out(values.size() * sizeof(float));
  if (!values.empty()) std::memcpy(out.data(), values.data(), out.size());
  return out;
}

frontend::Safetensors parse_st(const std::vector<uint8_t>& bytes) {
  return frontend::parse_safetensors(bytes, "w.safetensors");
}

void write_bytes(const std::string& path, const std::vector<uint8_t>& bytes) {
  write_file_atomic(path, bytes.data(), bytes.size());
}

// The valid baseline: small_paper_model() on disk, its JSON text and its weights.
struct Baseline {
  std::string dir;  // model.json + model.safetensors
  std::string json_text;
  Weights weights;
};

const Baseline& baseline() {
  static const Baseline b = [] {
    Baseline out;
    out.dir = scratch_dir("bad-input-baseline");
    frontend::write_model(small_paper_model(), out.dir);
    out.json_text = read_text_file(out.dir + "/model.json", frontend::kMaxModelJsonBytes);
    out.weights = frontend::read_safetensors(out.dir + "/model.safetensors").tensors;
    return out;
  }();
  return b;
}

json base_doc() { return json::parse(baseline().json_text); }
Weights base_weights() { return baseline().weights; }

// Parses an edited model document as "m.json" with the given weights.
ir::Graph parse_doc(const json& doc, Weights weights = base_weights()) {
  return frontend::parse_model_json(doc.dump(2), "m.json", std::move(weights));
}

size_t node_index(const json& doc, const std::string& name) {
  const json& nodes = doc.at("nodes");
  for (size_t i = 0; i < nodes.size(); ++i) {
    if (nodes[i].at("name") == name) return i;
  }
  throw std::runtime_error("baseline has no node " + name);
}
json& node(json& doc, const std::string& name) { return doc["nodes"][node_index(doc, name)]; }

// Writes DIR/model.json (the given document) and DIR/model.safetensors (the given weights,
// or the baseline's); returns the JSON path.
std::string write_variant(const std::string& name, const json& doc, const Weights* weights = nullptr) {
  const std::string dir = scratch_dir("bad-input-" + name);
  write_file_atomic(dir + "/model.json", doc.dump(2));
  if (weights) {
    frontend::Safetensors st;
    st.tensors = *weights;
    frontend::write_safetensors(dir + "/model.safetensors", st);
  } else {
    fs::copy_file(baseline().dir + "/model.safetensors", dir + "/model.safetensors");
  }
  return dir + "/model.json";
}

ir::Tensor f32_zeros(const ir::Shape& shape) { return ir::Tensor::zeros(ir::DType::F32, shape); }

// ---------------------------------------------------------------------------------------
// Safetensors: the reader checks the container before trusting any of it.
// ---------------------------------------------------------------------------------------

TEST(BadInput, SafetensorsValidBaselineParses) {
  const auto st = parse_st(st_bytes(
      R"({"__metadata__":{"generator":"test"},"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]},)"
      R"("b":{"dtype":"I32","shape":[1,1],"data_offsets":[8,12]}})",
      f32_bytes({1.5f, -2.0f, 0.0f})));
  ASSERT_EQ(st.tensors.size(), 2u);
  EXPECT_EQ(st.tensors.at("a").f32, (std::vector<float>{1.5f, -2.0f}));
  EXPECT_EQ(st.tensors.at("b").shape, (ir::Shape{1, 1}));
  EXPECT_EQ(st.metadata.at("generator"), "test");
}

TEST(BadInput, SafetensorsShorterThanEightBytes) {
  expect_user_error([] { parse_st({}); }, {"w.safetensors", "truncated", "0 bytes", "8-byte header length"});
  expect_user_error([] { parse_st({1, 2, 3}); }, {"w.safetensors", "truncated", "3 bytes"});
}

TEST(BadInput, SafetensorsHeaderLengthPastEndOfFile) {
  expect_user_error([] { parse_st(st_bytes(1000, "{}")); },
                    {"w.safetensors", "header length 1000", "past the end", "10-byte file", "truncated"});
  // The largest possible length must not be trusted for an allocation.
  expect_user_error([] { parse_st(st_bytes(~uint64_t{0}, "{}")); },
                    {"w.safetensors", "header length 18446744073709551615", "past the end"});
}

TEST(BadInput, SafetensorsHeaderLengthAboveLimit) {
  // A file large enough to hold the claimed header, but the header is above 64 MiB.
  const uint64_t len = frontend::kMaxSafetensorsHeaderBytes + 8;
  std::vector<uint8_t> bytes = st_bytes(len, "");
  bytes.resize(static_cast<size_t>(8 + len), ' ');
  expect_user_error([&] { parse_st(bytes); }, {"w.safetensors", "header length", "above the limit"});
}

TEST(BadInput, SafetensorsHeaderNotJson) {
  expect_user_error([] { parse_st(st_bytes("{\"a\": {dtype")); }, {"w.safetensors", "header is not valid JSON"});
  expect_user_error([] { parse_st(st_bytes("")); }, {"w.safetensors", "header is not valid JSON"});
}

TEST(BadInput, SafetensorsHeaderNotAnObject) {
  expect_user_error([] { parse_st(st_bytes("[1, 2, 3]")); },
                    {"w.safetensors", "header must be a JSON object", "dtype", "shape", "data_offsets"});
  expect_user_error([] { parse_st(st_bytes("42")); }, {"w.safetensors", "JSON object"});
}

TEST(BadInput, SafetensorsTensorEntryMissingFields) {
  expect_user_error([] { parse_st(st_bytes(R"({"w":{"dtype":"F32","shape":[1]}})", f32_bytes({1}))); },
                    {"w.safetensors", "tensor \"w\"", "needs \"dtype\", \"shape\" and \"data_offsets\""});
  expect_user_error([] { parse_st(st_bytes(R"({"w":{"dtype":7,"shape":[1],"data_offsets":[0,4]}})", f32_bytes({1}))); },
                    {"tensor \"w\"", "dtype must be a string"});
  expect_user_error([] { parse_st(st_bytes(R"({"__metadata__":{"k":1}})")); },
                    {"w.safetensors", "__metadata__", "\"k\"", "must be a string"});
}

TEST(BadInput, SafetensorsUnsupportedDtypeListsSupportedOnes) {
  expect_user_error(
      [] { parse_st(st_bytes(R"({"conv1.weight":{"dtype":"F16","shape":[2],"data_offsets":[0,4]}})", {0, 0, 0, 0})); },
      {"w.safetensors", "tensor \"conv1.weight\"", "dtype \"F16\" is not supported", "F32", "I32", "I8", "float32"});
  expect_user_error(
      [] { parse_st(st_bytes(R"({"w":{"dtype":"F64","shape":[1],"data_offsets":[0,8]}})", f32_bytes({0, 0}))); },
      {"tensor \"w\"", "\"F64\"", "not supported"});
}

TEST(BadInput, SafetensorsDataOffsetsOutsideTheData) {
  // Claims 8 bytes, the data section has 4.
  expect_user_error([] { parse_st(st_bytes(R"({"w":{"dtype":"F32","shape":[2],"data_offsets":[0,8]}})", f32_bytes({1}))); },
                    {"w.safetensors", "tensor \"w\"", "data_offsets [0, 8]", "outside the data section of 4 bytes"});
  // begin after end.
  expect_user_error([] { parse_st(st_bytes(R"({"w":{"dtype":"F32","shape":[1],"data_offsets":[8,4]}})", f32_bytes({1, 2, 3}))); },
                    {"tensor \"w\"", "data_offsets [8, 4]", "outside the data section"});
  // Huge offsets: rejected, nothing allocated.
  expect_user_error(
      [] {
        parse_st(st_bytes(
            R"({"w":{"dtype":"F32","shape":[1],"data_offsets":[18446744073709551612,18446744073709551615]}})",
            f32_bytes({1})));
      },
      {"tensor \"w\"", "outside the data section"});
}

TEST(BadInput, SafetensorsDataOffsetsMalformed) {
  expect_user_error([] { parse_st(st_bytes(R"({"w":{"dtype":"F32","shape":[1],"data_offsets":[-4,0]}})", f32_bytes({1}))); },
                    {"w.safetensors", "tensor \"w\"", "data_offsets must be [begin, end]", "non-negative"});
  expect_user_error([] { parse_st(st_bytes(R"({"w":{"dtype":"F32","shape":[1],"data_offsets":[0]}})", f32_bytes({1}))); },
                    {"tensor \"w\"", "data_offsets must be [begin, end]"});
}

TEST(BadInput, SafetensorsOverlappingTensors) {
  expect_user_error(
      [] {
        parse_st(st_bytes(R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]},)"
                          R"("b":{"dtype":"F32","shape":[2],"data_offsets":[4,12]}})",
                          f32_bytes({1, 2, 3})));
      },
      {"w.safetensors", "tensors \"a\" and \"b\" overlap"});
  // Two names for the very same bytes overlap too.
  expect_user_error(
      [] {
        parse_st(st_bytes(R"({"x":{"dtype":"F32","shape":[1],"data_offsets":[0,4]},)"
                          R"("y":{"dtype":"F32","shape":[1],"data_offsets":[0,4]}})",
                          f32_bytes({1})));
      },
      {"w.safetensors", "overlap"});
}

TEST(BadInput, SafetensorsByteSizeNotMatchingShape) {
  expect_user_error([] { parse_st(st_bytes(R"({"w":{"dtype":"F32","shape":[3],"data_offsets":[0,8]}})", f32_bytes({1, 2}))); },
                    {"w.safetensors", "tensor \"w\"", "holds 8 bytes", "F32[3] needs 12"});
  expect_user_error([] { parse_st(st_bytes(R"({"w":{"dtype":"I8","shape":[2,2],"data_offsets":[0,8]}})", f32_bytes({1, 2}))); },
                    {"tensor \"w\"", "holds 8 bytes", "needs 4"});
}

TEST(BadInput, SafetensorsNegativeDimension) {
  expect_user_error([] { parse_st(st_bytes(R"({"w":{"dtype":"F32","shape":[2,-1],"data_offsets":[0,8]}})", f32_bytes({1, 2}))); },
                    {"w.safetensors", "tensor \"w\"", "shape [2,-1]", "negative"});
  expect_user_error([] { parse_st(st_bytes(R"({"w":{"dtype":"F32","shape":[1.5],"data_offsets":[0,4]}})", f32_bytes({1}))); },
                    {"tensor \"w\"", "non-integer"});
}

TEST(BadInput, SafetensorsOverflowingDimensions) {
  // 2^32 * 2^32 elements wraps a 64-bit product to 0; it must be rejected, not allocated.
  expect_user_error(
      [] { parse_st(st_bytes(R"({"w":{"dtype":"F32","shape":[4294967296,4294967296],"data_offsets":[0,0]}})")); },
      {"w.safetensors", "tensor \"w\"", "more than 2^31 elements", "overflowing"});
  expect_user_error(
      [] { parse_st(st_bytes(R"({"w":{"dtype":"F32","shape":[65536,65536,2],"data_offsets":[0,0]}})")); },
      {"tensor \"w\"", "2^31"});
  // A zero dimension makes the product 0, but every dimension is still at most 2^31 (the
  // verifier's rule, applied as the file is read): [0, 2^62, 2^62] has no overflowing
  // product, and its strides would.
  EXPECT_EQ(parse_st(st_bytes(R"({"w":{"dtype":"F32","shape":[0,2147483648],"data_offsets":[0,0]}})")).tensors.at("w").size(), 0);
  expect_user_error(
      [] { parse_st(st_bytes(R"({"w":{"dtype":"F32","shape":[0,4611686018427387904,4611686018427387904],"data_offsets":[0,0]}})")); },
      {"tensor \"w\"", "2^31"});
}

TEST(BadInput, SafetensorsDimensionAboveInt64IsTooLargeNotNegative) {
  expect_user_error(
      [] { parse_st(st_bytes(R"({"w":{"dtype":"F32","shape":[9223372036854775808],"data_offsets":[0,0]}})")); },
      {"tensor \"w\"", "2^31"});
}

TEST(BadInput, SafetensorsNaNWeight) {
  expect_user_error(
      [] { parse_st(st_bytes(R"({"fc1.weight":{"dtype":"F32","shape":[3],"data_offsets":[0,12]}})", f32_bytes({1, kNaN, 3}))); },
      {"w.safetensors", "tensor \"fc1.weight\"", "element 1 is NaN", "corrupt or training diverged"});
}

TEST(BadInput, SafetensorsInfiniteWeight) {
  expect_user_error(
      [] { parse_st(st_bytes(R"({"w":{"dtype":"F32","shape":[2],"data_offsets":[0,8]}})", f32_bytes({kInf, 0}))); },
      {"w.safetensors", "tensor \"w\"", "element 0 is infinite"});
  expect_user_error(
      [] { parse_st(st_bytes(R"({"w":{"dtype":"F32","shape":[2],"data_offsets":[0,8]}})", f32_bytes({0, -kInf}))); },
      {"tensor \"w\"", "element 1 is infinite"});
}

TEST(BadInput, ReadSafetensorsNamesTheFile) {
  const std::string dir = scratch_dir("bad-input-read-st");
  const std::string path = dir + "/w.safetensors";
  write_bytes(path, {1, 2, 3, 4});
  expect_user_error([&] { frontend::read_safetensors(path); }, {path.c_str(), "truncated", "4 bytes"});

  write_bytes(path, st_bytes(R"({"w":{"dtype":"F32","shape":[1],"data_offsets":[0,4]}})", f32_bytes({kNaN})));
  expect_user_error([&] { frontend::read_safetensors(path); }, {path.c_str(), "tensor \"w\"", "NaN"});

  const std::string missing = dir + "/missing.safetensors";
  expect_user_error([&] { frontend::read_safetensors(missing); }, {missing.c_str(), "no such file"});
  expect_user_error([&] { frontend::read_safetensors(dir); }, {dir.c_str(), "not a regular file"});
}

// ---------------------------------------------------------------------------------------
// Model JSON: the envelope (JSON, format, version, required fields).
// ---------------------------------------------------------------------------------------

TEST(BadInput, ModelBaselineLoads) {
  const ir::Graph g = parse_doc(base_doc());
  EXPECT_EQ(g.nodes.size(), 14u);
  ASSERT_NE(g.find_node("fc1"), nullptr);
  EXPECT_EQ(g.find_node("fc1")->shape, (ir::Shape{512}));
  const ir::Graph from_file = frontend::load_model(baseline().dir + "/model.json");
  EXPECT_EQ(from_file.nodes.size(), g.nodes.size());
  EXPECT_EQ(from_file.constants.size(), g.constants.size());
}

TEST(BadInput, ModelNotJson) {
  expect_user_error([] { frontend::parse_model_json("{\"format\": \"glider-model\",", "m.json", {}); },
                    {"m.json", "not valid JSON"});
  expect_user_error([] { frontend::parse_model_json("", "m.json", {}); }, {"m.json", "not valid JSON"});
  // Through the file reader too: the message names the path.
  const std::string dir = scratch_dir("bad-input-not-json");
  write_file_atomic(dir + "/model.json", std::string("not json at all"));
  const std::string path = dir + "/model.json";
  expect_user_error([&] { frontend::read_model(path); }, {path.c_str(), "not valid JSON"});
}

TEST(BadInput, ModelJsonThatIsNotAGliderModel) {
  for (const char* text : {R"({"hello": 1})", R"([1, 2, 3])", R"("glider-model")", R"({"format": "onnx", "version": 1})"}) {
    SCOPED_TRACE(text);
    expect_user_error([&] { frontend::parse_model_json(text, "m.json", {}); },
                      {"m.json", "not a glider model", "\"format\": \"glider-model\""});
  }
  json doc = base_doc();
  doc.erase("format");
  expect_user_error([&] { parse_doc(doc); }, {"m.json", "not a glider model"});
}

TEST(BadInput, ModelWrongVersion) {
  json doc = base_doc();
  doc["version"] = 2;
  expect_user_error([&] { parse_doc(doc); }, {"m.json", "version 2 is not supported", "reads version 1", "re-export"});
  doc["version"] = "1";
  expect_user_error([&] { parse_doc(doc); }, {"m.json", "version \"1\" is not supported"});
  doc.erase("version");
  expect_user_error([&] { parse_doc(doc); }, {"m.json", "field 'version'", "is missing"});
}

TEST(BadInput, ModelMissingFieldNamesItsPath) {
  json doc = base_doc();
  doc.erase("nodes");
  expect_user_error([&] { parse_doc(doc); }, {"m.json", "field 'nodes'", "is missing"});

  doc = base_doc();
  doc.erase("outputs");
  expect_user_error([&] { parse_doc(doc); }, {"m.json", "field 'outputs'", "is missing"});

  doc = base_doc();
  node(doc, "relu1").erase("name");
  const std::string path = "field 'nodes[" + std::to_string(node_index(base_doc(), "relu1")) + "].name'";
  expect_user_error([&] { parse_doc(doc); }, {"m.json", path.c_str(), "is missing"});

  doc = base_doc();
  doc["inputs"][0].erase("shape");
  expect_user_error([&] { parse_doc(doc); }, {"m.json", "field 'inputs[0].shape'", "is missing"});
}

TEST(BadInput, ModelFieldOfWrongType) {
  json doc = base_doc();
  doc["name"] = 5;
  expect_user_error([&] { parse_doc(doc); }, {"m.json", "field 'name'", "must be a string"});

  doc = base_doc();
  doc["nodes"] = json::object();
  expect_user_error([&] { parse_doc(doc); }, {"m.json", "field 'nodes'", "must be an array"});

  doc = base_doc();
  doc["vocabulary"][2] = 7;
  expect_user_error([&] { parse_doc(doc); }, {"m.json", "field 'vocabulary[2]'", "must be a string"});

  doc = base_doc();
  doc["inputs"][0]["shape"] = json::array({48.5, 64, 3});
  expect_user_error([&] { parse_doc(doc); }, {"m.json", "field 'inputs[0].shape[0]'", "must be an integer"});
}

TEST(BadInput, ModelUnknownInputKindOrDtype) {
  json doc = base_doc();
  doc["inputs"][0]["kind"] = "depth";
  expect_user_error([&] { parse_doc(doc); },
                    {"m.json", "field 'inputs[0].kind'", "\"depth\" is not an input kind", "image, tokens, instruction_id"});
  doc = base_doc();
  doc["inputs"][0]["dtype"] = "f64";
  expect_user_error([&] { parse_doc(doc); }, {"m.json", "field 'inputs[0].dtype'", "\"f64\" is not a dtype"});
}

// ---------------------------------------------------------------------------------------
// Model JSON: ops, attributes and arity.
// ---------------------------------------------------------------------------------------

TEST(BadInput, ModelUnknownOpListsKnownOps) {
  json doc = base_doc();
  node(doc, "relu1")["op"] = "gelu";
  const std::string path = "field 'nodes[" + std::to_string(node_index(doc, "relu1")) + "].op'";
  expect_user_error([&] { parse_doc(doc); },
                    {"m.json", path.c_str(), "\"gelu\" is not a glider op", "known ops: embedding, gru, conv2d, relu",
                     "maxpool2d", "dense", "dense_bias_table"});
}

TEST(BadInput, ModelUnknownAttributeListsTheAllowedOnes) {
  json doc = base_doc();
  node(doc, "conv1")["attrs"]["dilation"] = json::array({1, 1});
  expect_user_error([&] { parse_doc(doc); },
                    {"m.json", "node \"conv1\" (conv2d)", "unknown attribute \"dilation\"", "it takes ", "pad", "stride"});
  doc = base_doc();
  node(doc, "relu1")["attrs"] = {{"stride", json::array({1, 1})}};
  expect_user_error([&] { parse_doc(doc); }, {"node \"relu1\" (relu)", "unknown attribute \"stride\"", "takes none"});
}

TEST(BadInput, ModelBadAttributeValues) {
  json doc = base_doc();
  node(doc, "conv1")["attrs"]["stride"] = json::array({4});
  expect_user_error([&] { parse_doc(doc); }, {"m.json", "node \"conv1\"", "attribute \"stride\" needs 2 values, got 1"});

  doc = base_doc();
  node(doc, "conv1")["attrs"]["stride"] = json::array({-4, 4});
  expect_user_error([&] { parse_doc(doc); }, {"node \"conv1\"", "attribute \"stride\" value -4 is out of range"});

  doc = base_doc();
  node(doc, "conv1")["attrs"]["stride"] = json::array({0, 4});
  expect_user_error([&] { parse_doc(doc); }, {"node \"conv1\"", "kernel and stride must be >= 1 along height"});

  doc = base_doc();
  node(doc, "conv1")["attrs"]["pad"] = json::array({8, 0, 0, 0});
  expect_user_error([&] { parse_doc(doc); }, {"node \"conv1\"", "padding along height must be in [0, kernel)"});

  doc = base_doc();
  node(doc, "conv1")["attrs"]["stride"] = json::array({"4", 4});
  const std::string path = "field 'nodes[" + std::to_string(node_index(doc, "conv1")) + "].attrs.stride[0]'";
  expect_user_error([&] { parse_doc(doc); }, {"m.json", path.c_str(), "must be an integer"});
}

TEST(BadInput, ModelUnknownKeyInANodeIsReported) {
  json doc = base_doc();
  json& conv1 = node(doc, "conv1");
  conv1["atrs"] = conv1["attrs"];
  conv1.erase("attrs");
  expect_user_error([&] { parse_doc(doc); }, {"m.json", "\"atrs\""});
}

TEST(BadInput, ModelWrongNumberOfNodeInputs) {
  json doc = base_doc();
  node(doc, "relu1")["inputs"] = json::array({"conv1", "conv1"});
  expect_user_error([&] { parse_doc(doc); }, {"m.json", "node \"relu1\" (relu) has 2 inputs; it takes 1"});
  doc = base_doc();
  node(doc, "fc1")["inputs"] = json::array({"concat", "fc1.weight"});
  expect_user_error([&] { parse_doc(doc); }, {"node \"fc1\" (dense) has 2 inputs; it takes 3"});
}

// ---------------------------------------------------------------------------------------
// Model JSON vs weights: each op's weight shapes and dtypes are checked, naming the node.
// ---------------------------------------------------------------------------------------

TEST(BadInput, ModelConvWeightCinMismatch) {
  Weights w = base_weights();
  w["conv1.weight"] = f32_zeros({32, 8, 8, 4});  // the image has 3 channels
  expect_user_error([&] { parse_doc(base_doc(), w); },
                    {"m.json", "node \"conv1\" (conv2d)", "the weight's Cin (last dimension) is 4 but must be 3"});
}

TEST(BadInput, ModelConvBiasLengthMismatch) {
  Weights w = base_weights();
  w["conv2.bias"] = f32_zeros({63});
  expect_user_error([&] { parse_doc(base_doc(), w); }, {"node \"conv2\" (conv2d)", "the bias length is 63 but must be 64"});
}

TEST(BadInput, ModelDenseWeightKMismatch) {
  Weights w = base_weights();
  const int64_t k = w.at("fc1.weight").shape[1];
  w["fc1.weight"] = f32_zeros({512, k + 1});
  const std::string detail = "the weight's K (column count) is " + std::to_string(k + 1) + " but must be " + std::to_string(k);
  expect_user_error([&] { parse_doc(base_doc(), w); }, {"m.json", "node \"fc1\" (dense)", detail.c_str()});
}

TEST(BadInput, ModelGruWeightMismatch) {
  Weights w = base_weights();
  w["gru.w_hh"] = f32_zeros({48, 15});  // H is 16
  expect_user_error([&] { parse_doc(base_doc(), w); }, {"node \"gru\" (gru)", "w_hh's column count", "is 15 but must be 16"});
  w = base_weights();
  w["gru.w_ih"] = f32_zeros({47, 32});
  expect_user_error([&] { parse_doc(base_doc(), w); }, {"node \"gru\"", "w_ih has 47 rows, not a positive multiple of 3"});
}

TEST(BadInput, ModelWeightOfWrongRankOrDtype) {
  Weights w = base_weights();
  w["conv1.weight"] = f32_zeros({32, 8, 8 * 3});
  expect_user_error([&] { parse_doc(base_doc(), w); },
                    {"node \"conv1\"", "input 1 (weight [Cout, Kh, Kw, Cin], \"conv1.weight\")", "must be f32 of rank 4",
                     "got f32[32,8,24]"});
  w = base_weights();
  w["fc1.bias"] = ir::Tensor::zeros(ir::DType::I32, {512});
  expect_user_error([&] { parse_doc(base_doc(), w); }, {"node \"fc1\"", "\"fc1.bias\"", "must be f32 of rank 1", "got i32[512]"});
}

TEST(BadInput, ModelEmbeddingRowsBelowVocabularySize) {
  Weights w = base_weights();
  w["embed.weight"] = f32_zeros({5, w.at("embed.weight").shape[1]});  // the vocabulary has 10 words
  expect_user_error([&] { parse_doc(base_doc(), w); }, {"m.json", "node \"embed\"", "vocabulary"});
}

TEST(BadInput, ModelActionCountMismatchesLogits) {
  json doc = base_doc();
  doc["actions"].erase(doc["actions"].size() - 1);
  expect_user_error([&] { parse_doc(doc); }, {"m.json", "output \"logits\" has shape [6]", "names 5 actions"});
}

// ---------------------------------------------------------------------------------------
// Model JSON: graph structure (dangling edges, cycles, order, names, outputs).
// ---------------------------------------------------------------------------------------

TEST(BadInput, ModelDanglingEdgeNamesNodeAndInput) {
  json doc = base_doc();
  node(doc, "relu1")["inputs"] = json::array({"conv1_typo"});
  expect_user_error([&] { parse_doc(doc); },
                    {"m.json", "node \"relu1\" reads \"conv1_typo\"", "not a graph input, a weight tensor or a node",
                     "dangling edge"});
}

TEST(BadInput, ModelWeightMissingFromWeightsFile) {
  Weights w = base_weights();
  w.erase("fc1.bias");
  expect_user_error([&] { parse_doc(base_doc(), w); },
                    {"m.json", "node \"fc1\" reads \"fc1.bias\"", "add the tensor to the weights file"});
}

TEST(BadInput, ModelCycleNamesTheNode) {
  json doc = base_doc();
  // relu1 -> conv2 -> relu2 -> relu1.
  node(doc, "relu1")["inputs"] = json::array({"relu2"});
  expect_user_error([&] { parse_doc(doc); },
                    {"m.json", "node \"relu1\" reads \"relu2\" before it is computed", "cycle", "topological order"});
  doc = base_doc();
  node(doc, "relu1")["inputs"] = json::array({"relu1"});  // a self loop
  expect_user_error([&] { parse_doc(doc); }, {"node \"relu1\" reads \"relu1\" before it is computed", "cycle"});
}

TEST(BadInput, ModelNodesOutOfOrder) {
  json doc = base_doc();
  std::swap(doc["nodes"][node_index(doc, "conv1")], doc["nodes"][node_index(doc, "relu1")]);
  expect_user_error([&] { parse_doc(doc); },
                    {"m.json", "node \"relu1\" reads \"conv1\" before it is computed", "out of order"});
}

TEST(BadInput, ModelDuplicateNames) {
  json doc = base_doc();
  node(doc, "relu2")["name"] = "relu1";
  expect_user_error([&] { parse_doc(doc); }, {"m.json", "node name \"relu1\" is defined twice"});

  doc = base_doc();
  node(doc, "relu1")["name"] = "image";  // clashes with the graph input
  expect_user_error([&] { parse_doc(doc); }, {"m.json", "\"image\" is defined twice"});

  doc = base_doc();
  doc["inputs"][1]["name"] = "image";
  expect_user_error([&] { parse_doc(doc); }, {"m.json", "input name \"image\" is defined twice"});

  doc = base_doc();
  doc["vocabulary"].push_back("red");
  expect_user_error([&] { parse_doc(doc); }, {"m.json", "vocabulary word \"red\" appears twice"});

  doc = base_doc();
  doc["instructions"].push_back("FLY to the   red sphere");
  expect_user_error([&] { parse_doc(doc); }, {"m.json", "instruction \"FLY to the   red sphere\" is declared twice"});

  doc = base_doc();
  doc["outputs"].push_back({{"name", "logits"}, {"role", "value"}});
  expect_user_error([&] { parse_doc(doc); }, {"m.json", "output \"logits\" is listed twice"});
}

TEST(BadInput, ModelInvalidName) {
  json doc = base_doc();
  node(doc, "relu1")["name"] = "1relu";
  expect_user_error([&] { parse_doc(doc); }, {"m.json", "node name \"1relu\" is not a valid IR name"});
}

TEST(BadInput, ModelOutputNamesNoNode) {
  json doc = base_doc();
  doc["outputs"][0]["name"] = "logitz";
  expect_user_error([&] { parse_doc(doc); }, {"m.json", "output \"logitz\" names no node"});
  doc = base_doc();
  doc["outputs"][0]["role"] = "";
  expect_user_error([&] { parse_doc(doc); }, {"m.json", "output \"logits\" needs a role"});
}

TEST(BadInput, ModelEmptyGraph) {
  json doc = base_doc();
  doc["nodes"] = json::array();
  expect_user_error([&] { parse_doc(doc); }, {"m.json", "the graph has no nodes"});
}

// ---------------------------------------------------------------------------------------
// Model JSON: image and token input shapes (negative, zero, overflowing).
// ---------------------------------------------------------------------------------------

TEST(BadInput, ModelNegativeImageDimension) {
  json doc = base_doc();
  doc["inputs"][0]["shape"] = json::array({-48, 64, 3});
  expect_user_error([&] { parse_doc(doc); }, {"m.json", "input \"image\"", "dimension 0 is negative (-48)"});
  doc["inputs"][0]["shape"] = json::array({48, 64, -1});
  expect_user_error([&] { parse_doc(doc); }, {"input \"image\"", "dimension 2 is negative (-1)"});
}

TEST(BadInput, ModelZeroOrWrongRankImage) {
  json doc = base_doc();
  doc["inputs"][0]["shape"] = json::array({0, 64, 3});
  expect_user_error([&] { parse_doc(doc); }, {"m.json", "input \"image\"", "image dimensions must be >= 1", "[0,64,3]"});
  doc["inputs"][0]["shape"] = json::array({48, 64});
  expect_user_error([&] { parse_doc(doc); }, {"input \"image\"", "must be u8 [H, W, C]", "u8[48,64]"});
  doc = base_doc();
  doc["inputs"][0]["scale"] = 0;
  expect_user_error([&] { parse_doc(doc); }, {"input \"image\"", "scale must be a positive finite number"});
}

TEST(BadInput, ModelOverflowingImageDimension) {
  json doc = base_doc();
  doc["inputs"][0]["shape"] = json::array({int64_t{4294967296}, int64_t{4294967296}, 3});
  expect_user_error([&] { parse_doc(doc); }, {"m.json", "input \"image\"", "has more than 2^31 elements"});
  doc["inputs"][0]["shape"] = json::array({int64_t{1} << 62, 4, 3});
  expect_user_error([&] { parse_doc(doc); }, {"input \"image\"", "2^31"});
}

TEST(BadInput, ModelLargeImageWithinLimitFailsOnShapesWithoutAllocating) {
  // 30000 x 30000 x 2 is under 2^31 elements: type inference only computes shapes, so the
  // mismatch with conv1's weight is found without allocating the image.
  json doc = base_doc();
  doc["inputs"][0]["shape"] = json::array({30000, 30000, 2});
  expect_user_error([&] { parse_doc(doc); }, {"m.json", "node \"conv1\"", "Cin", "is 3 but must be 2"});
}

TEST(BadInput, ModelImageDimensionAboveInt64IsTooLargeNotNegative) {
  std::string text = baseline().json_text;
  const std::string from = "\"shape\": [\n        48,";
  const size_t at = text.find(from);
  ASSERT_NE(at, std::string::npos);
  text.replace(at, from.size(), "\"shape\": [\n        9223372036854775808,");
  const std::string msg =
      expect_user_error([&] { frontend::parse_model_json(text, "m.json", base_weights()); }, {"m.json", "input \"image\""});
  EXPECT_EQ(msg.find("negative"), std::string::npos) << msg;
}

TEST(BadInput, ModelTokensInputOfWrongShape) {
  json doc = base_doc();
  doc["inputs"][1]["shape"] = json::array({2, 3});
  expect_user_error([&] { parse_doc(doc); }, {"m.json", "input \"tokens\"", "a tokens input must be i32 [?]", "[-1]"});
  doc["inputs"][1]["shape"] = json::array({0});
  expect_user_error([&] { parse_doc(doc); }, {"input \"tokens\"", "i32 [T] with T in 1..4096"});
  // A static length is a padded model: it needs the pad id, and a pad id needs a static length.
  doc["inputs"][1]["shape"] = json::array({5});
  expect_user_error([&] { parse_doc(doc); }, {"m.json", "input \"tokens\"", "static token length [5]", "pad_id"});
  doc["inputs"][1]["pad_id"] = -3;
  expect_user_error([&] { parse_doc(doc); }, {"inputs[1].pad_id", "must be a word id"});
  doc["inputs"][1]["pad_id"] = 0;
  doc["inputs"][1]["shape"] = json::array({-1});
  expect_user_error([&] { parse_doc(doc); }, {"pad_id 0 is given but the token length is dynamic"});
  doc["inputs"][1]["shape"] = json::array({2});
  expect_user_error([&] { parse_doc(doc); }, {"has 5 words", "exactly 2 tokens"});
}

// ---------------------------------------------------------------------------------------
// Model JSON: NaN / Inf weights reach the user as errors naming the tensor.
// ---------------------------------------------------------------------------------------

TEST(BadInput, ModelNaNWeightGivenInMemory) {
  Weights w = base_weights();
  w["fc1.bias"].f32[3] = kNaN;
  expect_user_error([&] { parse_doc(base_doc(), w); },
                    {"m.json", "constant \"fc1.bias\"", "element 3 is NaN", "retrain or re-export"});
}

TEST(BadInput, ModelNaNWeightThroughSafetensorsFile) {
  Weights w = base_weights();
  w["fc1.bias"].f32[3] = kNaN;
  const std::string path = write_variant("nan-weight", base_doc(), &w);
  const std::string st = fs::path(path).parent_path().string() + "/model.safetensors";
  expect_user_error([&] { frontend::read_model(path); }, {st.c_str(), "tensor \"fc1.bias\"", "element 3 is NaN"});
}

TEST(BadInput, ModelInfWeightThroughSafetensorsFile) {
  Weights w = base_weights();
  w["conv2.weight"].f32[0] = kInf;
  const std::string path = write_variant("inf-weight", base_doc(), &w);
  expect_user_error([&] { frontend::load_model(path); },
                    {"model.safetensors", "tensor \"conv2.weight\"", "element 0 is infinite"});
}

// ---------------------------------------------------------------------------------------
// Model JSON: declared instructions and the vocabulary.
// ---------------------------------------------------------------------------------------

TEST(BadInput, ModelInstructionWithWordNotInVocabulary) {
  json doc = base_doc();
  doc["instructions"].push_back("fly to the purple cube");
  expect_user_error([&] { parse_doc(doc); },
                    {"m.json", "instruction \"fly to the purple cube\"", "unknown word \"purple\"",
                     "the model's vocabulary is", "\"sphere\""});
}

TEST(BadInput, ModelEmptyDeclaredInstruction) {
  json doc = base_doc();
  doc["instructions"].push_back("   ");
  expect_user_error([&] { parse_doc(doc); }, {"m.json", "instruction \"   \" has no words"});
}

TEST(BadInput, ModelBadVocabularyWord) {
  json doc = base_doc();
  doc["vocabulary"].push_back("Red");
  expect_user_error([&] { parse_doc(doc); }, {"m.json", "vocabulary word \"Red\"", "single lower-case word"});
}

// ---------------------------------------------------------------------------------------
// Model files: extensions, missing files, weights paths, corrupt weights next to the JSON.
// ---------------------------------------------------------------------------------------

TEST(BadInput, LoadModelUnknownExtension) {
  const std::string dir = scratch_dir("bad-input-ext");
  const std::string tflite = dir + "/policy.tflite";
  write_file_atomic(tflite, std::string("tflite bytes"));
  expect_user_error([&] { frontend::load_model(tflite); },
                    {tflite.c_str(), "unrecognised model file extension \".tflite\"", ".json + .safetensors", "ONNX (.onnx)"});
  const std::string onnx = dir + "/policy.onnx";
  write_file_atomic(onnx, std::string("onnx bytes"));
  expect_user_error([&] { frontend::load_model(onnx); }, {onnx.c_str(), "not a readable ONNX model"});
  expect_user_error([&] { frontend::load_model(dir + "/policy"); }, {"policy", "extension \"\""});
}

TEST(BadInput, LoadModelMissingJson) {
  const std::string path = scratch_dir("bad-input-missing-json") + "/model.json";
  expect_user_error([&] { frontend::load_model(path); }, {path.c_str(), "no such file"});
}

TEST(BadInput, ModelMissingWeightsFileNamesThePath) {
  json doc = base_doc();
  doc["weights"] = "other.safetensors";
  const std::string path = write_variant("missing-weights", doc);
  const std::string want = (fs::path(path).parent_path() / "other.safetensors").string();
  expect_user_error([&] { frontend::read_model(path); }, {want.c_str(), "no such file"});
}

TEST(BadInput, ModelWeightsPathOutsideTheFolder) {
  json doc = base_doc();
  doc["weights"] = "../model.safetensors";
  const std::string path = write_variant("weights-dotdot", doc);
  expect_user_error([&] { frontend::read_model(path); },
                    {path.c_str(), "field 'weights'", "\"../model.safetensors\"", "relative to the model's folder"});
  doc["weights"] = "/etc/passwd";
  const std::string abs = write_variant("weights-absolute", doc);
  expect_user_error([&] { frontend::read_model(abs); }, {"field 'weights'", "\"/etc/passwd\""});
}

TEST(BadInput, ModelTruncatedWeightsFile) {
  const std::string path = write_variant("truncated-weights", base_doc());
  const std::string st = fs::path(path).parent_path().string() + "/model.safetensors";
  std::vector<uint8_t> bytes = read_file(st, frontend::kMaxSafetensorsFileBytes);
  bytes.resize(100);
  write_bytes(st, bytes);
  expect_user_error([&] { frontend::read_model(path); }, {st.c_str(), "header length", "past the end", "truncated"});
  // Data cut short (header intact): the first tensor whose data is gone is named.
  bytes = read_file(baseline().dir + "/model.safetensors", frontend::kMaxSafetensorsFileBytes);
  bytes.resize(bytes.size() - 4);
  write_bytes(st, bytes);
  expect_user_error([&] { frontend::read_model(path); }, {st.c_str(), "tensor \"", "outside the data section"});
}

TEST(BadInput, ModelWeightsFileIsNotSafetensors) {
  const std::string path = write_variant("json-as-weights", base_doc());
  const std::string st = fs::path(path).parent_path().string() + "/model.safetensors";
  write_file_atomic(st, baseline().json_text);  // the JSON where the weights should be
  expect_user_error([&] { frontend::read_model(path); }, {st.c_str(), "past the end", "not a safetensors file"});
}

// ---------------------------------------------------------------------------------------
// Instructions at run time: declared set, vocabulary, empty text, instruction ids.
// ---------------------------------------------------------------------------------------

TEST(BadInput, InstructionNotDeclaredListsTheDeclaredOnes) {
  const ir::Graph g = small_paper_model();
  EXPECT_EQ(ir::instruction_index(g, "  FLY to the   RED sphere "), 0);  // normalised, declared
  expect_user_error([&] { ir::instruction_index(g, "fly to the purple cube"); },
                    {"instruction \"fly to the purple cube\" is not declared", "the declared instructions are",
                     "\"fly to the red sphere\"", "\"fly to the green sphere\"", "\"fly to the blue sphere\"",
                     "\"aviate towards the red sphere\""});
}

TEST(BadInput, InstructionNotDeclaredWhenNoneAre) {
  ir::Graph g = small_paper_model();
  g.instructions.clear();
  expect_user_error([&] { ir::instruction_index(g, "fly to the red sphere"); },
                    {"\"fly to the red sphere\" is not declared", "declares no instructions"});
}

TEST(BadInput, TokenizeUnknownWordShowsVocabulary) {
  const ir::Graph g = small_paper_model();
  expect_user_error([&] { ir::tokenize(g, "Fly to the PURPLE sphere"); },
                    {"unknown word \"purple\"", "the model's vocabulary is", "\"fly\"", "\"sphere\"", "\"towards\"",
                     "rephrase"});
}

TEST(BadInput, EmptyInstruction) {
  const ir::Graph g = small_paper_model();
  expect_user_error([&] { ir::tokenize(g, ""); }, {"instruction \"\" has no words"});
  expect_user_error([&] { ir::tokenize(g, " \t\n"); }, {"has no words"});
  expect_user_error([&] { ir::instruction_index(g, ""); }, {"instruction \"\" is not declared"});
  const std::vector<uint8_t> image(48 * 64 * 3, 0);
  expect_user_error([&] { ir::make_feeds_text(g, image, "  "); }, {"has no words"});
}

TEST(BadInput, FeedsWithUndeclaredIdOrWrongImage) {
  const ir::Graph g = small_paper_model();
  const std::vector<uint8_t> image(48 * 64 * 3, 0);
  expect_user_error([&] { ir::make_feeds(g, image, 4); }, {"instruction id 4 is not declared", "declares 4 instructions"});
  expect_user_error([&] { ir::make_feeds(g, image, -1); }, {"instruction id -1 is not declared"});
  expect_user_error([&] { ir::make_feeds(g, std::vector<uint8_t>(10), 0); },
                    {"image has 10 bytes", "input \"image\" expects [48,64,3] = 9216"});
  expect_user_error([&] { ir::make_feeds_text(g, image, "fly to the purple sphere"); }, {"unknown word \"purple\""});
}

// ---------------------------------------------------------------------------------------
// Model construction options (init-model): too-small images, out-of-range sizes.
// ---------------------------------------------------------------------------------------

frontend::ArchOptions paper(int64_t width, int64_t height) {
  frontend::ArchOptions o;
  o.arch = "paper";
  o.image_width = width;
  o.image_height = height;
  o.text_dim = 16;
  return o;
}

TEST(BadInput, ArchImageTooSmallNamesTheConv) {
  expect_user_error([] { frontend::make_model(paper(4, 4)); },
                    {"node \"conv1\" (conv2d)", "8-wide window does not fit the padded 4-wide input", "larger image"});
  expect_user_error([] { frontend::make_model(paper(10, 10)); }, {"node \"conv2\" (conv2d)", "does not fit"});
}

TEST(BadInput, ArchOptionsOutOfRange) {
  expect_user_error([] { frontend::make_model(paper(0, 48)); }, {"image size 0x48 is out of range"});
  expect_user_error([] { frontend::make_model(paper(64, 100000)); }, {"64x100000", "out of range"});
  frontend::ArchOptions o = paper(64, 48);
  o.arch = "resnet";
  expect_user_error([&] { frontend::make_model(o); }, {"unknown architecture \"resnet\"", "paper or minigrid"});
  o = paper(6, 50);
  o.arch = "minigrid";
  expect_user_error([&] { frontend::make_model(o); }, {"minigrid", "at least 7x7", "6x50"});
  o = paper(64, 48);
  o.text_dim = 0;
  expect_user_error([&] { frontend::make_model(o); }, {"--text-dim must be in 1..4096"});
}

TEST(BadInput, ArchNegativeWordDim) {
  frontend::ArchOptions o = paper(64, 48);
  o.word_dim = -1;
  expect_user_error([&] { frontend::make_model(o); }, {"word-dim"});
}

TEST(BadInput, ArchHugeModelRejectedBeforeAllocating) {
  expect_user_error([] { frontend::make_model(paper(4096, 4096)); }, {"fc1", "2^28"});
  frontend::ArchOptions o = paper(64, 48);
  o.word_dim = int64_t{1} << 40;
  expect_user_error([&] { frontend::make_model(o); }, {"word-dim"});
}

TEST(BadInput, InstructionFileWithNoInstructions) {
  const std::string path = scratch_dir("bad-input-instr-file") + "/instructions.txt";
  write_file_atomic(path, std::string("# only a comment\n\n   \n"));
  expect_user_error([&] { frontend::read_instruction_file(path); }, {path.c_str(), "no instructions"});
}

// ---------------------------------------------------------------------------------------
// The command line: exit status exactly 2 and "glider: error: <message>" on stderr.
// ---------------------------------------------------------------------------------------

struct CliResult {
  int status = -1;  // exit status; 128 + signal when the shell reports a killed child
  std::string err;
};

std::string sh_quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

CliResult run_glider(const std::string& args, const std::string& dir) {
  const std::string err = dir + "/stderr.txt";
  const std::string cmd = sh_quote(GLIDER_BINARY) + " " + args + " >" + sh_quote(dir + "/stdout.txt") + " 2>" + sh_quote(err);
  const int rc = std::system(cmd.c_str());
  CliResult r;
  r.status = WIFEXITED(rc) ? WEXITSTATUS(rc) : 128 + WTERMSIG(rc);
  std::error_code ec;
  if (fs::exists(err, ec)) r.err = read_text_file(err, 1 << 20);
  return r;
}

// Expects exit status 2 (a UserError or a bad option, never 3 or a signal) and stderr
// containing every part.
void expect_cli_error(const CliResult& r, std::initializer_list<const char*> parts) {
  EXPECT_EQ(r.status, 2) << "stderr: " << r.err;
  for (const char* p : parts) EXPECT_NE(r.err.find(p), std::string::npos) << "stderr lacks \"" << p << "\": " << r.err;
}

// A model directory and a PNG of its input size, made once per test process.
struct CliModel {
  std::string dir, model, png;
};

const CliModel& cli_model() {
  static const CliModel m = [] {
    CliModel out;
    out.dir = scratch_dir("bad-input-cli-model");
    frontend::write_model(small_paper_model(), out.dir);
    out.model = out.dir + "/model.json";
    out.png = out.dir + "/frame.png";
    const CliResult r = run_glider("make-image " + sh_quote(out.model) + " -o " + sh_quote(out.png), out.dir);
    EXPECT_EQ(r.status, 0) << r.err;
    return out;
  }();
  return m;
}

TEST(BadInputCli, ValidModelRunsAndInspects) {
  const std::string dir = scratch_dir("bad-input-cli-ok");
  const CliModel& m = cli_model();
  EXPECT_EQ(run_glider("inspect " + sh_quote(m.model), dir).status, 0);
  const CliResult r = run_glider(
      "run " + sh_quote(m.model) + " --instruction 'fly to the red sphere' --image " + sh_quote(m.png), dir);
  EXPECT_EQ(r.status, 0) << r.err;
}

TEST(BadInputCli, InspectMissingModel) {
  const std::string dir = scratch_dir("bad-input-cli-missing");
  expect_cli_error(run_glider("inspect " + sh_quote(dir + "/missing.json"), dir),
                   {"glider: error: ", "missing.json", "no such file"});
}

TEST(BadInputCli, InspectUnknownExtension) {
  const std::string dir = scratch_dir("bad-input-cli-ext");
  write_file_atomic(dir + "/policy.tflite", std::string("x"));
  expect_cli_error(run_glider("inspect " + sh_quote(dir + "/policy.tflite"), dir),
                   {"glider: error: ", "policy.tflite", "unrecognised model file extension \".tflite\""});
}

TEST(BadInputCli, InspectWrongVersionAndCorruptWeights) {
  json doc = base_doc();
  doc["version"] = 2;
  const std::string v2 = write_variant("cli-v2", doc);
  const std::string dir = fs::path(v2).parent_path().string();
  expect_cli_error(run_glider("inspect " + sh_quote(v2), dir), {"glider: error: ", "model.json", "version 2 is not supported"});

  Weights w = base_weights();
  w["fc1.weight"].f32[7] = kNaN;
  const std::string nan = write_variant("cli-nan", base_doc(), &w);
  expect_cli_error(run_glider("inspect " + sh_quote(nan), dir),
                   {"glider: error: ", "model.safetensors", "tensor \"fc1.weight\"", "element 7 is NaN"});
}

TEST(BadInputCli, RunUndeclaredInstructionListsDeclaredOnes) {
  const std::string dir = scratch_dir("bad-input-cli-undeclared");
  const CliModel& m = cli_model();
  expect_cli_error(
      run_glider("run " + sh_quote(m.model) + " --instruction 'not declared thing' --image " + sh_quote(m.png), dir),
      {"glider: error: ", "instruction \"not declared thing\" is not declared", "\"fly to the red sphere\"",
       "\"aviate towards the red sphere\""});
}

TEST(BadInputCli, RunFreeTextWithUnknownWord) {
  const std::string dir = scratch_dir("bad-input-cli-unknown-word");
  const CliModel& m = cli_model();
  expect_cli_error(run_glider("run " + sh_quote(m.model) + " --any-instruction --instruction 'fly to the purple sphere' --image " +
                                  sh_quote(m.png),
                              dir),
                   {"glider: error: ", "unknown word \"purple\"", "vocabulary"});
}

TEST(BadInputCli, RunWithWrongImage) {
  const std::string dir = scratch_dir("bad-input-cli-image");
  const CliModel& m = cli_model();
  frontend::Image small;
  small.width = 10;
  small.height = 10;
  small.channels = 3;
  small.pixels.assign(10 * 10 * 3, 128);
  const std::string png = dir + "/small.png";
  frontend::write_png(png, small);
  expect_cli_error(
      run_glider("run " + sh_quote(m.model) + " --instruction 'fly to the red sphere' --image " + sh_quote(png), dir),
      {"glider: error: ", "small.png", "image is 10x10", "is 64x48", "resize the image"});

  const std::string not_png = dir + "/text.png";
  write_file_atomic(not_png, std::string("this is not a PNG"));
  expect_cli_error(
      run_glider("run " + sh_quote(m.model) + " --instruction 'fly to the red sphere' --image " + sh_quote(not_png), dir),
      {"glider: error: ", "text.png", "not a readable PNG"});

  expect_cli_error(run_glider("run " + sh_quote(m.model) + " --instruction 'fly to the red sphere' --image " +
                                  sh_quote(dir + "/absent.png"),
                              dir),
                   {"glider: error: ", "absent.png", "no such file"});
}

TEST(BadInputCli, InitModelImageTooSmallNamesTheConv) {
  const std::string dir = scratch_dir("bad-input-cli-init-small");
  expect_cli_error(run_glider("init-model --image 10x10 --arch paper -o " + sh_quote(dir + "/m"), dir),
                   {"glider: error: ", "node \"conv2\" (conv2d)", "does not fit", "larger image"});
  expect_cli_error(run_glider("init-model --image 4x4 --arch paper -o " + sh_quote(dir + "/m"), dir),
                   {"glider: error: ", "node \"conv1\" (conv2d)", "does not fit"});
  EXPECT_FALSE(fs::exists(dir + "/m/model.json"));
}

TEST(BadInputCli, InitModelBadOptions) {
  const std::string dir = scratch_dir("bad-input-cli-init-opts");
  expect_cli_error(run_glider("init-model --image 64 -o " + sh_quote(dir + "/m"), dir),
                   {"glider: error: ", "--image \"64\"", "WIDTHxHEIGHT"});
  expect_cli_error(run_glider("init-model --image -5x10 -o " + sh_quote(dir + "/m"), dir), {"WIDTHxHEIGHT"});
  expect_cli_error(run_glider("init-model --arch resnet -o " + sh_quote(dir + "/m"), dir), {"resnet"});
  expect_cli_error(run_glider("init-model --instructions " + sh_quote(dir + "/none.txt") + " -o " + sh_quote(dir + "/m"), dir),
                   {"glider: error: ", "none.txt", "no such file"});
}

TEST(BadInputCli, InitModelNegativeWordDim) {
  const std::string dir = scratch_dir("bad-input-cli-word-dim");
  expect_cli_error(run_glider("init-model --word-dim -1 -o " + sh_quote(dir + "/m"), dir), {"glider: error: ", "word-dim"});
}

TEST(BadInputCli, CompileUnknownTargetOrQuant) {
  const std::string dir = scratch_dir("bad-input-cli-compile");
  const CliModel& m = cli_model();
  expect_cli_error(run_glider("compile " + sh_quote(m.model) + " --target nope -o " + sh_quote(dir + "/out"), dir),
                   {"glider: error: ", "unknown target \"nope\"", "the targets are x86"});
  expect_cli_error(run_glider("compile " + sh_quote(m.model) + " --quant int3 -o " + sh_quote(dir + "/out"), dir),
                   {"glider: error: ", "--quant \"int3\"", "use --quant float"});
  EXPECT_FALSE(fs::exists(dir + "/out"));
}

TEST(BadInputCli, UnknownCommandIsNamed) {
  const std::string dir = scratch_dir("bad-input-cli-command");
  const CliResult r = run_glider("frobnicate", dir);
  EXPECT_EQ(r.status, 2) << r.err;  // the exit status is right already
  expect_cli_error(r, {"frobnicate", "init-model", "compile"});
}

TEST(BadInputCli, UnknownOptionOrValue) {
  const std::string dir = scratch_dir("bad-input-cli-args");
  expect_cli_error(run_glider("inspect " + sh_quote(cli_model().model) + " --bogus", dir), {"--bogus"});
  expect_cli_error(run_glider("inspect " + sh_quote(cli_model().model) + " --fold sometimes", dir), {"sometimes"});
  expect_cli_error(run_glider("run " + sh_quote(cli_model().model), dir), {"--instruction"});
}

}  // namespace
}  // namespace glider
