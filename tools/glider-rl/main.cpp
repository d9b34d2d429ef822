// glider-rl: the companion module's command line (environments now; training and
// evaluation build on them). This file only parses arguments.
#include <CLI/CLI.hpp>
#include <iostream>
#include <stdexcept>

#include "tools/glider-rl/render.h"

namespace {

using namespace glider;

void add_env_options(CLI::App* cmd, envs::EnvOptions& e, std::string& size, std::string& split) {
  cmd->add_option("--size", size, "Observation size WIDTHxHEIGHT (default: the environment's)");
  cmd->add_flag("--symbolic", e.symbolic, "gotodoor: the 7x7x3 symbolic observation");
  cmd->add_option("--grid-size", e.grid_size, "gotodoor: grid size 5..8 (default 8)");
  cmd->add_option("--max-steps", e.max_steps, "Episode step limit (default: the environment's)");
  cmd->add_flag("--domain-randomization", e.domain_randomization, "boxroom/drone: random colours, light, textures");
  cmd->add_option("--instructions", split, "train (default) or heldout paraphrases")
      ->check(CLI::IsMember({"train", "heldout"}));
}

void apply_env_options(envs::EnvOptions& e, const std::string& size, const std::string& split) {
  if (!size.empty()) rl_tools::parse_size(size, "--size", e.width, e.height);
  e.split = split == "heldout" ? envs::InstructionSplit::Heldout : envs::InstructionSplit::Train;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"glider-rl: training environments for language-guided policies"};
  app.require_subcommand(1);

  rl_tools::RenderOptions render;
  std::string size, split = "train";
  auto* r = app.add_subcommand("render", "Write PNG frames of an episode: the agent's view and a top-down map");
  r->add_option("--env", render.env, "gotodoor, boxroom, drone or drone-obstacles")->required();
  r->add_option("--seed", render.seed, "Episode seed (default 0)");
  r->add_option("--steps", render.steps, "Steps to take (default 20)");
  r->add_option("--policy", render.policy, "oracle (the scripted expert, default) or random");
  r->add_option("-o,--output", render.out_dir, "Output directory")->required();
  add_env_options(r, render.env_options, size, split);

  app.add_subcommand("list", "List the environments, their observations, actions and instructions");

  CLI11_PARSE(app, argc, argv);
  try {
    if (r->parsed()) {
      apply_env_options(render.env_options, size, split);
      return rl_tools::render(render);
    }
    return rl_tools::list_envs();
  } catch (const std::invalid_argument& e) {
    std::cerr << "glider-rl: error: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "glider-rl: error: " << e.what() << "\n";
    return 2;
  }
}
