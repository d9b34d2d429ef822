// A batch of environments of one kind, stepped together, with automatic reset.
//
// Observations, rewards and flags live in contiguous arrays (environment-major), ready to be
// wrapped as tensors without copying. When an episode ends, the environment is reset at once
// with its next seed; the arrays then hold the new episode's first observation and
// instruction, while rewards and flags describe the step that ended the old one, and the
// finished episode's statistics are appended to `finished()`. Episode k of environment i is
// seeded with derive_seed(run_seed, first_index + i, k): a run is reproducible from its seed
// alone, and a batch made with first_index f is environments f.. of a larger batch (what one
// rank of a data-parallel run steps).
//
// Every environment is a deterministic function of its seed and the actions applied, so the
// whole batch's state is its Position (episode numbers and the actions since each episode
// began): a trainer checkpoints that and restores it by replay, instead of cutting episodes.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "models/envs/env.h"

namespace glider::envs {

struct EpisodeStats {
  int env = 0;
  int length = 0;
  float episode_return = 0;
  bool success = false;
  int instruction = -1;  // Instruction::index of the episode
};

// Where a VecEnv is: per environment, the episode number and the actions taken in it so far.
struct VecEnvPosition {
  std::vector<uint64_t> episode;
  std::vector<std::vector<int>> actions;
};

// Whether batch environment g is in a share `fraction` of the batch spread evenly by index
// (floor((g + 1) f) > floor(g f)): --randomized-fraction's and --greedy-fraction's choice.
bool in_batch_share(int64_t g, double fraction);

class VecEnv {
 public:
  // Environment i is the batch's environment first_index + i (a data-parallel rank steps a
  // slice of a larger batch). With options.domain_randomization, randomized_fraction < 1
  // randomises only that share of the batch, spread evenly by batch index (environment g
  // is randomised when floor((g + 1) f) > floor(g f)), the others render the plain arena.
  VecEnv(const std::string& name, int num_envs, const EnvOptions& options, uint64_t run_seed, int first_index = 0,
         double randomized_fraction = 1.0);

  int size() const { return static_cast<int>(envs_.size()); }
  const EnvInfo& info() const { return envs_[0]->info(); }
  size_t obs_size() const;           // bytes of one observation
  int max_tokens() const { return max_tokens_; }

  // Resets every environment to episode 0 (done by the constructor too).
  void reset();
  // One action per environment.
  void step(const int* actions);

  const uint8_t* observations() const { return obs_.data(); }       // size() x obs_size()
  const int32_t* tokens() const { return tokens_.data(); }          // size() x max_tokens(), 0-padded
  const int32_t* token_counts() const { return token_counts_.data(); }
  const int32_t* instruction_index() const { return instruction_index_.data(); }
  const int32_t* target() const { return target_.data(); }
  const float* rewards() const { return rewards_.data(); }
  const uint8_t* terminated() const { return terminated_.data(); }
  const uint8_t* truncated() const { return truncated_.data(); }
  const uint8_t* success() const { return success_.data(); }
  Env& env(int i) { return *envs_[i]; }
  bool randomized(int i) const { return randomized_[i] != 0; }  // environment i renders under randomisation
  uint64_t episode(int i) const { return episode_[i]; }         // environment i's episode number, from 0
  // The action environment i took at its episode's last step; 0 at the episode's start
  // (what a previous-action policy reads: the drone hovers at take-off).
  int previous_action(int i) const { return actions_[i].empty() ? 0 : actions_[i].back(); }

  // The batch's position, and its restoration on a VecEnv made with the same name, options
  // and run seed: each environment is reset to its episode and the actions replayed, so
  // observations, instructions and episode returns are exactly where they were. rewards()
  // and the flags describe the last replayed step (zeros for an environment at its episode's
  // start); finished() is cleared. Throws std::invalid_argument if the position does not fit
  // (wrong size, or an episode that ends during the replay).
  VecEnvPosition position() const;
  void restore(const VecEnvPosition& position);

  // Episodes finished since the last clear_finished().
  const std::vector<EpisodeStats>& finished() const { return finished_; }
  void clear_finished() { finished_.clear(); }

 private:
  void start_episode(int i);
  void copy_out(int i);

  std::vector<std::unique_ptr<Env>> envs_;
  std::vector<uint8_t> randomized_;  // per environment: made with domain randomisation
  uint64_t run_seed_;
  int first_index_ = 0;
  int max_tokens_ = 0;
  std::vector<uint64_t> episode_;
  std::vector<std::vector<int>> actions_;  // per environment, since its episode began
  std::vector<float> returns_;
  std::vector<uint8_t> obs_;
  std::vector<int32_t> tokens_, token_counts_, instruction_index_, target_;
  std::vector<float> rewards_;
  std::vector<uint8_t> terminated_, truncated_, success_;
  std::vector<EpisodeStats> finished_;
};

}  // namespace glider::envs
