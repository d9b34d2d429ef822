// The one interface every glider training environment implements.
//
// An environment is a deterministic function of its seed: reset(seed) draws a new episode
// (layout, agent pose, target, instruction) from that seed alone, and step(action) advances
// it. Observations are 8-bit, height x width x channels, row-major (the layout the compiler's
// image input takes). Rewards follow the paper: on success R = 1 - 0.2 * step / max_steps,
// otherwise 0 (RewardFormula::Minigrid gives Minigrid's own 1 - 0.9 * step / max_steps).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "models/envs/image.h"
#include "models/envs/instructions.h"

namespace glider::envs {

enum class RewardFormula {
  Paper,     // 1 - 0.2 * step / max_steps on success (the seed paper)
  Minigrid,  // 1 - 0.9 * step / max_steps on success (Farama Minigrid)
};

struct EnvOptions {
  int width = 0;                 // observation width in pixels; 0 = the environment's default
  int height = 0;                // observation height in pixels; 0 = the environment's default
  bool symbolic = false;         // gotodoor only: the 7x7x3 symbolic encoding instead of RGB
  bool render = true;            // false: observations are not produced (oracle tests, logic benchmarks)
  int grid_size = 8;             // gotodoor only: outer grid size, 5..8
  int max_steps = 0;             // episode step limit; 0 = the environment's default
  RewardFormula reward = RewardFormula::Paper;
  InstructionSplit split = InstructionSplit::Train;  // which paraphrase set instructions come from
  bool domain_randomization = false;  // boxroom/drone: random colours, lighting and textures
};

struct StepResult {
  float reward = 0.0f;
  bool terminated = false;  // the episode ended by the task's rules (success or failure)
  bool truncated = false;   // the step limit was reached
  bool success = false;     // the task was completed on this step
  const char* ended_by = nullptr;  // terminated without success: what ended it, e.g. "obstacle"
};

struct EnvInfo {
  std::string name;
  int obs_width = 0, obs_height = 0, obs_channels = 0;
  std::vector<std::string> action_names;
  int max_steps = 0;
  const InstructionSet* instructions = nullptr;
};

class Env {
 public:
  virtual ~Env() = default;

  const EnvInfo& info() const { return info_; }

  // Starts an episode drawn from `seed` alone.
  virtual void reset(uint64_t seed) = 0;
  // Applies an action in [0, info().action_names.size()). After terminated or truncated the
  // caller must reset(); stepping a finished episode is a usage error (throws).
  virtual StepResult step(int action) = 0;

  // The current observation (empty when EnvOptions::render is false).
  const Image& observation() const { return obs_; }
  const Instruction& instruction() const { return *instruction_; }
  int step_count() const { return steps_; }

  // A scripted expert that reads the environment's privileged state (positions, the target):
  // the action it would take now. Used to prove each task solvable as configured.
  virtual int oracle_action() = 0;

  // A top-down picture of the whole episode state, for people (glider-rl render).
  virtual Image render_map() const = 0;

 protected:
  float success_reward() const;  // the reward formula at the current step count
  void check_action(int action) const;
  void begin_episode();          // resets the step counter and the finished flag
  // Counts a step and reports truncation; throws if the episode already ended.
  bool count_step();
  void finish(const StepResult& r) { done_ = r.terminated || r.truncated; }
  // Readies obs_ for this step's observation: false (and obs_ empty) when rendering is off.
  bool begin_observation();
  // Sets info_'s observation size from the options (0 = default) and checks it: 8..1024 pixels.
  void resolve_rgb_size(int default_width, int default_height);

  EnvInfo info_;
  EnvOptions options_;
  Image obs_;
  const Instruction* instruction_ = &kNoInstruction;  // points into the InstructionSet
  static const Instruction kNoInstruction;
  int steps_ = 0;
  bool done_ = true;
};

// Environment names: "gotodoor", "boxroom", "drone", "drone-obstacles", "drone-relations".
std::vector<std::string> env_names();
// Makes an environment; throws std::invalid_argument with a message naming the bad option.
std::unique_ptr<Env> make_env(const std::string& name, const EnvOptions& options = {});

}  // namespace glider::envs
