// glider-rl: the companion module's command line (environments now; training and
// evaluation build on them). This file only parses arguments.
#include <CLI/CLI.hpp>
#include <iostream>
#include <stdexcept>

#include "tools/glider-rl/render.h"
#include "ir/support.h"
#include "tools/glider-rl/eval.h"
#ifdef GLIDER_HAVE_RL
#include "models/rl/ppo.h"
#endif

namespace {

using namespace glider;

void add_env_options(CLI::App* cmd, envs::EnvOptions& e, std::string& size, std::string& split) {
  cmd->add_option("--size", size, "Observation size WIDTHxHEIGHT (default: the environment's)");
  cmd->add_flag("--symbolic", e.symbolic, "gotodoor: the 7x7x3 symbolic observation");
  cmd->add_option("--grid-size", e.grid_size, "gotodoor: grid size 5..8 (default 8)");
  cmd->add_option("--max-steps", e.max_steps, "Episode step limit (default: the environment's)");
  cmd->add_flag("--domain-randomization", e.domain_randomization, "boxroom/drone: random colours, light, textures");
  cmd->add_option("--instructions", split, "train (default), heldout paraphrases or novel instructions")
      ->check(CLI::IsMember({"train", "heldout", "novel"}));
}

envs::InstructionSplit parse_split(const std::string& split) {
  return split == "heldout" ? envs::InstructionSplit::Heldout
         : split == "novel" ? envs::InstructionSplit::Novel
                            : envs::InstructionSplit::Train;
}

void apply_env_options(envs::EnvOptions& e, const std::string& size, const std::string& split) {
  if (!size.empty()) rl_tools::parse_size(size, "--size", e.width, e.height);
  e.split = parse_split(split);
}

// Every value the command line sets, and the commands, in one place: the options are
// registered by the add_* functions below and read by run_command.
struct Cli {
  // render
  rl_tools::RenderOptions render;
  std::string size, split = "train";
  // record
  rl_tools::RecordOptions rec;
  std::string rec_size, rec_split = "train";
  // eval
  rl_tools::EvalOptions ev;
  std::string ev_split = "train";
  // export
  std::string ex_model, ex_env;
  int ex_frames = 256;
  uint64_t ex_seed = 7;
  bool ex_dr = false;
#ifdef GLIDER_HAVE_RL
  // train
  rl::PpoConfig ppo;
  std::string train_size;
#endif

  CLI::App *r = nullptr, *rc = nullptr, *x = nullptr, *e = nullptr, *t = nullptr;
};

// The --env help of every command that takes one.
constexpr const char* kEnvHelp = "gotodoor, boxroom, drone, drone-obstacles or drone-relations";

// render, list and record: the environments themselves.
void add_env_commands(CLI::App& app, Cli& c) {
  auto* r = c.r = app.add_subcommand("render", "Write PNG frames of an episode: the agent's view and a top-down map");
  r->add_option("--env", c.render.env, kEnvHelp)->required();
  r->add_option("--seed", c.render.seed, "Episode seed (default 0)");
  r->add_option("--steps", c.render.steps, "Steps to take (default 20)");
  r->add_option("--policy", c.render.policy, "oracle (the scripted expert, default) or random");
  r->add_option("-o,--output", c.render.out_dir, "Output directory")->required();
  add_env_options(r, c.render.env_options, c.size, c.split);

  app.add_subcommand("list", "List the environments, their observations, actions and instructions");

  auto* rc = c.rc = app.add_subcommand("record", "Record observations (oracle with random actions mixed in) for int8 calibration");
  rc->add_option("--env", c.rec.env, kEnvHelp)->required();
  rc->add_option("--episodes", c.rec.episodes, "Episodes to record (default 64)");
  rc->add_option("--max-frames", c.rec.max_frames, "At most this many frames (default 2048)");
  rc->add_option("--seed", c.rec.seed, "Seed (default 0)");
  rc->add_option("-o,--output", c.rec.out_file, "Output .npy (N x H x W x C uint8)")->required();
  add_env_options(rc, c.rec.env_options, c.rec_size, c.rec_split);
}

// export and eval: a model's calibration frames, and its closed-loop success rate.
void add_model_commands(CLI::App& app, Cli& c) {
  auto* x = c.x = app.add_subcommand("export", "Record calibration frames next to a model (calibration.npy, named in model.json)");
  x->add_option("model", c.ex_model, "model.json (glider's format, e.g. RUN/model/model.json)")->required();
  x->add_option("--env", c.ex_env, std::string("The environment the model acts in: ") + kEnvHelp)->required();
  x->add_option("--frames", c.ex_frames, "Frames to record (default 256: every 8th frame, oracle with random actions mixed in)");
  x->add_option("--seed", c.ex_seed, "Recording seed (default 7; keep it off the evaluation seeds)");
  x->add_flag("--domain-randomization", c.ex_dr, "Record under domain randomisation (for a policy trained under it)");

  rl_tools::EvalOptions& ev = c.ev;
  auto* e = c.e = app.add_subcommand("eval", "Closed-loop success rate of a model in an environment");
  e->add_option("model", ev.model, "model.json (glider's format, e.g. RUN/model/model.json)")->required();
  e->add_option("--env", ev.env, kEnvHelp)->required();
  e->add_option("--episodes", ev.episodes, "Episodes (default 500)");
  e->add_option("--policy", ev.policy, "float (reference interpreter), int8 (integer reference) or compiled (emitted x86 int8 code)")
      ->check(CLI::IsMember({"float", "int8", "compiled"}));
  e->add_option("--code", ev.code_dir, "compiled: directory of emitted x86 int8 code (default: compile now)");
  e->add_option("--calib", ev.calib, "int8/compiled: calibration .npy (default: 512 frames recorded from the environment)");
  e->add_option("--instructions", c.ev_split,
                 "train (default), heldout (paraphrases within the vocabulary) or novel (other verbs, nouns and word "
                 "order; unknown words become the unknown token and the float model's GRU runs)")
      ->check(CLI::IsMember({"train", "heldout", "novel"}));
  e->add_option("--probe", ev.probe,
                 "scramble: replace the non-colour words by random vocabulary words; rotate-colors: name the next "
                 "colour instead of the target's (the control); both run the float model's GRU")
      ->check(CLI::IsMember({"scramble", "rotate-colors"}));
  e->add_option("--seed", ev.seed, "Evaluation seed (default 1000)");
  e->add_option("--fc-density", ev.fc_density, "int8/compiled: compile with glider's --fc-density (a pruned model)");
  e->add_flag("--domain-randomization", ev.domain_randomization, "Evaluate under domain randomisation");
  e->add_flag("--sample", ev.sample, "Sample actions from the policy's softmax (default: argmax, as the emitted code does)");
  e->add_option("--temperature", ev.temperature, "With --sample: sample from softmax(logits / T) (default 1; below 1 nearer the argmax)");
}

#ifdef GLIDER_HAVE_RL
// train: PPO (models/rl), built only with libtorch.
void add_train_command(CLI::App& app, Cli& c) {
  rl::PpoConfig& ppo = c.ppo;
  auto* t = c.t = app.add_subcommand("train", "Train a policy with PPO; resumes when DIR holds a checkpoint of the same run");
  t->add_option("--env", ppo.env, kEnvHelp)->required();
  t->add_option("--steps", ppo.total_steps, "Environment steps (default 2000000)");
  t->add_option("--seed", ppo.seed, "Run seed (default 1)");
  t->add_option("--image", c.train_size, "Observation size WIDTHxHEIGHT (default: 7x7 symbolic for gotodoor, 64x48 otherwise)");
  t->add_flag("--rgb", "gotodoor: train on the RGB view instead of the symbolic one");
  t->add_option("--text-dim", ppo.text_dim, "GRU hidden width (default 128)");
  t->add_option("--word-dim", ppo.word_dim, "Word-embedding width (default 32)");
  t->add_flag("--no-language", "Train without the instruction (the paper's baseline)");
  t->add_option("--envs", ppo.num_envs, "Environments stepped together (default 16)");
  t->add_option("--rollout", ppo.num_steps, "Rollout length per environment (default 128)");
  t->add_option("--minibatches", ppo.num_minibatches, "Minibatches per epoch (default 4)");
  t->add_option("--epochs", ppo.update_epochs, "Epochs per update (default 4)");
  t->add_option("--lr", ppo.learning_rate, "Initial learning rate (default 2.5e-4)");
  t->add_option("--ent-coef", ppo.ent_coef, "Entropy bonus (default 0.01)");
  t->add_option("--gamma", ppo.gamma, "Discount (default 0.99)");
  t->add_flag("--domain-randomization", ppo.domain_randomization,
              "boxroom/drone: train under domain randomisation (random colours within their class, light, textures)");
  t->add_option("--instruction-noise", ppo.instruction_noise,
                "Share of the episodes (0..1) whose instruction the policy reads corrupted: words other than the "
                "target's replaced by the unknown token at random and the word order shuffled (default 0)");
  t->add_option("--greedy-fraction", ppo.greedy_fraction,
                "Share of the environments (0..1, spread over the batch) that act greedily in the rollouts, as the "
                "deployed policy does, so that training sees its loops (default 0)");
  t->add_flag("--previous-action", ppo.previous_action,
              "The network also reads the action it took at the previous step (one step of memory; the compiled "
              "policy keeps it between policy_run calls). With --init-from a network without it, those weights "
              "start at zero");
  t->add_option("--randomized-fraction", ppo.randomized_fraction,
                "With --domain-randomization: randomise only this share of the environments (e.g. 0.5; the others "
                "are plain; default 1)");
  t->add_option("--threads", ppo.threads, "libtorch threads (default 1; see docs/training-speed.md before raising it)");
  t->add_option("--checkpoint-every", ppo.checkpoint_every, "Updates between checkpoints (default 20)");
  t->add_flag("--quiet", ppo.quiet, "No progress lines");
  t->add_option("--init-from", ppo.init_from, "Start from this run directory's checkpoint, or from a model glider-rl exported (MODEL.json, e.g. a zoo model's): fine-tuning");
  t->add_option("--fc-density", ppo.fc_density, "Prune FC1's image weights to this density and train with them held at zero");
  t->add_option("--stop-after", ppo.stop_after, "Stop (and checkpoint) after this many updates (resume later with the same command)");
  t->add_option("--world-size", ppo.world_size,
                 "Data-parallel: number of processes (default 1); each steps --envs / N environments");
  t->add_option("--rank", ppo.rank, "Data-parallel: this process's rank, 0..N-1 (rank 0 writes the run directory)");
  t->add_option("--store", ppo.store, "Data-parallel: HOST:PORT of the rendezvous rank 0 serves (default 127.0.0.1:29500)");
  t->add_option("-o,--output", ppo.out_dir, "Run directory")->required();
}

// The train command, its options parsed: the options that need the others resolved, the
// training, then the exported model's calibration frames.
int run_train(Cli& c) {
  rl::PpoConfig& ppo = c.ppo;
  if (!c.train_size.empty()) rl_tools::parse_size(c.train_size, "--image", ppo.width, ppo.height);
  if (c.t->count("--rgb")) ppo.symbolic = false;
  if (c.t->count("--no-language")) ppo.language = false;
  if (ppo.env == "gotodoor" && ppo.symbolic && !c.train_size.empty() && (ppo.width != 7 || ppo.height != 7))
    ppo.symbolic = false;  // an explicit RGB size
  if (rl::init_from_model(ppo))
    for (auto& [name, w] : rl_tools::read_weights(ppo.init_from))
      ppo.init_weights[name] = {std::move(w.first), std::move(w.second)};
  const rl::TrainResult res = rl::train(ppo);
  // The exported model carries recorded frames for int8 calibration (glider-rl export).
  if (ppo.rank == 0)
    rl_tools::attach_calibration(ppo.out_dir + "/model/model.json", ppo.env, 256, 7, std::cout, ppo.domain_randomization);
  if (ppo.rank == 0)
    std::cout << "trained " << res.steps << " steps in " << res.seconds << " s; success rate (last 100 episodes) "
              << res.success_rate << "; model in " << ppo.out_dir << "/model\n";
  return 0;
}
#endif

// Runs the parsed command; its exit code, or 2 / 3 for the errors it reports.
int run_command(Cli& c) {
  try {
    if (c.r->parsed()) {
      apply_env_options(c.render.env_options, c.size, c.split);
      return rl_tools::render(c.render);
    }
    if (c.rc->parsed()) {
      apply_env_options(c.rec.env_options, c.rec_size, c.rec_split);
      rl_tools::record(c.rec, std::cout);
      return 0;
    }
    if (c.x->parsed()) {
      rl_tools::attach_calibration(c.ex_model, c.ex_env, c.ex_frames, c.ex_seed, std::cout, c.ex_dr);
      return 0;
    }
    if (c.e->parsed()) {
      c.ev.split = parse_split(c.ev_split);
      return rl_tools::eval(c.ev, std::cout);
    }
#ifdef GLIDER_HAVE_RL
    if (c.t->parsed()) return run_train(c);
#endif
    return rl_tools::list_envs();
  } catch (const std::invalid_argument& err) {
    std::cerr << "glider-rl: error: " << err.what() << "\n";
    return 2;
  } catch (const UserError& err) {
    std::cerr << "glider-rl: error: " << err.what() << "\n";
    return 2;
  } catch (const InternalError& err) {
    std::cerr << "glider-rl: internal error: " << err.what() << "\n";
    return 3;
  } catch (const std::exception& err) {
    std::cerr << "glider-rl: error: " << err.what() << "\n";
    return 2;
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"glider-rl: training environments for language-guided policies"};
  app.require_subcommand(1);
  Cli c;
  add_env_commands(app, c);
  add_model_commands(app, c);
#ifdef GLIDER_HAVE_RL
  add_train_command(app, c);
#endif
  CLI11_PARSE(app, argc, argv);
  return run_command(c);
}
