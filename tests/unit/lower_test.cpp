// The lowered IR (passes/lower.h, passes/lowered.h): its text form round-trips through the
// parser; the parser names the line of bad input; and, over the paper's 20 models and the
// zoo, the lowered footprints fit the target, the buffers do not overlap, and the cost
// model's bytes per level equal the transfers' totals, which in turn equal an explicit
// walk over every tile of the loop nest.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>

#include "frontend/architectures.h"
#include "frontend/image_io.h"
#include "frontend/load.h"
#include "frontend/target_desc.h"
#include "ir/support.h"
#include "passes/lower.h"
#include "passes/pipeline.h"
#include "tests/unit/test_util.h"

namespace glider {
namespace {

using passes::Axis;
using passes::Level;
using passes::LoweredGraph;
using passes::LoweredLayer;
using passes::Transfer;

ir::Target gap8() {
  return frontend::parse_target(read_text_file(testing::source_path("targets/gap8.json"), 1 << 20), "gap8.json");
}

// The deployed int8 graph, tiled for `target` with the nlopt tuner (what compile emits).
ir::Graph tiled(const ir::Graph& g, const ir::Target& target) {
  passes::PipelineOptions p;
  p.quantize.enabled = true;
  for (int i = 0; i < 2; ++i) p.quantize.calibration.push_back(frontend::random_image(g.inputs[0], 9 + i));
  p.tile.target = &target;
  return passes::run_pipeline(g, p);
}

// Every tile of the layer in loop order: a transfer's issues, pieces and bytes counted one
// tile at a time, with the emitted code's semantics (issue=changed: when the tiles of its
// dependent axes differ from the previous tile's; at=: only on the first/last tile).
// `commands`: the cluster DMA commands within the target's limits (per copy as
// passes::dma_piece_commands says), summed over the walked issues.
passes::TransferTotals walk(const LoweredLayer& y, const Transfer& t, int64_t chunk, const ir::Target* target = nullptr,
                            int64_t* commands = nullptr) {
  struct Tile {
    int64_t size, in_size;
  };
  std::vector<std::vector<Tile>> axis_tiles(y.loops.size());
  for (size_t i = 0; i < y.loops.size(); ++i) {
    for (const passes::TileRun& r : y.loops[i].runs) {
      for (int64_t c = 0; c < r.count; ++c) axis_tiles[i].push_back({r.size, r.in_size});
    }
  }
  passes::TransferTotals s;
  std::vector<size_t> idx(y.loops.size(), 0), last_dep;
  bool first = true;
  for (;;) {
    std::vector<size_t> dep;
    bool selected = true;
    std::map<Axis, Tile> tile;
    for (size_t i = 0; i < y.loops.size(); ++i) {
      const Axis a = y.loops[i].axis;
      tile[a] = axis_tiles[i][idx[i]];
      if (t.deps & (1u << static_cast<int>(a))) dep.push_back(idx[i]);
      if (static_cast<int>(a) == t.at) selected = idx[i] == (t.at_last ? axis_tiles[i].size() - 1 : 0);
    }
    const bool issue = t.issue == passes::Issue::Every ? selected : (first || dep != last_dep);
    if (issue) {
      auto prod = [&](const passes::Extents& list) {
        int64_t p = 1;
        for (const passes::Extent& e : list) p *= e.input ? tile[e.axis].in_size : tile[e.axis].size;
        return p;
      };
      const int64_t pieces = prod(t.pieces), lines = t.lines.empty() ? 1 : prod(t.lines);
      const int64_t bytes = pieces * lines * t.unit * prod(t.line);
      ++s.issues;
      s.pieces += pieces;
      s.lines += pieces * lines;
      s.bytes += bytes;
      s.max_bytes = std::max(s.max_bytes, bytes);
      if (commands && target) {
        *commands += pieces * passes::dma_piece_commands(lines, t.unit * prod(t.line), t.stride, !t.lines.empty(),
                                                          target->dma_max_1d_bytes, target->dma_max_2d_field);
      }
    }
    first = false;
    last_dep = dep;
    int i = static_cast<int>(y.loops.size()) - 1;
    for (; i >= 0; --i) {
      if (++idx[static_cast<size_t>(i)] < axis_tiles[static_cast<size_t>(i)].size()) break;
      idx[static_cast<size_t>(i)] = 0;
    }
    if (i < 0) break;
  }
  if (t.scale != 1.0) {
    s.bytes = std::llround(static_cast<double>(s.bytes) * t.scale);
    s.max_bytes = std::llround(static_cast<double>(s.max_bytes) * t.scale);
  }
  if (t.chunked) s.pieces = s.lines = (s.bytes + chunk - 1) / chunk;
  return s;
}

void check_graph(const std::string& what, const ir::Graph& deployed, const LoweredGraph& lowered, const ir::Target& t) {
  SCOPED_TRACE(what);
  ASSERT_FALSE(lowered.layers.empty());
  EXPECT_LE(lowered.plan.l2_total, lowered.plan.l2_budget) << "L2 plan beyond the budget";
  // What the code allocates in L2: the activation region, the resident weights and the
  // staging buffer of the weights streamed from L3.
  EXPECT_LE(lowered.plan.l2_activation_peak + lowered.plan.l2_weights + lowered.stage_bytes, lowered.plan.l2_budget)
      << "activations " << lowered.plan.l2_activation_peak << " + weights " << lowered.plan.l2_weights << " + staging "
      << lowered.stage_bytes << " (the plan reserved " << lowered.plan.l2_staging << ")";
  // The plan reserves exactly the staging buffer the code allocates (no more, no less).
  EXPECT_EQ(lowered.stage_bytes, lowered.plan.l2_staging);
  for (const LoweredLayer& y : lowered.layers) {
    SCOPED_TRACE(y.name);
    EXPECT_LE(y.l1_bytes, t.l1_budget());
    // Buffers: aligned, inside the footprint, disjoint.
    for (size_t i = 0; i < y.buffers.size(); ++i) {
      const passes::Buffer& b = y.buffers[i];
      EXPECT_EQ(b.offset % 4, 0) << b.name;
      EXPECT_LE(b.end(), y.l1_bytes) << b.name;
      for (size_t j = i + 1; j < y.buffers.size(); ++j) {
        EXPECT_TRUE(b.end() <= y.buffers[j].offset || y.buffers[j].end() <= b.offset) << b.name << " overlaps " << y.buffers[j].name;
      }
    }
    // Bytes per level: the cost model's, the closed-form totals', and a walk over every tile.
    const ir::Node& n = *deployed.find_node(y.name);
    const passes::LayerShape shape = *passes::placed_layer(deployed, n, lowered.plan);
    const passes::LayerCost cost = passes::layer_cost(y, shape, t);
    int64_t bytes[2][3] = {};  // [into L1 / out of L1 (or L3 leg)][level pair]
    int64_t l1_transfers = 0;
    for (const Transfer& x : y.transfers) {
      const passes::TransferTotals closed = passes::transfer_totals(y, x, t.l3_chunk_bytes);
      int64_t commands = 0;
      const passes::TransferTotals walked = walk(y, x, t.l3_chunk_bytes, &t, &commands);
      EXPECT_EQ(closed.issues, walked.issues) << x.tensor;
      EXPECT_EQ(closed.pieces, walked.pieces) << x.tensor;
      EXPECT_EQ(closed.lines, walked.lines) << x.tensor;
      EXPECT_EQ(closed.bytes, walked.bytes) << x.tensor;
      EXPECT_EQ(closed.max_bytes, walked.max_bytes) << x.tensor;
      if (x.to == Level::L1 || x.from == Level::L1) {
        const passes::Buffer* b = y.find_buffer(x.buffer);
        ASSERT_NE(b, nullptr) << x.tensor << " names buffer " << x.buffer;
        EXPECT_LE(walked.max_bytes, b->bytes) << x.tensor << " overflows its buffer";
        bytes[x.to == Level::L1 ? 0 : 1][0] += walked.bytes;
        l1_transfers += commands;
        EXPECT_GE(commands, walked.pieces) << x.tensor;
      } else {
        bytes[x.from == Level::L3 ? 0 : 1][1] += walked.bytes;
      }
    }
    EXPECT_EQ(cost.l2_to_l1_bytes, bytes[0][0]);
    EXPECT_EQ(cost.l1_to_l2_bytes, bytes[1][0]);
    EXPECT_EQ(cost.l3_to_l2_bytes, bytes[0][1]);
    EXPECT_EQ(cost.l2_to_l3_bytes, bytes[1][1]);
    EXPECT_EQ(cost.transfers, l1_transfers);
    EXPECT_EQ(cost.l1_bytes, y.l1_bytes);
    // Each input and output byte moves at least once; weights at least once (pruned: their estimate).
    EXPECT_GE(cost.l1_to_l2_bytes, shape.output_bytes());
  }
  // The text form round-trips.
  const std::string text = passes::print_lowered(lowered);
  EXPECT_EQ(passes::print_lowered(passes::parse_lowered(text, what)), text);
}

TEST(Lower, PaperModelsAndZooFitAndCountEveryByte) {
  const ir::Target t = gap8();
  int checked = 0;
  for (const char* size : {"324x244", "259x195", "194x146", "129x97", "64x48"}) {
    for (int64_t text : {256, 128, 64, 32}) {
      frontend::ArchOptions a;
      a.arch = "paper";
      a.text_dim = text;
      int64_t w = 0, h = 0;
      std::sscanf(size, "%ldx%ld", &w, &h);
      a.image_width = w;
      a.image_height = h;
      const ir::Graph g = tiled(frontend::make_model(a), t);
      check_graph(std::string("paper ") + size + " t" + std::to_string(text), g, passes::lower(g, t), t);
      ++checked;
    }
  }
  for (const auto& entry : std::filesystem::directory_iterator(testing::source_path("models/zoo"))) {
    const std::string model = (entry.path() / "model.json").string();
    if (!std::filesystem::exists(model)) continue;
    const ir::Graph g = tiled(frontend::load_model(model), t);
    check_graph(model, g, passes::lower(g, t), t);
    ++checked;
  }
  EXPECT_GE(checked, 28);
}

TEST(Lower, TextRoundTripsAndIsWhatPrintAfterShows) {
  const ir::Target t = gap8();
  const ir::Graph g = tiled(testing::small_paper_model(), t);
  const LoweredGraph lowered = passes::lower(g, t);
  const std::string text = passes::print_lowered(lowered);
  EXPECT_NE(text.find("lowered conv1 kind=conv"), std::string::npos) << text;
  EXPECT_NE(text.find("dma weights l2->l1 buffer=weights deps=c issue=changed"), std::string::npos) << text;
  EXPECT_NE(text.find("kernel glider_gap8_conv_hwc"), std::string::npos) << text;
  const LoweredGraph back = passes::parse_lowered(text);
  ASSERT_EQ(back.layers.size(), lowered.layers.size());
  EXPECT_EQ(passes::print_lowered(back), text);
  EXPECT_EQ(back.plan.tensors.size(), lowered.plan.tensors.size());
}

TEST(Lower, ParserNamesTheLineOfBadInput) {
  const std::string good =
      "lowered d kind=dense order=weights_outer split=channels l1=64\n"
      "  loop n runs=2x4\n"
      "  loop k runs=1x8\n"
      "  buffer input offset=0 bytes=8 copies=1\n"
      "  dma input l2->l1 buffer=input deps=k issue=changed unit=1 line=k\n"
      "  kernel glider_gap8_dense in=input\n";
  const LoweredGraph g = passes::parse_lowered(good, "d.lowered");
  ASSERT_EQ(g.layers.size(), 1u);
  EXPECT_EQ(g.layers[0].loop(Axis::C).trips(), 2);
  EXPECT_EQ(passes::transfer_totals(g.layers[0], g.layers[0].transfers[0], 1).bytes, 8);  // loaded once, kept
  auto with = [&](const std::string& from, const std::string& to) {
    std::string s = good;
    s.replace(s.find(from), from.size(), to);
    return s;
  };
  testing::expect_user_error([&] { passes::parse_lowered(with("kind=dense", "kind=lstm"), "d.lowered"); },
                             {"d.lowered:1", "kind must be conv, pool or dense"});
  testing::expect_user_error([&] { passes::parse_lowered(with("runs=2x4", "runs=2y4"), "d.lowered"); },
                             {"d.lowered:2", "not COUNTxSIZE"});
  testing::expect_user_error([&] { passes::parse_lowered(with("deps=k", "deps=y"), "d.lowered"); },
                             {"d.lowered:5", "axis \"y\"", "n, k"});
  testing::expect_user_error([&] { passes::parse_lowered(with("l2->l1", "l2-l1"), "d.lowered"); },
                             {"d.lowered:5", "FROM->TO"});
  testing::expect_user_error([&] { passes::parse_lowered(with(" unit=1", ""), "d.lowered"); },
                             {"d.lowered:5", "missing field unit="});
  testing::expect_user_error([&] { passes::parse_lowered(with("copies=1", "copies=3"), "d.lowered"); },
                             {"d.lowered:4", "copies must be 1 or 2"});
  testing::expect_user_error([&] { passes::parse_lowered(with("  kernel", "  kernal"), "d.lowered"); },
                             {"d.lowered:6", "unknown line \"kernal\""});
  testing::expect_user_error([&] { passes::parse_lowered(with("bytes=8", "bytes=99999999999999999"), "d.lowered"); },
                             {"d.lowered:4", "not a count"});
  // Counts up to 2^40 each are accepted; products of them that overflow int64 are not.
  auto s_at = [](const std::string& text, const char* what) { return text.find(what); };
  std::string tiles = with("runs=2x4", "runs=1099511627776x4");
  tiles.replace(tiles.find("runs=1x8"), 8, "runs=1099511627776x8");
  testing::expect_user_error([&] { passes::parse_lowered(tiles, "d.lowered"); },
                             {"d.lowered:1", "layer \"d\"", "tile count", "overflows int64"});
  testing::expect_user_error(
      [&] { passes::parse_lowered(with("unit=1 ", "unit=1099511627776 ").replace(s_at(good, "runs=1x8"), 8, "runs=1x1099511627776"), "d.lowered"); },
      {"d.lowered:1", "transfer input", "overflow int64"});
  // A transfer sized along an axis it does not depend on was an internal error.
  testing::expect_user_error([&] { passes::parse_lowered(with("line=k", "line=n"), "d.lowered"); },
                             {"d.lowered:5", "axis n, which is not in deps="});
  const std::string big = with("runs=2x4", "runs=1048576x1048576");
  EXPECT_EQ(passes::parse_lowered(big, "d.lowered").layers[0].loop(Axis::C).trips(), 1048576);
}

TEST(Lower, DoubleBuffersWhatChangesBetweenTiles) {
  ir::Target t = gap8();
  passes::LayerShape l;
  l.name = "c";
  l.kind = ir::TiledKind::Conv;
  l.in_h = 10, l.in_w = 12, l.in_c = 3, l.out_h = 8, l.out_w = 10, l.out_c = 4, l.kh = 3, l.kw = 3;
  l.channel_bytes = 12;
  passes::Tiling half = passes::max_tiling(l);
  half.rows = 4;
  const LoweredLayer blocking = passes::lower_layer(l, half, t);
  t.dma_blocking = false;
  const LoweredLayer overlapped = passes::lower_layer(l, half, t);
  // Input and output change per row tile: two copies; the weights load once: one.
  EXPECT_EQ(overlapped.find_buffer("input")->copies, 2);
  EXPECT_EQ(overlapped.find_buffer("output")->copies, 2);
  EXPECT_EQ(overlapped.find_buffer("weights")->copies, 1);
  EXPECT_EQ(blocking.find_buffer("input")->copies, 1);
  EXPECT_GT(overlapped.l1_bytes, blocking.l1_bytes);
}

}  // namespace
}  // namespace glider
