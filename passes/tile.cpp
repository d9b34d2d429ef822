#include "passes/tile.h"

#include <cstdio>

#include "ir/ops.h"
#include "ir/support.h"

namespace glider::passes {

namespace {

// For each output tile along one dimension, its input range [lo, hi) (clipped).
struct Range {
  int64_t lo, hi;
};
std::vector<std::pair<Range, Range>> tiles_1d(int64_t out, int64_t tile, int64_t in, int64_t k, int64_t s, int64_t pad) {
  std::vector<std::pair<Range, Range>> r;
  for (int64_t start = 0; start < out; start += tile) {
    const int64_t n = std::min(tile, out - start);
    r.push_back({{start, start + n},
                 {std::max<int64_t>(0, start * s - pad), std::min<int64_t>(in, (start + n - 1) * s - pad + k)}});
  }
  return r;
}

void check_dimension(const std::string& layer, const char* axis, int64_t out, int64_t tile, int64_t in, int64_t k,
                     int64_t s, int64_t pad) {
  std::vector<int> covered(static_cast<size_t>(out), 0);
  for (const auto& [o, i] : tiles_1d(out, tile, in, k, s, pad)) {
    int64_t need_lo = in, need_hi = 0;
    for (int64_t x = o.lo; x < o.hi; ++x) {
      covered[static_cast<size_t>(x)]++;
      need_lo = std::min<int64_t>(need_lo, std::max<int64_t>(0, x * s - pad));
      need_hi = std::max<int64_t>(need_hi, std::min<int64_t>(in, x * s - pad + k));
    }
    if (i.lo != need_lo || i.hi != need_hi) {
      user_error("tiling of " + quote(layer) + ": along " + axis + " the tile of outputs [" + std::to_string(o.lo) + ", " +
                 std::to_string(o.hi) + ") loads inputs [" + std::to_string(i.lo) + ", " + std::to_string(i.hi) +
                 ") but reads [" + std::to_string(need_lo) + ", " + std::to_string(need_hi) + ")");
    }
  }
  for (int64_t x = 0; x < out; ++x) {
    if (covered[static_cast<size_t>(x)] != 1) {
      user_error("tiling of " + quote(layer) + ": output " + axis + " " + std::to_string(x) + " is covered " +
                 std::to_string(covered[static_cast<size_t>(x)]) + " times");
    }
  }
}

}  // namespace

std::optional<LayerShape> placed_layer(const ir::Graph& g, const ir::Node& n, const MemoryPlan& plan) {
  std::optional<LayerShape> l = layer_shape(g, n);
  if (!l) return l;
  l->weights_in_l3 = plan.in_l3(weights_key(n.name));
  if (auto it = plan.tensors.find(weights_key(n.name)); it != plan.tensors.end() && it->second.level == "flash") {
    l->weights_in_flash = true;
    l->flash_fraction = it->second.bytes > 0 ? 1.0 - static_cast<double>(it->second.ram_bytes) / it->second.bytes : 1.0;
  }
  std::string input = n.inputs[0];
  for (const ir::Node* src = g.find_node(input); src && ir::op_traits(src->op).role == ir::OpRole::View; src = g.find_node(input)) {
    input = src->inputs[0];  // a view: the buffer is its input's
  }
  l->input_in_l3 = plan.in_l3(input);
  l->output_in_l3 = plan.in_l3(n.name);
  return l;
}

std::optional<Tiling> tiling_of(const ir::Node& n) {
  auto it = n.attrs.find("tile");
  if (it == n.attrs.end()) return std::nullopt;
  Tiling t;
  t.rows = it->second[0];
  t.cols = it->second[1];
  t.channels = it->second[2];
  t.order = static_cast<LoopOrder>(it->second[3]);
  t.split = static_cast<CoreSplit>(it->second[4]);
  return t;
}

ir::Graph tile(const ir::Graph& g, const TileOptions& opt, std::string* why_not) {
  if (!opt.target) {
    if (why_not) *why_not = "no target description (--target-desc)";
    return g;
  }
  const ir::Target& target = *opt.target;
  const MemoryPlan plan = plan_memory(g, target);
  ir::Graph out = g;
  std::vector<LayerTuning> rows;
  for (ir::Node& n : out.nodes) {
    std::optional<LayerShape> shape = placed_layer(g, n, plan);
    if (!shape) continue;
    LayerShape& l = *shape;
    LayerTuning row;
    row.layer = l;
    auto fixed = opt.fixed.find(n.name);
    if (fixed != opt.fixed.end()) {
      const Tiling m = max_tiling(l);
      const Tiling& t = fixed->second;
      if (t.rows < 1 || t.cols < 1 || t.channels < 1 || t.rows > m.rows || t.cols > m.cols || t.channels > m.channels) {
        user_error("tiles for " + quote(n.name) + ": [" + std::to_string(t.rows) + ", " + std::to_string(t.cols) + ", " +
                   std::to_string(t.channels) + "] is outside rows 1.." + std::to_string(m.rows) + ", cols 1.." +
                   std::to_string(m.cols) + ", channels 1.." + std::to_string(m.channels) + " (re-run glider tune)");
      }
      row.result.cost = layer_cost(l, t, target);
      row.result.tiling = t;
      row.result.tiling.split = row.result.cost.split;
      row.fixed = true;
      if (!row.result.cost.fits) {
        if (row.result.cost.l1_bytes > target.l1_budget()) {
          user_error("tiles for " + quote(n.name) + " need " + std::to_string(row.result.cost.l1_bytes) +
                     " bytes of L1; the budget of target " + quote(target.name) + " is " +
                     std::to_string(target.l1_budget()) + " (re-run glider tune for this target)");
        }
        user_error("tiles for " + quote(n.name) + " stream " + std::to_string(row.result.cost.stage_bytes) +
                   " bytes of weights from L3 per tile; target " + quote(target.name) + " stages at most " +
                   std::to_string(target.l3_chunk_bytes) + " (dma.l3_l2.chunk_bytes; re-run glider tune for this target)");
      }
    } else {
      row.result = tune_layer(l, target, opt.tuner);
    }
    const Tiling& t = row.result.tiling;
    ir::set_pass_attr(n, "tile", {t.rows, t.cols, t.channels, static_cast<int64_t>(t.order), static_cast<int64_t>(t.split)},
                      "tile");
    // mem = [weights: 0 L2, 1 HyperRAM, 2 HyperFlash; input, output: 1 when in L3]
    ir::set_pass_attr(n, "mem", {l.weights_in_flash ? 2 : l.weights_in_l3 ? 1 : 0, l.input_in_l3, l.output_in_l3}, "tile");
    rows.push_back(row);
  }
  if (opt.report) *opt.report = rows;
  if (opt.plan) *opt.plan = plan;
  verify_tiling(out, target);
  return out;
}

void verify_tiling(const ir::Graph& g, const ir::Target& target) {
  for (const ir::Node& n : g.nodes) {
    const std::optional<Tiling> t = tiling_of(n);
    const std::optional<LayerShape> l = layer_shape(g, n);
    if (!t || !l) continue;
    const int64_t fp = l1_footprint(*l, *t, target);
    if (fp > target.l1_budget()) {
      user_error("tiling of " + quote(n.name) + ": its buffers need " + std::to_string(fp) +
                 " bytes of L1 (double buffers included), the budget is " + std::to_string(target.l1_budget()));
    }
    if (l->kind == ir::TiledKind::Dense) {
      // Output neurons and input chunks: plain partitions (no halo).
      check_dimension(n.name, "outputs", l->out_c, t->channels, l->out_c, 1, 1, 0);
      check_dimension(n.name, "inputs", l->in_c, t->cols, l->in_c, 1, 1, 0);
    } else {
      check_dimension(n.name, "rows", l->out_h, t->rows, l->in_h, l->kh, l->sh, l->pt);
      check_dimension(n.name, "cols", l->out_w, t->cols, l->in_w, l->kw, l->sw, l->pl);
      check_dimension(n.name, "channels", l->out_c, t->channels, l->out_c, 1, 1, 0);
    }
  }
}

std::string format_tuning(const std::vector<LayerTuning>& rows, const ir::Target& target) {
  std::string s;
  char line[320];
  std::snprintf(line, sizeof line, "%-10s %-6s %-22s %-7s %9s %9s %10s %10s %7s %12s %12s %12s %12s  %s\n", "layer", "kind",
                "tile (r x c x ch)", "order", "L1 B", "L2 B", "L2->L1 B", "L3->L2 B", "xfers", "compute cyc",
                "DMA cyc", "L3 cyc", "total cyc", "bound");
  s += line;
  double total = 0;
  for (const LayerTuning& r : rows) {
    const LayerShape& l = r.layer;
    const Tiling& t = r.result.tiling;
    const LayerCost& c = r.result.cost;
    char tile[64];
    std::snprintf(tile, sizeof tile, "%lldx%lldx%lld%s", static_cast<long long>(t.rows), static_cast<long long>(t.cols),
                  static_cast<long long>(t.channels), r.fixed ? " (file)" : "");
    const int64_t l2 = (l.input_in_l3 ? 0 : l.input_bytes()) + (l.output_in_l3 ? 0 : l.output_bytes()) +
                       (l.weights_in_l3 ? 0 : l.weight_bytes());
    std::snprintf(line, sizeof line, "%-10s %-6s %-22s %-7s %9lld %9lld %10lld %10lld %7lld %12.0f %12.0f %12.0f %12.0f  %s\n",
                  l.name.c_str(), l.kind == ir::TiledKind::Conv ? "conv" : l.kind == ir::TiledKind::Pool ? "pool" : "dense", tile,
                  t.order == LoopOrder::WeightsOuter ? "w-outer" : "i-outer", static_cast<long long>(c.l1_bytes),
                  static_cast<long long>(l2), static_cast<long long>(c.l2_to_l1_bytes + c.l1_to_l2_bytes),
                  static_cast<long long>(c.l3_to_l2_bytes + c.l2_to_l3_bytes), static_cast<long long>(c.transfers),
                  c.compute_cycles, c.dma_cycles, c.l3_cycles, c.total_cycles, c.bound());
    s += line;
    total += c.total_cycles;
  }
  std::snprintf(line, sizeof line, "total %.0f cycles = %.3f ms at %.0f MHz (%s DMA)\n", total,
                1e3 * total / target.cluster_clock_hz, target.cluster_clock_hz / 1e6,
                target.dma_blocking ? "blocking" : "double-buffered");
  return s + line;
}

}  // namespace glider::passes
