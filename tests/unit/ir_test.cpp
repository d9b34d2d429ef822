// The IR: registry, printer/parser round trip, parse errors, verifier, interpreter basics.
#include <gtest/gtest.h>

#include "frontend/native/model_io.h"
#include "ir/interpreter.h"
#include "ir/ops.h"
#include "ir/parser.h"
#include "ir/printer.h"
#include "ir/support.h"
#include "ir/verifier.h"
#include "tests/unit/test_util.h"

namespace glider {
namespace {

TEST(OpRegistry, NamesRoundTrip) {
  for (int i = 0; i < ir::kNumOps; ++i) {
    const auto kind = static_cast<ir::OpKind>(i);
    EXPECT_EQ(ir::op_info(kind).kind, kind);
    EXPECT_EQ(ir::parse_op(ir::op_name(kind)), kind);
  }
  EXPECT_FALSE(ir::parse_op("conv3d").has_value());
}

TEST(Printer, RoundTripsWithData) {
  const ir::Graph g = frontend::read_model(testing::source_path("tests/golden/torch_small/model.json"));
  ir::PrintOptions p;
  p.inline_limit = 1 << 20;
  const std::string text = ir::print_graph(g, p);
  const ir::Graph back = ir::parse_graph(text, "roundtrip");
  EXPECT_EQ(ir::print_graph(back, p), text);
  // Data survives exactly: the interpreter agrees bit for bit.
  const std::vector<uint8_t> image(12 * 16 * 3, 77);
  const auto a = ir::evaluate(g, ir::make_feeds(g, image, 1)).at("logits").f32;
  const auto b = ir::evaluate(back, ir::make_feeds(back, image, 1)).at("logits").f32;
  EXPECT_EQ(a, b);
}

TEST(Printer, ElidesLargeConstantsWithAHash) {
  const ir::Graph g = testing::small_paper_model();
  const std::string text = ir::print_graph(g);
  EXPECT_NE(text.find("const fc1.weight : f32[512,528] = elided \"fnv1a64:"), std::string::npos);
  const ir::Graph back = ir::parse_graph(text);
  EXPECT_TRUE(back.find_constant("fc1.weight")->elided);
  testing::expect_user_error([&] { ir::evaluate(back, ir::make_feeds(back, std::vector<uint8_t>(64 * 48 * 3), 0)); },
                             {"elided"});
}

TEST(Printer, IsDeterministic) {
  EXPECT_EQ(ir::print_graph(testing::small_paper_model(5)), ir::print_graph(testing::small_paper_model(5)));
  EXPECT_NE(ir::print_graph(testing::small_paper_model(5), {0}), ir::print_graph(testing::small_paper_model(6), {0}));
}

TEST(Parser, ReportsLineAndExpectation) {
  testing::expect_user_error([] { ir::parse_graph("graph \"g\"\ninput image : u9[1,1,1] image\n", "t.ir"); },
                             {"t.ir:2", "unknown dtype", "u9"});
  testing::expect_user_error([] { ir::parse_graph("input x : f32[1] image\n", "t.ir"); }, {"t.ir:1", "graph"});
  testing::expect_user_error(
      [] { ir::parse_graph("graph \"g\"\ninput image : u8[2,2,1] image\nr = relu(image) : f32[2,2,2]\noutput r action_logits\n", "t.ir"); },
      {"t.ir:3", "declared f32[2,2,2]", "f32[2,2,1]"});
  testing::expect_user_error([] { ir::parse_graph("graph \"g\"\nconst c : f32[3] = [1, 2]\n", "t.ir"); },
                             {"t.ir:2", "lists 2 values", "holds 3"});
  testing::expect_user_error([] { ir::parse_graph("graph \"g\"\nconst c : f32[1] = [nan]\n", "t.ir"); },
                             {"t.ir:2", "expected a number"});
}

TEST(Verifier, DanglingEdgeAndCycle) {
  const std::string head = "graph \"g\"\ninput image : u8[2,2,1] image scale=1\n";
  testing::expect_user_error([&] { ir::parse_graph(head + "r = relu(ghost) : f32[2,2,1]\noutput r action_logits\n"); },
                             {"node \"r\"", "\"ghost\"", "dangling"});
  testing::expect_user_error(
      [&] {
        ir::parse_graph(head + "a = relu(b) : f32[2,2,1]\nb = relu(a) : f32[2,2,1]\noutput b action_logits\n");
      },
      {"node \"a\"", "\"b\"", "cycle"});
}

TEST(Verifier, ChecksTypesAfterAPass) {
  ir::Graph g = testing::small_paper_model();
  ir::verify(g);
  g.nodes[2].shape = {1, 2, 3};
  testing::expect_user_error([&] { ir::verify(g); }, {"recorded type", "conv1"});
}

TEST(Interpreter, ImageSizeAndInstructionChecked) {
  const ir::Graph g = testing::small_paper_model();
  testing::expect_user_error([&] { ir::make_feeds(g, std::vector<uint8_t>(10), 0); }, {"10 bytes", "[48,64,3]"});
  testing::expect_user_error([&] { ir::make_feeds(g, std::vector<uint8_t>(64 * 48 * 3), 99); }, {"not declared"});
}

TEST(Interpreter, FreeTextRunsThroughTheGru) {
  const ir::Graph g = testing::small_paper_model();
  const std::vector<uint8_t> image(64 * 48 * 3, 9);
  // A declared instruction given as text equals the same instruction given by id.
  const auto a = ir::evaluate(g, ir::make_feeds_text(g, image, "FLY to the  red sphere")).at("logits").f32;
  const auto b = ir::evaluate(g, ir::make_feeds(g, image, ir::instruction_index(g, "fly to the red sphere"))).at("logits").f32;
  EXPECT_EQ(a, b);
  // An undeclared paraphrase over known words still evaluates, and differs.
  const auto c = ir::evaluate(g, ir::make_feeds_text(g, image, "fly towards the red sphere")).at("logits").f32;
  EXPECT_NE(a, c);
}

TEST(Interpreter, MaxPoolIgnoresPadding) {
  const ir::Graph g = ir::parse_graph(
      "graph \"p\"\ninput image : u8[2,2,1] image scale=1\n"
      "p = maxpool2d(image) {kernel=[2,2], pad=[1,1,1,1], stride=[2,2]} : f32[2,2,1]\noutput p action_logits\n");
  ir::Values feeds;
  ir::Tensor img;
  img.dtype = ir::DType::U8;
  img.shape = {2, 2, 1};
  img.u8 = {1, 2, 3, 4};
  feeds["image"] = img;
  EXPECT_EQ(ir::evaluate(g, feeds).at("p").f32, (std::vector<float>{1, 2, 3, 4}));
}

}  // namespace
}  // namespace glider
