#include "passes/cost_model.h"

#include <algorithm>
#include <cmath>

#include "ir/ops.h"
#include "passes/lower.h"

namespace glider::passes {

namespace {

int64_t ceil_div(int64_t a, int64_t b) { return (a + b - 1) / b; }

// Share of lanes doing useful work when `n` items are dealt out in groups of `group`.
double fill(int64_t n, int64_t group) { return static_cast<double>(n) / static_cast<double>(group * ceil_div(n, group)); }

const ir::KernelModel& kernel_of(const LayerShape& l, const ir::Target& t) {
  return l.kind == LayerKind::Conv ? t.conv2d : l.kind == LayerKind::Dense ? t.dense : t.pool;
}

// The tile sizes along a loop: the full tiles and the one remainder tile, {size, count}.
struct Split {
  int64_t size[2];
  int64_t count[2];
};
Split split(const TileLoop& loop) {
  Split s{{loop.runs.front().size, 0}, {0, 0}};
  for (const TileRun& r : loop.runs) {
    const int i = r.size == s.size[0] ? 0 : 1;
    s.size[i] = r.size;
    s.count[i] += r.count;
  }
  return s;
}

}  // namespace

int64_t LayerShape::macs() const {
  if (kind == LayerKind::Dense) return std::llround(static_cast<double>(in_c * out_c) * mac_fraction);
  const int64_t window = kh * kw * (kind == LayerKind::Conv ? in_c : 1);
  return out_h * out_w * out_c * window;
}

int64_t LayerShape::weight_bytes() const {
  if (kind == LayerKind::Pool) return 0;
  const int64_t per_channel = kind == LayerKind::Dense ? in_c : kh * kw * in_c;
  return out_c * channel_bytes + std::llround(static_cast<double>(out_c * per_channel * weight_elem) * weight_fraction);
}

const char* LayerCost::bound() const {
  if (l3_cycles >= compute_cycles && l3_cycles >= dma_cycles) return "L3";
  return dma_cycles > compute_cycles ? "L2-L1 DMA" : "compute";
}

std::optional<LayerShape> layer_shape(const ir::Graph& g, const ir::Node& n) {
  LayerShape l;
  l.name = n.name;
  const ir::ValueType in = *ir::value_type(g, n.inputs[0]);
  l.in_elem = static_cast<int64_t>(ir::dtype_size(in.dtype));
  l.out_elem = static_cast<int64_t>(ir::dtype_size(n.dtype));
  const ir::TiledKind tiled = ir::op_traits(n.op).tiled;
  switch (tiled) {
    case ir::TiledKind::Conv:
    case ir::TiledKind::Pool: {
      l.kind = tiled == ir::TiledKind::Conv ? LayerKind::Conv : LayerKind::Pool;
      l.in_h = in.shape[0];
      l.in_w = in.shape[1];
      l.in_c = in.shape[2];
      l.out_h = n.shape[0];
      l.out_w = n.shape[1];
      l.out_c = n.shape[2];
      const std::vector<int64_t> pad = ir::attr_or(n, "pad", {0, 0, 0, 0});
      if (l.kind == LayerKind::Conv) {
        const ir::Tensor& w = *g.find_constant(n.inputs[1]);
        l.kh = w.shape[1];
        l.kw = w.shape[2];
        l.weight_elem = static_cast<int64_t>(ir::dtype_size(w.dtype));
        l.channel_bytes = n.quant ? 12 : 4;  // bias (+ multiplier and shift when quantised)
        const std::vector<int64_t> stride = ir::attr_or(n, "stride", {1, 1});
        l.sh = stride[0];
        l.sw = stride[1];
      } else {
        const std::vector<int64_t> kernel = ir::attr_or(n, "kernel", {1, 1});
        const std::vector<int64_t> stride = ir::attr_or(n, "stride", kernel);
        l.kh = kernel[0];
        l.kw = kernel[1];
        l.sh = stride[0];
        l.sw = stride[1];
      }
      l.pt = pad[0];
      l.pl = pad[1];
      return l;
    }
    case ir::TiledKind::Dense: {
      l.kind = LayerKind::Dense;
      const ir::Tensor& w = *g.find_constant(n.inputs[1]);
      l.in_c = w.shape[1];
      l.out_c = w.shape[0];
      l.weight_elem = static_cast<int64_t>(ir::dtype_size(w.dtype));
      l.channel_bytes = n.quant ? 12 : 4;  // the bias (table row) + multiplier + shift
      if (ir::attr_or(n, "sparse", {0})[0] == 1) {
        int64_t nnz = 0;
        for (int8_t v : w.i8) nnz += v != 0;
        for (float v : w.f32) nnz += v != 0.0f;
        const double dense = static_cast<double>(l.in_c * l.out_c);
        l.mac_fraction = static_cast<double>(nnz) / dense;
        l.weight_fraction = std::min(1.0, (3.0 * static_cast<double>(nnz) + 4.0 * static_cast<double>(l.out_c)) / dense);
      }
      return l;
    }
    case ir::TiledKind::None:
      return std::nullopt;
  }
  return std::nullopt;
}

Tiling max_tiling(const LayerShape& l) {
  Tiling t;
  if (l.kind == LayerKind::Dense) {
    t.rows = 1;
    t.cols = l.in_c;
    t.channels = l.out_c;
  } else {
    t.rows = l.out_h;
    t.cols = l.out_w;
    t.channels = l.out_c;
  }
  return t;
}

// The tuners evaluate thousands of tilings a layer: each thread lowers them into one
// reused layer, which allocates nothing once warm.
static LoweredLayer& scratch_layer() {
  thread_local LoweredLayer y;
  return y;
}

int64_t l1_footprint(const LayerShape& l, const Tiling& t, const ir::Target& target) {
  LoweredLayer& y = scratch_layer();
  lower_layer_into(l, t, target, y);
  return y.l1_bytes;
}

LayerCost layer_cost(const LayerShape& l, const Tiling& t, const ir::Target& target) {
  LoweredLayer& y = scratch_layer();
  lower_layer_into(l, t, target, y);
  return layer_cost(y, l, target);
}

LayerCost layer_cost(const LoweredLayer& y, const LayerShape& l, const ir::Target& target) {
  LayerCost c;
  c.tiles = y.tiles();
  c.l1_bytes = y.l1_bytes;
  c.fits = c.l1_bytes <= target.l1_budget();
  const ir::KernelModel& k = kernel_of(l, target);
  const int64_t P = target.cores;

  // ---- bytes and transfers per level: the lowered transfers, summed ----
  for (const Transfer& x : y.transfers) {
    const TransferTotals s = transfer_totals(y, x, target.l3_chunk_bytes);
    if (x.from == Level::L1 || x.to == Level::L1) {
      (x.to == Level::L1 ? c.l2_to_l1_bytes : c.l1_to_l2_bytes) += s.bytes;
      c.transfers += s.pieces;
    } else {
      (x.from == Level::L3 ? c.l3_to_l2_bytes : c.l2_to_l3_bytes) += s.bytes;
      c.l3_transfers += s.pieces;
    }
  }
  c.dma_cycles = static_cast<double>(c.l2_to_l1_bytes + c.l1_to_l2_bytes) / target.l2_l1_bytes_per_cycle +
                 static_cast<double>(c.transfers) * target.l2_l1_setup_cycles;
  c.l3_cycles = static_cast<double>(c.l3_to_l2_bytes + c.l2_to_l3_bytes) / target.l3_bytes_per_cycle() +
                static_cast<double>(c.l3_transfers) * target.l3_l2_setup_cycles;

  // ---- compute: full tiles and remainder tiles, each at its own MAC rate ----
  const Split ch = split(y.loop(Axis::C));
  const int64_t first_k = l.kind == LayerKind::Dense ? y.loop(Axis::X).runs.front().size : 0;
  const double simd = l.kind == LayerKind::Pool ? 1.0 : fill(l.kind == LayerKind::Dense ? first_k : l.in_c, k.simd_input_channels);
  double cycles = 0;
  if (l.kind == LayerKind::Dense) {
    const Split kc = split(y.loop(Axis::X));
    for (int a = 0; a < 2; ++a) {
      for (int b = 0; b < 2; ++b) {
        const int64_t count = ch.count[a] * kc.count[b];
        if (!count) continue;
        const double rate = k.peak_macs_per_cycle * fill(ch.size[a], P) * fill(kc.size[b], k.simd_input_channels);
        cycles += static_cast<double>(count) * static_cast<double>(ch.size[a] * kc.size[b]) / rate;
      }
    }
    c.split = CoreSplit::Channels;
  } else {
    // Cores share a tile by output rows or by output channels, whichever runs faster: a
    // channel split also leaves each core fewer channels for its register blocks.
    const int64_t B = k.output_channel_block;
    auto rate_of = [&](CoreSplit how, int64_t rows_n, int64_t ch_n) {
      const double share = how == CoreSplit::Rows ? fill(rows_n, P) * fill(ch_n, B)
                                                  : fill(ch_n, P) * fill(ceil_div(ch_n, P), B);
      return k.peak_macs_per_cycle * share * simd;
    };
    const int64_t tile_rows = y.loop(Axis::Y).runs.front().size, tile_channels = ch.size[0];
    c.split = rate_of(CoreSplit::Rows, tile_rows, tile_channels) >= rate_of(CoreSplit::Channels, tile_rows, tile_channels)
                  ? CoreSplit::Rows
                  : CoreSplit::Channels;
    const Split rows = split(y.loop(Axis::Y));
    const int64_t window = l.kh * l.kw * (l.kind == LayerKind::Conv ? l.in_c : 1);
    for (int a = 0; a < 2; ++a) {
      for (int b = 0; b < 2; ++b) {
        const int64_t count = rows.count[a] * ch.count[b];
        if (!count) continue;
        const double rate = rate_of(c.split, rows.size[a], ch.size[b]);
        // Columns: every column of the layer, once per (row tile, channel tile).
        cycles += static_cast<double>(count) * static_cast<double>(rows.size[a] * l.out_w * ch.size[b] * window) / rate;
      }
    }
  }
  c.compute_cycles = cycles + static_cast<double>(c.tiles) * k.call_overhead_cycles;

  // ---- combination per the overlap mode ----
  if (target.dma_blocking) {
    c.total_cycles = c.compute_cycles + c.dma_cycles + c.l3_cycles;
  } else {
    // Steady state: per tile the slowest of compute, L2-L1 and L3 traffic; the first
    // tile's load and the last tile's store do not overlap anything.
    const double n = static_cast<double>(c.tiles);
    const double per_tile = std::max({c.compute_cycles, c.dma_cycles, c.l3_cycles}) / n;
    c.total_cycles = per_tile * n + c.dma_cycles / n + c.l3_cycles / n;
  }
  return c;
}

}  // namespace glider::passes
