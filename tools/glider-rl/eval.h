// glider-rl record and eval: calibration frames from an environment, and the closed-loop
// success rate of a model — as float, as the int8 reference, or as the emitted x86 int8
// code itself — inside the environment.
#pragma once

#include <cstdint>
#include <iosfwd>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "models/envs/env.h"

namespace glider::rl_tools {

struct RecordOptions {
  std::string env = "gotodoor";
  int episodes = 64;
  int max_frames = 2048;      // cap on the frames written
  float random_actions = 0.3f;  // share of random actions mixed into the oracle's (covers more states)
  int keep_every = 1;         // keep every k-th frame (spreads a few frames over many episodes)
  uint64_t seed = 0;
  envs::EnvOptions env_options;
  std::string out_file;       // .npy, N x H x W x C uint8
};

// Writes observations of `episodes` episodes; returns the number of frames written.
int record(const RecordOptions& o, std::ostream& log);

// Records `frames` calibration frames for the model at `model_json` (its image size, from
// `env`, seed `seed`: every 8th frame of as many episodes as it takes) into calibration.npy beside it and
// names the file in model.json ("calibration"), both atomically. compile, golden, tune and
// sim then calibrate int8 on them when no --calib is given.
// `domain_randomization`: record under it (a policy trained that way sees such frames).
void attach_calibration(const std::string& model_json, const std::string& env, int frames, uint64_t seed,
                        std::ostream& log, bool domain_randomization = false);

struct EvalOptions {
  std::string model;           // model.json in glider's format
  std::string env = "gotodoor";
  int episodes = 500;
  std::string policy = "float";  // float | int8 | compiled
  std::string code_dir;        // compiled: emitted x86 int8 code (default: compile into a temporary directory)
  std::string calib;           // int8/compiled: calibration .npy (default: record 512 frames from the environment)
  envs::InstructionSplit split = envs::InstructionSplit::Train;
  uint64_t seed = 1000;        // episode k is seeded with derive_seed(seed, 0, k)
  bool domain_randomization = false;
  bool sample = false;         // sample actions from softmax(logits) instead of taking the argmax
  double temperature = 1.0;    // with sample: softmax(logits / temperature); below 1 nearer the argmax
  std::string fc_density;      // passed to the compiler's sparsify pass (--fc-density)
  // "scramble": replace every non-colour word of each episode's instruction by a random
  // vocabulary word (seeded per episode), to see whether the policy reads more than the
  // colour; "rotate-colors": name the next colour instead of the target's (success then
  // shows how much the colour word decides). Like --instructions novel, both run the float
  // model with its GRU.
  std::string probe;
};

struct EvalResult {
  int episodes = 0, successes = 0;
  int ended_early = 0;  // failures the task's rules ended (wrong object, toggle, collision)
  int timed_out = 0;    // failures that reached the step limit
  std::map<std::string, int> ended_by;  // ended_early by what ended them (StepResult::ended_by)
  // Per target word the instruction named (a colour, or drone-relations' "highest"/"lowest"):
  // episodes and successes, in the instruction set's order.
  std::vector<std::pair<std::string, std::pair<int, int>>> by_target;
  double mean_reward = 0, mean_length = 0;
  // Timed-out episodes: how often each action was taken in their last kTailActions steps
  // (a greedy policy that loops shows it here: hovering, or turning back and forth).
  static constexpr int kTailActions = 50;
  std::vector<std::string> action_names;
  std::vector<int64_t> timeout_tail_actions;  // per action
  int timeouts_stuck = 0;  // timed-out episodes whose last kTailActions steps were one action
};

EvalResult evaluate_policy(const EvalOptions& o, std::ostream& log);
int eval(const EvalOptions& o, std::ostream& out);

// The float constants of a model (any format glider reads), by name: what
// `glider-rl train --init-from MODEL.json` starts from.
std::map<std::string, std::pair<std::vector<int64_t>, std::vector<float>>> read_weights(const std::string& model);

}  // namespace glider::rl_tools
