#include "passes/lower.h"

#include <algorithm>
#include <cstring>

#include "ir/support.h"
#include "passes/tile.h"
#include "runtime/gap8/glider_gap8_model.h"

namespace glider::passes {

namespace {

int64_t align4(int64_t n) { return (n + 3) & ~int64_t{3}; }

unsigned bit(Axis a) { return 1u << static_cast<int>(a); }

// The tiles along one axis in runs: `out` outputs cut into `tile`-sized tiles, each
// reading the input window [start * s - pad, (start + n - 1) * s - pad + k) clipped to
// [0, in).
void tile_loop(TileLoop& loop, Axis axis, int64_t out, int64_t tile, int64_t in, int64_t k, int64_t s, int64_t pad) {
  loop.axis = axis;
  loop.runs.clear();
  for (int64_t start = 0; start < out; start += tile) {
    const int64_t n = std::min(tile, out - start);
    const int64_t lo = std::max<int64_t>(0, start * s - pad);
    const int64_t hi = std::min<int64_t>(in, (start + n - 1) * s - pad + k);
    const int64_t span = std::max<int64_t>(0, hi - lo);
    if (!loop.runs.empty() && loop.runs.back().size == n && loop.runs.back().in_size == span) {
      ++loop.runs.back().count;
    } else {
      loop.runs.push_back({1, n, span});
    }
  }
}

void plain_loop(TileLoop& loop, Axis axis, int64_t total, int64_t tile) {
  loop.axis = axis;
  loop.runs.clear();
  const int64_t full = total / tile, rem = total % tile;
  if (full) loop.runs.push_back({full, tile, tile});
  if (rem) loop.runs.push_back({1, rem, rem});
}

Transfer transfer(const char* tensor, const char* buffer, Level from, Level to, unsigned deps, Issue issue, int64_t unit,
                  Extents line) {
  Transfer t;
  t.tensor = tensor;
  t.buffer = buffer;
  t.from = from;
  t.to = to;
  t.deps = deps;
  t.issue = issue;
  t.unit = unit;
  t.line = line;
  return t;
}

Transfer at(Transfer t, Axis axis, bool last) {
  t.at = static_cast<int>(axis);
  t.at_last = last;
  return t;
}

// The L3 <-> L2 leg of a transfer whose L2 side is not resident: weights through the
// staging buffer, one request per issue; activations streamed in chunks.
Transfer l3_leg(const Transfer& t, bool weights) {
  Transfer l3 = t;
  l3.buffer = "stage";
  if (t.to == Level::L1) {
    l3.from = Level::L3;
    l3.to = Level::L2;
  } else {
    l3.from = Level::L2;
    l3.to = Level::L3;
  }
  if (weights) {
    // Tile-major in the L3 image: each issue is one contiguous request.
    Extents whole;
    for (const Extents* list : {&t.pieces, &t.lines, &t.line}) {
      for (const Extent& e : *list) whole.push_back(e);
    }
    l3.line = whole;
    l3.pieces.clear();
    l3.lines.clear();
    l3.stride = 0;
  } else {
    l3.chunked = true;
  }
  return l3;
}

// The kernel's arguments, reusing the strings' storage (the tuners lower a layer per
// evaluation).
void set_args(KernelCall& k, std::initializer_list<std::pair<const char*, const char*>> args) {
  k.args.resize(args.size());
  size_t i = 0;
  for (const auto& a : args) k.args[i++] = a;
}

}  // namespace

LoweredLayer lower_layer(const LayerShape& l, const Tiling& t, const ir::Target& target) {
  LoweredLayer y;
  lower_layer_into(l, t, target, y);
  return y;
}

void lower_layer_into(const LayerShape& l, const Tiling& t, const ir::Target& target, LoweredLayer& y) {
  y.name.assign(l.name);
  y.kind = l.kind;
  y.order = t.order;
  y.split = t.split;
  const bool dense = l.kind == ir::TiledKind::Dense, conv = l.kind == ir::TiledKind::Conv;
  const Extent C{Axis::C, false}, Y{Axis::Y, false}, X{Axis::X, false}, Yin{Axis::Y, true}, Xin{Axis::X, true};
  const unsigned c = bit(Axis::C), yx = bit(Axis::Y) | bit(Axis::X), k = bit(Axis::X);

  // ---- the loop nest ----
  const bool weights_outer = t.order == LoopOrder::WeightsOuter;
  if (dense) {
    y.loops.resize(2);
    plain_loop(y.loops[weights_outer ? 0 : 1], Axis::C, l.out_c, t.channels);
    plain_loop(y.loops[weights_outer ? 1 : 0], Axis::X, l.in_c, t.cols);
  } else {
    y.loops.resize(3);
    plain_loop(y.loops[weights_outer ? 0 : 2], Axis::C, l.out_c, t.channels);
    tile_loop(y.loops[weights_outer ? 1 : 0], Axis::Y, l.out_h, t.rows, l.in_h, l.kh, l.sh, l.pt);
    tile_loop(y.loops[weights_outer ? 2 : 1], Axis::X, l.out_w, t.cols, l.in_w, l.kw, l.sw, l.pl);
  }
  const int64_t n_k = dense ? y.loop(Axis::X).trips() : 1;

  // ---- the transfers, in the order a tile issues them ----
  // Per-channel arrays: bias (float), or bias, multiplier and shift (int8).
  const int per_channel = static_cast<int>(l.channel_bytes / 4);
  const char* arrays[3] = {"bias", "multiplier", "shift"};
  std::vector<Transfer>& tr = y.transfers;
  tr.clear();
  auto add = [&](Transfer x, bool from_l3, bool weights) {
    if (from_l3 && x.to == Level::L1) tr.push_back(l3_leg(x, weights));
    tr.push_back(x);
    if (from_l3 && x.to == Level::L2) tr.push_back(l3_leg(x, weights));
  };
  if (dense) {
    add(transfer("input", "input", Level::L2, Level::L1, k, Issue::Changed, l.in_elem, {X}), l.input_in_l3, false);
    const bool sparse = l.weight_fraction < 1.0 || l.mac_fraction < 1.0;
    Transfer w = transfer("weights", "weights", Level::L2, Level::L1, c | k, Issue::Every, l.weight_elem, {X});
    if (sparse || l.weights_in_l3) {
      w.line = {C, X};  // one contiguous block (tile-major, or a compressed tile)
    } else {
      w.lines = {C};
      w.stride = l.in_c * l.weight_elem;
    }
    w.scale = l.weight_fraction;
    if (l.weights_in_l3) w.buffer = "weights";
    add(w, l.weights_in_l3, true);
    for (int i = 0; i < per_channel; ++i) {
      // bias with the first input chunk, multiplier and shift with the last.
      add(at(transfer(arrays[i], arrays[i], Level::L2, Level::L1, c, Issue::Every, 4, {C}), Axis::X, i > 0), false, false);
    }
    add(at(transfer("output", "output", Level::L1, Level::L2, c, Issue::Every, l.out_elem, {C}), Axis::X, true),
        l.output_in_l3, false);
  } else {
    if (conv) {
      const int64_t per = l.weights_per_channel() * l.weight_elem;
      add(transfer("weights", "weights", Level::L2, Level::L1, c, Issue::Changed, per, {C}), l.weights_in_l3, true);
      for (int i = 0; i < per_channel; ++i) {
        add(transfer(arrays[i], arrays[i], Level::L2, Level::L1, c, Issue::Changed, 4, {C}), false, false);
      }
    }
    Transfer in = transfer("input", "input", Level::L2, Level::L1, yx, Issue::Changed, l.in_c * l.in_elem, {Xin});
    in.lines = {Yin};
    in.stride = l.in_w * l.in_c * l.in_elem;
    add(in, l.input_in_l3, false);
    // Store: whole rows of all channels in one 2-D transfer, else one per output row.
    Transfer out = transfer("output", "output", Level::L1, Level::L2, c | yx, Issue::Every, l.out_elem, {});
    if (t.channels >= l.out_c) {
      out.unit = l.out_c * l.out_elem;
      out.lines = {Y};
      out.line = {X};
      out.stride = l.out_w * l.out_c * l.out_elem;
    } else {
      out.pieces = {Y};
      out.lines = {X};
      out.line = {C};
      out.stride = l.out_c * l.out_elem;
    }
    add(out, l.output_in_l3, false);
  }

  // ---- the L1 buffers, sized by their largest transfer ----
  struct Need {
    const char* name;
    int64_t bytes;
    bool repeated;
  };
  Need needs[] = {{"input", 0, false}, {"weights", 0, false}, {"bias", 0, false}, {"multiplier", 0, false},
                  {"shift", 0, false}, {"output", 0, false}};
  for (const Transfer& x : tr) {
    if (x.from != Level::L1 && x.to != Level::L1) continue;
    for (Need& need : needs) {
      if (std::strcmp(x.buffer, need.name) != 0) continue;
      Transfer dense_size = x;
      dense_size.scale = 1.0;  // a compressed tile is at most its dense block
      const TransferTotals s = transfer_totals(y, dense_size, target.l3_chunk_bytes);
      need.bytes = std::max(need.bytes, s.max_bytes);
      need.repeated = need.repeated || s.issues > 1;
    }
  }
  int64_t off = 0;
  size_t used = 0;
  auto take = [&](const char* name, int64_t bytes, bool repeated) {
    if (bytes <= 0) return;
    if (used == y.buffers.size()) y.buffers.emplace_back();
    Buffer& b = y.buffers[used++];
    b.name = name;
    b.offset = off;
    b.bytes = bytes;
    b.copies = !target.dma_blocking && repeated ? 2 : 1;
    off = align4(b.end());
  };
  for (const Need& need : needs) take(need.name, need.bytes, need.repeated);
  // Partial sums across input chunks: per tile, or for all N when the chunks are outer.
  if (dense && n_k > 1) take("acc", (t.order == LoopOrder::InputsOuter ? l.out_c : t.channels) * 4, false);
  // Each core's im2col scratch: the windows of the two output pixels its 4x2 register
  // block works on (runtime/gap8/glider_gap8_q8.h); none for a pointwise layer.
  const bool im2col = conv && glider_gap8_conv_uses_im2col(static_cast<int32_t>(l.kh), static_cast<int32_t>(l.kw),
                                                           static_cast<int32_t>(l.in_c),
                                                           static_cast<int32_t>(target.cores), target.l1_budget());
  if (im2col) {
    take("im2col",
         target.cores * glider_gap8_im2col_bytes(static_cast<int32_t>(l.kh), static_cast<int32_t>(l.kw),
                                                 static_cast<int32_t>(l.in_c)),
         false);
  }
  y.buffers.resize(used);
  y.l1_bytes = off;

  // ---- the kernel ----
  const char* split = t.split == CoreSplit::Rows       ? "pixels"
                      : t.split == CoreSplit::Channels ? "channels"
                      : t.split == CoreSplit::Grid2    ? "grid2"
                                                       : "grid4";
  if (dense) {
    y.kernel.kernel = l.mac_fraction < 1.0 ? Kernel::Q8DenseCsr : n_k > 1 ? Kernel::Gap8DenseAcc : Kernel::Gap8Dense;
    set_args(y.kernel, {{"in", "input"}, {"w", "weights"}, {"out", n_k > 1 ? "acc" : "output"}, {"split", "outputs"}});
  } else if (conv) {
    y.kernel.kernel = im2col ? Kernel::Gap8Conv : Kernel::Q8ConvPortable;
    set_args(y.kernel, {{"in", "input"}, {"w", "weights"}, {"bias", "bias"}, {"out", "output"}, {"split", split}});
  } else {
    y.kernel.kernel = Kernel::Gap8MaxPool;
    set_args(y.kernel, {{"in", "input"}, {"out", "output"}, {"split", split}});
  }
}

LoweredGraph lower(const ir::Graph& g, const ir::Target& target) {
  LoweredGraph out;
  out.target = target.name;
  out.plan = plan_memory(g, target);
  for (const ir::Node& n : g.nodes) {
    const std::optional<LayerShape> l = placed_layer(g, n, out.plan);
    if (!l) continue;
    const std::optional<Tiling> t = tiling_of(n);
    if (!t) {
      user_error("lower: layer " + quote(n.name) + " has no tiles; compile with --target-desc (and --tiles), or run "
                 "glider tune first");
    }
    out.layers.push_back(lower_layer(*l, *t, target));
    for (const Transfer& x : out.layers.back().transfers) {
      if (x.from == Level::L3 && !x.chunked) {
        Transfer dense_size = x;
        dense_size.scale = 1.0;  // a compressed tile is at most its dense block
        out.stage_bytes =
            std::max(out.stage_bytes, transfer_totals(out.layers.back(), dense_size, target.l3_chunk_bytes).max_bytes);
      }
    }
  }
  // Overlapped DMA reads the next tile's weights into a second staging slot.
  if (!target.dma_blocking && out.stage_bytes > 0) out.stage_bytes = 2 * align4(out.stage_bytes);
  // ... and the first tiles of the first later dense layer that streams its (unpruned)
  // weights from L3 into the L2 left free, while the layers before it compute.
  if (!target.dma_blocking) {
    for (size_t i = 1; i < out.layers.size(); ++i) {
      const LoweredLayer& y = out.layers[i];
      const std::optional<LayerShape> l = placed_layer(g, *g.find_node(y.name), out.plan);
      if (!l || l->kind != ir::TiledKind::Dense || !l->weights_in_l3 || l->mac_fraction < 1.0) continue;
      const Tiling t = *tiling_of(*g.find_node(y.name));
      const int64_t slot = align4(std::min(t.channels, l->out_c) * std::min(t.cols, l->in_c) * l->weight_elem);
      const int64_t spare = out.plan.l2_budget - out.plan.l2_total;
      const int64_t tiles = std::min<int64_t>(y.tiles(), std::max<int64_t>(0, spare) / slot);
      if (tiles > 0) {
        out.prefetch_layer = y.name;
        out.prefetch_tiles = tiles;
        out.prefetch_slot = slot;
        out.plan.l2_prefetch = tiles * slot;
        out.plan.l2_total += out.plan.l2_prefetch;
      }
      break;
    }
  }
  return out;
}

}  // namespace glider::passes
