// Where PPO training time goes: runs glider's trainer (rl::train, the real code path) under
// libtorch's profiler and prints, per operator, the calls and the self time (time in the op
// minus the ops it called), and per phase of the trainer (the RECORD_USER_SCOPE ranges in
// models/rl/ppo.cpp: rollout, forward + loss, backward, optimiser) the inclusive time.
// Only the calling thread records; an op's time includes its OpenMP workers' share.
//
//   glider_bench_rl_profile [--env drone] [--image 129x97] [--updates 1] [--threads 2]
//                           [--envs 16] [--rollout 128] [--minibatches 4] [--epochs 4] [--top 25]
//                           [--shapes 1]   (one row per op and input shapes)
//                           [--reuse 0]    (libtorch's own CPU allocator, see below)
//
// The profiler costs a little per op (microseconds; at 129x97 the ops take milliseconds),
// but its own allocations (an event per op) fragment glibc's heap, so that the trainer's
// freed tens-of-MB blocks no longer fit the next request and fresh pages are faulted in
// again: with libtorch's allocator, a profiled 129x97 update took ~400k minor faults
// against none in an unprofiled one, and the element-wise ops looked 50-100x slower than
// they are. So this tool gives libtorch a CPU allocator that keeps freed blocks for reuse
// by size (what the trainer's heap achieves unprofiled), and reports the faults it saw;
// --reuse 0 keeps libtorch's own allocator.
#include <c10/core/CPUAllocator.h>
#include <sys/resource.h>
#include <torch/csrc/autograd/profiler_legacy.h>
#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <mutex>
#include <string>
#include <vector>

#include "models/rl/ppo.h"

namespace {

// libtorch CPU allocator that keeps every freed block and hands it out again for a request
// of the same size. A 64-byte header before the data holds the size, so the data pointer
// is the deleter's context (what raw_allocate needs). Never returns memory: a bench only.
class ReusingAllocator final : public c10::Allocator {
 public:
  c10::DataPtr allocate(size_t n) const override {
    void* data = take(n);
    return {data, data, &release, c10::Device(c10::DeviceType::CPU)};
  }
  c10::DeleterFnPtr raw_deleter() const override { return &release; }

 private:
  static constexpr size_t kHeader = 64;
  static std::mutex& mutex() {
    static std::mutex m;
    return m;
  }
  static std::map<size_t, std::vector<char*>>& free_blocks() {
    static std::map<size_t, std::vector<char*>> f;
    return f;
  }
  static void* take(size_t n) {
    {
      std::lock_guard<std::mutex> g(mutex());
      auto it = free_blocks().find(n);
      if (it != free_blocks().end() && !it->second.empty()) {
        char* base = it->second.back();
        it->second.pop_back();
        return base + kHeader;
      }
    }
    void* base = nullptr;
    if (posix_memalign(&base, kHeader, n + kHeader) != 0) throw std::bad_alloc();
    *static_cast<size_t*>(base) = n;
    return static_cast<char*>(base) + kHeader;
  }
  static void release(void* data) {
    if (!data) return;
    char* base = static_cast<char*>(data) - kHeader;
    std::lock_guard<std::mutex> g(mutex());
    free_blocks()[*reinterpret_cast<size_t*>(base)].push_back(base);
  }
};

long minor_faults() {
  struct rusage u;
  getrusage(RUSAGE_SELF, &u);
  return u.ru_minflt;
}

using torch::autograd::profiler::LegacyEvent;
using torch::autograd::profiler::thread_event_lists;

struct Totals {
  int64_t calls = 0;
  double self_us = 0, total_us = 0;
};

std::string shape_text(const std::vector<std::vector<int64_t>>& shapes) {
  std::string s;
  for (const auto& shape : shapes) {
    if (shape.empty()) continue;
    s += s.empty() ? " [" : " x [";
    for (size_t i = 0; i < shape.size(); ++i) s += (i ? "," : "") + std::to_string(shape[i]);
    s += "]";
  }
  return s;
}

// Self and inclusive time per name (and input shapes, when recorded) from push/pop pairs,
// thread by thread.
std::map<std::string, Totals> aggregate(const thread_event_lists& lists, bool by_shape) {
  std::map<std::string, Totals> out;
  for (const auto& events : lists) {
    struct Open {
      const LegacyEvent* push;
      double children_us;
    };
    std::vector<Open> stack;
    for (const LegacyEvent& e : events) {
      if (e.kindStr() == "push") {
        stack.push_back({&e, 0.0});
      } else if (e.kindStr() == "pop" && !stack.empty()) {
        const Open o = stack.back();
        stack.pop_back();
        const double us = o.push->cpuElapsedUs(e);
        std::string key = o.push->name();
        if (by_shape && key.rfind("ppo::", 0) != 0) key += shape_text(o.push->shapes());
        Totals& t = out[key];
        ++t.calls;
        t.total_us += us;
        t.self_us += us - o.children_us;
        if (!stack.empty()) stack.back().children_us += us;
      }
    }
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  glider::rl::PpoConfig c;
  c.env = "drone";
  c.width = 129;
  c.height = 97;
  c.quiet = true;
  int updates = 1, top = 25;
  bool by_shape = false, reuse = true;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string k = argv[i], v = argv[i + 1];
    if (k == "--env") c.env = v;
    else if (k == "--image") std::sscanf(v.c_str(), "%dx%d", &c.width, &c.height);
    else if (k == "--updates") updates = std::atoi(v.c_str());
    else if (k == "--threads") c.threads = std::atoi(v.c_str());
    else if (k == "--envs") c.num_envs = std::atoi(v.c_str());
    else if (k == "--rollout") c.num_steps = std::atoi(v.c_str());
    else if (k == "--minibatches") c.num_minibatches = std::atoi(v.c_str());
    else if (k == "--epochs") c.update_epochs = std::atoi(v.c_str());
    else if (k == "--top") top = std::atoi(v.c_str());
    else if (k == "--shapes") by_shape = v == "1";
    else if (k == "--reuse") reuse = v == "1";
    else {
      std::fprintf(stderr, "unknown option %s\n", k.c_str());
      return 2;
    }
  }
  c.total_steps = static_cast<int64_t>(c.num_envs) * c.num_steps * updates;
  c.checkpoint_every = 1 << 30;  // the final checkpoint only
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "glider_bench_rl_profile";
  std::filesystem::remove_all(dir);
  c.out_dir = dir.string();

  static ReusingAllocator reusing;
  if (reuse) c10::SetCPUAllocator(&reusing, /*priority=*/1);
  std::map<std::string, Totals> ops;
  const long faults0 = minor_faults();
  const auto t0 = std::chrono::steady_clock::now();
  {
    torch::autograd::profiler::TLSLegacyProfilerGuard guard(
        torch::profiler::impl::ProfilerConfig(torch::profiler::impl::ProfilerState::CPU, by_shape),
        [&](const thread_event_lists& lists) { ops = aggregate(lists, by_shape); });
    glider::rl::train(c);
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const long faults = minor_faults() - faults0;
  std::filesystem::remove_all(dir);

  const int64_t steps = c.total_steps;
  std::printf("# %s %dx%d, %d envs x %d steps x %d updates (%lld steps), %d minibatches x %d epochs, %d threads: "
              "%.1f s wall, %.1f steps/s, %ld minor page faults (%s allocator)\n",
              c.env.c_str(), c.width, c.height, c.num_envs, c.num_steps, updates, static_cast<long long>(steps),
              c.num_minibatches, c.update_epochs, c.threads, wall, steps / wall, faults,
              reuse ? "reusing" : "libtorch's");
  std::printf("\n%-28s %8s %12s %7s\n", "phase (inclusive)", "calls", "ms", "share");
  for (const auto& [name, t] : ops)
    if (name.rfind("ppo::", 0) == 0)
      std::printf("%-28s %8lld %12.1f %6.1f%%\n", name.c_str(), static_cast<long long>(t.calls), t.total_us / 1e3,
                  100 * t.total_us / 1e6 / wall);
  std::vector<std::pair<std::string, Totals>> sorted;
  double self_sum = 0;
  for (const auto& [name, t] : ops) {
    if (name.rfind("ppo::", 0) == 0) continue;
    sorted.push_back({name, t});
    self_sum += t.self_us;
  }
  std::sort(sorted.begin(), sorted.end(), [](const auto& a, const auto& b) { return a.second.self_us > b.second.self_us; });
  const int w = by_shape ? 90 : 44;
  std::printf("\n%-*s %8s %12s %12s %7s\n", w, "op (self time)", "calls", "self ms", "incl. ms", "share");
  for (int i = 0; i < top && i < static_cast<int>(sorted.size()); ++i) {
    const auto& [name, t] = sorted[i];
    std::printf("%-*s %8lld %12.1f %12.1f %6.1f%%\n", w, name.substr(0, w).c_str(), static_cast<long long>(t.calls),
                t.self_us / 1e3, t.total_us / 1e3, 100 * t.self_us / 1e6 / wall);
  }
  std::printf("%-*s %8s %12.1f %12s %6.1f%%\n", w, "all ops", "", self_sum / 1e3, "", 100 * self_sum / 1e6 / wall);
  return 0;
}
