#include "passes/tuners.h"

#include <nlopt.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include "ir/support.h"

namespace glider::passes {

namespace {

constexpr double kInfeasible = 1e18;

struct Search {
  const LayerShape& layer;
  const ir::Target& target;
  int64_t evaluations = 0;
  Tiling best;
  LayerCost best_cost;
  bool have = false;

  // Cost of a tiling; infeasible ones get the penalty.
  double objective(const Tiling& t) {
    ++evaluations;
    const LayerCost c = layer_cost(layer, t, target);
    if (!c.fits) return kInfeasible * (1.0 + static_cast<double>(c.l1_bytes) / static_cast<double>(target.l1_budget()));
    if (!have || c.total_cycles < best_cost.total_cycles) {
      best = t;
      best.split = c.split;
      best_cost = c;
      have = true;
    }
    return c.total_cycles;
  }
};

// The tuned variables of a layer: dense tiles (cols = input chunk, channels = outputs);
// conv/pool tiles (rows, cols, channels).
int dims(const LayerShape& l) { return l.kind == ir::TiledKind::Dense ? 2 : 3; }

Tiling from_vector(const LayerShape& l, const int64_t* v, LoopOrder order) {
  Tiling t;
  t.order = order;
  if (l.kind == ir::TiledKind::Dense) {
    t.rows = 1;
    t.cols = v[0];
    t.channels = v[1];
  } else {
    t.rows = v[0];
    t.cols = v[1];
    t.channels = v[2];
  }
  return t;
}

std::vector<int64_t> upper(const LayerShape& l) {
  const Tiling m = max_tiling(l);
  if (l.kind == ir::TiledKind::Dense) return {m.cols, m.channels};
  return {m.rows, m.cols, m.channels};
}

struct NloptData {
  Search* search;
  LoopOrder order;
  std::vector<int64_t> hi;
};

double nlopt_objective(unsigned n, const double* x, double*, void* data) {
  auto* d = static_cast<NloptData*>(data);
  std::vector<int64_t> v(3, 1);
  for (unsigned i = 0; i < n; ++i) v[i] = std::clamp<int64_t>(std::llround(std::exp(x[i])), 1, d->hi[i]);
  return d->search->objective(from_vector(d->search->layer, v.data(), d->order));
}

// Neighbours of one tiling variable: small steps, doubling and halving, and the balanced
// sizes (ceil(total / count)) for one tile more or fewer, which is where the cost model's
// ceil divisions change.
std::vector<int64_t> neighbours(int64_t x, int64_t hi) {
  const int64_t count = (hi + x - 1) / x;
  std::vector<int64_t> c = {x - 1, x + 1, x - 2, x + 2, x * 2, x / 2, hi};
  for (int64_t n : {count - 2, count - 1, count + 1, count + 2}) {
    if (n >= 1) c.push_back((hi + n - 1) / n);
  }
  std::vector<int64_t> out;
  for (int64_t v : c) {
    if (v >= 1 && v <= hi && v != x) out.push_back(v);
  }
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

// Steepest-descent integer search from `v` (within bounds) over single-variable and
// two-variable moves (one tile grows while another shrinks to stay within L1); the best
// point lands in `s`.
void polish(Search& s, std::vector<int64_t> v, LoopOrder order, const std::vector<int64_t>& hi) {
  const size_t n = v.size();
  v.resize(3, 1);
  double cur = s.objective(from_vector(s.layer, v.data(), order));
  for (int round = 0; round < 200; ++round) {
    std::vector<int64_t> best = v;
    double best_cost = cur;
    auto consider = [&](const std::vector<int64_t>& point) {
      const double c = s.objective(from_vector(s.layer, point.data(), order));
      if (c < best_cost) {
        best_cost = c;
        best = point;
      }
    };
    for (size_t i = 0; i < n; ++i) {
      for (int64_t a : neighbours(v[i], hi[i])) {
        std::vector<int64_t> w = v;
        w[i] = a;
        consider(w);
        for (size_t j = 0; j < n; ++j) {
          if (j == i) continue;
          for (int64_t b : neighbours(v[j], hi[j])) {
            std::vector<int64_t> u = w;
            u[j] = b;
            consider(u);
          }
        }
      }
    }
    if (!(best_cost < cur)) return;
    v = best;
    cur = best_cost;
  }
}

void run_nlopt(Search& s) {
  const int n = dims(s.layer);
  const std::vector<int64_t> hi = upper(s.layer);
  for (LoopOrder order : {LoopOrder::WeightsOuter, LoopOrder::InputsOuter}) {
    NloptData data{&s, order, hi};
    nlopt_opt opt = nlopt_create(NLOPT_GN_DIRECT_L, static_cast<unsigned>(n));
    std::vector<double> lo(static_cast<size_t>(n), 0.0), up(static_cast<size_t>(n)), x(static_cast<size_t>(n));
    for (int i = 0; i < n; ++i) {
      up[static_cast<size_t>(i)] = std::log(static_cast<double>(hi[static_cast<size_t>(i)]) + 0.49);
      x[static_cast<size_t>(i)] = 0.5 * up[static_cast<size_t>(i)];
    }
    nlopt_set_lower_bounds(opt, lo.data());
    nlopt_set_upper_bounds(opt, up.data());
    nlopt_set_min_objective(opt, nlopt_objective, &data);
    nlopt_set_maxeval(opt, 4000);
    double value = 0;
    nlopt_optimize(opt, x.data(), &value);  // a stop by maxeval is expected, not an error
    nlopt_destroy(opt);
  }
  if (!s.have) return;
  // Polish from the best point, in both loop orders, until neither improves.
  for (int round = 0; round < 8; ++round) {
    const double before = s.best_cost.total_cycles;
    for (LoopOrder order : {LoopOrder::WeightsOuter, LoopOrder::InputsOuter}) {
      const Tiling b = s.best;
      const std::vector<int64_t> v = s.layer.kind == ir::TiledKind::Dense ? std::vector<int64_t>{b.cols, b.channels}
                                                                      : std::vector<int64_t>{b.rows, b.cols, b.channels};
      polish(s, v, order, hi);
    }
    if (!(s.best_cost.total_cycles < before)) break;
  }
}

void run_exhaustive(Search& s) {
  const std::vector<int64_t> hi = upper(s.layer);
  for (LoopOrder order : {LoopOrder::WeightsOuter, LoopOrder::InputsOuter}) {
    if (s.layer.kind == ir::TiledKind::Dense) {
      for (int64_t n = 1; n <= hi[1]; ++n) {
        for (int64_t k = 1; k <= hi[0]; ++k) {
          const int64_t v[3] = {k, n, 1};
          s.objective(from_vector(s.layer, v, order));
        }
      }
    } else {
      for (int64_t r = 1; r <= hi[0]; ++r) {
        for (int64_t c = 1; c <= hi[1]; ++c) {
          for (int64_t ch = 1; ch <= hi[2]; ++ch) {
            const int64_t v[3] = {r, c, ch};
            s.objective(from_vector(s.layer, v, order));
          }
        }
      }
    }
  }
}

// DORY-like: the feasible tiling with the largest L1 use plus shape bonuses.
void run_heuristic(Search& s) {
  const LayerShape& l = s.layer;
  const ir::Target& t = s.target;
  const std::vector<int64_t> hi = upper(l);
  // The kernels' granules (runtime/gap8/glider_gap8_model.h): 4 output channels per
  // register block, 4 input bytes per SIMD word.
  const int64_t channel_block = l.kind == ir::TiledKind::Pool ? 1 : GLIDER_GAP8_CHANNEL_GRANULE, simd_word = 4;
  double best_score = -1;
  Tiling chosen;
  auto consider = [&](const Tiling& tile) {
    const int64_t fp = l1_footprint(l, tile, t);
    if (fp > t.l1_budget() || !layer_cost(l, tile, t).fits) return;
    double score = static_cast<double>(fp) / static_cast<double>(t.l1_budget());
    score += (tile.channels % channel_block == 0 || tile.channels == l.out_c) ? 0.5 : 0.0;
    if (l.kind != ir::TiledKind::Dense) {
      score += (tile.rows % t.cores == 0 || tile.rows == l.out_h) ? 0.5 : 0.0;
      score += tile.cols == l.out_w ? 0.5 : 0.0;
    } else {
      score += (tile.cols % simd_word == 0 || tile.cols == l.in_c) ? 0.5 : 0.0;
    }
    if (score > best_score) {
      best_score = score;
      chosen = tile;
    }
  };
  if (l.kind == ir::TiledKind::Dense) {
    // Whole input rows when they fit, else the largest chunk that does; then all the
    // output neurons that fit beside it.
    for (int64_t chunk = hi[0]; chunk >= 1; chunk = chunk > 1 ? (chunk + 1) / 2 : 0) {
      for (int64_t n = hi[1]; n >= 1; n = n > 1 ? (n + 1) / 2 : 0) {
        const int64_t v[3] = {chunk, n, 1};
        consider(from_vector(l, v, LoopOrder::WeightsOuter));
        if (n == 1) break;
      }
      if (best_score >= 0 || chunk == 1) break;
    }
  } else {
    for (int64_t r = 1; r <= hi[0]; ++r) {
      for (int64_t c = 1; c <= hi[1]; ++c) {
        for (int64_t ch = 1; ch <= hi[2]; ++ch) {
          const int64_t v[3] = {r, c, ch};
          consider(from_vector(l, v, LoopOrder::WeightsOuter));
        }
      }
    }
  }
  if (best_score >= 0) s.objective(chosen);
}

}  // namespace

TunerKind parse_tuner(const std::string& name) {
  if (name == "nlopt") return TunerKind::NLopt;
  if (name == "exhaustive") return TunerKind::Exhaustive;
  if (name == "heuristic") return TunerKind::Heuristic;
  user_error("unknown tuner " + quote(name) + "; the tuners are nlopt, exhaustive, heuristic");
}

const char* tuner_name(TunerKind kind) {
  switch (kind) {
    case TunerKind::NLopt: return "nlopt";
    case TunerKind::Exhaustive: return "exhaustive";
    case TunerKind::Heuristic: return "heuristic";
  }
  return "?";
}

int64_t min_footprint(const LayerShape& layer, const ir::Target& target) {
  int64_t best = std::numeric_limits<int64_t>::max();
  for (LoopOrder order : {LoopOrder::WeightsOuter, LoopOrder::InputsOuter}) {
    Tiling t;
    t.order = order;
    best = std::min(best, l1_footprint(layer, t, target));
  }
  return best;
}

TuneResult tune_layer(const LayerShape& layer, const ir::Target& target, TunerKind tuner) {
  const int64_t smallest = min_footprint(layer, target);
  if (smallest > target.l1_budget()) {
    user_error("layer " + quote(layer.name) + " cannot be tiled for target " + quote(target.name) +
               ": its smallest tiles need " + std::to_string(smallest) + " bytes of L1, the budget is " +
               std::to_string(target.l1_budget()) + " (memory.l1.bytes minus stacks and reserved bytes)");
  }
  const auto start = std::chrono::steady_clock::now();
  Search s{layer, target, 0, {}, {}, false};
  switch (tuner) {
    case TunerKind::NLopt: run_nlopt(s); break;
    case TunerKind::Exhaustive: run_exhaustive(s); break;
    case TunerKind::Heuristic: run_heuristic(s); break;
  }
  GLIDER_INTERNAL_CHECK(s.have, "tuner found no feasible tiling for " + layer.name + " though the smallest fits");
  TuneResult r;
  r.tiling = s.best;
  r.cost = s.best_cost;
  r.evaluations = s.evaluations;
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return r;
}

}  // namespace glider::passes
