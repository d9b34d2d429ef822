// Steps per second of each environment on one core, per observation size, with and without
// rendering. Random actions (drawn before timing), reset when an episode ends (resets are part
// of the measured loop, as in training). Run: build/bin/glider_bench_envs
#include <benchmark/benchmark.h>

#include <vector>

#include "models/envs/env.h"
#include "models/envs/rng.h"

namespace {

using namespace glider::envs;

void run(benchmark::State& state, const char* name, int width, int height, bool render, bool symbolic) {
  EnvOptions o;
  o.width = width;
  o.height = height;
  o.render = render;
  o.symbolic = symbolic;
  auto env = make_env(name, o);
  Rng rng(1);
  std::vector<int> actions(1 << 16);
  for (int& a : actions) a = rng.uniform_int(0, static_cast<int>(env->info().action_names.size()));
  uint64_t episode = 0;
  env->reset(episode);
  size_t i = 0;
  for (auto _ : state) {
    const StepResult r = env->step(actions[i++ & (actions.size() - 1)]);
    if (r.terminated || r.truncated) env->reset(++episode);
    benchmark::DoNotOptimize(env->observation().pixels.data());
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["episodes"] = static_cast<double>(episode);
}

#define ENV_BENCH(label, ...) \
  BENCHMARK_CAPTURE(run, label, __VA_ARGS__)->Unit(benchmark::kMicrosecond)

ENV_BENCH(gotodoor_symbolic, "gotodoor", 0, 0, true, true);
ENV_BENCH(gotodoor_rgb_56x56, "gotodoor", 56, 56, true, false);
ENV_BENCH(gotodoor_no_render, "gotodoor", 0, 0, false, true);
ENV_BENCH(boxroom_80x60, "boxroom", 80, 60, true, false);
ENV_BENCH(boxroom_64x48, "boxroom", 64, 48, true, false);
ENV_BENCH(boxroom_324x244, "boxroom", 324, 244, true, false);
ENV_BENCH(boxroom_no_render, "boxroom", 80, 60, false, false);
ENV_BENCH(drone_64x48, "drone", 64, 48, true, false);
ENV_BENCH(drone_129x97, "drone", 129, 97, true, false);
ENV_BENCH(drone_324x244, "drone", 324, 244, true, false);
ENV_BENCH(drone_no_render, "drone", 64, 48, false, false);
ENV_BENCH(drone_obstacles_64x48, "drone-obstacles", 64, 48, true, false);
ENV_BENCH(drone_obstacles_324x244, "drone-obstacles", 324, 244, true, false);
ENV_BENCH(drone_obstacles_no_render, "drone-obstacles", 64, 48, false, false);

}  // namespace

BENCHMARK_MAIN();
