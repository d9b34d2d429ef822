#include "models/envs/env.h"

#include <stdexcept>

#include "models/envs/boxroom.h"
#include "models/envs/drone.h"
#include "models/envs/gotodoor.h"

namespace glider::envs {

const Instruction Env::kNoInstruction{};

float Env::success_reward() const {
  const float frac = static_cast<float>(steps_) / static_cast<float>(info_.max_steps);
  return options_.reward == RewardFormula::Paper ? 1.0f - 0.2f * frac : 1.0f - 0.9f * frac;
}

void Env::check_action(int action) const {
  if (action < 0 || action >= static_cast<int>(info_.action_names.size()))
    throw std::invalid_argument(info_.name + ": action " + std::to_string(action) + " out of range [0, " +
                                std::to_string(info_.action_names.size()) + ")");
}

void Env::begin_episode() {
  steps_ = 0;
  done_ = false;
}

bool Env::count_step() {
  if (done_) throw std::logic_error(info_.name + ": step() after the episode ended; call reset() first");
  ++steps_;
  return steps_ >= info_.max_steps;
}

bool Env::begin_observation() {
  if (!options_.render) {
    obs_.pixels.clear();
    return false;
  }
  if (obs_.width != info_.obs_width || obs_.empty()) obs_.resize(info_.obs_width, info_.obs_height, info_.obs_channels);
  return true;
}

void Env::resolve_rgb_size(int default_width, int default_height) {
  const int w = options_.width ? options_.width : default_width;
  const int h = options_.height ? options_.height : default_height;
  if (w < 8 || h < 8 || w > 1024 || h > 1024)
    throw std::invalid_argument(info_.name + ": observation size " + std::to_string(w) + "x" + std::to_string(h) +
                                " out of range (8..1024 pixels each way)");
  if (options_.symbolic) throw std::invalid_argument(info_.name + ": only gotodoor has a symbolic observation");
  info_.obs_width = w;
  info_.obs_height = h;
  info_.obs_channels = 3;
}

std::vector<std::string> env_names() { return {"gotodoor", "boxroom", "drone", "drone-obstacles", "drone-relations"}; }

std::unique_ptr<Env> make_env(const std::string& name, const EnvOptions& options) {
  if (options.max_steps < 0) throw std::invalid_argument("max_steps must be >= 0 (0 = the environment's default)");
  if (name == "gotodoor") return std::make_unique<GoToDoor>(options);
  if (name == "boxroom") return std::make_unique<BoxRoom>(options);
  if (name == "drone") return std::make_unique<Drone>(options, false);
  if (name == "drone-obstacles") return std::make_unique<Drone>(options, true);
  if (name == "drone-relations") return std::make_unique<Drone>(options, false, true);
  std::string known;
  for (const std::string& n : env_names()) known += (known.empty() ? "" : ", ") + n;
  throw std::invalid_argument("unknown environment \"" + name + "\" (known: " + known + ")");
}

}  // namespace glider::envs
