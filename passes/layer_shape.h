// The tiling problem of one layer: its shape (LayerShape) and a tiling of it (Tiling).
// A conv2d / maxpool2d tiling cuts the output into rows x cols x channels tiles; each tile
// reads its input window (with halos; padding is never transferred) and, for conv, its
// channels' weights. A dense tiling cuts the N outputs into `channels`-wide tiles and the
// K inputs into `cols`-wide chunks (rows == 1). Loop order: WeightsOuter keeps a weight
// tile in L1 while the inputs stream past it; InputsOuter the other way round.
// passes/lower.h turns a (LayerShape, Tiling) pair into the lowered form everything else reads.
#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include "ir/graph.h"
#include "ir/ops.h"

namespace glider::passes {

enum class LoopOrder : int { WeightsOuter = 0, InputsOuter = 1 };
// How the cores share a conv or pool tile: by output pixels (Rows, the historical name),
// by output channels, or as a grid of 2 or 4 channel groups, each group's cores sharing
// the pixels (runtime/gap8/glider_gap8_model.h).
enum class CoreSplit : int { Rows = 0, Channels = 1, Grid2 = 2, Grid4 = 3 };
// The channel groups of a split on `cores` cores (the pixel groups are cores / that).
inline int32_t channel_groups(CoreSplit s, int64_t cores) {
  switch (s) {
    case CoreSplit::Channels: return static_cast<int32_t>(cores);
    case CoreSplit::Grid2: return cores >= 2 ? 2 : 1;
    case CoreSplit::Grid4: return cores >= 4 ? 4 : 1;
    default: return 1;
  }
}

struct LayerShape {
  std::string name;
  ir::TiledKind kind = ir::TiledKind::Conv;  // how the layer is cut into tiles (ir/ops.h)
  ir::OpKind op = ir::OpKind::Conv2d;        // the op itself: kinds that tile alike (max and average pooling) differ here
  int64_t in_h = 1, in_w = 1, in_c = 1;     // dense: in_c = K
  int64_t out_h = 1, out_w = 1, out_c = 1;  // dense: out_c = N
  int64_t kh = 1, kw = 1, sh = 1, sw = 1, pt = 0, pl = 0;
  int64_t in_elem = 1, out_elem = 1, weight_elem = 1;  // bytes per element
  int64_t channel_bytes = 0;  // per output channel beside the weights: bias, multiplier, shift
  bool weights_in_l3 = false, input_in_l3 = false, output_in_l3 = false;
  bool weights_in_flash = false;  // weights_in_l3, and beyond the HyperRAM: read from HyperFlash
  double flash_fraction = 0;      // weights_in_flash: the share read from HyperFlash (the rest from HyperRAM)
  // A pruned dense layer (sparse=[1]): the share of the dense MACs that remain (the
  // nonzeros) and the compressed weight bytes over the dense ones (3 bytes a nonzero plus
  // row pointers, at most 1: the backend keeps a tile dense where that is smaller).
  double mac_fraction = 1.0, weight_fraction = 1.0;

  int64_t macs() const;
  // Weights of one output channel (elements): a conv's kh * kw * in_c, a dense layer's
  // row of in_c (pooling has none, and its window counts as a conv's would).
  int64_t weights_per_channel() const { return kind == ir::TiledKind::Dense ? in_c : kh * kw * in_c; }
  int64_t weight_bytes() const;  // weights + per-channel bytes
  int64_t input_bytes() const { return in_h * in_w * in_c * in_elem; }
  int64_t output_bytes() const { return out_h * out_w * out_c * out_elem; }
};

struct Tiling {
  int64_t rows = 1, cols = 1, channels = 1;
  LoopOrder order = LoopOrder::WeightsOuter;
  CoreSplit split = CoreSplit::Rows;  // set by layer_cost: how a tile is shared by the cores
  bool operator==(const Tiling& o) const {
    return rows == o.rows && cols == o.cols && channels == o.channels && order == o.order;
  }
};

// The tiling problem of a node, or nullopt for nodes that are not tiled (flatten is a
// view; relu folds into its producer). Sizes come from the node's types (int8 after
// quantize, f32 before).
std::optional<LayerShape> layer_shape(const ir::Graph& graph, const ir::Node& node);

// Upper bounds of the tiling variables (rows, cols, channels).
Tiling max_tiling(const LayerShape& layer);

}  // namespace glider::passes
