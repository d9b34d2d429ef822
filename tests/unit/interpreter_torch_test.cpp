// The float reference interpreter against PyTorch: the fixture in tests/golden/torch_small
// was made by tests/golden/make_torch_reference.py from an nn.Module (Embedding, GRU,
// convs with padding, maxpool, linear layers) evaluated in float64.
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>

#include "frontend/native/model_io.h"
#include "ir/interpreter.h"
#include "ir/support.h"
#include "passes/pipeline.h"
#include "tests/unit/test_util.h"

namespace glider {
namespace {

constexpr double kTolerance = 1e-5;
const char* const kRegenerate =
    "; if the model format or the script changed, regenerate the fixture with "
    "`/usr/bin/python3 tests/golden/make_torch_reference.py` (needs Debian's python3-torch)";

struct Fixture {
  ir::Graph model;
  nlohmann::json reference;
};

Fixture load_fixture() {
  Fixture f;
  f.model = frontend::read_model(testing::source_path("tests/golden/torch_small/model.json"));
  const std::string text = read_text_file(testing::source_path("tests/golden/torch_small/reference.json"), 1 << 24);
  f.reference = nlohmann::json::parse(text);
  return f;
}

double max_abs_diff(const std::vector<float>& got, const nlohmann::json& want) {
  EXPECT_EQ(got.size(), want.size());
  double d = 0;
  for (size_t i = 0; i < got.size() && i < want.size(); ++i) d = std::max(d, std::fabs(got[i] - want[i].get<double>()));
  return d;
}

TEST(InterpreterTorch, FixtureIsVersioned) {
  const Fixture f = load_fixture();
  ASSERT_EQ(f.reference.value("format", ""), "glider-golden") << kRegenerate;
  ASSERT_EQ(f.reference.value("version", 0), 1) << "reference.json has an unknown version" << kRegenerate;
  EXPECT_EQ(f.reference["cases"].size(), 12u);
}

TEST(InterpreterTorch, MatchesPyTorchForEveryInstructionAndImage) {
  const Fixture f = load_fixture();
  const auto& images = f.reference["images"];
  for (const auto& c : f.reference["cases"]) {
    const int id = c["instruction_id"].get<int>();
    ASSERT_EQ(f.model.instructions.at(static_cast<size_t>(id)), c["instruction"].get<std::string>()) << kRegenerate;
    const std::vector<uint8_t> image = images.at(c["image_index"].get<size_t>()).get<std::vector<uint8_t>>();
    const ir::Values out = ir::evaluate(f.model, ir::make_feeds(f.model, image, id), {"gru", "logits", "value"});
    SCOPED_TRACE("instruction " + c["instruction"].get<std::string>() + ", image " + c["image_index"].dump());
    EXPECT_LE(max_abs_diff(out.at("gru").f32, c["gru_hidden"]), kTolerance) << "GRU state differs" << kRegenerate;
    EXPECT_LE(max_abs_diff(out.at("logits").f32, c["logits"]), kTolerance) << "logits differ" << kRegenerate;
    EXPECT_LE(max_abs_diff(out.at("value").f32, c["value"]), kTolerance) << "value differs" << kRegenerate;
  }
}

// The deployed graph (vector map folded into FC1) still reproduces PyTorch.
TEST(InterpreterTorch, DeployedGraphMatchesPyTorch) {
  const Fixture f = load_fixture();
  const ir::Graph deployed = passes::run_pipeline(f.model, {});
  const auto& images = f.reference["images"];
  for (const auto& c : f.reference["cases"]) {
    const int id = c["instruction_id"].get<int>();
    const std::vector<uint8_t> image = images.at(c["image_index"].get<size_t>()).get<std::vector<uint8_t>>();
    const ir::Values out = ir::evaluate(deployed, ir::make_feeds(deployed, image, id));
    EXPECT_LE(max_abs_diff(out.at("logits").f32, c["logits"]), kTolerance) << kRegenerate;
  }
}

}  // namespace
}  // namespace glider
