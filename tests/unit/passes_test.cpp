// Pass tests, two kinds:
//  - IR text in, IR text out: tests/passes/tiny*.ir, run through one pass each and
//    compared with the expected file (GLIDER_UPDATE_EXPECTED=1 rewrites them; review the
//    diff before committing);
//  - numerical: the interpreter before vs after each pass, on random images, for every
//    declared instruction, max |diff| <= 1e-5.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <sstream>

#include "frontend/architectures.h"
#include "frontend/image_io.h"
#include "frontend/native/model_io.h"
#include "ir/analysis.h"
#include "ir/interpreter.h"
#include "ir/parser.h"
#include "ir/printer.h"
#include "ir/support.h"
#include "ir/verifier.h"
#include "passes/pipeline.h"
#include "tests/unit/test_util.h"

namespace glider {
namespace {

using passes::FoldPolicy;

ir::Graph read_ir(const std::string& rel) {
  const std::string path = testing::source_path(rel);
  return ir::parse_graph(read_text_file(path, 1 << 24), path);
}

// Runs `pass` on `input` and compares the printed result with `expected`.
template <typename Pass>
void check_text(const std::string& input, const std::string& expected, Pass pass) {
  const ir::Graph in = read_ir(input);
  std::string why_not;
  const ir::Graph out = pass(in, &why_not);
  EXPECT_EQ(why_not, "") << "the pass declined";
  ir::verify(out);
  ir::PrintOptions p;
  p.inline_limit = 64;
  const std::string got = ir::print_graph(out, p);
  const std::string path = testing::source_path(expected);
  if (std::getenv("GLIDER_UPDATE_EXPECTED")) write_file_atomic(path, got);
  EXPECT_EQ(got, read_text_file(path, 1 << 24))
      << "IR after the pass differs from " << expected << " (GLIDER_UPDATE_EXPECTED=1 rewrites it; review the diff)";
}

TEST(PassText, PruneOutputs) {
  check_text("tests/passes/tiny.ir", "tests/passes/tiny.prune_outputs.ir",
             [](const ir::Graph& g, std::string* w) { return passes::prune_outputs(g, {}, w); });
}

TEST(PassText, GruToVectorMap) {
  check_text("tests/passes/tiny.prune_outputs.ir", "tests/passes/tiny.gru_to_vector_map.ir",
             [](const ir::Graph& g, std::string* w) { return passes::gru_to_vector_map(g, {}, w); });
}

TEST(PassText, FoldVectorMapIntoFc) {
  check_text("tests/passes/tiny.gru_to_vector_map.ir", "tests/passes/tiny.fold_vector_map_into_fc.ir",
             [](const ir::Graph& g, std::string* w) { return passes::fold_vector_map_into_fc(g, {}, w); });
}

TEST(PassText, Fuse) {
  check_text("tests/passes/tiny.fold_vector_map_into_fc.ir", "tests/passes/tiny.fuse.ir",
             [](const ir::Graph& g, std::string* w) { return passes::fuse(g, {}, w); });
}

// ---- numerical equivalence ----

double max_diff_all(const ir::Graph& before, const ir::Graph& after, int images) {
  const ir::Input* image_in = before.find_input_of_kind(ir::InputKind::Image);
  double worst = 0;
  for (int i = 0; i < images; ++i) {
    const std::vector<uint8_t> image = frontend::random_image(*image_in, 100 + static_cast<uint64_t>(i));
    for (size_t k = 0; k < before.instructions.size(); ++k) {
      const ir::Values a = ir::evaluate(before, ir::make_feeds(before, image, static_cast<int>(k)), {"logits"});
      const ir::Values b = ir::evaluate(after, ir::make_feeds(after, image, static_cast<int>(k)), {"logits"});
      const auto& x = a.at("logits").f32;
      const auto& y = b.at("logits").f32;
      EXPECT_EQ(x.size(), y.size());
      for (size_t j = 0; j < x.size() && j < y.size(); ++j) worst = std::max(worst, double(std::fabs(x[j] - y[j])));
    }
  }
  return worst;
}

std::vector<ir::Graph> models() {
  std::vector<ir::Graph> out;
  out.push_back(frontend::read_model(testing::source_path("tests/golden/torch_small/model.json")));
  out.push_back(read_ir("tests/passes/tiny.ir"));
  out.push_back(testing::small_paper_model());
  frontend::ArchOptions mg;
  mg.arch = "minigrid";
  mg.image_width = mg.image_height = 56;
  mg.text_dim = 32;
  out.push_back(frontend::make_model(mg));
  return out;
}

TEST(PassNumeric, EachPassPreservesLogits) {
  for (const ir::Graph& g : models()) {
    SCOPED_TRACE(g.name);
    const ir::Graph pruned = passes::prune_outputs(g, {});
    EXPECT_LE(max_diff_all(g, pruned, 3), 1e-5);
    const ir::Graph mapped = passes::gru_to_vector_map(pruned, {});
    EXPECT_LE(max_diff_all(pruned, mapped, 3), 1e-5);
    const ir::Graph folded = passes::fold_vector_map_into_fc(mapped, {});
    EXPECT_LE(max_diff_all(mapped, folded, 3), 1e-5);
    std::string why;
    const ir::Graph fused = passes::fuse(folded, {}, &why);
    EXPECT_EQ(why, "");
    EXPECT_LT(fused.nodes.size(), folded.nodes.size());
    EXPECT_LE(max_diff_all(folded, fused, 3), 1e-5);
  }
}

TEST(PassNumeric, PipelineRemovesTheTextBranch) {
  for (const ir::Graph& g : models()) {
    SCOPED_TRACE(g.name);
    const ir::Graph d = passes::run_pipeline(g, {});
    for (const ir::Node& n : d.nodes) {
      EXPECT_NE(n.op, ir::OpKind::Embedding);
      EXPECT_NE(n.op, ir::OpKind::Gru);
      EXPECT_NE(n.op, ir::OpKind::VectorMap) << "the fold should have absorbed the vector map";
    }
    EXPECT_EQ(d.find_input_of_kind(ir::InputKind::Tokens), nullptr);
    EXPECT_NE(d.find_input_of_kind(ir::InputKind::InstructionId), nullptr);
    EXPECT_GT(ir::analyze(g).text_macs, 0);
    EXPECT_EQ(ir::analyze(d).text_macs, 0);
    EXPECT_EQ(d.outputs.size(), 1u);
    EXPECT_LE(max_diff_all(g, d, 2), 1e-5);
  }
}

ir::Graph many_instruction_model() {
  frontend::ArchOptions o;
  o.arch = "paper";
  o.image_width = 64;
  o.image_height = 48;
  o.text_dim = 16;
  for (const char* verb : {"fly to", "go to", "reach", "find", "approach"}) {
    for (const char* c : {"red", "green", "blue", "yellow"}) o.instructions.push_back(std::string(verb) + " the " + c + " sphere");
  }
  return frontend::make_model(o);  // 20 instructions x FC1 512 > 512 x 16 + 20 x 16
}

TEST(PassFold, CostPolicyDeclinesWhenTheTableWouldGrow) {
  const ir::Graph mapped = passes::gru_to_vector_map(passes::prune_outputs(many_instruction_model(), {}), {});
  std::string why;
  const ir::Graph kept = passes::fold_vector_map_into_fc(mapped, {FoldPolicy::Cost}, &why);
  EXPECT_NE(why.find("larger"), std::string::npos) << why;
  EXPECT_NE(kept.find_node("fc1"), nullptr);
  EXPECT_EQ(kept.find_node("fc1")->op, ir::OpKind::Dense);

  why.clear();
  const ir::Graph folded = passes::fold_vector_map_into_fc(mapped, {FoldPolicy::Always}, &why);
  EXPECT_EQ(why, "");
  EXPECT_EQ(folded.find_node("fc1")->op, ir::OpKind::DenseBiasTable);
  EXPECT_LE(max_diff_all(mapped, folded, 1), 1e-5);
}

TEST(PassFold, NeverPolicyLeavesTheGraph) {
  const ir::Graph mapped = passes::gru_to_vector_map(passes::prune_outputs(testing::small_paper_model(), {}), {});
  std::string why;
  passes::fold_vector_map_into_fc(mapped, {FoldPolicy::Never}, &why);
  EXPECT_NE(why.find("disabled"), std::string::npos);
}

TEST(PassVectorMap, NeedsDeclaredInstructions) {
  ir::Graph g = testing::small_paper_model();
  g.instructions.clear();
  testing::expect_user_error([&] { passes::gru_to_vector_map(g, {}); }, {"declares no instructions", "gru"});
}

// Found by mutating the fixture's weights: finite but huge weights overflow the GRU.
TEST(PassVectorMap, OverflowingWeightsAreAUserError) {
  ir::Graph g = testing::small_paper_model();
  for (float& v : g.constants.at("gru.w_ih").f32) v = 3e38f;
  testing::expect_user_error([&] { passes::run_pipeline(g, {}); }, {"gru_to_vector_map", "non-finite", "\"gru\""});
}

TEST(PassVectorMap, DeclinesWithoutAGru) {
  const ir::Graph d = passes::run_pipeline(testing::small_paper_model(), {});
  std::string why;
  passes::gru_to_vector_map(d, {}, &why);
  EXPECT_NE(why.find("no GRU"), std::string::npos);
}

TEST(PassPrune, KeepsOnlyDeployedOutputsAndFailsWithoutOne) {
  ir::Graph g = testing::small_paper_model();
  const ir::Graph p = passes::prune_outputs(g, {});
  EXPECT_EQ(p.find_node("value"), nullptr);
  EXPECT_EQ(p.find_constant("value.weight"), nullptr);
  g.outputs = {{"value", "value"}};
  testing::expect_user_error([&] { passes::prune_outputs(g, {}); }, {"action_logits"});
}

TEST(Pipeline, PrintAfterAllLogsEachChangedPass) {
  passes::PipelineOptions o;
  std::ostringstream log;
  o.print_after_all = true;
  o.log = &log;
  passes::run_pipeline(read_ir("tests/passes/tiny.ir"), o);
  for (const char* p : {"IR after prune_outputs", "IR after gru_to_vector_map", "IR after fold_vector_map_into_fc",
                        "IR after fuse"}) {
    EXPECT_NE(log.str().find(p), std::string::npos) << p;
  }
}

TEST(Pipeline, UnknownPrintAfterPassIsAUserError) {
  passes::PipelineOptions o;
  o.print_after = {"quantise"};
  testing::expect_user_error([&] { passes::run_pipeline(read_ir("tests/passes/tiny.ir"), o); },
                             {"unknown pass", "prune_outputs"});
}

}  // namespace
}  // namespace glider
