#include "passes/plan_memory.h"

#include <algorithm>
#include <cstdio>
#include <map>
#include <vector>

#include "ir/support.h"
#include "ir/ops.h"
#include "passes/cost_model.h"
#include "passes/tile.h"

namespace glider::passes {

namespace {

struct Activation {
  std::string name;
  int64_t bytes = 0;
  int first = 0, last = 0;  // node indices; the image is live from -1
};

// Buffers start at 4-byte boundaries: the logits are int32.
int64_t aligned4(int64_t n) { return (n + 3) & ~int64_t{3}; }

// Activations and their lifetimes. Flatten is a view of its input: one buffer.
std::vector<Activation> activations(const ir::Graph& g) {
  std::map<std::string, std::string> buffer_of;  // value -> the buffer holding it
  std::map<std::string, Activation> acts;
  for (const ir::Input& in : g.inputs) {
    if (in.kind != ir::InputKind::Image) continue;
    buffer_of[in.name] = in.name;
    acts[in.name] = {in.name, aligned4(ir::num_elements(in.shape) * static_cast<int64_t>(ir::dtype_size(in.dtype))), -1, -1};
  }
  for (size_t i = 0; i < g.nodes.size(); ++i) {
    const ir::Node& n = g.nodes[i];
    const int idx = static_cast<int>(i);
    for (const std::string& in : n.inputs) {
      auto b = buffer_of.find(in);
      if (b != buffer_of.end()) acts[b->second].last = std::max(acts[b->second].last, idx);
    }
    if (ir::op_traits(n.op).role == ir::OpRole::View) {
      buffer_of[n.name] = buffer_of.at(n.inputs[0]);
      continue;
    }
    buffer_of[n.name] = n.name;
    acts[n.name] = {n.name, aligned4(ir::num_elements(n.shape) * static_cast<int64_t>(ir::dtype_size(n.dtype))), idx, idx};
  }
  for (const ir::Output& o : g.outputs) {
    auto b = buffer_of.find(o.name);
    if (b != buffer_of.end()) acts[b->second].last = static_cast<int>(g.nodes.size());
  }
  std::vector<Activation> out;
  for (auto& [name, a] : acts) out.push_back(a);
  return out;
}

}  // namespace

std::string weights_key(const std::string& layer) { return layer + ".weights"; }

namespace {

bool overlap(const Activation& a, const Activation& b) { return a.first <= b.last && b.first <= a.last; }

}  // namespace

MemoryPlan plan_memory(const ir::Graph& g, const ir::Target& t) {
  MemoryPlan plan;
  int64_t layers = 0;
  for (const ir::Node& n : g.nodes) layers += layer_shape(g, n).has_value();
  plan.l2_budget = t.l2_budget(layers);

  // ---- activations: first-fit, largest first ----
  std::vector<Activation> acts = activations(g);
  std::sort(acts.begin(), acts.end(), [](const Activation& a, const Activation& b) {
    return a.bytes != b.bytes ? a.bytes > b.bytes : a.name < b.name;
  });
  std::vector<std::pair<Activation, int64_t>> placed;
  for (const Activation& a : acts) {
    // Candidate offsets: 0 and the end of every conflicting placed tensor.
    std::vector<int64_t> candidates = {0};
    for (const auto& [b, off] : placed) {
      if (overlap(a, b)) candidates.push_back(off + b.bytes);
    }
    std::sort(candidates.begin(), candidates.end());
    int64_t chosen = 0;
    for (int64_t off : candidates) {
      bool free = true;
      for (const auto& [b, boff] : placed) {
        if (overlap(a, b) && off < boff + b.bytes && boff < off + a.bytes) {
          free = false;
          break;
        }
      }
      if (free) {
        chosen = off;
        break;
      }
    }
    placed.push_back({a, chosen});
    plan.l2_activation_peak = std::max(plan.l2_activation_peak, chosen + a.bytes);
  }
  for (int step = -1; step <= static_cast<int>(g.nodes.size()); ++step) {
    int64_t live = 0;
    for (const Activation& a : acts) live += (a.first <= step && step <= a.last) ? a.bytes : 0;
    plan.l2_live_peak = std::max(plan.l2_live_peak, live);
  }
  // Activations that do not fit stream through L3 too, largest first.
  std::set<std::string> act_l3;
  if (plan.l2_activation_peak > plan.l2_budget) {
    int64_t remaining = plan.l2_activation_peak;
    for (const Activation& a : acts) {
      if (remaining <= plan.l2_budget) break;
      act_l3.insert(a.name);
      remaining -= a.bytes;
    }
    plan.l2_activation_peak = std::max<int64_t>(0, remaining);
  }
  for (const auto& [a, off] : placed) {
    plan.tensors[a.name] = act_l3.count(a.name) ? Placement{"l3", 0, a.bytes} : Placement{"l2", off, a.bytes};
  }

  // ---- weights: resident in L2 while they fit, else L3 (largest first), else flash ----
  std::vector<std::pair<std::string, int64_t>> weights;
  for (const ir::Node& n : g.nodes) {
    if (auto l = layer_shape(g, n); l && l->weight_bytes() > 0) weights.push_back({weights_key(n.name), aligned4(l->weight_bytes())});
  }
  int64_t total = 0;
  for (const auto& [name, bytes] : weights) total += bytes;
  std::vector<std::pair<std::string, int64_t>> by_size = weights;
  std::stable_sort(by_size.begin(), by_size.end(), [](const auto& a, const auto& b) { return a.second > b.second; });
  std::set<std::string> spilled;
  // The L2 staging buffer that weights streamed from L3 pass through: once the layers are
  // tiled, the largest weight tile of a spilled layer (what the lowered code allocates,
  // passes/lower.cpp); before that, two L3 chunks. Spilling more can only enlarge it, so
  // the spill set is recomputed until the staging it needs stops growing.
  std::map<std::string, int64_t> tile_bytes;  // weights key -> its largest weight tile
  for (const ir::Node& n : g.nodes) {
    const auto l = layer_shape(g, n);
    const auto tiling = tiling_of(n);
    if (!l || !tiling || l->weight_bytes() <= 0) continue;
    const int64_t per_channel = l->kind == ir::TiledKind::Dense ? std::min(tiling->cols, l->in_c) : l->kh * l->kw * l->in_c;
    tile_bytes[weights_key(n.name)] = aligned4(std::min(tiling->channels, l->out_c) * per_channel * l->weight_elem);
  }
  auto staging_for = [&] {
    int64_t need = 0;
    bool known = !spilled.empty();
    for (const std::string& name : spilled) {
      auto it = tile_bytes.find(name);
      if (it == tile_bytes.end()) known = false;
      else need = std::max(need, it->second);
    }
    // Overlapped DMA: two slots, the next tile's weights read while this one's are copied.
    return known ? (t.dma_blocking ? need : 2 * need) : 2 * t.l3_chunk_bytes;
  };
  int64_t staging = 2 * t.l3_chunk_bytes;
  auto room = [&] { return plan.l2_budget - plan.l2_activation_peak - (spilled.empty() && act_l3.empty() ? 0 : staging); };
  for (int round = 0; round < 8; ++round) {
    spilled.clear();
    int64_t resident = total;
    for (const auto& [name, bytes] : by_size) {
      if (resident <= room()) break;
      spilled.insert(name);
      resident -= bytes;
    }
    const int64_t need = staging_for();
    if (need <= staging || round == 7) {
      staging = spilled.empty() ? staging : need;
      break;
    }
    staging = need;
  }
  int64_t act_l3_bytes = 0;
  for (const Activation& a : acts) act_l3_bytes += act_l3.count(a.name) ? a.bytes : 0;
  int64_t l2_off = plan.l2_activation_peak, l3_off = act_l3_bytes, flash_off = 0;
  for (const auto& [name, bytes] : weights) {
    if (!spilled.count(name)) {
      plan.tensors[name] = {"l2", l2_off, bytes};
      l2_off += bytes;
      plan.l2_weights += bytes;
    } else if (l3_off + bytes <= t.l3_bytes) {
      plan.tensors[name] = {"l3", l3_off, bytes};
      l3_off += bytes;
    } else if (flash_off + bytes <= t.l3_flash_bytes) {
      // What HyperRAM has left takes this tensor's first bytes (only the first tensor that
      // overflows it finds room there).
      const int64_t ram = std::max<int64_t>(0, std::min(bytes, t.l3_bytes - l3_off));
      plan.tensors[name] = {"flash", flash_off, bytes, ram};
      l3_off += ram;
      flash_off += bytes;
    } else {
      user_error("plan_memory: the weights of " + quote(name) + " (" + std::to_string(bytes) +
                 " bytes) fit neither L2, nor the HyperRAM, nor the HyperFlash of target " + quote(t.name));
    }
  }
  int64_t split = 0;  // bytes of "flash" tensors held in HyperRAM
  for (const auto& [name, p] : plan.tensors) {
    if (p.level == "l3") plan.l3_bytes += p.bytes;
    if (p.level == "flash") split += p.ram_bytes;
  }
  plan.l3_bytes += split;
  plan.flash_bytes = flash_off - split;
  plan.l2_staging = (spilled.empty() && act_l3.empty()) ? 0 : staging;
  plan.l2_total = plan.l2_activation_peak + plan.l2_weights + plan.l2_staging;
  if (plan.l2_total > plan.l2_budget) {
    user_error("plan_memory: the network needs " + std::to_string(plan.l2_total) + " bytes of L2 for its live tensors, "
               "the budget of target " + quote(t.name) + " is " + std::to_string(plan.l2_budget));
  }
  return plan;
}

std::string format_budgets(const ir::Target& t, int64_t layers) {
  char line[640];
  std::snprintf(line, sizeof line,
                "L1 %lld B: cluster stacks %lld B (master %lld + %lld workers x %lld, allocated when the task is sent), "
                "reserved %lld B, tiles %lld B (one arena from pi_cl_l1_malloc: no load image in L2)\n"
                "L2 %lld B: runtime %lld B, kernel code %lld B, layer code %lld B (%lld layers x %lld), FC stack %lld B, "
                "network %lld B\n",
                static_cast<long long>(t.l1_bytes), static_cast<long long>(t.l1_stack_bytes()),
                static_cast<long long>(t.l1_master_stack_bytes), static_cast<long long>(t.cores - 1),
                static_cast<long long>(t.l1_worker_stack_bytes), static_cast<long long>(t.l1_reserved_bytes),
                static_cast<long long>(t.l1_budget()), static_cast<long long>(t.l2_bytes),
                static_cast<long long>(t.l2_runtime_bytes), static_cast<long long>(t.l2_kernel_code_bytes),
                static_cast<long long>(layers * t.l2_code_bytes_per_layer), static_cast<long long>(layers),
                static_cast<long long>(t.l2_code_bytes_per_layer), static_cast<long long>(t.l2_fc_stack_bytes),
                static_cast<long long>(t.l2_budget(layers)));
  return line;
}

std::string format_plan(const MemoryPlan& p) {
  char line[256];
  std::snprintf(line, sizeof line,
                "L2 budget %lld B: activations %lld B (live peak %lld B, fragmentation %lld B), resident weights %lld B, "
                "L3 staging %lld B, prefetch %lld B, total %lld B; L3 HyperRAM %lld B, HyperFlash %lld B\n",
                static_cast<long long>(p.l2_budget), static_cast<long long>(p.l2_activation_peak),
                static_cast<long long>(p.l2_live_peak), static_cast<long long>(p.fragmentation()),
                static_cast<long long>(p.l2_weights), static_cast<long long>(p.l2_staging),
                static_cast<long long>(p.l2_prefetch), static_cast<long long>(p.l2_total), static_cast<long long>(p.l3_bytes),
                static_cast<long long>(p.flash_bytes));
  return line;
}

}  // namespace glider::passes
