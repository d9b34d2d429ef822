// Deterministic random numbers for the environments.
//
// The standard library's distributions are implementation-defined, so an episode drawn with
// them could differ between libstdc++ and libc++. This generator (xoshiro256** seeded through
// splitmix64, both public-domain algorithms by Vigna) and the helpers below are fully
// specified here: the same seed gives the same episode on every platform.
#pragma once

#include <array>
#include <cstdint>

namespace glider::envs {

// One step of splitmix64: a good 64-bit mixer, used for seeding and for deriving
// per-environment, per-episode seeds from a run seed.
inline uint64_t splitmix64(uint64_t& state) {
  uint64_t z = (state += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

// Seed of episode `episode` of environment `index` in a run seeded with `run_seed`.
inline uint64_t derive_seed(uint64_t run_seed, uint64_t index, uint64_t episode) {
  uint64_t s = run_seed;
  uint64_t a = splitmix64(s);
  s = a ^ (index * 0xD1B54A32D192ED03ull);
  uint64_t b = splitmix64(s);
  s = b ^ (episode * 0x8CB92BA72F3D8DD7ull);
  return splitmix64(s);
}

class Rng {
 public:
  explicit Rng(uint64_t seed = 0) { reseed(seed); }

  void reseed(uint64_t seed) {
    uint64_t s = seed;
    for (uint64_t& w : s_) w = splitmix64(s);
  }

  // The generator's whole state, to checkpoint it and continue the same stream later.
  std::array<uint64_t, 4> state() const { return {s_[0], s_[1], s_[2], s_[3]}; }
  void set_state(const std::array<uint64_t, 4>& s) {
    for (int i = 0; i < 4; ++i) s_[i] = s[i];
  }

  uint64_t next_u64() {
    const uint64_t result = rotl(s_[1] * 5, 7) * 9;
    const uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = rotl(s_[3], 45);
    return result;
  }

  // Uniform integer in [lo, hi), hi > lo. Rejection sampling: no modulo bias.
  int uniform_int(int lo, int hi) {
    const uint64_t range = static_cast<uint64_t>(static_cast<int64_t>(hi) - lo);
    const uint64_t limit = UINT64_MAX - UINT64_MAX % range;
    uint64_t x;
    do {
      x = next_u64();
    } while (x >= limit);
    return lo + static_cast<int>(x % range);
  }

  // Uniform double in [0, 1) with 53 random bits.
  double uniform01() { return static_cast<double>(next_u64() >> 11) * 0x1.0p-53; }

  // Uniform float in [lo, hi).
  float uniform(float lo, float hi) { return lo + static_cast<float>(uniform01()) * (hi - lo); }

 private:
  static uint64_t rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  uint64_t s_[4];
};

}  // namespace glider::envs
