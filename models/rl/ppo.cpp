#include "models/rl/ppo.h"

#include <sys/stat.h>
#ifdef __GLIBC__
#include <malloc.h>
#endif

#include <array>
#include <cerrno>
#include <chrono>
#include <climits>
#include <ctime>
#include <cstdlib>
#include <cstring>
#include <cmath>
#include <cstdio>
#include <deque>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>

#include "models/envs/rng.h"
#include "models/envs/vec_env.h"
#include "models/rl/distributed.h"
#include "models/rl/export.h"
#include "models/rl/policy_net.h"
#include "support/gnuplot.h"


namespace glider::rl {
namespace {

using nlohmann::json;

json config_json(const PpoConfig& c) {
  return {{"env", c.env},
          {"total_steps", c.total_steps},
          {"seed", c.seed},
          {"num_envs", c.num_envs},
          {"num_steps", c.num_steps},
          {"learning_rate", c.learning_rate},
          {"anneal_lr", c.anneal_lr},
          {"adam_eps", c.adam_eps},
          {"gamma", c.gamma},
          {"gae_lambda", c.gae_lambda},
          {"num_minibatches", c.num_minibatches},
          {"update_epochs", c.update_epochs},
          {"norm_adv", c.norm_adv},
          {"clip_coef", c.clip_coef},
          {"clip_vloss", c.clip_vloss},
          {"ent_coef", c.ent_coef},
          {"vf_coef", c.vf_coef},
          {"max_grad_norm", c.max_grad_norm},
          {"width", c.width},
          {"height", c.height},
          {"symbolic", c.symbolic},
          {"text_dim", c.text_dim},
          {"word_dim", c.word_dim},
          {"language", c.language},
          {"checkpoint_every", c.checkpoint_every},
          {"init_from", c.init_from},
          {"fc_density", c.fc_density}};
}

// The run's identity: config_json, plus the keys added since runs began to be checkpointed
// (written only when set, so a checkpoint of an earlier run still resumes).
json identity_json(const PpoConfig& c) {
  json j = config_json(c);
  if (c.domain_randomization) j["domain_randomization"] = true;
  if (c.randomized_fraction != 1.0) j["randomized_fraction"] = c.randomized_fraction;
  if (c.instruction_noise > 0) j["instruction_noise"] = c.instruction_noise;
  if (c.previous_action) j["previous_action"] = true;
  if (c.greedy_fraction > 0) j["greedy_fraction"] = c.greedy_fraction;
  return j;
}

void check_config(const PpoConfig& c) {
  auto bad = [](const std::string& what) { throw std::invalid_argument(what); };
  if (c.out_dir.empty()) bad("train: an output directory is required (-o DIR)");
  if (c.num_envs < 1 || c.num_envs > 1024) bad("--envs must be in 1..1024");
  if (c.domain_randomization && c.env == "gotodoor") bad("--domain-randomization is for boxroom and the drone arenas");
  if (!(c.randomized_fraction > 0 && c.randomized_fraction <= 1))
    bad("--randomized-fraction must be in (0, 1]");
  if (!(c.instruction_noise >= 0 && c.instruction_noise <= 1)) bad("--instruction-noise must be in [0, 1]");
  if (!(c.greedy_fraction >= 0 && c.greedy_fraction < 1))
    bad("--greedy-fraction must be in [0, 1) (some environments must sample, or nothing explores)");
  if (c.instruction_noise > 0 && !c.language) bad("--instruction-noise needs the instruction (not --no-language)");
  if (c.randomized_fraction != 1.0 && !c.domain_randomization)
    bad("--randomized-fraction needs --domain-randomization (it is the share of the environments randomised)");
  if (c.num_steps < 1 || c.num_steps > 4096) bad("--rollout must be in 1..4096");
  if (c.total_steps < 1 || c.total_steps > int64_t{1} << 40) bad("--steps must be in 1..2^40");
  if (c.num_minibatches < 1 || (c.num_envs * c.num_steps) % c.num_minibatches != 0)
    bad("--minibatches must divide envs x rollout (" + std::to_string(c.num_envs * c.num_steps) + ")");
  if (c.update_epochs < 1 || c.update_epochs > 100) bad("--epochs must be in 1..100");
  if (c.text_dim < 1 || c.text_dim > 1024) bad("--text-dim must be in 1..1024");
  if (c.word_dim < 1 || c.word_dim > 1024) bad("--word-dim must be in 1..1024");
  if (c.threads < 1 || c.threads > 64) bad("--threads must be in 1..64");
  if (c.checkpoint_every < 1) bad("--checkpoint-every must be >= 1");
  if (!(c.fc_density > 0 && c.fc_density <= 1)) bad("--fc-density must be in (0, 1]");
  if (c.world_size < 1 || c.world_size > 1024) bad("--world-size must be in 1..1024");
  if (c.rank < 0 || c.rank >= c.world_size) bad("--rank must be in 0..world size - 1");
  if (c.num_envs % c.world_size != 0)
    bad("--envs (" + std::to_string(c.num_envs) + ") must be a multiple of --world-size (" +
        std::to_string(c.world_size) + "): each rank steps an equal share");
  if (!(c.learning_rate > 0) || !(c.gamma > 0 && c.gamma <= 1) || !(c.gae_lambda >= 0 && c.gae_lambda <= 1))
    bad("learning rate must be > 0, gamma in (0, 1], lambda in [0, 1]");
}

// net = src, whose FC1 lacks net's previous-action columns (the last ones): they start at
// zero, so net acts exactly as src did until training moves them.
void copy_widening_fc1(PolicyNet& net, PolicyNet& src) {
  torch::NoGradGuard g;
  auto to = net->named_parameters();
  for (const auto& p : src->named_parameters()) {
    torch::Tensor d = to[p.key()];
    if (p.key() == "fc1.weight") {
      d.zero_();
      d.narrow(1, 0, p.value().size(1)).copy_(p.value());
    } else {
      d.copy_(p.value());
    }
  }
}

void make_dir(const std::string& dir) {
  if (mkdir(dir.c_str(), 0777) != 0 && errno != EEXIST) throw std::runtime_error(dir + ": cannot create directory");
}

bool exists(const std::string& path) {
  struct stat st;
  return stat(path.c_str(), &st) == 0;
}

std::string read_bytes(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw std::runtime_error(path + ": cannot read");
  std::ostringstream os;
  os << f.rdbuf();
  return os.str();
}

// FNV-1a over the parameters' bytes: the ranks of a data-parallel run compare it at every
// checkpoint (their weights must be bit-identical).
uint64_t parameter_hash(const PolicyNet& net) {
  uint64_t h = 0xcbf29ce484222325ull;
  for (const torch::Tensor& p : net->parameters()) {
    const torch::Tensor c = p.detach().contiguous();
    const auto* b = static_cast<const uint8_t*>(c.data_ptr());
    for (size_t i = 0, n = c.numel() * c.element_size(); i < n; ++i) h = (h ^ b[i]) * 0x100000001b3ull;
  }
  return h;
}

void remove_tree(const std::string& dir) {
  for (const char* f : {"/net.pt", "/optim.pt", "/state.json"}) std::remove((dir + f).c_str());
  rmdir(dir.c_str());
}

struct LogRow {
  int64_t update = 0, steps = 0;
  double seconds = 0, steps_per_second = 0, success_rate = 0, mean_return = 0, mean_length = 0;
  double learning_rate = 0, value_loss = 0, policy_loss = 0, entropy = 0, approx_kl = 0, clip_fraction = 0;
  int64_t episodes = 0;
};

const char* kCsvHeader =
    "update,steps,seconds,steps_per_second,episodes,success_rate,mean_return,mean_length,learning_rate,value_loss,"
    "policy_loss,entropy,approx_kl,clip_fraction";

std::string csv_of(const std::vector<LogRow>& rows) {
  std::ostringstream os;
  os << kCsvHeader << "\n" << std::setprecision(6);
  for (const LogRow& r : rows)
    os << r.update << "," << r.steps << "," << r.seconds << "," << r.steps_per_second << "," << r.episodes << ","
       << r.success_rate << "," << r.mean_return << "," << r.mean_length << "," << r.learning_rate << ","
       << r.value_loss << "," << r.policy_loss << "," << r.entropy << "," << r.approx_kl << "," << r.clip_fraction
       << "\n";
  return os.str();
}

std::vector<LogRow> read_csv(const std::string& path, int64_t up_to_update) {
  std::vector<LogRow> rows;
  std::ifstream f(path);
  std::string line;
  std::getline(f, line);  // header
  while (std::getline(f, line)) {
    std::istringstream is(line);
    LogRow r;
    char comma;
    is >> r.update >> comma >> r.steps >> comma >> r.seconds >> comma >> r.steps_per_second >> comma >> r.episodes >>
        comma >> r.success_rate >> comma >> r.mean_return >> comma >> r.mean_length >> comma >> r.learning_rate >>
        comma >> r.value_loss >> comma >> r.policy_loss >> comma >> r.entropy >> comma >> r.approx_kl >> comma >>
        r.clip_fraction;
    if (is && r.update <= up_to_update) rows.push_back(r);
  }
  return rows;
}

void plot_curves(const std::string& dir, const std::string& title) {
  const std::string script = dir + "/curves.gp";
  std::ostringstream gp;
  gp << "set terminal pngcairo size 1000,420 font ',10' noenhanced\n"
     << "set output '" << dir << "/curves.png.tmp'\n"
     << "set datafile separator ','\nset key off\nset grid\nset format x '%.1s%c'\nset multiplot layout 1,2 title '" << title << "'\n"
     << "set xlabel 'environment steps'\nset ylabel 'success rate (last 100 episodes)'\nset yrange [0:1]\n"
     << "plot '" << dir << "/log.csv' using 2:6 every ::1 with lines lw 2\n"
     << "set ylabel 'value loss'\nset autoscale y\n"
     << "plot '" << dir << "/log.csv' using 2:10 every ::1 with lines lw 2\nunset multiplot\n";
  write_file_atomic(script, gp.str());
  if (!support::plot_png(script, dir + "/curves.png")) {
    std::cerr << "glider-rl: warning: gnuplot failed or is missing; " << dir << "/curves.png not drawn\n";
  }
}

// Training allocates and frees tensors of tens of MB many times per update (at 129x97 a
// minibatch's float images are 77 MB, conv1's activations 47 MB). glibc serves those with
// mmap and returns them with munmap, so every allocation faults its pages in afresh: on
// this machine (a VM) ~100 ms per 77 MB, a third of the update. Heap memory that is kept
// is reused without faults. Process-wide, once; the results do not change.
void keep_freed_memory() {
#ifdef __GLIBC__
  mallopt(M_MMAP_MAX, 0);                 // large blocks from the heap, not from mmap
  mallopt(M_TRIM_THRESHOLD, INT_MAX);     // and never give the heap's top back
#endif
}

std::string format_duration(double seconds) {
  const int64_t s = static_cast<int64_t>(seconds);
  std::ostringstream os;
  if (s >= 3600) os << s / 3600 << "h";
  os << (s % 3600) / 60 << "m" << std::setw(2) << std::setfill('0') << s % 60 << "s";
  return os.str();
}

}  // namespace

std::vector<std::vector<std::vector<int>>> instruction_variants(const envs::InstructionSet& ins, uint64_t seed,
                                                                int per_instruction) {
  const auto text = ins.enumerate(envs::InstructionSplit::Train);
  const int colors = static_cast<int>(ins.colors().size());
  envs::Rng rng(envs::derive_seed(seed, 0x7E47, 0));
  std::vector<std::vector<std::vector<int>>> out(text.size());
  for (size_t i = 0; i < text.size(); ++i) {
    const std::vector<int> tokens = ins.tokenize(text[i]);
    const int target_word = ins.tokenize(ins.colors()[i % colors]).at(0);
    for (int k = 0; k < per_instruction; ++k) {
      std::vector<int> v = tokens;
      bool kept = false;  // one occurrence of the target word is kept
      for (int& w : v) {
        if (w == target_word && !kept) {
          kept = true;
          continue;
        }
        if (rng.uniform_int(0, 2) == 0) w = 0;
      }
      for (int j = static_cast<int>(v.size()) - 1; j > 0; --j) std::swap(v[j], v[rng.uniform_int(0, j + 1)]);
      out[i].push_back(std::move(v));
    }
  }
  return out;
}

envs::EnvOptions env_options(const PpoConfig& c) {
  envs::EnvOptions o;
  o.width = c.width;
  o.height = c.height;
  o.domain_randomization = c.domain_randomization;
  if (c.env == "gotodoor") {
    o.symbolic = c.symbolic;
  } else if (!c.width && !c.height) {
    o.width = 64;  // small enough to train on two cores and to keep zoo files small
    o.height = 48;
  }
  return o;
}

void compute_gae(const std::vector<float>& rewards, const std::vector<float>& values, const std::vector<float>& dones,
                 const std::vector<float>& next_value, const std::vector<float>& next_done, int steps, int envs,
                 float gamma, float lambda, std::vector<float>& advantages, std::vector<float>& returns) {
  advantages.assign(static_cast<size_t>(steps) * envs, 0.0f);
  returns.assign(advantages.size(), 0.0f);
  for (int e = 0; e < envs; ++e) {
    float last = 0;
    for (int t = steps - 1; t >= 0; --t) {
      const size_t i = static_cast<size_t>(t) * envs + e;
      const float next_nonterminal = 1.0f - (t == steps - 1 ? next_done[e] : dones[i + envs]);
      const float next_v = t == steps - 1 ? next_value[e] : values[i + envs];
      const float delta = rewards[i] + gamma * next_v * next_nonterminal - values[i];
      last = delta + gamma * lambda * next_nonterminal * last;
      advantages[i] = last;
      returns[i] = last + values[i];
    }
  }
}

namespace {

// ---- the run's fixed facts ----

// The run's sizes: N environments x S steps a rollout (B samples, minibatches of M), this
// rank's share of the environments, [e0, e0 + n) (all N in one process), and the
// observations' shape, which the environments decide.
struct Sizes {
  int N, S, B, M;
  int n, e0;
  int Bl;  // this rank's samples of a rollout: S x n
  int64_t num_updates;
  int H, W, C;
  size_t obs_bytes;  // of one observation
};

Sizes run_sizes(const PpoConfig& cfg, const envs::EnvInfo& info) {
  Sizes z;
  z.N = cfg.num_envs;
  z.S = cfg.num_steps;
  z.B = z.N * z.S;
  z.M = z.B / cfg.num_minibatches;
  // Whole rollouts only, rounded up: at least the steps asked for (the minibatches need the
  // full B samples, so a short last rollout would change the update).
  z.num_updates = (cfg.total_steps + z.B - 1) / z.B;
  z.n = z.N / cfg.world_size;
  z.e0 = cfg.rank * z.n;
  z.Bl = z.S * z.n;
  z.H = info.obs_height;
  z.W = info.obs_width;
  z.C = info.obs_channels;
  z.obs_bytes = static_cast<size_t>(info.obs_width) * info.obs_height * info.obs_channels;
  return z;
}

// What every phase of the run reads and none changes, so that the helpers below need not
// take them one by one.
struct Run {
  const PpoConfig& cfg;
  Sizes z;
  envs::EnvOptions eo;
  ProcessGroup* group;  // data-parallel: the other ranks; null in one process
  bool lead;            // rank 0: the one that writes the run directory
  std::string dir, ckpt;
  json identity;  // identity_json(cfg): what a checkpoint must have been written by
};

// ---- the network ----

// The network's sizes: the environments decide its input and output.
NetConfig net_config(const PpoConfig& cfg, const envs::EnvInfo& info) {
  const envs::InstructionSet& ins = *info.instructions;
  NetConfig nc = default_net(cfg.env, info.obs_width, info.obs_height, info.obs_channels,
                             static_cast<int>(ins.vocabulary().size()), static_cast<int>(info.action_names.size()),
                             cfg.text_dim);
  nc.word_dim = cfg.word_dim;
  nc.language = cfg.language;
  nc.previous_action = cfg.previous_action;
  return nc;
}

// --init-from MODEL.json: the weights the caller read from an exported model.
void load_model_weights(PolicyNet& net, const PpoConfig& cfg) {
  if (cfg.init_weights.empty())
    throw std::invalid_argument("--init-from " + cfg.init_from + ": a model.json's weights must be read by the caller "
                                "(glider-rl train does)");
  std::map<std::string, torch::Tensor> t;
  for (const auto& [name, w] : cfg.init_weights) {
    int64_t n = 1;
    for (int64_t d : w.shape) n *= d;
    if (n != static_cast<int64_t>(w.values.size()))
      throw std::invalid_argument("--init-from " + cfg.init_from + ": tensor \"" + name + "\" has " +
                                  std::to_string(w.values.size()) + " values for its shape");
    t[name] = torch::from_blob(const_cast<float*>(w.values.data()), w.shape, torch::kFloat32).clone();
  }
  import_weights(net, t, "--init-from " + cfg.init_from);
}

// --init-from RUN: that run's checkpointed network, of this shape or (for a previous-action
// network) of this shape without the previous-action columns.
void load_run_weights(PolicyNet& net, const NetConfig& nc, const PpoConfig& cfg) {
  const std::string from = cfg.init_from + "/checkpoint/net.pt";
  if (!exists(from)) throw std::invalid_argument("--init-from " + cfg.init_from + ": no checkpoint/net.pt there");
  // torch::load replaces the parameters whatever their shapes: compare them after.
  auto shapes = [](PolicyNet& m) {
    std::map<std::string, std::vector<int64_t>> out;
    for (const auto& p : m->named_parameters()) out[p.key()] = p.value().sizes().vec();
    return out;
  };
  const auto want = shapes(net);
  auto load_into = [&](PolicyNet& m) {
    try {
      torch::load(m, from);
      return true;
    } catch (const c10::Error&) {
      return false;
    }
  };
  bool ok = load_into(net) && shapes(net) == want;
  if (!ok && nc.previous_action) {
    // A previous-action network may start from one without: load that, widen FC1.
    NetConfig plain = nc;
    plain.previous_action = false;
    PolicyNet src(plain);
    const auto want_plain = shapes(src);
    if (load_into(src) && shapes(src) == want_plain) {
      PolicyNet fresh(nc);  // net's parameters may have been replaced by the failed load
      net = fresh;
      copy_widening_fc1(net, src);
      ok = true;
    }
  }
  if (!ok)
    throw std::invalid_argument("--init-from " + from + ": not a network of this shape (same --env, --image, "
                                "--text-dim, --word-dim, --previous-action needed)");
}

// The network as the run starts it: seeded, orthogonally initialised, then --init-from.
PolicyNet make_network(const PpoConfig& cfg, const NetConfig& nc) {
  torch::manual_seed(cfg.seed);
  PolicyNet net(nc);
  orthogonal_init(net, cfg.seed);
  if (init_from_model(cfg)) {
    load_model_weights(net, cfg);
  } else if (!cfg.init_from.empty()) {
    load_run_weights(net, nc, cfg);
  }
  return net;
}

// --fc-density: FC1's image columns (the part glider's sparsify prunes after folding the
// text branch) pruned; the mask keeps the largest magnitudes and is re-applied after every
// step.
struct Fc1Mask {
  torch::Tensor mask;  // undefined when nothing is pruned

  // The mask of net's current weights, applied to them.
  void make(PolicyNet& net, double density) {
    torch::NoGradGuard g;
    const torch::Tensor img = net->fc1->weight.narrow(1, 0, net->image_features());
    const int64_t keep = std::max<int64_t>(1, std::llround(density * static_cast<double>(img.numel())));
    const torch::Tensor flat = img.abs().flatten();
    const torch::Tensor idx = std::get<1>(flat.topk(keep));
    torch::Tensor m = torch::zeros_like(flat);
    m.index_fill_(0, idx, 1.0);
    mask = torch::ones_like(net->fc1->weight);
    mask.narrow(1, 0, net->image_features()).copy_(m.view_as(img));
    net->fc1->weight.mul_(mask);
  }

  // After an optimiser step: the pruned weights back to zero.
  void apply(PolicyNet& net) const {
    if (mask.defined()) {
      torch::NoGradGuard g;
      net->fc1->weight.mul_(mask);
    }
  }
};

// The network and what trains it, kept together because the update, a resume and a
// checkpoint all need them.
struct Learner {
  NetConfig nc;
  PolicyNet net;
  Fc1Mask mask;
  std::unique_ptr<torch::optim::Adam> optimizer;
  // Data-parallel: the gradients are summed over the ranks while backward runs. Declared
  // last, so destroyed first: its hooks are on net's parameters.
  std::unique_ptr<GradientSum> grad_sum;
};

// Every rank starts from rank 0's weights (the same seed gives the same, --init-from too).
void broadcast_parameters(ProcessGroup& group, PolicyNet& net) {
  torch::NoGradGuard g;
  for (torch::Tensor& p : net->parameters()) {
    torch::Tensor d = p.detach();
    group.broadcast(d);
  }
}

// The network the run starts from, the same on every rank, pruned for --fc-density, and its
// optimiser.
Learner make_learner(const PpoConfig& cfg, const envs::EnvInfo& info, ProcessGroup* group) {
  const NetConfig nc = net_config(cfg, info);
  Learner l{nc, make_network(cfg, nc), {}, nullptr, nullptr};
  if (group) broadcast_parameters(*group, l.net);
  if (cfg.fc_density < 1.0) l.mask.make(l.net, cfg.fc_density);
  l.optimizer = std::make_unique<torch::optim::Adam>(l.net->parameters(),
                                                     torch::optim::AdamOptions(cfg.learning_rate).eps(cfg.adam_eps));
  return l;
}

// What the exported model says about itself: its name, vocabulary, instructions, actions.
ExportInfo export_info(const PpoConfig& cfg, const envs::EnvInfo& info) {
  const envs::InstructionSet& ins = *info.instructions;
  ExportInfo ex;
  ex.name = cfg.env + (cfg.language ? "" : "-nolang") + (cfg.fc_density < 1 ? "-pruned" : "") + "-" + std::to_string(info.obs_width) + "x" +
            std::to_string(info.obs_height) + "-t" + std::to_string(cfg.text_dim);
  ex.vocabulary = ins.vocabulary();
  ex.instructions = ins.enumerate(envs::InstructionSplit::Train);
  for (const std::string& h : ins.enumerate(envs::InstructionSplit::Heldout)) ex.instructions.push_back(h);
  ex.actions = info.action_names;
  return ex;
}

// ---- the instructions the network reads ----

// Every training instruction, tokenised: the GRU encodes this table once per batch.
// --instruction-noise: the table also holds kVariants corrupted copies of each instruction
// (id i + I * (1 + k)); an episode reads one of them with probability instruction_noise,
// drawn from the run seed, the environment's batch index and its episode number, so the
// same on a resume and whatever the data-parallel split.
struct InstructionTable {
  static constexpr int kVariants = 16;
  torch::Tensor tokens, lengths;
  int I = 0;  // training instructions
  uint64_t noise_seed = 0;
  double noise = 0;  // --instruction-noise

  // The id environment e of vec (the batch's e0 + e) reads in its current episode.
  int64_t read(const envs::VecEnv& vec, int e, int e0) const {
    const int64_t id = vec.instruction_index()[e];
    if (noise <= 0) return id;
    envs::Rng r(envs::derive_seed(noise_seed, static_cast<uint64_t>(e0 + e), vec.episode(e)));
    if (r.uniform(0.0f, 1.0f) >= noise) return id;
    return id + I * (1 + r.uniform_int(0, kVariants));
  }
};

InstructionTable instruction_table(const envs::InstructionSet& ins, const PpoConfig& cfg) {
  constexpr int kVariants = InstructionTable::kVariants;
  const int T = ins.max_tokens();
  const auto train_text = ins.enumerate(envs::InstructionSplit::Train);
  const int I = static_cast<int>(train_text.size());
  torch::Tensor all_tokens = torch::zeros({I, T}, torch::kInt64), all_lengths = torch::empty({I}, torch::kInt64);
  for (int i = 0; i < I; ++i) {
    const std::vector<int> tk = ins.tokenize(train_text[i]);
    for (size_t k = 0; k < tk.size(); ++k) all_tokens[i][k] = tk[k];
    all_lengths[i] = static_cast<int64_t>(tk.size());
  }
  if (cfg.instruction_noise > 0) {
    const auto variants = instruction_variants(ins, cfg.seed, kVariants);
    torch::Tensor t = torch::zeros({I * (1 + kVariants), T}, torch::kInt64);
    torch::Tensor l = torch::empty({I * (1 + kVariants)}, torch::kInt64);
    t.slice(0, 0, I).copy_(all_tokens);
    l.slice(0, 0, I).copy_(all_lengths);
    for (int i = 0; i < I; ++i)
      for (int k = 0; k < kVariants; ++k) {
        const std::vector<int>& v = variants[i][k];
        for (size_t j = 0; j < v.size(); ++j) t[I * (1 + k) + i][j] = v[j];
        l[I * (1 + k) + i] = static_cast<int64_t>(v.size());
      }
    all_tokens = t;
    all_lengths = l;
  }
  InstructionTable table;
  table.tokens = all_tokens;
  table.lengths = all_lengths;
  table.I = I;
  table.noise_seed = envs::derive_seed(cfg.seed, 0x7E47, 1);
  table.noise = cfg.instruction_noise;
  return table;
}

// ---- progress ----

// An episode that ended in a rollout: at step t, in environment env (of all N).
struct Ended {
  int t, env;
  envs::EpisodeStats stats;
};

// Where the run is, besides the network, the optimiser, the environments and the sampler:
// what a checkpoint holds of it and the log is made of.
struct Progress {
  int64_t update = 0, global_step = 0;
  double seconds_before = 0;  // trained before this invocation (resumed runs)
  std::vector<LogRow> rows;
  std::deque<std::pair<bool, float>> window;  // the last 100 episodes: success, return
  std::deque<int> window_length;
};

// The rollout's finished episodes into the last-100 window.
void add_to_window(Progress& p, const std::vector<Ended>& ended) {
  for (const Ended& x : ended) {
    p.window.push_back({x.stats.success, x.stats.episode_return});
    p.window_length.push_back(x.stats.length);
    if (p.window.size() > 100) {
      p.window.pop_front();
      p.window_length.pop_front();
    }
  }
}

// The environments and the action sampler run on through the whole run; a checkpoint
// holds where they are (VecEnvPosition, the sampler's state), and a resume replays the
// environments to that point instead of resetting them.
struct Actors {
  std::unique_ptr<envs::VecEnv> vec;
  envs::Rng sampler;

  // New environments and sampler; at_update > 0 only for checkpoints older than positions.
  void fresh(const Run& run, int64_t at_update) {
    vec = std::make_unique<envs::VecEnv>(run.cfg.env, run.z.n, run.eo, envs::derive_seed(run.cfg.seed, 0xE5, at_update),
                                         run.z.e0, run.cfg.randomized_fraction);
    sampler.reseed(envs::derive_seed(run.cfg.seed, 0x5A, at_update));
  }
};

// ---- data-parallel: the rank split ----

// Data-parallel: this rank joins the others (null in one process); pinned_cpu, the CPU
// rank 0 is pinned to, for the notes.
std::unique_ptr<ProcessGroup> connect_ranks(const PpoConfig& cfg, int& pinned_cpu) {
  std::unique_ptr<ProcessGroup> group;
  pinned_cpu = -1;
  if (cfg.world_size > 1) {
    pinned_cpu = pin_rank_to_cpu(cfg.store, cfg.rank, cfg.world_size);  // before gloo starts its threads
    group = ProcessGroup::connect(cfg.store, cfg.rank, cfg.world_size);
  }
  return group;
}

// Every rank must run the same configuration, or the collectives would not match.
void check_same_configuration(ProcessGroup& group, const PpoConfig& cfg, const json& identity) {
  const std::vector<std::string> all =
      group.all_gather_bytes(identity.dump() + " stop_after " + std::to_string(cfg.stop_after));
  for (int r = 0; r < cfg.world_size; ++r)
    if (all[r] != all[cfg.rank])
      throw std::invalid_argument("data-parallel: rank " + std::to_string(r) + " runs a different configuration from rank " +
                                  std::to_string(cfg.rank) + "'s; give every rank the same options but --rank and -o");
}

// Every rank's finished episodes, in the single process's order (step, then environment),
// so that every rank holds the same last-100 window. One slot per step and environment (at
// most one episode ends there): flag, success, return, length; a sum with zeros is exact.
void gather_episodes(ProcessGroup& group, std::vector<Ended>& ended, int S, int N) {
  torch::Tensor slots = torch::zeros({S, N, 4}, torch::kFloat64);
  auto sl = slots.accessor<double, 3>();
  for (const Ended& x : ended) {
    sl[x.t][x.env][0] = 1;
    sl[x.t][x.env][1] = x.stats.success;
    sl[x.t][x.env][2] = x.stats.episode_return;
    sl[x.t][x.env][3] = x.stats.length;
  }
  group.all_reduce_sum(slots);
  ended.clear();
  for (int t = 0; t < S; ++t)
    for (int e = 0; e < N; ++e)
      if (sl[t][e][0] > 0) {
        envs::EpisodeStats st;
        st.env = e;
        st.success = sl[t][e][1] > 0;
        st.episode_return = static_cast<float>(sl[t][e][2]);
        st.length = static_cast<int>(sl[t][e][3]);
        ended.push_back({t, e, st});
      }
}

// Data-parallel: every rank holds all B advantages (index t N + e, zeros from the other
// ranks: the sum is exact), so that it normalises a minibatch's with the mean and standard
// deviation one process computes, on the same values in the same order, without a
// collective per minibatch.
torch::Tensor gather_advantages(ProcessGroup& group, const std::vector<float>& advantages, const Sizes& z) {
  torch::Tensor all_adv = torch::zeros({z.B}, torch::kFloat32);
  float* a = all_adv.data_ptr<float>();
  for (int t = 0; t < z.S; ++t)
    for (int e = 0; e < z.n; ++e) a[t * z.N + z.e0 + e] = advantages[t * z.n + e];
  group.all_reduce_sum(all_adv);
  return all_adv;
}

// The lead checkpoints all N environments, in order: every rank's position, after a check
// that the ranks' weights are still bit-identical (at update + 1, just trained).
envs::VecEnvPosition gather_positions(ProcessGroup& group, const PpoConfig& cfg, const PolicyNet& net,
                                      const envs::VecEnvPosition& mine, int64_t update) {
  const json mine_json = {{"episode", mine.episode}, {"actions", mine.actions},
                          {"weights", std::to_string(parameter_hash(net))}};
  const std::vector<std::string> all = group.all_gather_bytes(mine_json.dump());
  envs::VecEnvPosition pos;
  for (int r = 0; r < cfg.world_size; ++r) {
    const json p = json::parse(all[r]);
    if (p.at("weights") != mine_json.at("weights"))
      throw std::runtime_error("data-parallel: rank " + std::to_string(r) + "'s weights differ from rank " +
                               std::to_string(cfg.rank) + "'s at update " + std::to_string(update + 1));
    for (const auto& e : p.at("episode")) pos.episode.push_back(e.get<uint64_t>());
    for (const auto& a : p.at("actions")) pos.actions.push_back(a.get<std::vector<int>>());
  }
  return pos;
}

// ---- checkpoints and resume ----

// A checkpoint's files. The lead reads them and sends them to the other ranks (which need
// no access to the run directory): every rank resumes from the same bytes. Empty without a
// checkpoint.
struct CheckpointBytes {
  std::string state, net, optim;
};

CheckpointBytes read_checkpoint(const Run& run) {
  CheckpointBytes b;
  if (run.lead && exists(run.ckpt + "/state.json")) {
    b.state = read_bytes(run.ckpt + "/state.json");
    b.net = read_bytes(run.ckpt + "/net.pt");
    b.optim = read_bytes(run.ckpt + "/optim.pt");
  }
  if (run.group) {
    b.state = run.group->broadcast_bytes(b.state);
    b.net = run.group->broadcast_bytes(b.net);
    b.optim = run.group->broadcast_bytes(b.optim);
  }
  return b;
}

// The environments of a checkpoint that saved their position: this rank's share of the N
// it holds (whatever the world size that wrote it), replayed to where they were, and the
// sampler's state.
void restore_actors(const Run& run, const json& st, Actors& actors) {
  const int N = run.z.N, n = run.z.n, e0 = run.z.e0;
  const auto episode = st.at("envs").at("episode").get<std::vector<uint64_t>>();
  const auto actions = st.at("envs").at("actions").get<std::vector<std::vector<int>>>();
  if (episode.size() != static_cast<size_t>(N) || actions.size() != static_cast<size_t>(N))
    throw std::invalid_argument(run.ckpt + ": holds " + std::to_string(episode.size()) + " environments, the run " +
                                std::to_string(N));
  envs::VecEnvPosition pos;
  pos.episode.assign(episode.begin() + e0, episode.begin() + e0 + n);
  pos.actions.assign(actions.begin() + e0, actions.begin() + e0 + n);
  actors.fresh(run, 0);
  try {
    actors.vec->restore(pos);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(run.ckpt + ": its environments cannot be replayed (" + e.what() +
                                "); has the environment changed since?");
  }
  actors.sampler.set_state(st.at("sampler").get<std::array<uint64_t, 4>>());
}

// Continues from a checkpoint of this configuration: the network, the optimiser, the mask,
// the progress, the environments and the sampler as they were.
void resume(const Run& run, const CheckpointBytes& saved, Learner& learner, Progress& p, Actors& actors) {
  const PpoConfig& cfg = run.cfg;
  const json st = json::parse(saved.state);
  if (st.at("config") != run.identity)
    throw std::invalid_argument((run.lead ? run.dir : "rank 0's run directory") +
                                std::string(": holds a checkpoint of a different configuration; use a new directory"));
  std::istringstream net_in(saved.net), optim_in(saved.optim);
  torch::load(learner.net, net_in);
  torch::load(*learner.optimizer, optim_in);
  if (cfg.fc_density < 1.0) learner.mask.make(learner.net, cfg.fc_density);  // the pruned weights are the zeros: the same mask
  p.update = st.at("update");
  p.global_step = st.at("steps");
  p.seconds_before = st.at("seconds");
  for (const auto& e : st.at("window")) {
    p.window.push_back({e.at(0).get<bool>(), e.at(1).get<float>()});
    p.window_length.push_back(e.at(2).get<int>());
  }
  if (run.lead) p.rows = read_csv(run.dir + "/log.csv", p.update);
  if (st.contains("envs")) {
    restore_actors(run, st, actors);
  } else {
    // A checkpoint from before positions were saved: the environments were reset at every
    // checkpoint, seeded from (seed, update); start them there as that code did.
    actors.fresh(run, p.update);
  }
  if (!cfg.quiet && run.lead)
    std::cout << "resuming " << run.dir << " at update " << p.update << " (" << p.global_step << " steps)"
              << (st.contains("envs") ? "" : "; an older checkpoint: the environments start new episodes") << "\n";
}

// The lead's checkpoint after update p.update (written as checkpoint.new, then swapped in
// through checkpoint.old, so that a kill leaves a whole checkpoint to resume from), then the
// model and the curves.
void save_checkpoint(const Run& run, Learner& learner, const Progress& p, const envs::VecEnvPosition& pos,
                     const envs::Rng& sampler, double seconds, const ExportInfo& ex) {
  const std::string& ckpt = run.ckpt;
  const std::string fresh = ckpt + ".new";
  remove_tree(fresh);
  make_dir(fresh);
  torch::save(learner.net, fresh + "/net.pt");
  torch::save(*learner.optimizer, fresh + "/optim.pt");
  json win = json::array();
  for (size_t i = 0; i < p.window.size(); ++i) win.push_back({p.window[i].first, p.window[i].second, p.window_length[i]});
  const json st = {{"config", run.identity},
                   {"update", p.update + 1},
                   {"steps", p.global_step},
                   {"seconds", seconds},
                   {"window", win},
                   {"envs", {{"episode", pos.episode}, {"actions", pos.actions}}},
                   {"sampler", sampler.state()}};
  write_file_atomic(fresh + "/state.json", st.dump(2) + "\n");
  remove_tree(ckpt + ".old");
  if (exists(ckpt)) std::rename(ckpt.c_str(), (ckpt + ".old").c_str());
  std::rename(fresh.c_str(), ckpt.c_str());
  remove_tree(ckpt + ".old");
  make_dir(run.dir + "/model");
  export_model(learner.net, ex, run.dir + "/model");
  plot_curves(run.dir, ex.name);
}

// ---- logging ----

// The loss terms summed over an update's minibatches (and over the ranks), for the log.
struct UpdateStats {
  double v_loss_sum = 0, pg_loss_sum = 0, ent_sum = 0, kl_sum = 0, clip_sum = 0;
  double reduce_seconds = 0;  // data-parallel: in the gradient all-reduces (waiting for the other ranks included)
  int batches = 0;
};

// The lines at the start of a run: the rank split, and the steps rounded up to rollouts.
void print_run_notes(const Run& run, int pinned_cpu) {
  const PpoConfig& cfg = run.cfg;
  const int N = run.z.N, S = run.z.S, B = run.z.B, n = run.z.n;
  const int64_t num_updates = run.z.num_updates;
  if (!cfg.quiet && run.lead && run.group)
    std::cout << "data-parallel: " << cfg.world_size << " ranks of " << n << " environments each (store " << cfg.store
              << (pinned_cpu >= 0 ? "; one CPU per rank, rank 0 on CPU " + std::to_string(pinned_cpu) : std::string())
              << ")\n";
  if (!cfg.quiet && run.lead && num_updates * B != cfg.total_steps)
    std::cout << "training " << num_updates * B << " steps: " << cfg.total_steps << " rounded up to " << num_updates
              << " whole rollouts of " << N << " environments x " << S << " steps\n";
}

// GLIDER_RL_PROFILE: wall-clock seconds of each phase, CPU seconds of both (bench/rl_speed.sh).
void print_phase_times(std::chrono::steady_clock::time_point t_rollout, std::chrono::steady_clock::time_point t_update,
                       std::chrono::steady_clock::time_point t_done, std::clock_t cpu_rollout, bool data_parallel,
                       double reduce_seconds) {
  std::cerr << "rollout " << std::chrono::duration<double>(t_update - t_rollout).count() << " s, update "
            << std::chrono::duration<double>(t_done - t_update).count() << " s, cpu "
            << static_cast<double>(std::clock() - cpu_rollout) / CLOCKS_PER_SEC << " s"
            << (data_parallel ? ", gradient all-reduce " + std::to_string(reduce_seconds) + " s" : std::string()) << "\n";
}

// log.csv's row for the update just done: the last-100 window's means and the loss terms'
// means over the minibatches.
LogRow log_row(const Progress& p, const UpdateStats& s, double seconds, int64_t first_update, int B, float lr,
               int64_t episodes_this_update) {
  LogRow row;
  row.update = p.update + 1;
  row.steps = p.global_step;
  row.seconds = seconds;
  row.steps_per_second = (p.global_step - first_update * B) / std::max(1e-9, row.seconds - p.seconds_before);
  row.episodes = episodes_this_update;
  double succ = 0, ret = 0, len = 0;
  for (size_t i = 0; i < p.window.size(); ++i) {
    succ += p.window[i].first;
    ret += p.window[i].second;
    len += p.window_length[i];
  }
  const double w = std::max<size_t>(1, p.window.size());
  row.success_rate = succ / w;
  row.mean_return = ret / w;
  row.mean_length = len / w;
  row.learning_rate = lr;
  row.value_loss = s.v_loss_sum / s.batches;
  row.policy_loss = s.pg_loss_sum / s.batches;
  row.entropy = s.ent_sum / s.batches;
  row.approx_kl = s.kl_sum / s.batches;
  row.clip_fraction = s.clip_sum / s.batches;
  return row;
}

// The progress line after an update.
void print_progress(const Run& run, const Progress& p, const LogRow& row) {
  const PpoConfig& cfg = run.cfg;
  const int B = run.z.B;
  const int64_t num_updates = run.z.num_updates;
  const double eta = (num_updates - p.update - 1) * B / std::max(1.0, row.steps_per_second);
  std::cout << "[" << cfg.env << "] step " << p.global_step << "/" << num_updates * B << "  " << std::fixed
            << std::setprecision(0) << row.steps_per_second << " steps/s  success " << std::setprecision(2)
            << row.success_rate << "  return " << row.mean_return << "  value loss " << std::setprecision(4)
            << row.value_loss << "  ETA " << format_duration(eta) << std::defaultfloat << "\n"
            << std::flush;
}

// ---- the algorithm: rollout, GAE (compute_gae above), PPO update ----

// This rank's share of a rollout, S steps x n environments, time-major (index t n + e),
// and what GAE makes of it.
struct Rollout {
  torch::Tensor obs, ids, prev;  // observations, instruction ids into the table, --previous-action: the action before each step's
  std::vector<float> rewards, values, dones, logprobs, next_done, next_value;
  std::vector<int64_t> actions;
  std::vector<int> step_actions;
  std::vector<float> advantages, returns;
  torch::Tensor all_adv;  // data-parallel with norm_adv: all B advantages (gather_advantages)

  explicit Rollout(const Sizes& z)
      : obs(torch::empty({z.S, z.n, z.H, z.W, z.C}, torch::kUInt8)),
        ids(torch::empty({z.S, z.n}, torch::kInt64)),
        prev(torch::zeros({z.S, z.n}, torch::kInt64)),
        rewards(z.Bl), values(z.Bl), dones(z.Bl), logprobs(z.Bl), next_done(z.n), next_value(z.n),
        actions(z.Bl), step_actions(z.n) {}
};

// The network's previous-action input (an undefined tensor when it has none).
torch::Tensor previous_input(const PpoConfig& cfg, const torch::Tensor& p) {
  return cfg.previous_action ? p : torch::Tensor();
}

// S steps of this rank's environments under the current policy, into ro; returns the
// episodes that ended (of this rank's environments).
std::vector<Ended> collect_rollout(const Run& run, Learner& learner, const InstructionTable& instructions, Actors& actors,
                                   Rollout& ro) {
  const PpoConfig& cfg = run.cfg;
  const int N = run.z.N, S = run.z.S, n = run.z.n, e0 = run.z.e0;
  PolicyNet& net = learner.net;
  envs::VecEnv& vec = *actors.vec;
  std::vector<Ended> ended;
  auto load_obs = [&](uint8_t* obs, int64_t* ids, int64_t* prev) {
    std::memcpy(obs, vec.observations(), run.z.obs_bytes * n);
    for (int e = 0; e < n; ++e) ids[e] = instructions.read(vec, e, e0);
    for (int e = 0; e < n; ++e) prev[e] = vec.previous_action(e);
  };
  // --greedy-fraction: environment g of the batch acts greedily (spread evenly, as
  // --randomized-fraction spreads the randomised ones).
  auto greedy_env = [&](int g) { return cfg.greedy_fraction > 0 && envs::in_batch_share(g, cfg.greedy_fraction); };
  RECORD_USER_SCOPE("ppo::rollout");  // phases named for bench/rl/profile_training.cpp; free when not profiling
  torch::NoGradGuard no_grad;
  const torch::Tensor table = net->encode_text(instructions.tokens, instructions.lengths);  // fixed during the rollout
  for (int t = 0; t < S; ++t) {
    torch::Tensor o = ro.obs[t], k = ro.ids[t], p = ro.prev[t];
    load_obs(o.data_ptr<uint8_t>(), k.data_ptr<int64_t>(), p.data_ptr<int64_t>());
    for (int e = 0; e < n; ++e) ro.dones[t * n + e] = ro.next_done[e];
    const auto out = net->forward_encoded(o, table.index_select(0, k), previous_input(cfg, p));
    const torch::Tensor logp = torch::log_softmax(out.logits, 1).contiguous();
    const float* lp = logp.data_ptr<float>();
    const torch::Tensor v = out.value.contiguous();
    const int A = learner.nc.actions;
    for (int g = 0; g < N; ++g) {
      // Inverse-CDF sampling with the run's own generator (reproducible, checkpointed).
      // Every rank draws every environment's number, so the stream (and the minibatch
      // shuffle drawn from it) is the single-process one.
      const double u = actors.sampler.uniform01();
      const int e = g - e0;
      if (e < 0 || e >= n) continue;
      double acc = 0;
      int a = A - 1;
      if (greedy_env(g)) {  // --greedy-fraction: the deployed policy's action (the first of equal maxima)
        a = 0;
        for (int j = 1; j < A; ++j)
          if (lp[e * A + j] > lp[e * A + a]) a = j;
      } else {
        for (int j = 0; j < A; ++j) {
          acc += std::exp(static_cast<double>(lp[e * A + j]));
          if (u < acc) {
            a = j;
            break;
          }
        }
      }
      ro.step_actions[e] = a;
      ro.actions[t * n + e] = a;
      ro.logprobs[t * n + e] = lp[e * A + a];
      ro.values[t * n + e] = v.data_ptr<float>()[e];
    }
    vec.step(ro.step_actions.data());
    for (int e = 0; e < n; ++e) {
      ro.rewards[t * n + e] = vec.rewards()[e];
      ro.next_done[e] = (vec.terminated()[e] || vec.truncated()[e]) ? 1.0f : 0.0f;
    }
    for (const envs::EpisodeStats& ep : vec.finished()) ended.push_back({t, e0 + ep.env, ep});
    vec.clear_finished();
  }
  torch::Tensor o = torch::empty({n, run.z.H, run.z.W, run.z.C}, torch::kUInt8);
  torch::Tensor k = torch::empty({n}, torch::kInt64), p = torch::empty({n}, torch::kInt64);
  load_obs(o.data_ptr<uint8_t>(), k.data_ptr<int64_t>(), p.data_ptr<int64_t>());
  const torch::Tensor v = net->forward_encoded(o, table.index_select(0, k), previous_input(cfg, p)).value.contiguous();
  for (int e = 0; e < n; ++e) ro.next_value[e] = v.data_ptr<float>()[e];
  return ended;
}

// The rollout as the minibatches read it: this rank's Bl samples (local index t n + e).
struct Samples {
  const uint8_t* obs;  // Bl observations of obs_bytes each
  torch::Tensor ids, prev, act, logp, adv, ret, val;
  torch::Tensor all_adv;  // Rollout::all_adv
};

// This rank's loss terms for its samples `mine` of the minibatch `drawn` (M indices over
// all B samples); fills stats (value loss, policy loss, entropy, approx KL, clip fraction).
torch::Tensor minibatch_loss(const Run& run, PolicyNet& net, const InstructionTable& instructions, const Samples& b,
                             std::vector<int64_t>& mine, int64_t* drawn, std::array<double, 5>& stats) {
  const PpoConfig& cfg = run.cfg;
  const int M = run.z.M;
  const size_t obs_bytes = run.z.obs_bytes;
  ProcessGroup* group = run.group;
  const int m = static_cast<int>(mine.size());
  // One process: the minibatch mean. Data-parallel: this rank's share of the minibatch's
  // sum over its M samples, divided by M: the ranks' shares add up to the mean.
  auto batch_mean = [&](const torch::Tensor& x) { return group ? x.sum() / static_cast<double>(M) : x.mean(); };
  const torch::Tensor idx = torch::from_blob(mine.data(), {m}, torch::kInt64);
  const torch::Tensor text =
      net->encode_text(instructions.tokens, instructions.lengths).index_select(0, b.ids.index_select(0, idx));
  // The minibatch's images by memcpy: index_select on a uint8 [B, H, W, C] tensor takes
  // ~40 ms at 129x97 on this machine for what a copy does in ~1 ms.
  torch::Tensor mb_obs = torch::empty({m, run.z.H, run.z.W, run.z.C}, torch::kUInt8);
  for (int i = 0; i < m; ++i)
    std::memcpy(mb_obs.data_ptr<uint8_t>() + i * obs_bytes, b.obs + mine[i] * obs_bytes, obs_bytes);
  const PolicyNetImpl::Output out = net->forward_encoded(mb_obs, text, previous_input(cfg, b.prev.index_select(0, idx)));
  const torch::Tensor logp_all = torch::log_softmax(out.logits, 1);
  const torch::Tensor act = b.act.index_select(0, idx);
  const torch::Tensor new_logp = logp_all.gather(1, act.unsqueeze(1)).squeeze(1);
  const torch::Tensor entropy = batch_mean(-(logp_all.exp() * logp_all).sum(1));
  const torch::Tensor logratio = new_logp - b.logp.index_select(0, idx);
  const torch::Tensor ratio = logratio.exp();
  {
    torch::NoGradGuard no_grad;
    stats[3] = batch_mean((ratio - 1) - logratio).item<double>();  // the k3 estimator
    stats[4] = batch_mean(((ratio - 1).abs() > cfg.clip_coef).to(torch::kFloat32)).item<double>();
  }
  torch::Tensor adv = b.adv.index_select(0, idx);
  if (cfg.norm_adv) {
    // Over the whole minibatch: in one process adv is it; data-parallel, all_adv holds it.
    const torch::Tensor whole =
        group ? b.all_adv.index_select(0, torch::from_blob(drawn, {M}, torch::kInt64)) : adv;
    adv = (adv - whole.mean()) / (whole.std() + 1e-8);
  }
  const torch::Tensor pg_loss =
      batch_mean(torch::max(-adv * ratio, -adv * torch::clamp(ratio, 1 - cfg.clip_coef, 1 + cfg.clip_coef)));
  const torch::Tensor ret = b.ret.index_select(0, idx);
  torch::Tensor v_loss;
  if (cfg.clip_vloss) {
    const torch::Tensor old_v = b.val.index_select(0, idx);
    const torch::Tensor v_clipped = old_v + torch::clamp(out.value - old_v, -cfg.clip_coef, cfg.clip_coef);
    v_loss = 0.5 * batch_mean(torch::max((out.value - ret).pow(2), (v_clipped - ret).pow(2)));
  } else {
    v_loss = 0.5 * batch_mean((out.value - ret).pow(2));
  }
  const torch::Tensor loss = pg_loss - cfg.ent_coef * entropy + cfg.vf_coef * v_loss;
  stats[0] = v_loss.item<double>();
  stats[1] = pg_loss.item<double>();
  stats[2] = entropy.item<double>();
  return loss;
}

// update_epochs passes over the rollout in minibatches shuffled from the sampler: for each,
// the loss, backward (the gradients summed over the ranks, data-parallel), the gradient-norm
// clip and an Adam step.
UpdateStats ppo_update(const Run& run, Learner& learner, const InstructionTable& instructions, Rollout& ro,
                       envs::Rng& sampler) {
  const PpoConfig& cfg = run.cfg;
  const int N = run.z.N, B = run.z.B, M = run.z.M, n = run.z.n, e0 = run.z.e0, Bl = run.z.Bl;
  PolicyNet& net = learner.net;
  GradientSum* grad_sum = learner.grad_sum.get();
  // Minibatch indices are drawn over all B = S x N samples (index t N + e), the same on
  // every rank; a rank trains on those of its environments (local index t n + e - e0).
  Samples b;
  b.obs = ro.obs.data_ptr<uint8_t>();
  b.ids = ro.ids.view({Bl});
  b.prev = ro.prev.view({Bl});
  b.act = torch::from_blob(ro.actions.data(), {Bl}, torch::kInt64);
  b.logp = torch::from_blob(ro.logprobs.data(), {Bl}, torch::kFloat32);
  b.adv = torch::from_blob(ro.advantages.data(), {Bl}, torch::kFloat32);
  b.ret = torch::from_blob(ro.returns.data(), {Bl}, torch::kFloat32);
  b.val = torch::from_blob(ro.values.data(), {Bl}, torch::kFloat32);
  b.all_adv = ro.all_adv;
  std::vector<int64_t> order(B), mine;
  mine.reserve(M);
  UpdateStats s;
  for (int epoch = 0; epoch < cfg.update_epochs; ++epoch) {
    for (int i = 0; i < B; ++i) order[i] = i;
    for (int i = B - 1; i > 0; --i) std::swap(order[i], order[sampler.uniform_int(0, i + 1)]);  // Fisher-Yates
    for (int mb = 0; mb < B; mb += M) {
      RECORD_USER_SCOPE("ppo::minibatch");
      mine.clear();
      for (int i = mb; i < mb + M; ++i) {
        const int64_t t = order[i] / N, e = order[i] % N - e0;
        if (e >= 0 && e < n) mine.push_back(t * n + e);  // one process: mine is order[mb, mb + M)
      }
      const int m = static_cast<int>(mine.size());
      // This rank's loss terms; a rank may have no samples in a minibatch, and then only
      // takes part in the sums.
      std::array<double, 5> stats{};  // value loss, policy loss, entropy, approx KL, clip fraction
      torch::Tensor loss;
      if (m > 0) loss = minibatch_loss(run, net, instructions, b, mine, order.data() + mb, stats);
      if (grad_sum) grad_sum->begin();  // also clears the gradients (its last sums)
      else learner.optimizer->zero_grad();
      if (m > 0) {
        RECORD_USER_SCOPE("ppo::backward");
        loss.backward();
      }
      if (grad_sum) {
        RECORD_USER_SCOPE("ppo::all_reduce");
        torch::Tensor st = torch::from_blob(stats.data(), {5}, torch::kFloat64).clone();
        grad_sum->finish(&st);  // the statistics are summed in the same round
        s.reduce_seconds += grad_sum->take_wait_seconds();
        for (int j = 0; j < 5; ++j) stats[j] = st[j].item<double>();
      }
      {
        RECORD_USER_SCOPE("ppo::optimizer");
        torch::nn::utils::clip_grad_norm_(net->parameters(), cfg.max_grad_norm);
        learner.optimizer->step();
        learner.mask.apply(net);
      }
      s.v_loss_sum += stats[0];
      s.pg_loss_sum += stats[1];
      s.ent_sum += stats[2];
      s.kl_sum += stats[3];
      s.clip_sum += stats[4];
      ++s.batches;
    }
  }
  return s;
}

}  // namespace

// cleanrl's loop: a rollout, GAE, the PPO update, then the log row and (at intervals) a
// checkpoint; the data-parallel collectives sit where the ranks must agree.
TrainResult train(const PpoConfig& cfg) {
  check_config(cfg);
  torch::set_num_threads(cfg.threads);
  keep_freed_memory();
  const envs::EnvOptions eo = env_options(cfg);
  // Data-parallel: this rank steps environments [e0, e0 + n) of the N; rank 0 (the lead)
  // alone writes the run directory.
  int pinned_cpu = -1;
  const std::unique_ptr<ProcessGroup> group = connect_ranks(cfg, pinned_cpu);
  const bool lead = cfg.rank == 0;
  if (lead) make_dir(cfg.out_dir);

  // The environments decide the network's input and output sizes.
  auto probe = envs::make_env(cfg.env, eo);
  const envs::EnvInfo info = probe->info();
  const Run run{cfg, run_sizes(cfg, info), eo, group.get(), lead, cfg.out_dir, cfg.out_dir + "/checkpoint",
                identity_json(cfg)};
  const int N = run.z.N, S = run.z.S, B = run.z.B, n = run.z.n;
  const int64_t num_updates = run.z.num_updates;
  Learner learner = make_learner(cfg, info, group.get());
  const ExportInfo ex = export_info(cfg, info);

  // Resume from a checkpoint of the same configuration, if there is one.
  if (lead && !exists(run.ckpt) && exists(run.ckpt + ".old")) std::rename((run.ckpt + ".old").c_str(), run.ckpt.c_str());
  Progress progress;
  Actors actors;
  if (group) check_same_configuration(*group, cfg, run.identity);
  const CheckpointBytes saved = read_checkpoint(run);
  if (!saved.state.empty()) {
    resume(run, saved, learner, progress, actors);
  } else if (lead) {
    write_file_atomic(run.dir + "/config.json", run.identity.dump(2) + "\n");
  }
  print_run_notes(run, pinned_cpu);

  const InstructionTable instructions = instruction_table(*info.instructions, cfg);
  if (!actors.vec) actors.fresh(run, 0);
  Rollout ro(run.z);
  if (group) learner.grad_sum = std::make_unique<GradientSum>(*group, learner.net->parameters());

  const auto start = std::chrono::steady_clock::now();
  auto elapsed = [&] {
    return progress.seconds_before + std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  };
  const int64_t first_update = progress.update;
  TrainResult result;
  // next_done starts at 0, after a resume too: a rollout's first done flags are never read
  // (GAE reads dones[t + 1]), so they need no checkpointing.
  for (; progress.update < num_updates; ++progress.update) {
    const int64_t update = progress.update;
    const float lr = cfg.anneal_lr ? cfg.learning_rate * (1.0f - static_cast<float>(update) / num_updates)
                                   : cfg.learning_rate;
    for (auto& g : learner.optimizer->param_groups()) static_cast<torch::optim::AdamOptions&>(g.options()).lr(lr);

    // ---- rollout ----
    const auto t_rollout = std::chrono::steady_clock::now();
    const std::clock_t cpu_rollout = std::clock();  // process CPU time, all threads
    std::vector<Ended> ended = collect_rollout(run, learner, instructions, actors, ro);
    if (group) gather_episodes(*group, ended, S, N);
    add_to_window(progress, ended);
    const int64_t episodes_this_update = static_cast<int64_t>(ended.size());
    progress.global_step += B;
    const auto t_update = std::chrono::steady_clock::now();

    // ---- GAE ----
    compute_gae(ro.rewards, ro.values, ro.dones, ro.next_value, ro.next_done, S, n, cfg.gamma, cfg.gae_lambda,
                ro.advantages, ro.returns);
    if (group && cfg.norm_adv) ro.all_adv = gather_advantages(*group, ro.advantages, run.z);

    // ---- update ----
    const UpdateStats stats = ppo_update(run, learner, instructions, ro, actors.sampler);

    // ---- logging ----
    const auto t_done = std::chrono::steady_clock::now();
    if (std::getenv("GLIDER_RL_PROFILE"))
      print_phase_times(t_rollout, t_update, t_done, cpu_rollout, group != nullptr, stats.reduce_seconds);
    const LogRow row = log_row(progress, stats, elapsed(), first_update, B, lr, episodes_this_update);
    progress.rows.push_back(row);
    if (lead) write_file_atomic(run.dir + "/log.csv", csv_of(progress.rows));
    if (!cfg.quiet && lead) print_progress(run, progress, row);

    // ---- checkpoint ----
    // At the regular interval, at the end, and where --stop-after stops this call (or the
    // next call would redo the updates since the last checkpoint).
    const bool last = update + 1 == num_updates;
    const bool stopping = cfg.stop_after > 0 && update + 1 - first_update >= cfg.stop_after;
    const bool checkpoint = (update + 1) % cfg.checkpoint_every == 0 || last || stopping;
    envs::VecEnvPosition pos;
    if (checkpoint) {
      pos = actors.vec->position();
      if (group) pos = gather_positions(*group, cfg, learner.net, pos, update);
    }
    if (lead && checkpoint) save_checkpoint(run, learner, progress, pos, actors.sampler, row.seconds, ex);
    result.success_rate = row.success_rate;
    if (stopping) {
      ++progress.update;
      break;
    }
  }
  result.steps = progress.global_step;
  result.seconds = elapsed();
  result.updates = static_cast<int>(progress.update);
  if (lead && (progress.rows.empty() || progress.update == first_update)) {  // nothing left to do: the run was complete
    make_dir(run.dir + "/model");
    export_model(learner.net, ex, run.dir + "/model");
    if (!progress.rows.empty()) plot_curves(run.dir, ex.name);
    if (!progress.rows.empty()) result.success_rate = progress.rows.back().success_rate;
  }
  return result;
}

}  // namespace glider::rl
