// glider-rl render: PNG frames of an environment (the agent's view and a top-down map), so a
// person can check an environment by looking.
#pragma once

#include <cstdint>
#include <string>

#include "models/envs/env.h"

namespace glider::rl_tools {

struct RenderOptions {
  std::string env = "gotodoor";
  uint64_t seed = 0;
  int steps = 20;                 // steps after the reset (frames = steps + 1)
  std::string policy = "oracle";  // oracle (the scripted expert) or random
  std::string out_dir;
  envs::EnvOptions env_options;
};

// Writes DIR/view_NNN.png, DIR/map_NNN.png and DIR/episode.txt; returns the process exit code.
int render(const RenderOptions& o);

// Prints every environment with its observation, actions and instructions.
int list_envs();

// Parses "WxH"; throws std::invalid_argument naming the option.
void parse_size(const std::string& text, const std::string& option, int& width, int& height);

}  // namespace glider::rl_tools
