#include "tools/glider-rl/render.h"

#include <sys/stat.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iostream>
#include <stdexcept>

#include "models/envs/rng.h"

namespace glider::rl_tools {
namespace {

void make_dir(const std::string& dir) {
  if (mkdir(dir.c_str(), 0777) != 0 && errno != EEXIST)
    throw std::runtime_error(dir + ": cannot create the output directory (" + std::strerror(errno) + ")");
}

std::string frame_name(const std::string& dir, const char* kind, int i) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%s_%03d.png", kind, i);
  return dir + "/" + buf;
}

}  // namespace

void parse_size(const std::string& text, const std::string& option, int& width, int& height) {
  const size_t x = text.find('x');
  try {
    size_t used_w = 0, used_h = 0;
    if (x == std::string::npos) throw std::invalid_argument("");
    width = std::stoi(text.substr(0, x), &used_w);
    height = std::stoi(text.substr(x + 1), &used_h);
    if (used_w != x || used_h != text.size() - x - 1) throw std::invalid_argument("");
  } catch (const std::exception&) {
    throw std::invalid_argument(option + " \"" + text + "\": expected WIDTHxHEIGHT, e.g. 80x60");
  }
}

int render(const RenderOptions& o) {
  if (o.policy != "oracle" && o.policy != "random")
    throw std::invalid_argument("--policy \"" + o.policy + "\": expected oracle or random");
  if (o.steps < 0 || o.steps > 10000) throw std::invalid_argument("--steps must be in 0..10000");
  auto env = envs::make_env(o.env, o.env_options);
  if (o.env_options.symbolic) throw std::invalid_argument("render draws RGB frames; drop --symbolic");
  make_dir(o.out_dir);
  env->reset(o.seed);
  envs::Rng actions(o.seed ^ 0x5eed);
  std::ofstream log(o.out_dir + "/episode.txt.tmp");
  log << "env " << o.env << "\nseed " << o.seed << "\ninstruction " << env->instruction().text << "\n";
  log << "observation " << env->info().obs_width << "x" << env->info().obs_height << "\n";
  log << "step action reward terminated truncated success\n";
  const int view_scale = std::max(1, 320 / env->info().obs_width);
  int frame = 0;
  for (;; ++frame) {
    envs::write_png(frame_name(o.out_dir, "view", frame), envs::upscale(env->observation(), view_scale));
    envs::write_png(frame_name(o.out_dir, "map", frame), env->render_map());
    if (frame == o.steps) break;
    const int a = o.policy == "oracle" ? env->oracle_action()
                                       : actions.uniform_int(0, static_cast<int>(env->info().action_names.size()));
    const envs::StepResult r = env->step(a);
    log << frame + 1 << " " << env->info().action_names[a] << " " << r.reward << " " << r.terminated << " "
        << r.truncated << " " << r.success << "\n";
    if (r.terminated || r.truncated) {
      ++frame;
      envs::write_png(frame_name(o.out_dir, "view", frame), envs::upscale(env->observation(), view_scale));
      envs::write_png(frame_name(o.out_dir, "map", frame), env->render_map());
      break;
    }
  }
  log.close();
  if (!log || std::rename((o.out_dir + "/episode.txt.tmp").c_str(), (o.out_dir + "/episode.txt").c_str()) != 0)
    throw std::runtime_error(o.out_dir + "/episode.txt: cannot write");
  std::cout << "wrote " << frame + 1 << " frames (view_NNN.png, map_NNN.png) and episode.txt to " << o.out_dir
            << "\ninstruction: " << env->instruction().text << "\n";
  return 0;
}

int list_envs() {
  for (const std::string& name : envs::env_names()) {
    auto env = envs::make_env(name);
    const envs::EnvInfo& in = env->info();
    std::cout << name << ": observation " << in.obs_width << "x" << in.obs_height << "x" << in.obs_channels
              << ", max_steps " << in.max_steps << "\n  actions:";
    for (size_t a = 0; a < in.action_names.size(); ++a) std::cout << " " << a << "=" << in.action_names[a];
    for (auto split : {envs::InstructionSplit::Train, envs::InstructionSplit::Heldout, envs::InstructionSplit::Novel}) {
      std::cout << "\n  " << envs::split_name(split) << " templates:";
      for (const std::string& t : in.instructions->templates(split)) std::cout << " \"" << t << "\"";
    }
    std::cout << "\n  colours:";
    for (const std::string& c : in.instructions->colors()) std::cout << " " << c;
    std::cout << "\n";
  }
  return 0;
}

}  // namespace glider::rl_tools
