// The cost model of one layer on a target (ir/target.h): for a tiling, its L1 footprint,
// the bytes and transfers of every DMA level, the kernel cycles, and their combination
// per the target's overlap mode. The tuners minimise it; the simulator (later) checks it.
//
// A conv2d / maxpool2d tiling cuts the output into rows x cols x channels tiles; each tile
// reads its input window (with halos; padding is never transferred) and, for conv, its
// channels' weights. A dense tiling cuts the N outputs into `channels`-wide tiles and the
// K inputs into `cols`-wide chunks (rows == 1). Loop order: WeightsOuter keeps a weight
// tile in L1 while the inputs stream past it; InputsOuter the other way round.
#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include "ir/graph.h"
#include "ir/target.h"

namespace glider::passes {

enum class LayerKind { Conv, Pool, Dense };
enum class LoopOrder : int { WeightsOuter = 0, InputsOuter = 1 };
enum class CoreSplit : int { Rows = 0, Channels = 1 };

struct LayerShape {
  std::string name;
  LayerKind kind = LayerKind::Conv;
  int64_t in_h = 1, in_w = 1, in_c = 1;     // dense: in_c = K
  int64_t out_h = 1, out_w = 1, out_c = 1;  // dense: out_c = N
  int64_t kh = 1, kw = 1, sh = 1, sw = 1, pt = 0, pl = 0;
  int64_t in_elem = 1, out_elem = 1, weight_elem = 1;  // bytes per element
  int64_t channel_bytes = 0;  // per output channel beside the weights: bias, multiplier, shift
  bool weights_in_l3 = false, input_in_l3 = false, output_in_l3 = false;
  // A pruned dense layer (sparse=[1]): the share of the dense MACs that remain (the
  // nonzeros) and the compressed weight bytes over the dense ones (3 bytes a nonzero plus
  // row pointers, at most 1: the backend keeps a tile dense where that is smaller).
  double mac_fraction = 1.0, weight_fraction = 1.0;

  int64_t macs() const;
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

struct LayerCost {
  bool fits = false;        // footprint within the L1 budget
  int64_t l1_bytes = 0;     // footprint, double buffers included
  int64_t tiles = 0;
  int64_t l2_to_l1_bytes = 0, l1_to_l2_bytes = 0, l3_to_l2_bytes = 0, l2_to_l3_bytes = 0;
  int64_t transfers = 0, l3_transfers = 0;
  double compute_cycles = 0, dma_cycles = 0, l3_cycles = 0, total_cycles = 0;
  CoreSplit split = CoreSplit::Rows;
  const char* bound() const;  // "compute", "L2-L1 DMA" or "L3"
};

// The tiling problem of a node, or nullopt for nodes that are not tiled (flatten is a
// view; relu folds into its producer). Sizes come from the node's types (int8 after
// quantize, f32 before).
std::optional<LayerShape> layer_shape(const ir::Graph& graph, const ir::Node& node);

// Upper bounds of the tiling variables (rows, cols, channels).
Tiling max_tiling(const LayerShape& layer);

int64_t l1_footprint(const LayerShape& layer, const Tiling& tiling, const ir::Target& target);
LayerCost layer_cost(const LayerShape& layer, const Tiling& tiling, const ir::Target& target);

}  // namespace glider::passes
