// The sparsify pass and the compressed-row format (passes/sparsify.h).
#include <gtest/gtest.h>

#include <cmath>

#include "frontend/load.h"
#include "ir/ops.h"
#include "passes/pipeline.h"
#include "passes/sparsify.h"
#include "tests/unit/test_util.h"

namespace glider {
namespace {

using testing::expect_user_error;

// The paper model through the passes up to (and including) sparsify, in float.
ir::Graph pruned(const ir::Graph& model, const std::string& density) {
  passes::PipelineOptions o;
  o.sparsify = passes::parse_fc_density(density);
  return passes::run_pipeline(model, o);
}

TEST(Sparsify, KeepsTheLargestWeightsAtTheRequestedDensity) {
  const ir::Graph model = testing::small_paper_model();
  const ir::Graph dense = passes::run_pipeline(model, passes::PipelineOptions{});
  for (double d : {0.5, 0.25, 0.1}) {
    const ir::Graph g = pruned(model, std::to_string(d));
    const ir::Node* fc1 = g.find_node("fc1");
    ASSERT_NE(fc1, nullptr);
    EXPECT_EQ(ir::attr_or(*fc1, "sparse", {0})[0], 1);
    const ir::Tensor& w = *g.find_constant(fc1->inputs[1]);
    const ir::Tensor& w0 = *dense.find_constant(fc1->inputs[1]);
    int64_t nnz = 0;
    float min_kept = INFINITY, max_dropped = 0;
    for (size_t i = 0; i < w.f32.size(); ++i) {
      if (w.f32[i] != 0.0f) {
        ++nnz;
        EXPECT_EQ(w.f32[i], w0.f32[i]);  // kept weights are unchanged
        min_kept = std::min(min_kept, std::fabs(w0.f32[i]));
      } else {
        max_dropped = std::max(max_dropped, std::fabs(w0.f32[i]));
      }
    }
    EXPECT_EQ(nnz, std::llround(d * static_cast<double>(w.f32.size())));
    EXPECT_GE(min_kept, max_dropped);
    // The heads stay dense unless named.
    const ir::Node* head = g.find_node(g.outputs[0].name);
    EXPECT_EQ(ir::attr_or(*head, "sparse", {0})[0], 0);
  }
  const ir::Graph named = pruned(model, "logits=0.5");
  EXPECT_EQ(ir::attr_or(*named.find_node("logits"), "sparse", {0})[0], 1);
  EXPECT_EQ(ir::attr_or(*named.find_node("fc1"), "sparse", {0})[0], 0);
}

TEST(Sparsify, CompressedRowsRoundTrip) {
  ir::Tensor w = ir::Tensor::zeros(ir::DType::I8, {5, 300});
  for (size_t i = 0; i < w.i8.size(); ++i) w.i8[i] = (i * 7919) % 5 == 0 ? static_cast<int8_t>(int(i % 255) - 127) : 0;
  w.i8[0] = 0;  // an empty first element; row 3 left entirely empty:
  for (int c = 0; c < 300; ++c) w.i8[3 * 300 + c] = 0;
  const passes::CsrI8 csr = passes::compress_rows_i8(w, "test");
  ASSERT_EQ(csr.row_ptr.size(), 6u);
  EXPECT_EQ(csr.row_ptr[3], csr.row_ptr[4]);
  std::vector<int8_t> back(w.i8.size(), 0);
  for (int64_t r = 0; r < 5; ++r)
    for (int32_t j = csr.row_ptr[r]; j < csr.row_ptr[r + 1]; ++j) {
      if (j > csr.row_ptr[r]) {
        EXPECT_LT(csr.col[j - 1], csr.col[j]);  // ascending columns
      }
      EXPECT_NE(csr.val[j], 0);
      back[static_cast<size_t>(r * 300 + csr.col[j])] = csr.val[j];
    }
  EXPECT_EQ(back, w.i8);
  EXPECT_EQ(csr.bytes(), csr.nnz() * 3 + 6 * 4);
}

TEST(Sparsify, BadDensitiesAreClearErrors) {
  expect_user_error([] { passes::parse_fc_density("0"); }, {"--fc-density \"0\"", "(0, 1]"});
  expect_user_error([] { passes::parse_fc_density("quarter"); }, {"a density is a number"});
  expect_user_error([] { passes::parse_fc_density("fc1="); }, {"a density is a number"});
  expect_user_error([] { passes::parse_fc_density("=0.5"); }, {"LAYER=DENSITY"});
  const ir::Graph model = testing::small_paper_model();
  expect_user_error([&] { pruned(model, "conv1=0.5"); }, {"\"conv1\"", "not a dense layer"});
  expect_user_error([&] { pruned(model, "nothere=0.5"); }, {"\"nothere\"", "not a dense layer"});
}

}  // namespace
}  // namespace glider
