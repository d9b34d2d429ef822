// Target descriptions, the cost model, the tuners (nlopt against the exhaustive optimum),
// the tile pass and its verifier, the memory plan and the tiles file.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "frontend/architectures.h"
#include "frontend/image_io.h"
#include "frontend/target_desc.h"
#include "ir/support.h"
#include "passes/pipeline.h"
#include "tests/unit/test_util.h"
#include "tools/glider/tiles_file.h"

namespace glider {
namespace {

using ir::TiledKind;
using passes::LayerShape;
using passes::TunerKind;

std::string gap8_text() { return read_text_file(testing::source_path("targets/gap8.json"), 1 << 20); }
ir::Target gap8() { return frontend::parse_target(gap8_text(), "gap8.json"); }

ir::Target edited(const std::function<void(nlohmann::json&)>& edit) {
  nlohmann::json j = nlohmann::json::parse(gap8_text());
  edit(j);
  return frontend::parse_target(j.dump(), "t.json");
}

ir::Graph quantized(const ir::Graph& g) {
  passes::PipelineOptions p;
  p.quantize.enabled = true;
  for (int i = 0; i < 2; ++i) p.quantize.calibration.push_back(frontend::random_image(g.inputs[0], 9 + i));
  return passes::run_pipeline(g, p);
}

ir::Graph minigrid(int w, int h) {
  frontend::ArchOptions o;
  o.arch = "minigrid";
  o.image_width = w;
  o.image_height = h;
  o.text_dim = 32;
  return frontend::make_model(o);
}

TEST(Target, Gap8ReadsWithSources) {
  const ir::Target t = gap8();
  EXPECT_EQ(t.cores, 8);
  EXPECT_EQ(t.l1_bytes, 65536);
  EXPECT_TRUE(t.dma_blocking);
  EXPECT_EQ(t.l1_budget(), 65536 - (2048 + 7 * 1024) - 4096);  // the SDK's default stacks
  EXPECT_GT(t.l2_budget(5), 400000);
  EXPECT_NE(t.sources.at("dma.overlap").find("DORY"), std::string::npos);
  for (const auto& [field, source] : t.sources) EXPECT_FALSE(source.empty()) << field;
}

TEST(Target, ValidatorNamesTheField) {
  testing::expect_user_error([] { edited([](nlohmann::json& j) { j["memory"]["l1"]["bytes"]["value"] = 0; }); },
                             {"t.json", "memory.l1.bytes", "outside"});
  testing::expect_user_error([] { edited([](nlohmann::json& j) { j["cores"]["source"] = ""; }); },
                             {"t.json", "'cores'", "non-empty source"});
  testing::expect_user_error([] { edited([](nlohmann::json& j) { j["dma"].erase("l2_l1"); }); },
                             {"dma.l2_l1.bytes_per_cycle", "missing"});
  testing::expect_user_error([] { edited([](nlohmann::json& j) { j["dma"]["overlap"]["value"] = "sometimes"; }); },
                             {"dma.overlap", "blocking"});
  testing::expect_user_error([] { edited([](nlohmann::json& j) { j["memory"]["l2"]["runtime_bytes"]["value"] = 600000; }); },
                             {"L2 leaves", "memory.l2"});
  testing::expect_user_error([] { frontend::parse_target("{\"format\": \"glider-model\"}", "x.json"); },
                             {"x.json", "not a glider target"});
}

TEST(CostModel, OneTileMovesEachByteOnce) {
  LayerShape l;
  l.name = "c";
  l.kind = TiledKind::Conv;
  l.in_h = 10, l.in_w = 12, l.in_c = 3, l.out_h = 8, l.out_w = 10, l.out_c = 4, l.kh = 3, l.kw = 3;
  l.channel_bytes = 12;
  const ir::Target t = gap8();
  const passes::Tiling whole = passes::max_tiling(l);
  const passes::LayerCost c = passes::layer_cost(l, whole, t);
  EXPECT_EQ(c.tiles, 1);
  EXPECT_EQ(c.l2_to_l1_bytes, l.input_bytes() + l.weight_bytes());
  EXPECT_EQ(c.l1_to_l2_bytes, l.output_bytes());
  // Blocking: no double buffers; each core's im2col scratch holds two 3x3x3 windows.
  EXPECT_EQ(c.l1_bytes, l.input_bytes() + l.weight_bytes() + l.output_bytes() + t.cores * glider_gap8_im2col_bytes(3, 3, 3));
  // Two row tiles re-read the halo rows: (4 rows + 2) x 2 tiles = 12 input rows of 10.
  passes::Tiling half = whole;
  half.rows = 4;
  EXPECT_EQ(passes::layer_cost(l, half, t).l2_to_l1_bytes, 12 * 12 * 3 + l.weight_bytes());
  EXPECT_GT(passes::layer_cost(l, half, t).total_cycles, c.total_cycles);
  // Overlapped DMA double-buffers what changes between tiles.
  const ir::Target db = edited([](nlohmann::json& j) { j["dma"]["overlap"]["value"] = "double_buffered"; });
  EXPECT_GT(passes::l1_footprint(l, half, db), passes::l1_footprint(l, half, t));
}

TEST(Tuners, NloptWithinTwoPercentOfExhaustiveOnSmallLayers) {
  const ir::Target t = gap8();
  std::vector<LayerShape> layers;
  for (const ir::Graph& g : {quantized(testing::small_paper_model()), quantized(minigrid(64, 48)), quantized(minigrid(56, 56))}) {
    for (const ir::Node& n : g.nodes) {
      if (auto l = passes::layer_shape(g, n)) layers.push_back(*l);
    }
  }
  ASSERT_GE(layers.size(), 12u);
  for (const LayerShape& l : layers) {
    const auto nl = passes::tune_layer(l, t, TunerKind::NLopt);
    const auto ex = passes::tune_layer(l, t, TunerKind::Exhaustive);
    const auto he = passes::tune_layer(l, t, TunerKind::Heuristic);
    EXPECT_TRUE(nl.cost.fits && ex.cost.fits && he.cost.fits) << l.name;
    EXPECT_LE(nl.cost.total_cycles, 1.02 * ex.cost.total_cycles) << l.name;
    EXPECT_LE(ex.cost.total_cycles, nl.cost.total_cycles) << l.name << ": exhaustive is the optimum";
    EXPECT_LE(ex.cost.total_cycles, he.cost.total_cycles) << l.name;
  }
}

TEST(TilePass, VerifierAcceptsEveryTunedModel) {
  const ir::Target t = gap8();
  for (const ir::Graph& g : {quantized(testing::small_paper_model()), quantized(minigrid(56, 56)), quantized(minigrid(64, 48))}) {
    passes::TileOptions o;
    o.target = &t;
    std::vector<passes::LayerTuning> rows;
    o.report = &rows;
    const ir::Graph tiled = passes::tile(g, o);
    passes::verify_tiling(tiled, t);
    EXPECT_FALSE(rows.empty());
    for (const ir::Node& n : tiled.nodes) {
      if (passes::layer_shape(tiled, n)) {
        EXPECT_TRUE(passes::tiling_of(n).has_value()) << n.name;
      }
    }
  }
}

TEST(TilePass, VerifierRejectsTilesThatDoNotFit) {
  const ir::Target t = gap8();
  passes::TileOptions o;
  o.target = &t;
  ir::Graph tiled = passes::tile(quantized(testing::small_paper_model()), o);
  for (ir::Node& n : tiled.nodes) {
    if (n.name == "fc1") n.attrs["tile"] = {1, n.attrs["tile"][1] * 4, 512, 0, 1};
  }
  testing::expect_user_error([&] { passes::verify_tiling(tiled, t); }, {"fc1", "bytes of L1", "budget"});
}

TEST(TilePass, TinyL1GetsAClearError) {
  // L1 budget 1100 bytes: conv3's smallest tile (a 3x3x64 window and its weights, each buffer
  // 4-byte aligned as emitted) needs more.
  const ir::Target tiny = edited([](nlohmann::json& j) {
    j["memory"]["l1"]["bytes"]["value"] = 1100;
    j["memory"]["l1"]["master_stack_bytes"]["value"] = 0;
    j["memory"]["l1"]["worker_stack_bytes"]["value"] = 0;
    j["memory"]["l1"]["reserved_bytes"]["value"] = 0;
  });
  passes::TileOptions o;
  o.target = &tiny;
  const ir::Graph g = quantized(testing::small_paper_model());
  testing::expect_user_error([&] { passes::tile(g, o); },
                             {"layer \"conv3\" cannot be tiled", "smallest tiles need 1168 bytes", "the budget is 1100"});
}

TEST(PlanMemory, ReusesL2AndSpillsBigWeights) {
  const ir::Target t = gap8();
  const ir::Graph small = quantized(testing::small_paper_model());
  const passes::MemoryPlan p = passes::plan_memory(small, t);
  int64_t all = 0;
  for (const auto& [name, pl] : p.tensors) all += pl.level == "l2" && name.find(".weights") == std::string::npos ? pl.bytes : 0;
  EXPECT_LT(p.l2_activation_peak, all) << "liveness should let activations share L2";
  EXPECT_GE(p.l2_activation_peak, p.l2_live_peak);
  EXPECT_EQ(p.l3_bytes + p.flash_bytes, 0);  // 64x48 fits in L2

  frontend::ArchOptions big;
  big.image_width = 259;
  big.image_height = 195;
  const passes::MemoryPlan q = passes::plan_memory(quantized(frontend::make_model(big)), t);
  EXPECT_NE(q.tensors.at("fc1.weights").level, "l2");  // ~18 MB of int8 weights
  EXPECT_EQ(q.tensors.at("conv1.weights").level, "l2");
  EXPECT_LE(q.l2_total, q.l2_budget);
}

TEST(TilesFile, RoundTripsAndRejectsBadFiles) {
  const ir::Target t = gap8();
  const ir::Graph g = quantized(testing::small_paper_model());
  passes::TileOptions o;
  o.target = &t;
  std::vector<passes::LayerTuning> rows;
  o.report = &rows;
  passes::tile(g, o);
  const std::string dir = testing::scratch_dir("tiles");
  tools::write_tiles(dir + "/t.json", rows, "gap8", "nlopt", g.name, "h");
  const auto read = tools::read_tiles(dir + "/t.json", g);
  ASSERT_EQ(read.size(), rows.size());
  for (const auto& r : rows) EXPECT_TRUE(read.at(r.layer.name) == r.result.tiling) << r.layer.name;
  // Reused as fixed tiles, they give the same tiled graph.
  passes::TileOptions fixed = o;
  fixed.fixed = read;
  fixed.report = nullptr;
  EXPECT_EQ(passes::tile(g, fixed).nodes[0].attrs, passes::tile(g, o).nodes[0].attrs);

  write_file_atomic(dir + "/bad.json", std::string(R"({"format":"glider-tiles","version":1,"layers":[{"name":"conv9","tile":[1,1,1]}]})"));
  testing::expect_user_error([&] { tools::read_tiles(dir + "/bad.json", g); }, {"bad.json", "no layer \"conv9\""});
  write_file_atomic(dir + "/bad.json", std::string(R"({"format":"glider-tiles","version":1,"layers":[{"name":"fc1","tile":[1,0,1]}]})"));
  testing::expect_user_error([&] { tools::read_tiles(dir + "/bad.json", g); }, {"layers[0]'.tile[1]", "1..2^20"});
  fixed.fixed = {{"fc1", passes::Tiling{1, 512, 512, passes::LoopOrder::WeightsOuter, passes::CoreSplit::Rows}}};
  testing::expect_user_error([&] { passes::tile(g, fixed); }, {"tiles for \"fc1\"", "bytes of L1", "re-run glider tune"});
}

}  // namespace
}  // namespace glider
