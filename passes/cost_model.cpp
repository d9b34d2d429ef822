#include "passes/cost_model.h"

#include <algorithm>
#include <cmath>
#include <string_view>

#include "ir/ops.h"
#include "passes/lower.h"
#include "runtime/gap8/glider_gap8_model.h"

namespace glider::passes {

namespace {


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
  if (kind == ir::TiledKind::Dense) return std::llround(static_cast<double>(in_c * out_c) * mac_fraction);
  const int64_t window = kh * kw * (kind == ir::TiledKind::Conv ? in_c : 1);
  return out_h * out_w * out_c * window;
}

int64_t LayerShape::weight_bytes() const {
  if (kind == ir::TiledKind::Pool) return 0;
  return out_c * channel_bytes + std::llround(static_cast<double>(out_c * weights_per_channel() * weight_elem) * weight_fraction);
}

const char* LayerCost::bound() const {
  if (l3_cycles >= compute_cycles && l3_cycles >= dma_cycles) return "L3";
  return dma_cycles > compute_cycles ? "L2-L1 DMA" : "compute";
}

std::optional<LayerShape> layer_shape(const ir::Graph& g, const ir::Node& n) {
  LayerShape l;
  l.name = n.name;
  l.op = n.op;
  const ir::ValueType in = *ir::value_type(g, n.inputs[0]);
  l.in_elem = static_cast<int64_t>(ir::dtype_size(in.dtype));
  l.out_elem = static_cast<int64_t>(ir::dtype_size(n.dtype));
  const ir::TiledKind tiled = ir::op_traits(n.op).tiled;
  switch (tiled) {
    case ir::TiledKind::Conv:
    case ir::TiledKind::Pool: {
      l.kind = tiled;
      l.in_h = in.shape[0];
      l.in_w = in.shape[1];
      l.in_c = in.shape[2];
      l.out_h = n.shape[0];
      l.out_w = n.shape[1];
      l.out_c = n.shape[2];
      const std::vector<int64_t> pad = ir::attr_or(n, "pad", {0, 0, 0, 0});
      if (l.kind == ir::TiledKind::Conv) {
        const ir::Tensor& w = *g.find_constant(n.inputs[1]);
        l.kh = w.shape[1];
        l.kw = w.shape[2];
        l.weight_elem = static_cast<int64_t>(ir::dtype_size(w.dtype));
        l.channel_bytes = n.quant ? 12 : 4;  // bias (+ multiplier and shift when quantised)
        const std::vector<int64_t> stride = ir::attr_or(n, "stride", {1, 1});
        l.sh = stride[0];
        l.sw = stride[1];
      } else {
        const ir::Window w = ir::pool_window(n);
        l.kh = w.kh;
        l.kw = w.kw;
        l.sh = w.sh;
        l.sw = w.sw;
      }
      l.pt = pad[0];
      l.pl = pad[1];
      return l;
    }
    case ir::TiledKind::Dense: {
      l.kind = ir::TiledKind::Dense;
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
  if (l.kind == ir::TiledKind::Dense) {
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

namespace {

// The bytes and DMA commands per level of the lowered transfers, summed, and their cycles.
// The cluster DMA's limits (targets/*.json dma.l2_l1.max_*): the emitted code splits a
// copy larger than max_1d_bytes into pieces (a 2-D one by groups of rows) and a 2-D copy
// whose stride does not fit the command into one command per row; each piece is
// programmed and waited for.
void transfer_costs(const LoweredLayer& y, const LayerShape& l, const ir::Target& target, LayerCost& c) {
  const int64_t max_1d = target.dma_max_1d_bytes;
  for (const Transfer& x : y.transfers) {
    const TransferTotals s = transfer_totals(y, x, target.l3_chunk_bytes);
    if (x.from == Level::L1 || x.to == Level::L1) {
      (x.to == Level::L1 ? c.l2_to_l1_bytes : c.l1_to_l2_bytes) += s.bytes;
      c.transfers += dma_commands(y, x, max_1d, target.dma_max_2d_field);
    } else if (x.from == Level::L3 && l.weights_in_flash && std::string_view(x.tensor) == "weights") {
      // The share beyond what HyperRAM holds is read from HyperFlash.
      const int64_t flash_bytes = std::llround(static_cast<double>(s.bytes) * l.flash_fraction);
      const int64_t flash_pieces = std::llround(static_cast<double>(s.pieces) * l.flash_fraction);
      c.l3_to_l2_bytes += s.bytes;
      c.flash_to_l2_bytes += flash_bytes;
      c.flash_transfers += flash_pieces;
      c.l3_transfers += s.pieces - flash_pieces;
    } else {
      (x.from == Level::L3 ? c.l3_to_l2_bytes : c.l2_to_l3_bytes) += s.bytes;
      c.l3_transfers += s.pieces;
    }
  }
  c.dma_cycles = static_cast<double>(c.l2_to_l1_bytes + c.l1_to_l2_bytes) / target.l2_l1_bytes_per_cycle +
                 static_cast<double>(c.transfers) * target.l2_l1_setup_cycles;
  c.l3_cycles = static_cast<double>(c.l3_to_l2_bytes - c.flash_to_l2_bytes + c.l2_to_l3_bytes) / target.l3_bytes_per_cycle() +
                static_cast<double>(c.l3_transfers) * target.l3_l2_setup_cycles +
                static_cast<double>(c.flash_to_l2_bytes) / target.flash_bytes_per_cycle() +
                static_cast<double>(c.flash_transfers) * target.flash_l2_setup_cycles;

}

// A dense layer's compute: rows dealt out in fours; the chunks of K in order, the first
// setting the partial sums to the bias and the last requantising them.
double dense_compute_cycles(const LoweredLayer& y, const LayerShape& l, const ir::Target& target) {
  const ir::KernelCosts& k = target.kernels;
  const int32_t P = static_cast<int32_t>(target.cores);
  const double fork = std::ceil(k.fork_cycles);
  double cycles = 0;
  const TileLoop& kl = y.loop(Axis::X);
  const int64_t chunks = kl.trips();
  const Split ch = split(y.loop(Axis::C));
  const bool csr = l.mac_fraction < 1.0;
  for (int a = 0; a < 2; ++a) {
    if (!ch.count[a]) continue;
    const int32_t rows = static_cast<int32_t>(ch.size[a]);
    int64_t index = 0;
    for (const TileRun& r : kl.runs) {
      for (int64_t i = 0; i < r.count;) {
        const bool first = index == 0, last = index == chunks - 1;
        // Chunks that are neither first nor last repeat with the same cost.
        const int64_t same = first || last ? 1 : std::min(r.count - i, chunks - 1 - index);
        double slowest = 0;
        for (int32_t core = 0; core < P; ++core) {
          int32_t lo, hi;
          glider_gap8_share(rows, GLIDER_GAP8_CHANNEL_GRANULE, P, core, &lo, &hi);
          const double c1 = csr ? glider_gap8_csr_cycles(&k.csr, hi - lo,
                                                         static_cast<double>((hi - lo) * r.size) * l.mac_fraction)
                                : glider_gap8_dense_cycles(&k.dense, hi - lo, static_cast<int32_t>(r.size), first, last);
          slowest = std::max(slowest, std::ceil(c1));
        }
        cycles += static_cast<double>(ch.count[a] * same) * (fork + slowest);
        i += same;
        index += same;
      }
    }
  }
  return cycles;
}

// A conv or pool layer's compute under the fastest core split, which goes to *best.
double window_compute_cycles(const LoweredLayer& y, const LayerShape& l, const ir::Target& target, CoreSplit* best) {
  const ir::KernelCosts& k = target.kernels;
  const int32_t P = static_cast<int32_t>(target.cores);
  const double fork = std::ceil(k.fork_cycles);
  double cycles = 0;
  const bool conv = l.kind == ir::TiledKind::Conv;
  const int32_t K = static_cast<int32_t>(l.weights_per_channel()), taps = static_cast<int32_t>(l.kh * l.kw);
  const int32_t im2col_rows = glider_gap8_im2col_bytes(static_cast<int32_t>(l.kh), static_cast<int32_t>(l.kw),
                                                       static_cast<int32_t>(l.in_c)) != 0
                                  ? static_cast<int32_t>(l.kh)
                                  : 0;
  const bool portable = conv && !glider_gap8_conv_uses_im2col(static_cast<int32_t>(l.kh), static_cast<int32_t>(l.kw),
                                                               static_cast<int32_t>(l.in_c), P, target.l1_budget());
  auto work = [&](int32_t pixels, int32_t channels) {
    if (portable) return glider_gap8_conv_ref_cycles(&k.conv_ref, pixels, channels, K);
    return conv ? glider_gap8_conv_cycles(&k.conv2d, pixels, channels, K, im2col_rows)
                : glider_gap8_pool_cycles(&k.pool, pixels, channels, taps);
  };
  // One tile of `pixels` x `channels` shared by the cores as `how` says (pixels in
  // pairs, channels in fours; a grid: channel groups, each group's cores sharing the
  // pixels): the slowest core's cycles.
  auto tile_cycles = [&](CoreSplit how, int32_t rows_n, int32_t cols, int32_t channels) {
    const int32_t cg = channel_groups(how, P), pg = P / cg, pixels = rows_n * cols;
    if (portable) {  // the portable kernel takes whole output rows (or channels, one at a time)
      double slowest = 0;
      for (int32_t core = 0; core < P; ++core) {
        int32_t lo, hi;
        if (how == CoreSplit::Channels) {
          glider_gap8_share(channels, 1, P, core, &lo, &hi);
          slowest = std::max(slowest, std::ceil(work(pixels, hi - lo)));
        } else {
          glider_gap8_share(rows_n, 1, P, core, &lo, &hi);
          slowest = std::max(slowest, std::ceil(work((hi - lo) * cols, channels)));
        }
      }
      return fork + slowest;
    }
    double slowest = 0;
    for (int32_t core = 0; core < pg * cg; ++core) {
      int32_t p0, p1, c0, c1;
      glider_gap8_share(pixels, GLIDER_GAP8_PIXEL_GRANULE, pg, core / cg, &p0, &p1);
      glider_gap8_share(channels, GLIDER_GAP8_CHANNEL_GRANULE, cg, core % cg, &c0, &c1);
      slowest = std::max(slowest, std::ceil(work(p1 - p0, c1 - c0)));
    }
    return fork + slowest;
  };
  const Split rows = split(y.loop(Axis::Y)), cols = split(y.loop(Axis::X)), ch = split(y.loop(Axis::C));
  auto total = [&](CoreSplit how) {
    double sum = 0;
    for (int a = 0; a < 2; ++a)
      for (int b = 0; b < 2; ++b)
        for (int d = 0; d < 2; ++d) {
          const int64_t count = rows.count[a] * cols.count[b] * ch.count[d];
          if (!count) continue;
          sum += static_cast<double>(count) *
                 tile_cycles(how, static_cast<int32_t>(rows.size[a]), static_cast<int32_t>(cols.size[b]),
                             static_cast<int32_t>(ch.size[d]));
        }
    return sum;
  };
  // Whichever split runs fastest (the first of equals): pixels, where each core builds
  // only its own pixels' windows, unless a tile has too few pixels for the cores.
  cycles = -1;
  for (CoreSplit how : {CoreSplit::Rows, CoreSplit::Channels, CoreSplit::Grid2, CoreSplit::Grid4}) {
    if (P % channel_groups(how, P) != 0 || (portable && how != CoreSplit::Rows && how != CoreSplit::Channels)) continue;
    const double t = total(how);
    if (cycles < 0 || t < cycles) {
      cycles = t;
      *best = how;
    }
  }
  return cycles;
}

}  // namespace

LayerCost layer_cost(const LoweredLayer& y, const LayerShape& l, const ir::Target& target) {
  LayerCost c;
  c.tiles = y.tiles();
  c.l1_bytes = y.l1_bytes;
  c.fits = c.l1_bytes <= target.l1_budget();
  // Weights streamed from L3 pass through the L2 staging buffer a tile at a time: a tile's
  // weights stay within dma.l3_l2.chunk_bytes (or one output channel's, if larger), so the
  // staging buffer the memory plan reserved before tiling (two chunks) is enough.
  if (l.weights_in_l3) {
    const int64_t one_channel = l.kind == ir::TiledKind::Dense ? 1 : l.weights_per_channel() * l.weight_elem;
    for (const Transfer& x : y.transfers) {
      if (x.from != Level::L3 || x.chunked) continue;
      Transfer dense_size = x;
      dense_size.scale = 1.0;
      c.stage_bytes = std::max(c.stage_bytes, transfer_totals(y, dense_size, target.l3_chunk_bytes).max_bytes);
    }
    c.fits = c.fits && c.stage_bytes <= std::max(target.l3_chunk_bytes, one_channel);
  }

  transfer_costs(y, l, target, c);

  // ---- compute: the kernels' cycle formulas (runtime/gap8/glider_gap8_model.h) per tile
  // size, the slowest core's share, as the simulator charges them ----
  const ir::KernelCosts& k = target.kernels;
  double cycles = 0;
  if (l.kind == ir::TiledKind::Dense) {
    cycles = dense_compute_cycles(y, l, target);
    c.split = CoreSplit::Channels;
  } else {
    cycles = window_compute_cycles(y, l, target, &c.split);
  }
  c.compute_cycles = cycles + k.layer_cycles;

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
