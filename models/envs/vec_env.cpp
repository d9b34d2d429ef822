#include "models/envs/vec_env.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "models/envs/rng.h"

namespace glider::envs {

bool in_batch_share(int64_t g, double fraction) {
  return std::floor(static_cast<double>(g + 1) * fraction) > std::floor(static_cast<double>(g) * fraction);
}

VecEnv::VecEnv(const std::string& name, int num_envs, const EnvOptions& options, uint64_t run_seed, int first_index,
               double randomized_fraction)
    : run_seed_(run_seed), first_index_(first_index) {
  if (first_index < 0) throw std::invalid_argument("first environment index must be >= 0");
  if (num_envs < 1 || num_envs > 4096)
    throw std::invalid_argument("number of environments " + std::to_string(num_envs) + " out of range 1..4096");
  if (!(randomized_fraction >= 0 && randomized_fraction <= 1))
    throw std::invalid_argument("randomised fraction " + std::to_string(randomized_fraction) + " out of range 0..1");
  for (int i = 0; i < num_envs; ++i) {
    EnvOptions o = options;
    o.domain_randomization = options.domain_randomization && in_batch_share(first_index + i, randomized_fraction);
    randomized_.push_back(o.domain_randomization);
    envs_.push_back(make_env(name, o));
  }
  max_tokens_ = info().instructions->max_tokens();
  const size_t n = envs_.size();
  episode_.assign(n, 0);
  actions_.assign(n, {});
  returns_.assign(n, 0);
  obs_.assign(n * obs_size(), 0);
  tokens_.assign(n * max_tokens_, 0);
  token_counts_.assign(n, 0);
  instruction_index_.assign(n, 0);
  target_.assign(n, 0);
  rewards_.assign(n, 0);
  terminated_.assign(n, 0);
  truncated_.assign(n, 0);
  success_.assign(n, 0);
  reset();
}

size_t VecEnv::obs_size() const {
  const EnvInfo& in = info();
  return static_cast<size_t>(in.obs_width) * in.obs_height * in.obs_channels;
}

void VecEnv::reset() {
  std::fill(episode_.begin(), episode_.end(), 0);
  finished_.clear();
  for (int i = 0; i < size(); ++i) start_episode(i);
}

void VecEnv::start_episode(int i) {
  envs_[i]->reset(derive_seed(run_seed_, static_cast<uint64_t>(first_index_ + i), episode_[i]));
  returns_[i] = 0;
  actions_[i].clear();
  copy_out(i);
}

void VecEnv::copy_out(int i) {
  const Image& o = envs_[i]->observation();
  if (!o.empty()) std::copy(o.pixels.begin(), o.pixels.end(), obs_.begin() + i * obs_size());
  const Instruction& ins = envs_[i]->instruction();
  int32_t* t = &tokens_[static_cast<size_t>(i) * max_tokens_];
  std::fill(t, t + max_tokens_, 0);
  std::copy(ins.tokens.begin(), ins.tokens.end(), t);
  token_counts_[i] = static_cast<int32_t>(ins.tokens.size());
  instruction_index_[i] = ins.index;
  target_[i] = ins.target;
}

void VecEnv::step(const int* actions) {
  for (int i = 0; i < size(); ++i) {
    const StepResult r = envs_[i]->step(actions[i]);
    rewards_[i] = r.reward;
    terminated_[i] = r.terminated;
    truncated_[i] = r.truncated;
    success_[i] = r.success;
    returns_[i] += r.reward;
    actions_[i].push_back(actions[i]);
    if (r.terminated || r.truncated) {
      finished_.push_back({i, envs_[i]->step_count(), returns_[i], r.success, envs_[i]->instruction().index});
      ++episode_[i];
      start_episode(i);
    } else {
      copy_out(i);
    }
  }
}

VecEnvPosition VecEnv::position() const { return {episode_, actions_}; }

void VecEnv::restore(const VecEnvPosition& p) {
  if (p.episode.size() != envs_.size() || p.actions.size() != envs_.size())
    throw std::invalid_argument("environment position for " + std::to_string(p.episode.size()) +
                                " environments restored into " + std::to_string(envs_.size()));
  finished_.clear();
  for (int i = 0; i < size(); ++i) {
    episode_[i] = p.episode[i];
    start_episode(i);
    rewards_[i] = 0;
    terminated_[i] = truncated_[i] = success_[i] = 0;
    for (size_t k = 0; k < p.actions[i].size(); ++k) {
      const StepResult r = envs_[i]->step(p.actions[i][k]);
      if (r.terminated || r.truncated)
        throw std::invalid_argument("environment " + std::to_string(i) + ": the episode ends at replayed action " +
                                    std::to_string(k + 1) + " of " + std::to_string(p.actions[i].size()) +
                                    " (a position from another run seed or environment?)");
      rewards_[i] = r.reward;
      returns_[i] += r.reward;
    }
    actions_[i] = p.actions[i];
    copy_out(i);
  }
}

}  // namespace glider::envs
