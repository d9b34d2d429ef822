// Tests of the PPO trainer: GAE by hand, export to glider's format checked against the
// compiler's reference interpreter, a smoke run per environment, a short gotodoor training
// that must learn, resume-from-checkpoint equivalence, and data-parallel training (two
// glider-rl processes on loopback) against one process.
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <torch/torch.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <thread>

#include "frontend/load.h"
#include "ir/interpreter.h"
#include "models/envs/env.h"
#include "models/rl/distributed.h"
#include "models/rl/export.h"
#include "models/rl/policy_net.h"
#include "models/rl/ppo.h"
#include "passes/pipeline.h"

namespace glider::rl {
namespace {

namespace fs = std::filesystem;

std::string scratch(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("glider_rl_test_" + name);
  fs::remove_all(p);
  fs::create_directories(p);
  return p.string();
}

std::string slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::ostringstream os;
  os << f.rdbuf();
  return os.str();
}

TEST(Gae, MatchesHandComputedValues) {
  // One environment, three steps; the episode ends after step 1 (dones[2] = 1: the
  // observation at t = 2 starts a new episode), so step 1 does not bootstrap from step 2.
  const float g = 0.9f, l = 0.5f;
  const std::vector<float> rewards = {1, 2, 3}, values = {0.5f, 1.0f, 1.5f}, dones = {0, 0, 1};
  const std::vector<float> next_value = {2.0f}, next_done = {0};
  std::vector<float> adv, ret;
  compute_gae(rewards, values, dones, next_value, next_done, 3, 1, g, l, adv, ret);
  const float d2 = 3 + g * 2.0f - 1.5f;       // 3.3
  const float d1 = 2 + 0 - 1.0f;              // 1.0 (episode boundary)
  const float d0 = 1 + g * 1.0f - 0.5f;       // 1.4
  const float a2 = d2, a1 = d1, a0 = d0 + g * l * a1;
  EXPECT_NEAR(adv[2], a2, 1e-6);
  EXPECT_NEAR(adv[1], a1, 1e-6);
  EXPECT_NEAR(adv[0], a0, 1e-6);
  EXPECT_NEAR(ret[0], a0 + 0.5f, 1e-6);
  // Two environments interleaved time-major give each its own answer.
  std::vector<float> r2 = {1, 0, 2, 0, 3, 0}, v2 = {0.5f, 0, 1.0f, 0, 1.5f, 0}, dn2 = {0, 0, 0, 0, 1, 0};
  compute_gae(r2, v2, dn2, {2.0f, 0.0f}, {0, 1}, 3, 2, g, l, adv, ret);
  EXPECT_NEAR(adv[0], a0, 1e-6);
  EXPECT_NEAR(adv[4], a2, 1e-6);
  EXPECT_NEAR(adv[5], 0.0f, 1e-6);
}

// Exported models reproduce libtorch's logits in glider's float reference interpreter, for
// every declared instruction: through the GRU (the graph as trained) and through the
// vector map (the deployed graph). A previous-action network is checked for every
// previous action, and its logits must depend on it.
void check_export(const std::string& env_name, int width, int height, bool language, bool previous_action = false) {
  auto env = envs::make_env(env_name, [&] {
    envs::EnvOptions o;
    o.width = width;
    o.height = height;
    o.symbolic = env_name == "gotodoor" && width == 7;
    return o;
  }());
  const envs::EnvInfo& info = env->info();
  const envs::InstructionSet& ins = *info.instructions;
  NetConfig nc = default_net(env_name, info.obs_width, info.obs_height, 3, static_cast<int>(ins.vocabulary().size()),
                             static_cast<int>(info.action_names.size()), 32);
  nc.language = language;
  nc.previous_action = previous_action;
  torch::manual_seed(3);
  PolicyNet net(nc);
  orthogonal_init(net, 3);
  {
    torch::NoGradGuard g;  // a trained-looking actor head, not orthogonal(0.01)'s tiny one
    net->actor->weight.normal_(0, 0.1);
  }
  ExportInfo ex;
  ex.name = "export-test";
  ex.vocabulary = ins.vocabulary();
  ex.instructions = ins.enumerate(envs::InstructionSplit::Train);
  ex.actions = info.action_names;
  const std::string dir = scratch(env_name + std::to_string(width) + (language ? "" : "nolang"));
  export_model(net, ex, dir);

  const ir::Graph g = frontend::load_model(dir + "/model.json");
  const ir::Graph deployed = passes::run_pipeline(g, passes::PipelineOptions{});
  float worst = 0, spread = 0;  // spread: how much the logits move with the previous action
  const int prevs = previous_action ? static_cast<int>(info.action_names.size()) : 1;
  for (uint64_t seed = 0; seed < 3; ++seed) {
    env->reset(seed);
    const std::vector<uint8_t>& img = env->observation().pixels;
    for (size_t i = 0; i < ex.instructions.size(); ++i)
    for (int p = 0; p < prevs; ++p) {
      const std::vector<int> tk = ins.tokenize(ex.instructions[i]);
      torch::Tensor tokens = torch::zeros({1, static_cast<int64_t>(tk.size())}, torch::kInt64);
      for (size_t k = 0; k < tk.size(); ++k) tokens[0][static_cast<int64_t>(k)] = tk[k];
      torch::Tensor image = torch::from_blob(const_cast<uint8_t*>(img.data()), {1, info.obs_height, info.obs_width, 3},
                                             torch::kUInt8);
      torch::NoGradGuard guard;
      const torch::Tensor prev = torch::tensor({static_cast<int64_t>(p)});
      const torch::Tensor expect =
          net->forward(image, tokens, torch::tensor({static_cast<int64_t>(tk.size())}), previous_action ? prev : torch::Tensor())
              .logits[0]
              .contiguous();
      const torch::Tensor first =
          previous_action ? net->forward(image, tokens, torch::tensor({static_cast<int64_t>(tk.size())}), torch::tensor({int64_t{0}}))
                                .logits[0]
                          : expect;
      spread = std::max(spread, (expect - first).abs().max().item<float>());
      const std::vector<float> through_gru =
          ir::evaluate(g, ir::make_feeds_text(g, img, ex.instructions[i], p), {"logits"}).at("logits").f32;
      const std::string out = deployed.outputs[0].name;
      const std::vector<float> through_map =
          ir::evaluate(deployed, ir::make_feeds(deployed, img, static_cast<int>(i), p), {out}).at(out).f32;
      ASSERT_EQ(through_gru.size(), static_cast<size_t>(expect.numel()));
      for (int64_t a = 0; a < expect.numel(); ++a) {
        worst = std::max(worst, std::fabs(through_gru[a] - expect[a].item<float>()));
        worst = std::max(worst, std::fabs(through_map[a] - expect[a].item<float>()));
      }
    }
  }
  if (previous_action) {
    EXPECT_GT(spread, 1e-3f) << "the logits do not depend on the previous action";
    EXPECT_NE(deployed.find_input_of_kind(ir::InputKind::PreviousAction), nullptr);
    EXPECT_NE(deployed.find_input_of_kind(ir::InputKind::InstructionId), nullptr);  // the GRU's table folded
  }
  std::printf("%s %dx%d%s: max abs logit difference %.3g\n", env_name.c_str(), width, height, language ? "" : " no-language", worst);
  EXPECT_LT(worst, 1e-5f) << env_name << " " << width << "x" << height;
  // Exporting again gives the same bytes.
  const std::string again = scratch(env_name + "again");
  export_model(net, ex, again);
  EXPECT_EQ(slurp(dir + "/model.safetensors"), slurp(again + "/model.safetensors"));
}

TEST(Export, GliderReproducesLibtorchForEveryInstruction) {
  check_export("gotodoor", 7, 7, true);
  check_export("gotodoor", 56, 56, true);
  check_export("boxroom", 64, 48, true);
  check_export("drone", 80, 60, true);
  check_export("drone", 32, 24, false);
}

TEST(Export, APreviousActionNetworkMatchesForEveryPreviousAction) {
  check_export("drone-obstacles", 32, 24, true, true);
}

PpoConfig small(const std::string& env, const std::string& dir) {
  PpoConfig c;
  c.env = env;
  c.out_dir = dir;
  c.num_envs = 4;
  c.num_steps = 32;
  c.total_steps = 4 * 32 * 3;
  c.num_minibatches = 2;
  c.update_epochs = 2;
  c.text_dim = 16;
  c.checkpoint_every = 2;
  c.threads = 1;
  c.quiet = true;
  c.width = env == "gotodoor" ? 0 : 32;
  c.height = env == "gotodoor" ? 0 : 24;
  return c;
}

std::vector<std::string> learning_columns(const std::string& path) {  // log.csv without wall-clock columns
  std::ifstream f(path);
  std::vector<std::string> out;
  for (std::string line; std::getline(f, line);) {
    std::stringstream ss(line);
    std::string cell, kept;
    for (int col = 0; std::getline(ss, cell, ','); ++col)
      if (col != 2 && col != 3) kept += cell + ",";
    out.push_back(kept);
  }
  return out;
}

// Trains `c` in two calls, stopped after `stop` updates and resumed: the run a crash and a
// restart give.
void train_interrupted(PpoConfig c, int64_t stop) {
  c.stop_after = stop;
  train(c);
  c.stop_after = 0;
  train(c);
}

// --init-from MODEL.json needs the caller to read its weights (glider-rl train does).
void read_init_weights(PpoConfig& c) {
  for (const auto& [name, t] : frontend::load_model(c.init_from).constants)
    if (t.dtype == ir::DType::F32) c.init_weights[name] = {t.shape, t.f32};
}

int64_t checkpointed_update(const std::string& dir) {
  std::ifstream f(dir + "/checkpoint/state.json");
  if (!f) return -1;
  const std::string text = slurp(dir + "/checkpoint/state.json");
  const size_t at = text.find("\"update\":");
  return at == std::string::npos ? -1 : std::stoll(text.substr(at + 9));
}

TEST(Ppo, SmokeRunOnEveryEnvironment) {
  for (const std::string& env : envs::env_names()) {
    const std::string dir = scratch("smoke_" + env);
    const TrainResult r = train(small(env, dir));
    EXPECT_EQ(r.steps, 4 * 32 * 3) << env;
    EXPECT_TRUE(fs::exists(dir + "/model/model.json"));
    EXPECT_TRUE(fs::exists(dir + "/checkpoint/state.json"));
    std::ifstream log(dir + "/log.csv");
    int lines = 0;
    for (std::string l; std::getline(log, l);) ++lines;
    EXPECT_EQ(lines, 1 + 3) << env;  // header + one row per update
    EXPECT_NO_THROW(frontend::load_model(dir + "/model/model.json"));
  }
}

TEST(Ppo, ResumeContinuesTheSameRun) {
  const std::string a = scratch("resume_a"), b = scratch("resume_b");
  PpoConfig ca = small("gotodoor", a);
  ca.total_steps = 4 * 32 * 6;
  train(ca);
  PpoConfig cb = ca;
  cb.out_dir = b;
  train_interrupted(cb, 3);  // interrupted after update 3, between two regular checkpoints
  EXPECT_EQ(slurp(a + "/model/model.safetensors"), slurp(b + "/model/model.safetensors"));
  // The logs agree on everything but wall-clock columns.
  EXPECT_EQ(learning_columns(a + "/log.csv"), learning_columns(b + "/log.csv"));
  // A different configuration in the same directory is refused.
  PpoConfig other = ca;
  other.seed = 99;
  EXPECT_THROW(train(other), std::invalid_argument);
}

TEST(Ppo, StopAfterCheckpointsAtTheStop) {
  // --stop-after 3 with checkpoints every 4 updates: the stop itself must be checkpointed,
  // or the next call redoes updates 1..3.
  const std::string a = scratch("stop_a"), b = scratch("stop_b");
  PpoConfig ca = small("gotodoor", a);
  ca.total_steps = 4 * 32 * 6;
  ca.checkpoint_every = 4;
  train(ca);
  PpoConfig cb = ca;
  cb.out_dir = b;
  cb.stop_after = 3;
  const TrainResult first = train(cb);
  EXPECT_EQ(first.updates, 3);
  EXPECT_EQ(checkpointed_update(b), 3);
  EXPECT_EQ(learning_columns(b + "/log.csv").size(), 1u + 3);
  cb.stop_after = 1;  // one more update: resumed at 3, stops (and checkpoints) at 4
  EXPECT_EQ(train(cb).updates, 4);
  EXPECT_EQ(checkpointed_update(b), 4);
  cb.stop_after = 0;
  train(cb);
  EXPECT_TRUE(slurp(a + "/model/model.safetensors") == slurp(b + "/model/model.safetensors")) << "the weights differ";
  EXPECT_EQ(learning_columns(a + "/log.csv"), learning_columns(b + "/log.csv"));
}

TEST(Ppo, CheckpointsDoNotCutEpisodes) {
  // Checkpointing must not reset the environments: episodes running at a checkpoint would
  // be dropped from the logged success rate, and the dropped ones are the long ones (the
  // failures), which biases it upward. So a run is the same whatever --checkpoint-every is,
  // and an episode longer than the updates between two checkpoints still gets logged.
  const std::string a = scratch("cut_a"), b = scratch("cut_b");
  PpoConfig ca = small("drone", a);
  ca.num_steps = 16;
  ca.num_minibatches = 1;
  ca.update_epochs = 1;
  ca.total_steps = 4 * 16 * 16;
  ca.checkpoint_every = 1;
  train(ca);
  PpoConfig cb = ca;
  cb.out_dir = b;
  cb.checkpoint_every = 100;
  train(cb);
  EXPECT_EQ(learning_columns(a + "/log.csv"), learning_columns(b + "/log.csv"));
  EXPECT_TRUE(slurp(a + "/model/model.safetensors") == slurp(b + "/model/model.safetensors")) << "the weights differ";
  // mean_length (column 7) of the last row: episodes of more than 16 steps were counted.
  std::ifstream f(a + "/log.csv");
  std::string line, last;
  while (std::getline(f, line)) last = line;
  std::stringstream ss(last);
  std::string cell;
  for (int col = 0; col <= 7; ++col) std::getline(ss, cell, ',');
  EXPECT_GT(std::stod(cell), 16.0) << "the window holds only episodes shorter than a checkpoint interval";
}

TEST(Ppo, StepsAreHonoured) {
  // --steps that is not a whole number of rollouts rounds up: at least the steps asked for.
  const std::string dir = scratch("steps");
  PpoConfig c = small("gotodoor", dir);
  c.total_steps = 4 * 32 * 3 + 1;
  const TrainResult r = train(c);
  EXPECT_EQ(r.steps, 4 * 32 * 4);
  EXPECT_EQ(r.updates, 4);
  EXPECT_EQ(learning_columns(dir + "/log.csv").size(), 1u + 4);
}

TEST(Ppo, ShortGoToDoorTrainingLearns) {
  // The zoo's gotodoor configuration, cut short: a random policy succeeds in about 1% of
  // episodes; after 160k steps PPO must be far above that.
  PpoConfig c;
  c.env = "gotodoor";
  c.out_dir = scratch("learns");
  c.total_steps = 160000;
  c.learning_rate = 1e-3f;
  c.num_minibatches = 8;
  c.quiet = true;
  const TrainResult r = train(c);
  std::printf("gotodoor after %lld steps (%.0f s): success rate %.2f\n", static_cast<long long>(r.steps), r.seconds,
              r.success_rate);
  EXPECT_GT(r.success_rate, 0.3);
}

}  // namespace
}  // namespace glider::rl

namespace glider::rl {
namespace {

TEST(Ppo, FineTunePrunedKeepsTheMaskAndMatchesTheCompilersPruning) {
  const std::string base = scratch("prune_base"), tuned = scratch("prune_tuned");
  PpoConfig c = small("boxroom", base);
  train(c);
  PpoConfig f = c;
  f.out_dir = tuned;
  f.init_from = base;
  f.fc_density = 0.3;
  train(f);
  const ir::Graph g = frontend::load_model(tuned + "/model/model.json");
  // glider's sparsify at the same density finds nothing more to remove: the trained zeros
  // are exactly the pruned set.
  passes::PipelineOptions dense_opts, pruned_opts;
  pruned_opts.sparsify.density = 0.3;
  const ir::Graph a = passes::run_pipeline(g, dense_opts), b = passes::run_pipeline(g, pruned_opts);
  const ir::Node* fc1 = a.find_node("fc1");
  ASSERT_NE(fc1, nullptr);
  const ir::Tensor& wa = *a.find_constant(fc1->inputs[1]);
  const ir::Tensor& wb = *b.find_constant(fc1->inputs[1]);
  int64_t nnz = 0;
  for (float v : wa.f32) nnz += v != 0.0f;
  EXPECT_EQ(nnz, std::llround(0.3 * static_cast<double>(wa.f32.size())));
  EXPECT_EQ(wa.f32, wb.f32);
  // Bad fine-tuning sources are clear errors.
  PpoConfig bad = f;
  bad.out_dir = scratch("prune_bad");
  bad.init_from = scratch("empty_run");
  EXPECT_THROW(train(bad), std::invalid_argument);
}

}  // namespace
}  // namespace glider::rl

// ---- data-parallel training: two `glider-rl train` processes on loopback ----
namespace glider::rl {
namespace {

int free_port() {  // a port the kernel just handed out (and that we released)
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = 0;
  socklen_t len = sizeof a;
  if (fd < 0 || bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 ||
      getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) != 0)
    return 29500 + static_cast<int>(getpid() % 1000);
  close(fd);
  return ntohs(a.sin_port);
}

// Runs `glider-rl ARGS --world-size W --rank R --store 127.0.0.1:PORT` for every rank at
// once; returns the exit codes. Rank r's run directory is dirs[r].
std::vector<int> run_ranks(std::vector<std::string> args, const std::vector<std::string>& dirs) {
  const int world = static_cast<int>(dirs.size());
  const std::string store = "127.0.0.1:" + std::to_string(free_port());
  std::vector<pid_t> pids;
  for (int r = 0; r < world; ++r) {
    std::vector<std::string> a = {GLIDER_RL_BINARY};
    a.insert(a.end(), args.begin(), args.end());
    for (const std::string& x : {std::string("--world-size"), std::to_string(world), std::string("--rank"),
                                 std::to_string(r), std::string("--store"), store, std::string("-o"), dirs[r]})
      a.push_back(x);
    std::vector<char*> argv;
    for (std::string& x : a) argv.push_back(x.data());
    argv.push_back(nullptr);
    pid_t pid = 0;
    EXPECT_EQ(posix_spawn(&pid, GLIDER_RL_BINARY, nullptr, nullptr, argv.data(), environ), 0);
    pids.push_back(pid);
  }
  std::vector<int> codes;
  for (pid_t pid : pids) {
    int status = 0;
    waitpid(pid, &status, 0);
    codes.push_back(WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status));
  }
  return codes;
}

// The checkpointed network of a run of config c (its weights by name).
std::map<std::string, torch::Tensor> checkpoint_weights(const PpoConfig& c, const std::string& dir) {
  const envs::EnvInfo info = envs::make_env(c.env, env_options(c))->info();
  NetConfig nc = default_net(c.env, info.obs_width, info.obs_height, info.obs_channels,
                             static_cast<int>(info.instructions->vocabulary().size()),
                             static_cast<int>(info.action_names.size()), c.text_dim);
  nc.word_dim = c.word_dim;
  nc.language = c.language;
  PolicyNet net(nc);
  torch::load(net, dir + "/checkpoint/net.pt");
  std::map<std::string, torch::Tensor> w;
  for (const auto& p : net->named_parameters()) w[p.key()] = p.value().detach().clone();
  return w;
}

double max_abs_difference(const PpoConfig& c, const std::string& a, const std::string& b) {
  const auto wa = checkpoint_weights(c, a), wb = checkpoint_weights(c, b);
  EXPECT_EQ(wa.size(), wb.size());
  EXPECT_GT(wa.size(), 0u);
  double worst = 0;
  for (const auto& [k, t] : wa) {
    EXPECT_TRUE(wb.count(k)) << k;
    if (wb.count(k)) worst = std::max(worst, (t - wb.at(k)).abs().max().item<double>());
  }
  return worst;
}

std::vector<std::vector<std::string>> log_cells(const std::string& path) {
  std::ifstream f(path);
  std::vector<std::vector<std::string>> rows;
  std::string line;
  std::getline(f, line);  // header
  while (std::getline(f, line)) {
    std::stringstream ss(line);
    std::vector<std::string> cells;
    for (std::string c; std::getline(ss, c, ',');) cells.push_back(c);
    rows.push_back(cells);
  }
  return rows;
}

// A tiny run: gotodoor's symbolic 7x7 view, 4 environments x 32 steps, 2 minibatches, 2 epochs.
const std::vector<std::string> kTinyRun = {"train", "--env", "gotodoor", "--envs", "4", "--rollout", "32",
                                           "--minibatches", "2", "--epochs", "2", "--text-dim", "16",
                                           "--lr", "1e-3", "--threads", "1", "--checkpoint-every", "2",
                                           "--seed", "7", "--quiet", "--steps", "768",  // 6 updates
                                           "--instruction-noise", "0.5"};  // the ranks must draw the same variants

PpoConfig tiny_config(const std::string& dir) {  // kTinyRun in one process
  PpoConfig c;
  c.env = "gotodoor";
  c.num_envs = 4;
  c.num_steps = 32;
  c.num_minibatches = 2;
  c.update_epochs = 2;
  c.text_dim = 16;
  c.learning_rate = 1e-3f;
  c.threads = 1;
  c.checkpoint_every = 2;
  c.seed = 7;
  c.quiet = true;
  c.total_steps = 768;
  c.instruction_noise = 0.5;
  c.out_dir = dir;
  return c;
}

// --instruction-noise's corrupted instructions: the same length, the target word kept, the
// other words unknown about half the time, the order shuffled; and they reach training
// (the run differs from one without them).
TEST(Ppo, InstructionNoiseCorruptsAllButTheTargetWordAndReachesTraining) {
  const envs::InstructionSet& ins = *envs::make_env("drone", {})->info().instructions;
  const auto text = ins.enumerate(envs::InstructionSplit::Train);
  const auto v = instruction_variants(ins, 3, 16);
  ASSERT_EQ(v.size(), text.size());
  EXPECT_EQ(v, instruction_variants(ins, 3, 16));
  EXPECT_NE(v, instruction_variants(ins, 4, 16));
  const int colors = static_cast<int>(ins.colors().size());
  int words = 0, unknown = 0, reordered = 0;
  for (size_t i = 0; i < text.size(); ++i) {
    const std::vector<int> tokens = ins.tokenize(text[i]);
    const int target = ins.tokenize(ins.colors()[i % colors])[0];
    ASSERT_EQ(v[i].size(), 16u);
    for (const std::vector<int>& w : v[i]) {
      ASSERT_EQ(w.size(), tokens.size()) << text[i];
      EXPECT_EQ(std::count(w.begin(), w.end(), target), std::count(tokens.begin(), tokens.end(), target)) << text[i];
      std::vector<int> known;
      for (int t : w)
        if (t != 0) known.push_back(t);
      for (int t : known) EXPECT_NE(std::find(tokens.begin(), tokens.end(), t), tokens.end()) << text[i];
      words += static_cast<int>(w.size()) - 1;
      unknown += static_cast<int>(w.size() - known.size());
      std::vector<int> in_order;
      for (int t : tokens)
        if (std::find(known.begin(), known.end(), t) != known.end()) in_order.push_back(t);
      reordered += known != in_order;
    }
  }
  EXPECT_GT(unknown, words * 0.4);
  EXPECT_LT(unknown, words * 0.6);
  EXPECT_GT(reordered, static_cast<int>(text.size()) * 16 / 2);
  // In training: the same run with and without the noise learns differently.
  const std::string a = scratch("noise_off"), b = scratch("noise_on");
  PpoConfig ca = small("drone", a), cb = small("drone", b);
  cb.instruction_noise = 1.0;
  train(ca);
  train(cb);
  EXPECT_NE(slurp(a + "/model/model.safetensors"), slurp(b + "/model/model.safetensors"));
  EXPECT_NE(slurp(b + "/config.json").find("\"instruction_noise\": 1"), std::string::npos);
  PpoConfig bad = cb;
  bad.instruction_noise = 1.5;
  EXPECT_THROW(train(bad), std::invalid_argument);
}

TEST(DataParallel, TwoProcessesMatchOneWithTheSameGlobalBatch) {
  if (!distributed_available()) GTEST_SKIP() << "built without gloo (Debian libgloo-dev)";
  const std::string one = scratch("dp_one"), two = scratch("dp_two"), two_r1 = scratch("dp_two_rank1");
  fs::remove_all(two_r1);
  train(tiny_config(one));
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_EQ(run_ranks(kTinyRun, {two, two_r1}), (std::vector<int>{0, 0}));
  std::printf("2 ranks: %.2f s\n", std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  EXPECT_FALSE(fs::exists(two_r1)) << "rank 1 wrote its run directory";
  // The same environments, actions and episodes: the episode columns and the checkpointed
  // environment positions and sampler state are equal; the weights and the losses differ
  // only by the all-reduce's summation order.
  const double worst = max_abs_difference(tiny_config(one), one, two);
  std::printf("max abs weight difference, 2 ranks vs 1 process, after 6 updates: %.3g\n", worst);
  EXPECT_LT(worst, 1e-6);  // measured 1.2e-7 (libtorch 1.13.1, one thread); the weights move ~1e-2 in these updates
  const auto a = log_cells(one + "/log.csv"), b = log_cells(two + "/log.csv");
  ASSERT_EQ(a.size(), 6u);
  ASSERT_EQ(b.size(), a.size());
  for (size_t r = 0; r < a.size(); ++r) {
    for (int c : {0, 1, 4, 5, 6, 7, 8}) EXPECT_EQ(a[r][c], b[r][c]) << "row " << r << " column " << c;
    for (int c = 9; c < 14; ++c)  // value loss, policy loss, entropy, approx KL, clip fraction
      EXPECT_NEAR(std::stod(a[r][c]), std::stod(b[r][c]), 1e-6 + 1e-4 * std::fabs(std::stod(a[r][c])))
          << "row " << r << " column " << c;
  }
  const std::string sa = slurp(one + "/checkpoint/state.json"), sb = slurp(two + "/checkpoint/state.json");
  auto part = [](const std::string& s, const std::string& from, const std::string& to) {
    const size_t a = s.find(from), b = s.find(to, a);
    return a == std::string::npos || b == std::string::npos ? std::string() : s.substr(a, b - a);
  };
  EXPECT_NE(part(sa, "\"envs\"", "\"seconds\""), "");
  EXPECT_EQ(part(sa, "\"envs\"", "\"seconds\""), part(sb, "\"envs\"", "\"seconds\""))
      << "environment positions or sampler differ";
  EXPECT_EQ(part(sa, "\"window\"", "}"), part(sb, "\"window\"", "}")) << "the last-100-episodes windows differ";
}

// Fine-tuning from an exported model (e.g. a zoo model, which has no checkpoint) starts
// from the same weights as fine-tuning from its run's checkpoint: the two runs log the same.
TEST(Ppo, FineTuneFromAnExportedModelEqualsFromItsCheckpoint) {
  const std::string base = scratch("ft_base"), from_dir = scratch("ft_dir"), from_model = scratch("ft_model");
  PpoConfig c = small("boxroom", base);
  train(c);
  PpoConfig a = c, b = c;
  a.out_dir = from_dir;
  a.init_from = base;
  a.seed = b.seed = 7;
  b.out_dir = from_model;
  b.init_from = base + "/model/model.json";
  read_init_weights(b);
  train(a);
  train(b);
  const auto la = log_cells(from_dir + "/log.csv"), lb = log_cells(from_model + "/log.csv");
  ASSERT_EQ(la.size(), 3u);
  ASSERT_EQ(lb.size(), la.size());
  for (size_t r = 0; r < la.size(); ++r)
    for (size_t k = 0; k < la[r].size(); ++k)
      if (k != 2 && k != 3) {  // not the seconds and steps/s
        EXPECT_EQ(la[r][k], lb[r][k]) << "row " << r << " column " << k;
      }
  // A model of another shape is refused, naming the tensor.
  PpoConfig bad = b;
  bad.out_dir = scratch("ft_bad");
  bad.text_dim = 8;
  try {
    train(bad);
    ADD_FAILURE() << "a model of another --text-dim was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("gru.w_ih"), std::string::npos) << e.what();
  }
}

// --previous-action from a network without it: from its run directory and from its
// exported model alike (FC1 widened by zero columns), the model reads the previous action,
// and an interrupted run resumes exactly (the environments' replay restores each one's
// previous action).
TEST(Ppo, PreviousActionFineTunesFromAPlainNetworkAndResumes) {
  const std::string base = scratch("pa_base"), a = scratch("pa_a"), b = scratch("pa_b"), m = scratch("pa_m");
  PpoConfig c = small("drone-obstacles", base);
  train(c);
  PpoConfig ca = c;
  ca.out_dir = a;
  ca.init_from = base;
  ca.previous_action = true;
  ca.total_steps = 4 * 32 * 6;
  train(ca);
  PpoConfig cb = ca;
  cb.out_dir = b;
  train_interrupted(cb, 3);
  EXPECT_EQ(slurp(a + "/model/model.safetensors"), slurp(b + "/model/model.safetensors"));
  PpoConfig cm = ca;
  cm.out_dir = m;
  cm.init_from = base + "/model/model.json";
  read_init_weights(cm);
  train(cm);
  EXPECT_EQ(slurp(a + "/model/model.safetensors"), slurp(m + "/model/model.safetensors"));

  const ir::Graph plain = frontend::load_model(base + "/model/model.json");
  const ir::Graph g = frontend::load_model(a + "/model/model.json");
  ASSERT_NE(g.find_input_of_kind(ir::InputKind::PreviousAction), nullptr);
  EXPECT_EQ(plain.find_input_of_kind(ir::InputKind::PreviousAction), nullptr);
  const ir::Shape& wp = plain.constants.at("fc1.weight").shape;
  EXPECT_EQ(g.constants.at("fc1.weight").shape, (ir::Shape{wp[0], wp[1] + static_cast<int64_t>(g.actions.size())}));
  // A previous-action network cannot resume a run without it.
  PpoConfig other = ca;
  other.previous_action = false;
  EXPECT_THROW(train(other), std::invalid_argument);

  // --greedy-fraction: a quarter of the environments act by the argmax; a different run
  // from the same start, and it too resumes exactly.
  const std::string ga = scratch("pa_ga"), gb = scratch("pa_gb");
  PpoConfig g1 = ca;
  g1.out_dir = ga;
  g1.greedy_fraction = 0.25;
  train(g1);
  PpoConfig g2 = g1;
  g2.out_dir = gb;
  train_interrupted(g2, 2);
  EXPECT_EQ(slurp(ga + "/model/model.safetensors"), slurp(gb + "/model/model.safetensors"));
  EXPECT_NE(slurp(ga + "/model/model.safetensors"), slurp(a + "/model/model.safetensors"));
  PpoConfig all = g1;
  all.out_dir = scratch("pa_all");
  all.greedy_fraction = 1.0;
  EXPECT_THROW(train(all), std::invalid_argument);
}

// GradientSum on its own, two ranks as two threads of this process: buckets of a few
// floats, so that some start during backward and some after it; a parameter rank 1's loss
// does not use (flag 0 there: rank 0's gradient alone), one neither uses (stays undefined),
// a pass in which rank 1 runs no backward at all, and statistics summed in the same round.
TEST(DataParallel, GradientSumSumsDuringBackwardAndFillsMissingGradients) {
  if (!distributed_available()) GTEST_SKIP() << "built without gloo (Debian libgloo-dev)";
  const std::string store = "127.0.0.1:" + std::to_string(free_port());
  struct Seen {
    std::vector<torch::Tensor> grads[2];
    double stats[2] = {0, 0};
    std::string error;
  } seen[2];
  auto rank_main = [&](int r) {
    try {
      auto group = ProcessGroup::connect(store, r, 2, 60);
      // Registration order a, b, c, d: buckets are filled from d backwards, 3 floats each.
      std::vector<torch::Tensor> p = {torch::zeros({4}).requires_grad_(), torch::zeros({2, 3}).requires_grad_(),
                                      torch::zeros({5}).requires_grad_(), torch::zeros({2}).requires_grad_()};
      GradientSum sum(*group, p, 3);
      const torch::Tensor wa = torch::arange(4, torch::kFloat32) + 10 * r;  // a's gradient on rank r
      const torch::Tensor wb = torch::full({2, 3}, 0.5f);                   // b: rank 0 only
      const torch::Tensor wd = torch::tensor({1.0f, -2.0f}) * (r + 1);      // d: both
      for (int pass = 0; pass < 2; ++pass) {
        sum.begin();
        if (pass == 0 || r == 0) {  // pass 1: rank 1 has no samples, no backward
          torch::Tensor loss = (p[0] * wa).sum() + (p[3] * wd).sum();
          if (r == 0) loss = loss + (p[1] * wb).sum();
          loss.backward();
        }
        torch::Tensor st = torch::tensor({1.5 * (r + 1)}, torch::kFloat64);
        sum.finish(&st);
        seen[r].stats[pass] = st.item<double>();
        for (const torch::Tensor& t : p) seen[r].grads[pass].push_back(t.grad().defined() ? t.grad().clone() : t.grad());
      }
    } catch (const std::exception& e) {
      seen[r].error = e.what();
    }
  };
  std::thread t1(rank_main, 1);
  rank_main(0);
  t1.join();
  ASSERT_EQ(seen[0].error, "");
  ASSERT_EQ(seen[1].error, "");
  const torch::Tensor a0 = torch::arange(4, torch::kFloat32), a1 = a0 + 10;
  const torch::Tensor d = torch::tensor({1.0f, -2.0f});
  for (int r = 0; r < 2; ++r) {
    const auto& g = seen[r].grads;
    ASSERT_EQ(g[0].size(), 4u);
    EXPECT_TRUE(torch::equal(g[0][0], a0 + a1)) << "rank " << r;
    EXPECT_TRUE(torch::equal(g[0][1], torch::full({2, 3}, 0.5f))) << "rank " << r << ": rank 0's gradient alone";
    EXPECT_FALSE(g[0][2].defined()) << "rank " << r << ": a parameter no rank used has no gradient";
    EXPECT_TRUE(torch::equal(g[0][3], d * 3)) << "rank " << r;
    EXPECT_DOUBLE_EQ(seen[r].stats[0], 4.5);
    // Rank 1 ran no backward: rank 0's gradients alone, on both ranks.
    EXPECT_TRUE(torch::equal(g[1][0], a0)) << "rank " << r;
    EXPECT_TRUE(torch::equal(g[1][1], torch::full({2, 3}, 0.5f))) << "rank " << r;
    EXPECT_FALSE(g[1][2].defined()) << "rank " << r;
    EXPECT_TRUE(torch::equal(g[1][3], d)) << "rank " << r << ": the first pass's sum is not carried over";
    EXPECT_DOUBLE_EQ(seen[r].stats[1], 4.5);
  }
}

TEST(DataParallel, TwoProcessesResumeFromTheirCheckpoint) {
  if (!distributed_available()) GTEST_SKIP() << "built without gloo (Debian libgloo-dev)";
  const std::string whole = scratch("dp_whole"), cut = scratch("dp_cut"), r1 = scratch("dp_resume_rank1");
  ASSERT_EQ(run_ranks(kTinyRun, {whole, r1}), (std::vector<int>{0, 0}));
  std::vector<std::string> first = kTinyRun;
  first.insert(first.end(), {"--stop-after", "3"});  // between two regular checkpoints
  ASSERT_EQ(run_ranks(first, {cut, r1}), (std::vector<int>{0, 0}));
  EXPECT_EQ(checkpointed_update(cut), 3);
  // Rank 1 resumes from the checkpoint rank 0 sends it: its own directory is empty.
  ASSERT_EQ(run_ranks(kTinyRun, {cut, r1}), (std::vector<int>{0, 0}));
  EXPECT_TRUE(slurp(whole + "/model/model.safetensors") == slurp(cut + "/model/model.safetensors"))
      << "the resumed 2-rank run's weights differ from the uninterrupted one's";
  EXPECT_EQ(learning_columns(whole + "/log.csv"), learning_columns(cut + "/log.csv"));
  // A checkpoint of a different configuration is refused by every rank (none hangs).
  std::vector<std::string> other = kTinyRun;
  *(std::find(other.begin(), other.end(), "--seed") + 1) = "8";
  EXPECT_EQ(run_ranks(other, {cut, r1}), (std::vector<int>{2, 2}));
}

}  // namespace
}  // namespace glider::rl
