#include "passes/cost_model.h"

#include <algorithm>
#include <cmath>

#include "ir/ops.h"

namespace glider::passes {

namespace {

int64_t ceil_div(int64_t a, int64_t b) { return (a + b - 1) / b; }

// Share of lanes doing useful work when `n` items are dealt out in groups of `group`.
double fill(int64_t n, int64_t group) { return static_cast<double>(n) / static_cast<double>(group * ceil_div(n, group)); }

const ir::KernelModel& kernel_of(const LayerShape& l, const ir::Target& t) {
  return l.kind == LayerKind::Conv ? t.conv2d : l.kind == LayerKind::Dense ? t.dense : t.pool;
}

// Input rows (or cols) the output tiles of size `tile` read, summed over all tiles, with
// the window clipped to the tensor (padding is never transferred).
int64_t input_span_sum(int64_t out, int64_t tile, int64_t in, int64_t k, int64_t s, int64_t pad) {
  int64_t sum = 0;
  for (int64_t start = 0; start < out; start += tile) {
    const int64_t n = std::min(tile, out - start);
    const int64_t lo = std::max<int64_t>(0, start * s - pad);
    const int64_t hi = std::min<int64_t>(in, (start + n - 1) * s - pad + k);
    sum += std::max<int64_t>(0, hi - lo);
  }
  return sum;
}

// Full tiles and the one remainder tile along a dimension: {size, count} pairs.
struct Split {
  int64_t size[2];
  int64_t count[2];
};
Split split(int64_t total, int64_t tile) {
  const int64_t full = total / tile, rem = total % tile;
  return {{tile, rem}, {full, rem ? 1 : 0}};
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
  switch (n.op) {
    case ir::OpKind::Conv2d:
    case ir::OpKind::MaxPool2d: {
      l.kind = n.op == ir::OpKind::Conv2d ? LayerKind::Conv : LayerKind::Pool;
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
    case ir::OpKind::Dense:
    case ir::OpKind::DenseBiasTable: {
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
    default:
      return std::nullopt;
  }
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

namespace {

struct Geometry {
  int64_t n_rows, n_cols, n_ch, tiles, spatial;  // spatial: tiles per channel tile (dense: input chunks)
  int64_t in_tile, w_tile, out_tile, acc_tile;   // bytes of the largest tile of each tensor
};

Geometry geometry(const LayerShape& l, const Tiling& t) {
  Geometry g{};
  g.n_ch = ceil_div(l.out_c, t.channels);
  if (l.kind == LayerKind::Dense) {
    g.n_rows = 1;
    g.n_cols = ceil_div(l.in_c, t.cols);
    g.spatial = g.n_cols;
    g.in_tile = t.cols * l.in_elem;
    g.w_tile = t.channels * (t.cols * l.weight_elem + l.channel_bytes);
    g.out_tile = t.channels * l.out_elem;
    // Partial sums across input chunks: per tile, or for all N when the chunks are outer.
    g.acc_tile = g.n_cols > 1 ? (t.order == LoopOrder::InputsOuter ? l.out_c : t.channels) * 4 : 0;
  } else {
    g.n_rows = ceil_div(l.out_h, t.rows);
    g.n_cols = ceil_div(l.out_w, t.cols);
    g.spatial = g.n_rows * g.n_cols;
    const int64_t ih = std::min(l.in_h, (t.rows - 1) * l.sh + l.kh);
    const int64_t iw = std::min(l.in_w, (t.cols - 1) * l.sw + l.kw);
    g.in_tile = ih * iw * l.in_c * l.in_elem;
    g.w_tile = l.kind == LayerKind::Conv ? t.channels * (l.kh * l.kw * l.in_c * l.weight_elem + l.channel_bytes) : 0;
    g.out_tile = t.rows * t.cols * t.channels * l.out_elem;
    g.acc_tile = 0;
  }
  g.tiles = g.spatial * g.n_ch;
  return g;
}

}  // namespace

int64_t l1_footprint(const LayerShape& l, const Tiling& t, const ir::Target& target) {
  const Geometry g = geometry(l, t);
  // Double buffers only where transfers overlap compute and the tensor changes between tiles.
  const bool db = !target.dma_blocking;
  const bool inputs_change = t.order == LoopOrder::WeightsOuter ? g.spatial > 1 || g.n_ch > 1 : g.spatial > 1;
  const bool weights_change = t.order == LoopOrder::WeightsOuter ? g.n_ch > 1 : g.tiles > 1;
  const int64_t in = g.in_tile * (db && inputs_change ? 2 : 1);
  const int64_t w = g.w_tile * (db && weights_change ? 2 : 1);
  const int64_t out = g.out_tile * (db && g.tiles > 1 ? 2 : 1);
  return in + w + out + g.acc_tile;
}

LayerCost layer_cost(const LayerShape& l, const Tiling& t, const ir::Target& target) {
  LayerCost c;
  const Geometry g = geometry(l, t);
  c.tiles = g.tiles;
  c.l1_bytes = l1_footprint(l, t, target);
  c.fits = c.l1_bytes <= target.l1_budget();
  const ir::KernelModel& k = kernel_of(l, target);
  const int64_t P = target.cores;

  // ---- bytes and transfers per level ----
  int64_t in_once = 0;  // every input byte the tiles of one channel tile read
  if (l.kind == LayerKind::Dense) {
    in_once = l.in_c * l.in_elem;
  } else {
    in_once = input_span_sum(l.out_h, t.rows, l.in_h, l.kh, l.sh, l.pt) *
              input_span_sum(l.out_w, t.cols, l.in_w, l.kw, l.sw, l.pl) * l.in_c * l.in_elem;
  }
  const int64_t weights = l.weight_bytes();
  int64_t in_bytes, w_bytes, in_transfers, w_transfers, weight_loads;
  const bool input_resident = g.spatial == 1;  // one input tile: loaded once, kept
  if (l.kind == LayerKind::Dense) {
    // Each weight is used once whatever the order; inputs repeat per output tile unless
    // the chunks are outer (or there is one chunk).
    w_bytes = weights;
    w_transfers = g.tiles + 3 * g.n_ch;  // a weight tile each; bias, multiplier, shift per output tile
    weight_loads = g.tiles;
    const bool inputs_once = t.order == LoopOrder::InputsOuter || input_resident;
    in_bytes = inputs_once ? in_once : in_once * g.n_ch;
    in_transfers = inputs_once ? g.n_cols : g.tiles;
  } else if (t.order == LoopOrder::WeightsOuter) {
    w_bytes = weights;
    weight_loads = l.kind == LayerKind::Conv ? g.n_ch : 0;
    w_transfers = 4 * weight_loads;  // the weights and their bias, multiplier and shift arrays
    in_bytes = input_resident ? in_once : in_once * g.n_ch;
    in_transfers = input_resident ? 1 : g.tiles;
  } else {
    const bool weights_resident = g.n_ch == 1;
    w_bytes = weights_resident ? weights : weights * g.spatial;
    weight_loads = l.kind == LayerKind::Conv ? (weights_resident ? 1 : g.tiles) : 0;
    w_transfers = 4 * weight_loads;
    in_bytes = in_once;
    in_transfers = g.spatial;
  }
  const int64_t out_bytes = l.output_bytes();
  const int64_t out_transfers = l.kind == LayerKind::Dense ? g.n_ch : g.tiles;
  c.l2_to_l1_bytes = in_bytes + w_bytes;
  c.l1_to_l2_bytes = out_bytes;
  c.transfers = in_transfers + w_transfers + out_transfers;
  c.dma_cycles = static_cast<double>(c.l2_to_l1_bytes + c.l1_to_l2_bytes) / target.l2_l1_bytes_per_cycle +
                 static_cast<double>(c.transfers) * target.l2_l1_setup_cycles;

  // What is not resident in L2 streams through it from L3, in chunks.
  // Only the weights themselves stream from L3; the per-channel arrays stay in L2.
  const int64_t loads = weights > 0 ? w_bytes / weights : 0;
  const int64_t l3_weights = loads * (weights - l.out_c * l.channel_bytes);
  c.l3_to_l2_bytes = (l.weights_in_l3 ? l3_weights : 0) + (l.input_in_l3 ? in_bytes : 0);
  c.l2_to_l3_bytes = l.output_in_l3 ? out_bytes : 0;
  const int64_t l3_total = c.l3_to_l2_bytes + c.l2_to_l3_bytes;
  // One HyperBus read per weight tile; activations stream in chunks.
  const int64_t act_l3 = (l.input_in_l3 ? in_bytes : 0) + c.l2_to_l3_bytes;
  c.l3_transfers = (l.weights_in_l3 ? weight_loads : 0) + (act_l3 ? ceil_div(act_l3, target.l3_chunk_bytes) : 0);
  c.l3_cycles = static_cast<double>(l3_total) / target.l3_bytes_per_cycle() +
                static_cast<double>(c.l3_transfers) * target.l3_l2_setup_cycles;

  // ---- compute: full tiles and remainder tiles, each at its own MAC rate ----
  const Split ch = split(l.out_c, t.channels);
  const double simd = l.kind == LayerKind::Pool ? 1.0 : fill(l.kind == LayerKind::Dense ? t.cols : l.in_c, k.simd_input_channels);
  double cycles = 0;
  if (l.kind == LayerKind::Dense) {
    const Split kc = split(l.in_c, t.cols);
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
    c.split = rate_of(CoreSplit::Rows, t.rows, t.channels) >= rate_of(CoreSplit::Channels, t.rows, t.channels)
                  ? CoreSplit::Rows
                  : CoreSplit::Channels;
    const Split rows = split(l.out_h, t.rows);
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
  c.compute_cycles = cycles + static_cast<double>(g.tiles) * k.call_overhead_cycles;

  // ---- combination per the overlap mode ----
  if (target.dma_blocking) {
    c.total_cycles = c.compute_cycles + c.dma_cycles + c.l3_cycles;
  } else {
    // Steady state: per tile the slowest of compute, L2-L1 and L3 traffic; the first
    // tile's load and the last tile's store do not overlap anything.
    const double n = static_cast<double>(g.tiles);
    const double per_tile = std::max({c.compute_cycles, c.dma_cycles, c.l3_cycles}) / n;
    c.total_cycles = per_tile * n + c.dma_cycles / n + c.l3_cycles / n;
  }
  return c;
}

}  // namespace glider::passes
