// Tile-size search for one layer, three ways, all minimising passes/cost_model.h's total
// cycles subject to the L1 budget:
//
//  nlopt       NLopt's DIRECT-L (NLOPT_GN_DIRECT_L, deterministic global search) over the
//              continuous box of log(tile size) per variable, for each loop order. The
//              objective evaluates the integer cost at the rounded point (integrality);
//              a tiling that overflows L1 costs 1e18 x (1 + footprint / budget), a penalty
//              that still points toward feasible sizes (the memory constraint). The best
//              point is then polished by a steepest-descent integer search (steps of 1
//              and 2, doubling, halving, the balanced size for one tile more or fewer;
//              single and paired moves) in both loop orders until nothing improves.
//  exhaustive  every integer tiling and both loop orders: the ground truth.
//  heuristic   DORY-like: among feasible tilings, maximise L1 use plus shape bonuses
//              (channels a multiple of the register block, rows a multiple of the cores,
//              whole rows), without looking at the cost model.
#pragma once

#include <cstdint>
#include <string>

#include "passes/cost_model.h"

namespace glider::passes {

enum class TunerKind { NLopt, Exhaustive, Heuristic };
TunerKind parse_tuner(const std::string& name);  // UserError listing the tuners
const char* tuner_name(TunerKind kind);

struct TuneResult {
  Tiling tiling;
  LayerCost cost;
  int64_t evaluations = 0;  // cost-model calls
  double seconds = 0;
};

// UserError if even the smallest tiles do not fit: names the layer, the smallest
// footprint and the budget.
TuneResult tune_layer(const LayerShape& layer, const ir::Target& target, TunerKind tuner);

// The smallest possible footprint over both loop orders (all tile sizes 1).
int64_t min_footprint(const LayerShape& layer, const ir::Target& target);

}  // namespace glider::passes
