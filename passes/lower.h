// lower: a tiled graph (after `tile`) and its target in, the lowered IR (passes/lowered.h)
// out: per tiled layer its loop nest, L1 buffers, DMA transfers and kernel call, and the
// memory plan. The tuners' cost model, the GAP8 backend and (through that code) the
// simulator all read this one form, so the footprint the tuner planned is the one emitted.
#pragma once

#include "ir/graph.h"
#include "ir/target.h"
#include "passes/lowered.h"

namespace glider::passes {

// One layer under one tiling: what the tuners evaluate (cheap: no per-tile enumeration).
// Buffers are 4-byte aligned in the order input, weights, bias, multiplier, shift,
// output, acc; a buffer whose transfer is issued more than once gets two copies on a
// target that overlaps DMA with compute.
LoweredLayer lower_layer(const LayerShape& layer, const Tiling& tiling, const ir::Target& target);
// The same into `out`, reusing its storage: after the first call with a layer of this kind
// it allocates nothing (what the cost model does for the tuners).
void lower_layer_into(const LayerShape& layer, const Tiling& tiling, const ir::Target& target, LoweredLayer& out);

// Every tiled layer of `graph` (tile attributes set by the tile pass), in node order, with
// the memory plan. UserError naming the layer if one has no tiles.
LoweredGraph lower(const ir::Graph& graph, const ir::Target& target);

}  // namespace glider::passes
