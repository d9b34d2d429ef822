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

TrainResult train(const PpoConfig& cfg) {
  check_config(cfg);
  torch::set_num_threads(cfg.threads);
  keep_freed_memory();
  const envs::EnvOptions eo = env_options(cfg);
  const int N = cfg.num_envs, S = cfg.num_steps, B = N * S, M = B / cfg.num_minibatches;
  // Whole rollouts only, rounded up: at least the steps asked for (the minibatches need the
  // full B samples, so a short last rollout would change the update).
  const int64_t num_updates = (cfg.total_steps + B - 1) / B;
  const std::string dir = cfg.out_dir;
  // Data-parallel: this rank steps environments [e0, e0 + n) of the N; rank 0 (the lead)
  // alone writes the run directory.
  std::unique_ptr<ProcessGroup> group;
  int pinned_cpu = -1;
  if (cfg.world_size > 1) {
    pinned_cpu = pin_rank_to_cpu(cfg.store, cfg.rank, cfg.world_size);  // before gloo starts its threads
    group = ProcessGroup::connect(cfg.store, cfg.rank, cfg.world_size);
  }
  const bool lead = cfg.rank == 0;
  const int n = N / cfg.world_size, e0 = cfg.rank * n;
  if (lead) make_dir(dir);

  // The environments decide the network's input and output sizes.
  auto probe = envs::make_env(cfg.env, eo);
  const envs::EnvInfo info = probe->info();
  const envs::InstructionSet& ins = *info.instructions;
  const int T = ins.max_tokens();
  const size_t obs_bytes = static_cast<size_t>(info.obs_width) * info.obs_height * info.obs_channels;
  NetConfig nc = default_net(cfg.env, info.obs_width, info.obs_height, info.obs_channels,
                             static_cast<int>(ins.vocabulary().size()), static_cast<int>(info.action_names.size()),
                             cfg.text_dim);
  nc.word_dim = cfg.word_dim;
  nc.language = cfg.language;
  nc.previous_action = cfg.previous_action;
  torch::manual_seed(cfg.seed);
  PolicyNet net(nc);
  orthogonal_init(net, cfg.seed);
  if (init_from_model(cfg)) {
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
  } else if (!cfg.init_from.empty()) {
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
  // Pruning FC1's image columns (the part glider's sparsify prunes after folding the text
  // branch): the mask keeps the largest magnitudes and is re-applied after every step.
  torch::Tensor fc1_mask;
  auto make_mask = [&] {
    torch::NoGradGuard g;
    const torch::Tensor img = net->fc1->weight.narrow(1, 0, net->image_features());
    const int64_t keep = std::max<int64_t>(1, std::llround(cfg.fc_density * static_cast<double>(img.numel())));
    const torch::Tensor flat = img.abs().flatten();
    const torch::Tensor idx = std::get<1>(flat.topk(keep));
    torch::Tensor m = torch::zeros_like(flat);
    m.index_fill_(0, idx, 1.0);
    fc1_mask = torch::ones_like(net->fc1->weight);
    fc1_mask.narrow(1, 0, net->image_features()).copy_(m.view_as(img));
    net->fc1->weight.mul_(fc1_mask);
  };
  if (group) {  // every rank starts from rank 0's weights (the same seed gives the same, --init-from too)
    torch::NoGradGuard g;
    for (torch::Tensor& p : net->parameters()) {
      torch::Tensor d = p.detach();
      group->broadcast(d);
    }
  }
  if (cfg.fc_density < 1.0) make_mask();
  torch::optim::Adam optimizer(net->parameters(), torch::optim::AdamOptions(cfg.learning_rate).eps(cfg.adam_eps));

  ExportInfo ex;
  ex.name = cfg.env + (cfg.language ? "" : "-nolang") + (cfg.fc_density < 1 ? "-pruned" : "") + "-" + std::to_string(info.obs_width) + "x" +
            std::to_string(info.obs_height) + "-t" + std::to_string(cfg.text_dim);
  ex.vocabulary = ins.vocabulary();
  ex.instructions = ins.enumerate(envs::InstructionSplit::Train);
  for (const std::string& h : ins.enumerate(envs::InstructionSplit::Heldout)) ex.instructions.push_back(h);
  ex.actions = info.action_names;

  // Resume from a checkpoint of the same configuration, if there is one.
  const json cfg_json = identity_json(cfg);
  const std::string ckpt = dir + "/checkpoint";
  if (lead && !exists(ckpt) && exists(ckpt + ".old")) std::rename((ckpt + ".old").c_str(), ckpt.c_str());
  int64_t update = 0, global_step = 0;
  double seconds_before = 0;
  std::vector<LogRow> rows;
  std::deque<std::pair<bool, float>> window;  // the last 100 episodes: success, return
  std::deque<int> window_length;
  // The environments and the action sampler run on through the whole run; a checkpoint
  // holds where they are (VecEnvPosition, the sampler's state), and a resume replays the
  // environments to that point instead of resetting them.
  std::unique_ptr<envs::VecEnv> vec;
  envs::Rng sampler;
  auto fresh_envs = [&](int64_t at_update) {  // at_update > 0 only for checkpoints older than positions
    vec = std::make_unique<envs::VecEnv>(cfg.env, n, eo, envs::derive_seed(cfg.seed, 0xE5, at_update), e0,
                                           cfg.randomized_fraction);
    sampler.reseed(envs::derive_seed(cfg.seed, 0x5A, at_update));
  };
  if (group) {  // every rank must run the same configuration, or the collectives would not match
    const std::vector<std::string> all =
        group->all_gather_bytes(cfg_json.dump() + " stop_after " + std::to_string(cfg.stop_after));
    for (int r = 0; r < cfg.world_size; ++r)
      if (all[r] != all[cfg.rank])
        throw std::invalid_argument("data-parallel: rank " + std::to_string(r) + " runs a different configuration from rank " +
                                    std::to_string(cfg.rank) + "'s; give every rank the same options but --rank and -o");
  }
  // The lead reads the checkpoint and sends it to the other ranks (which need no access to
  // the run directory): every rank resumes from the same bytes.
  std::string state_text, net_bytes, optim_bytes;
  if (lead && exists(ckpt + "/state.json")) {
    state_text = read_bytes(ckpt + "/state.json");
    net_bytes = read_bytes(ckpt + "/net.pt");
    optim_bytes = read_bytes(ckpt + "/optim.pt");
  }
  if (group) {
    state_text = group->broadcast_bytes(state_text);
    net_bytes = group->broadcast_bytes(net_bytes);
    optim_bytes = group->broadcast_bytes(optim_bytes);
  }
  if (!state_text.empty()) {
    const json st = json::parse(state_text);
    if (st.at("config") != cfg_json)
      throw std::invalid_argument((lead ? dir : "rank 0's run directory") +
                                  std::string(": holds a checkpoint of a different configuration; use a new directory"));
    std::istringstream net_in(net_bytes), optim_in(optim_bytes);
    torch::load(net, net_in);
    torch::load(optimizer, optim_in);
    if (cfg.fc_density < 1.0) make_mask();  // the pruned weights are the zeros: the same mask
    update = st.at("update");
    global_step = st.at("steps");
    seconds_before = st.at("seconds");
    for (const auto& e : st.at("window")) {
      window.push_back({e.at(0).get<bool>(), e.at(1).get<float>()});
      window_length.push_back(e.at(2).get<int>());
    }
    if (lead) rows = read_csv(dir + "/log.csv", update);
    if (st.contains("envs")) {
      // The checkpoint holds all N environments (whatever the world size that wrote it):
      // this rank's share.
      const auto episode = st.at("envs").at("episode").get<std::vector<uint64_t>>();
      const auto actions = st.at("envs").at("actions").get<std::vector<std::vector<int>>>();
      if (episode.size() != static_cast<size_t>(N) || actions.size() != static_cast<size_t>(N))
        throw std::invalid_argument(ckpt + ": holds " + std::to_string(episode.size()) + " environments, the run " +
                                    std::to_string(N));
      envs::VecEnvPosition pos;
      pos.episode.assign(episode.begin() + e0, episode.begin() + e0 + n);
      pos.actions.assign(actions.begin() + e0, actions.begin() + e0 + n);
      fresh_envs(0);
      try {
        vec->restore(pos);
      } catch (const std::invalid_argument& e) {
        throw std::invalid_argument(ckpt + ": its environments cannot be replayed (" + e.what() +
                                    "); has the environment changed since?");
      }
      sampler.set_state(st.at("sampler").get<std::array<uint64_t, 4>>());
    } else {
      // A checkpoint from before positions were saved: the environments were reset at every
      // checkpoint, seeded from (seed, update); start them there as that code did.
      fresh_envs(update);
    }
    if (!cfg.quiet && lead)
      std::cout << "resuming " << dir << " at update " << update << " (" << global_step << " steps)"
                << (st.contains("envs") ? "" : "; an older checkpoint: the environments start new episodes") << "\n";
  } else if (lead) {
    write_file_atomic(dir + "/config.json", cfg_json.dump(2) + "\n");
  }
  if (!cfg.quiet && lead && group)
    std::cout << "data-parallel: " << cfg.world_size << " ranks of " << n << " environments each (store " << cfg.store
              << (pinned_cpu >= 0 ? "; one CPU per rank, rank 0 on CPU " + std::to_string(pinned_cpu) : std::string())
              << ")\n";
  if (!cfg.quiet && lead && num_updates * B != cfg.total_steps)
    std::cout << "training " << num_updates * B << " steps: " << cfg.total_steps << " rounded up to " << num_updates
              << " whole rollouts of " << N << " environments x " << S << " steps\n";

  // Every training instruction, tokenised: the GRU encodes this table once per batch.
  const auto train_text = ins.enumerate(envs::InstructionSplit::Train);
  const int I = static_cast<int>(train_text.size());
  torch::Tensor all_tokens = torch::zeros({I, T}, torch::kInt64), all_lengths = torch::empty({I}, torch::kInt64);
  for (int i = 0; i < I; ++i) {
    const std::vector<int> tk = ins.tokenize(train_text[i]);
    for (size_t k = 0; k < tk.size(); ++k) all_tokens[i][k] = tk[k];
    all_lengths[i] = static_cast<int64_t>(tk.size());
  }
  // --instruction-noise: the table also holds kVariants corrupted copies of each instruction
  // (id i + I * (1 + k)); an episode reads one of them with probability instruction_noise,
  // drawn from the run seed, the environment's batch index and its episode number, so the
  // same on a resume and whatever the data-parallel split.
  constexpr int kVariants = 16;
  const uint64_t noise_seed = envs::derive_seed(cfg.seed, 0x7E47, 1);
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
  auto read_instruction = [&](int e) -> int64_t {
    const int64_t id = vec->instruction_index()[e];
    if (cfg.instruction_noise <= 0) return id;
    envs::Rng r(envs::derive_seed(noise_seed, static_cast<uint64_t>(e0 + e), vec->episode(e)));
    if (r.uniform(0.0f, 1.0f) >= cfg.instruction_noise) return id;
    return id + I * (1 + r.uniform_int(0, kVariants));
  };

  if (!vec) fresh_envs(0);
  // This rank's share of the rollout: S steps x n environments (all N in one process).
  const int Bl = S * n;
  torch::Tensor obs_buf = torch::empty({S, n, info.obs_height, info.obs_width, info.obs_channels}, torch::kUInt8);
  torch::Tensor id_buf = torch::empty({S, n}, torch::kInt64);  // instruction ids into the table
  torch::Tensor prev_buf = torch::zeros({S, n}, torch::kInt64);  // --previous-action: the action before each step's
  std::vector<float> rewards(Bl), values(Bl), dones(Bl), logprobs(Bl), next_done(n), next_value(n);
  std::vector<int64_t> actions(Bl);
  std::vector<int> step_actions(n);
  // Data-parallel: the gradients are summed over the ranks while backward runs.
  std::unique_ptr<GradientSum> grad_sum;
  if (group) grad_sum = std::make_unique<GradientSum>(*group, net->parameters());

  auto load_obs = [&](uint8_t* obs, int64_t* ids, int64_t* prev) {
    std::memcpy(obs, vec->observations(), obs_bytes * n);
    for (int e = 0; e < n; ++e) ids[e] = read_instruction(e);
    for (int e = 0; e < n; ++e) prev[e] = vec->previous_action(e);
  };
  // --greedy-fraction: environment g of the batch acts greedily (spread evenly, as
  // --randomized-fraction spreads the randomised ones).
  auto greedy_env = [&](int g) { return cfg.greedy_fraction > 0 && envs::in_batch_share(g, cfg.greedy_fraction); };
  // The network's previous-action input (an undefined tensor when it has none).
  auto previous = [&](const torch::Tensor& p) { return cfg.previous_action ? p : torch::Tensor(); };
  // An episode that ended in this rollout: at step t, in environment env (of all N).
  struct Ended {
    int t, env;
    envs::EpisodeStats stats;
  };

  const auto start = std::chrono::steady_clock::now();
  auto elapsed = [&] {
    return seconds_before + std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  };
  const int64_t first_update = update;
  TrainResult result;
  // next_done starts at 0, after a resume too: a rollout's first done flags are never read
  // (GAE reads dones[t + 1]), so they need no checkpointing.
  for (; update < num_updates; ++update) {
    const float lr = cfg.anneal_lr ? cfg.learning_rate * (1.0f - static_cast<float>(update) / num_updates)
                                   : cfg.learning_rate;
    for (auto& group : optimizer.param_groups()) static_cast<torch::optim::AdamOptions&>(group.options()).lr(lr);

    // ---- rollout ----
    std::vector<Ended> ended;
    const auto t_rollout = std::chrono::steady_clock::now();
    const std::clock_t cpu_rollout = std::clock();  // process CPU time, all threads
    {
      RECORD_USER_SCOPE("ppo::rollout");  // phases named for bench/rl/profile_training.cpp; free when not profiling
      torch::NoGradGuard no_grad;
      const torch::Tensor table = net->encode_text(all_tokens, all_lengths);  // fixed during the rollout
      for (int t = 0; t < S; ++t) {
        torch::Tensor o = obs_buf[t], k = id_buf[t], p = prev_buf[t];
        load_obs(o.data_ptr<uint8_t>(), k.data_ptr<int64_t>(), p.data_ptr<int64_t>());
        for (int e = 0; e < n; ++e) dones[t * n + e] = next_done[e];
        const auto out = net->forward_encoded(o, table.index_select(0, k), previous(p));
        const torch::Tensor logp = torch::log_softmax(out.logits, 1).contiguous();
        const float* lp = logp.data_ptr<float>();
        const torch::Tensor v = out.value.contiguous();
        const int A = nc.actions;
        for (int g = 0; g < N; ++g) {
          // Inverse-CDF sampling with the run's own generator (reproducible, checkpointed).
          // Every rank draws every environment's number, so the stream (and the minibatch
          // shuffle drawn from it) is the single-process one.
          const double u = sampler.uniform01();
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
          step_actions[e] = a;
          actions[t * n + e] = a;
          logprobs[t * n + e] = lp[e * A + a];
          values[t * n + e] = v.data_ptr<float>()[e];
        }
        vec->step(step_actions.data());
        for (int e = 0; e < n; ++e) {
          rewards[t * n + e] = vec->rewards()[e];
          next_done[e] = (vec->terminated()[e] || vec->truncated()[e]) ? 1.0f : 0.0f;
        }
        for (const envs::EpisodeStats& ep : vec->finished()) ended.push_back({t, e0 + ep.env, ep});
        vec->clear_finished();
      }
      torch::Tensor o = torch::empty({n, info.obs_height, info.obs_width, info.obs_channels}, torch::kUInt8);
      torch::Tensor k = torch::empty({n}, torch::kInt64), p = torch::empty({n}, torch::kInt64);
      load_obs(o.data_ptr<uint8_t>(), k.data_ptr<int64_t>(), p.data_ptr<int64_t>());
      const torch::Tensor v = net->forward_encoded(o, table.index_select(0, k), previous(p)).value.contiguous();
      for (int e = 0; e < n; ++e) next_value[e] = v.data_ptr<float>()[e];
    }
    if (group) {
      // Every rank's finished episodes, in the single process's order (step, then
      // environment), so that every rank holds the same last-100 window. One slot per step
      // and environment (at most one episode ends there): flag, success, return, length;
      // a sum with zeros is exact.
      torch::Tensor slots = torch::zeros({S, N, 4}, torch::kFloat64);
      auto sl = slots.accessor<double, 3>();
      for (const Ended& x : ended) {
        sl[x.t][x.env][0] = 1;
        sl[x.t][x.env][1] = x.stats.success;
        sl[x.t][x.env][2] = x.stats.episode_return;
        sl[x.t][x.env][3] = x.stats.length;
      }
      group->all_reduce_sum(slots);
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
    for (const Ended& x : ended) {
      window.push_back({x.stats.success, x.stats.episode_return});
      window_length.push_back(x.stats.length);
      if (window.size() > 100) {
        window.pop_front();
        window_length.pop_front();
      }
    }
    const int64_t episodes_this_update = static_cast<int64_t>(ended.size());
    global_step += B;
    const auto t_update = std::chrono::steady_clock::now();

    // ---- GAE ----
    std::vector<float> advantages, returns;
    compute_gae(rewards, values, dones, next_value, next_done, S, n, cfg.gamma, cfg.gae_lambda, advantages, returns);
    // Data-parallel: every rank holds all B advantages (index t N + e, zeros from the other
    // ranks: the sum is exact), so that it normalises a minibatch's with the mean and
    // standard deviation one process computes, on the same values in the same order,
    // without a collective per minibatch.
    torch::Tensor all_adv;
    if (group && cfg.norm_adv) {
      all_adv = torch::zeros({B}, torch::kFloat32);
      float* a = all_adv.data_ptr<float>();
      for (int t = 0; t < S; ++t)
        for (int e = 0; e < n; ++e) a[t * N + e0 + e] = advantages[t * n + e];
      group->all_reduce_sum(all_adv);
    }

    // ---- update ----
    // Minibatch indices are drawn over all B = S x N samples (index t N + e), the same on
    // every rank; a rank trains on those of its environments (local index t n + e - e0).
    const uint8_t* b_obs = obs_buf.data_ptr<uint8_t>();  // Bl observations of obs_bytes each
    const torch::Tensor b_ids = id_buf.view({Bl});
    const torch::Tensor b_prev = prev_buf.view({Bl});
    const torch::Tensor b_act = torch::from_blob(actions.data(), {Bl}, torch::kInt64);
    const torch::Tensor b_logp = torch::from_blob(logprobs.data(), {Bl}, torch::kFloat32);
    const torch::Tensor b_adv = torch::from_blob(advantages.data(), {Bl}, torch::kFloat32);
    const torch::Tensor b_ret = torch::from_blob(returns.data(), {Bl}, torch::kFloat32);
    const torch::Tensor b_val = torch::from_blob(values.data(), {Bl}, torch::kFloat32);
    std::vector<int64_t> order(B), mine;
    mine.reserve(M);
    // One process: the minibatch mean. Data-parallel: this rank's share of the minibatch's
    // sum over its M samples, divided by M: the ranks' shares add up to the mean.
    auto batch_mean = [&](const torch::Tensor& x) { return group ? x.sum() / static_cast<double>(M) : x.mean(); };
    double v_loss_sum = 0, pg_loss_sum = 0, ent_sum = 0, kl_sum = 0, clip_sum = 0;
    double reduce_seconds = 0;  // data-parallel: in the gradient all-reduces (waiting for the other ranks included)
    int batches = 0;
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
        torch::Tensor idx, ratio, entropy, logratio, adv;
        PolicyNetImpl::Output out;
        if (m > 0) {
          idx = torch::from_blob(mine.data(), {m}, torch::kInt64);
          const torch::Tensor text =
              net->encode_text(all_tokens, all_lengths).index_select(0, b_ids.index_select(0, idx));
          // The minibatch's images by memcpy: index_select on a uint8 [B, H, W, C] tensor takes
          // ~40 ms at 129x97 on this machine for what a copy does in ~1 ms.
          torch::Tensor mb_obs = torch::empty({m, info.obs_height, info.obs_width, info.obs_channels}, torch::kUInt8);
          for (int i = 0; i < m; ++i)
            std::memcpy(mb_obs.data_ptr<uint8_t>() + i * obs_bytes, b_obs + mine[i] * obs_bytes, obs_bytes);
          out = net->forward_encoded(mb_obs, text, previous(b_prev.index_select(0, idx)));
          const torch::Tensor logp_all = torch::log_softmax(out.logits, 1);
          const torch::Tensor act = b_act.index_select(0, idx);
          const torch::Tensor new_logp = logp_all.gather(1, act.unsqueeze(1)).squeeze(1);
          entropy = batch_mean(-(logp_all.exp() * logp_all).sum(1));
          logratio = new_logp - b_logp.index_select(0, idx);
          ratio = logratio.exp();
          {
            torch::NoGradGuard no_grad;
            stats[3] = batch_mean((ratio - 1) - logratio).item<double>();  // the k3 estimator
            stats[4] = batch_mean(((ratio - 1).abs() > cfg.clip_coef).to(torch::kFloat32)).item<double>();
          }
          adv = b_adv.index_select(0, idx);
          if (cfg.norm_adv) {
            // Over the whole minibatch: in one process adv is it; data-parallel, all_adv holds it.
            const torch::Tensor whole =
                group ? all_adv.index_select(0, torch::from_blob(order.data() + mb, {M}, torch::kInt64)) : adv;
            adv = (adv - whole.mean()) / (whole.std() + 1e-8);
          }
          const torch::Tensor pg_loss =
              batch_mean(torch::max(-adv * ratio, -adv * torch::clamp(ratio, 1 - cfg.clip_coef, 1 + cfg.clip_coef)));
          const torch::Tensor ret = b_ret.index_select(0, idx);
          torch::Tensor v_loss;
          if (cfg.clip_vloss) {
            const torch::Tensor old_v = b_val.index_select(0, idx);
            const torch::Tensor v_clipped = old_v + torch::clamp(out.value - old_v, -cfg.clip_coef, cfg.clip_coef);
            v_loss = 0.5 * batch_mean(torch::max((out.value - ret).pow(2), (v_clipped - ret).pow(2)));
          } else {
            v_loss = 0.5 * batch_mean((out.value - ret).pow(2));
          }
          loss = pg_loss - cfg.ent_coef * entropy + cfg.vf_coef * v_loss;
          stats[0] = v_loss.item<double>();
          stats[1] = pg_loss.item<double>();
          stats[2] = entropy.item<double>();
        }
        if (grad_sum) grad_sum->begin();  // also clears the gradients (its last sums)
        else optimizer.zero_grad();
        if (m > 0) {
          RECORD_USER_SCOPE("ppo::backward");
          loss.backward();
        }
        if (grad_sum) {
          RECORD_USER_SCOPE("ppo::all_reduce");
          torch::Tensor st = torch::from_blob(stats.data(), {5}, torch::kFloat64).clone();
          grad_sum->finish(&st);  // the statistics are summed in the same round
          reduce_seconds += grad_sum->take_wait_seconds();
          for (int j = 0; j < 5; ++j) stats[j] = st[j].item<double>();
        }
        {
          RECORD_USER_SCOPE("ppo::optimizer");
          torch::nn::utils::clip_grad_norm_(net->parameters(), cfg.max_grad_norm);
          optimizer.step();
          if (fc1_mask.defined()) {
            torch::NoGradGuard g;
            net->fc1->weight.mul_(fc1_mask);
          }
        }
        v_loss_sum += stats[0];
        pg_loss_sum += stats[1];
        ent_sum += stats[2];
        kl_sum += stats[3];
        clip_sum += stats[4];
        ++batches;
      }
    }

    // ---- logging ----
    const auto t_done = std::chrono::steady_clock::now();
    if (std::getenv("GLIDER_RL_PROFILE"))  // wall-clock seconds of each phase, CPU seconds of both (bench/rl_speed.sh)
      std::cerr << "rollout " << std::chrono::duration<double>(t_update - t_rollout).count() << " s, update "
                << std::chrono::duration<double>(t_done - t_update).count() << " s, cpu "
                << static_cast<double>(std::clock() - cpu_rollout) / CLOCKS_PER_SEC << " s"
                << (group ? ", gradient all-reduce " + std::to_string(reduce_seconds) + " s" : std::string()) << "\n";
    LogRow row;
    row.update = update + 1;
    row.steps = global_step;
    row.seconds = elapsed();
    row.steps_per_second = (global_step - first_update * B) / std::max(1e-9, row.seconds - seconds_before);
    row.episodes = episodes_this_update;
    double succ = 0, ret = 0, len = 0;
    for (size_t i = 0; i < window.size(); ++i) {
      succ += window[i].first;
      ret += window[i].second;
      len += window_length[i];
    }
    const double w = std::max<size_t>(1, window.size());
    row.success_rate = succ / w;
    row.mean_return = ret / w;
    row.mean_length = len / w;
    row.learning_rate = lr;
    row.value_loss = v_loss_sum / batches;
    row.policy_loss = pg_loss_sum / batches;
    row.entropy = ent_sum / batches;
    row.approx_kl = kl_sum / batches;
    row.clip_fraction = clip_sum / batches;
    rows.push_back(row);
    if (lead) write_file_atomic(dir + "/log.csv", csv_of(rows));
    if (!cfg.quiet && lead) {
      const double eta = (num_updates - update - 1) * B / std::max(1.0, row.steps_per_second);
      std::cout << "[" << cfg.env << "] step " << global_step << "/" << num_updates * B << "  " << std::fixed
                << std::setprecision(0) << row.steps_per_second << " steps/s  success " << std::setprecision(2)
                << row.success_rate << "  return " << row.mean_return << "  value loss " << std::setprecision(4)
                << row.value_loss << "  ETA " << format_duration(eta) << std::defaultfloat << "\n"
                << std::flush;
    }

    // ---- checkpoint ----
    // At the regular interval, at the end, and where --stop-after stops this call (or the
    // next call would redo the updates since the last checkpoint).
    const bool last = update + 1 == num_updates;
    const bool stopping = cfg.stop_after > 0 && update + 1 - first_update >= cfg.stop_after;
    const bool checkpoint = (update + 1) % cfg.checkpoint_every == 0 || last || stopping;
    envs::VecEnvPosition pos;
    if (checkpoint) {
      pos = vec->position();
      if (group) {
        // The lead checkpoints all N environments, in order, and checks that the ranks'
        // weights are still bit-identical.
        const json mine_json = {{"episode", pos.episode}, {"actions", pos.actions},
                                {"weights", std::to_string(parameter_hash(net))}};
        const std::vector<std::string> all = group->all_gather_bytes(mine_json.dump());
        pos = {};
        for (int r = 0; r < cfg.world_size; ++r) {
          const json p = json::parse(all[r]);
          if (p.at("weights") != mine_json.at("weights"))
            throw std::runtime_error("data-parallel: rank " + std::to_string(r) + "'s weights differ from rank " +
                                     std::to_string(cfg.rank) + "'s at update " + std::to_string(update + 1));
          for (const auto& e : p.at("episode")) pos.episode.push_back(e.get<uint64_t>());
          for (const auto& a : p.at("actions")) pos.actions.push_back(a.get<std::vector<int>>());
        }
      }
    }
    if (lead && checkpoint) {
      const std::string fresh = ckpt + ".new";
      remove_tree(fresh);
      make_dir(fresh);
      torch::save(net, fresh + "/net.pt");
      torch::save(optimizer, fresh + "/optim.pt");
      json win = json::array();
      for (size_t i = 0; i < window.size(); ++i) win.push_back({window[i].first, window[i].second, window_length[i]});
      const json st = {{"config", cfg_json},
                       {"update", update + 1},
                       {"steps", global_step},
                       {"seconds", row.seconds},
                       {"window", win},
                       {"envs", {{"episode", pos.episode}, {"actions", pos.actions}}},
                       {"sampler", sampler.state()}};
      write_file_atomic(fresh + "/state.json", st.dump(2) + "\n");
      remove_tree(ckpt + ".old");
      if (exists(ckpt)) std::rename(ckpt.c_str(), (ckpt + ".old").c_str());
      std::rename(fresh.c_str(), ckpt.c_str());
      remove_tree(ckpt + ".old");
      make_dir(dir + "/model");
      export_model(net, ex, dir + "/model");
      plot_curves(dir, ex.name);
    }
    result.success_rate = row.success_rate;
    if (stopping) {
      ++update;
      break;
    }
  }
  result.steps = global_step;
  result.seconds = elapsed();
  result.updates = static_cast<int>(update);
  if (lead && (rows.empty() || update == first_update)) {  // nothing left to do: the run was complete
    make_dir(dir + "/model");
    export_model(net, ex, dir + "/model");
    if (!rows.empty()) plot_curves(dir, ex.name);
    if (!rows.empty()) result.success_rate = rows.back().success_rate;
  }
  return result;
}

}  // namespace glider::rl
