#include "tools/glider-rl/eval.h"

#include <dlfcn.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <sstream>
#include <stdexcept>

#include "backends/backend.h"
#include "frontend/load.h"
#include "ir/interpreter.h"
#include <nlohmann/json.hpp>
#include "ir/support.h"
#include "models/envs/rng.h"
#include "support/npy.h"
#include "tools/glider/commands.h"
#include "tools/glider/process.h"

namespace glider::rl_tools {
namespace {

namespace fs = std::filesystem;

// The environment options that produce the model's image input.
envs::EnvOptions options_for(const ir::Graph& g, const std::string& env, const std::string& model) {
  const ir::Input* image = g.find_input_of_kind(ir::InputKind::Image);
  if (!image || image->shape.size() != 3) throw std::invalid_argument(model + ": the model has no HWC image input");
  envs::EnvOptions o;
  o.height = static_cast<int>(image->shape[0]);
  o.width = static_cast<int>(image->shape[1]);
  if (image->shape[2] != 3) throw std::invalid_argument(model + ": the environments give 3-channel images");
  if (env == "gotodoor" && o.width == 7 && o.height == 7) o.symbolic = true;
  return o;
}

// The emitted x86 code as a shared library.
class CompiledPolicy {
 public:
  explicit CompiledPolicy(const std::string& dir) {
    // This machine runs it: its own vector units pick the kernel variant (glider_q8_x86.h).
    std::vector<std::string> cmd = {"cc", "-std=c99", "-O3", "-march=native", "-shared", "-fPIC", "-I", dir, "-o", dir + "/libpolicy.so"};
    for (const auto& e : fs::directory_iterator(dir))
      if (e.path().extension() == ".c") cmd.push_back(e.path().string());
    if (fs::exists(dir + "/policy_weights.bin"))
      throw std::invalid_argument(dir + ": the weights are in a separate .bin; eval needs them embedded (compile with a larger --embed-limit-mb)");
    if (tools::run_process(cmd) != 0) throw std::runtime_error("building the emitted code failed: " + tools::join_command(cmd));
    handle_ = dlopen((dir + "/libpolicy.so").c_str(), RTLD_NOW | RTLD_LOCAL);
    if (!handle_) throw std::runtime_error(dir + "/libpolicy.so: " + dlerror());
    init_ = reinterpret_cast<int (*)()>(dlsym(handle_, "policy_init"));
    run_ = reinterpret_cast<int (*)(const uint8_t*, int, int32_t*)>(dlsym(handle_, "policy_run"));
    set_previous_ = reinterpret_cast<int (*)(int)>(dlsym(handle_, "policy_set_previous_action"));
    if (!init_ || !run_ || !set_previous_)
      throw std::runtime_error(dir + ": policy_init/policy_run/policy_set_previous_action not found (not int8 x86 code "
                                     "of this glider?)");
    if (init_() != 0) throw std::runtime_error(dir + ": policy_init failed");
  }
  ~CompiledPolicy() {
    if (handle_) dlclose(handle_);
  }
  int act(const uint8_t* image, int id, std::vector<int32_t>& logits) { return run_(image, id, logits.data()); }
  // The action the next act() reads as the previous one (policy_run remembers its argmax;
  // a sampled action, or an episode's start, is set here).
  void set_previous_action(int action) {
    if (set_previous_(action) != 0) throw std::runtime_error("policy_set_previous_action(" + std::to_string(action) + ") failed");
  }

 private:
  void* handle_ = nullptr;
  int (*init_)() = nullptr;
  int (*run_)(const uint8_t*, int, int32_t*) = nullptr;
  int (*set_previous_)(int) = nullptr;
};

}  // namespace

int record(const RecordOptions& o, std::ostream& log) {
  if (o.episodes < 1 || o.max_frames < 1 || o.max_frames > 65536)
    throw std::invalid_argument("record: --episodes must be >= 1 and --max-frames in 1..65536");
  if (o.keep_every < 1 || o.keep_every > 1000) throw std::invalid_argument("record: keep_every must be in 1..1000");
  if (o.out_file.empty()) throw std::invalid_argument("record: -o FILE.npy is required");
  auto env = envs::make_env(o.env, o.env_options);
  const envs::EnvInfo& in = env->info();
  const size_t frame = static_cast<size_t>(in.obs_width) * in.obs_height * in.obs_channels;
  std::vector<uint8_t> data;
  envs::Rng rng(o.seed ^ 0xCA11B);
  int frames = 0;
  int64_t seen = 0;
  for (int ep = 0; ep < o.episodes && frames < o.max_frames; ++ep) {
    env->reset(envs::derive_seed(o.seed, 0, static_cast<uint64_t>(ep)));
    for (;;) {
      if (seen++ % o.keep_every == 0) {
        data.insert(data.end(), env->observation().pixels.begin(), env->observation().pixels.end());
        if (++frames >= o.max_frames) break;
      }
      const int a = rng.uniform01() < o.random_actions
                        ? rng.uniform_int(0, static_cast<int>(in.action_names.size()))
                        : env->oracle_action();
      const envs::StepResult r = env->step(a);
      if (r.terminated || r.truncated) break;
    }
  }
  (void)frame;
  write_file_atomic(o.out_file, support::npy_u8_bytes({frames, in.obs_height, in.obs_width, in.obs_channels}, data.data(), data.size()));
  log << "recorded " << frames << " frames (" << in.obs_width << "x" << in.obs_height << "x" << in.obs_channels
      << ") from " << o.env << " into " << o.out_file << "\n";
  return frames;
}

void attach_calibration(const std::string& model_json, const std::string& env, int frames, uint64_t seed,
                        std::ostream& log, bool domain_randomization) {
  if (frames < 1 || frames > 4096) throw std::invalid_argument("export: --frames must be in 1..4096");
  const ir::Graph g = frontend::load_model(model_json);
  RecordOptions r;
  r.env = env;
  r.env_options = options_for(g, env, model_json);
  r.env_options.domain_randomization = domain_randomization;
  r.episodes = 4096;  // recording stops at `frames`; short episodes need many
  r.keep_every = 8;
  r.max_frames = frames;
  r.seed = seed;
  const fs::path dir = fs::path(model_json).parent_path();
  r.out_file = (dir / "calibration.npy").string();
  record(r, log);
  nlohmann::ordered_json doc = nlohmann::ordered_json::parse(read_text_file(model_json, uint64_t{16} << 20));
  doc["calibration"] = "calibration.npy";
  write_file_atomic(model_json, doc.dump(2) + "\n");
  frontend::ModelInfo info;
  frontend::load_model(model_json, &info);  // the model still reads, and names the frames
  log << "export: " << model_json << " now names its calibration frames (" << info.calibration << ")\n";
}
namespace {

// What evaluate_policy refuses before it loads anything.
void check_eval_options(const EvalOptions& o) {
  if (o.policy != "float" && o.policy != "int8" && o.policy != "compiled")
    throw std::invalid_argument("--policy \"" + o.policy + "\": expected float, int8 or compiled");
  if (o.episodes < 1 || o.episodes > 1000000) throw std::invalid_argument("--episodes must be in 1..1000000");
  if (!(o.temperature >= 0.01 && o.temperature <= 100)) throw std::invalid_argument("--temperature must be in 0.01..100");
  if (o.temperature != 1.0 && !o.sample) throw std::invalid_argument("--temperature needs --sample (greedy takes the argmax)");
}

// The policy under evaluation, one of three: the float model with its GRU (instructions
// outside the declared set), the emitted code, or the deployed graph (float, or the int8
// reference); act() hides which.
struct EvalPolicy {
  const ir::Graph* source = nullptr;
  const ir::Input* tokens_in = nullptr;
  bool run_gru = false;
  ir::Graph deployed;
  std::string out_name;
  float logit_scale = 1.0f;  // int8 logits are integers in units of the output's scale
  std::unique_ptr<CompiledPolicy> compiled;
  std::string scratch;  // a temporary directory (calibration frames, compiled code), or empty
  std::vector<int32_t> ilogits;

  // The policy's action for one observation (its argmax) and its logits: ids are the
  // GRU's tokens (run_gru), id the declared instruction's index otherwise.
  int act(const std::vector<uint8_t>& img, int id, int previous, const std::vector<int32_t>& ids,
          std::vector<float>& logits) {
    int action;
    if (run_gru) {
      ir::Values feeds = ir::make_feeds_text(*source, img, source->instructions.at(0), previous);
      feeds[tokens_in->name] = ir::Tensor::from_i32({static_cast<int64_t>(ids.size())}, ids);
      const std::string& logits_name = source->outputs.at(0).name;
      logits = ir::evaluate(*source, feeds, {logits_name}).at(logits_name).f32;
      action = ir::argmax(logits);
    } else if (compiled) {
      action = compiled->act(img.data(), id, ilogits);  // the emitted code's own argmax
      logits.assign(ilogits.begin(), ilogits.end());
      for (float& v : logits) v *= logit_scale;
    } else {
      const ir::Tensor t = ir::evaluate(deployed, ir::make_feeds(deployed, img, id, previous), {out_name}).at(out_name);
      logits = t.f32;
      if (logits.empty())
        for (int32_t v : t.i32) logits.push_back(static_cast<float>(v) * logit_scale);
      action = ir::argmax(logits);
    }
    return action;
  }
};

// Builds the policy o.policy names: int8 calibrated on the model's frames, o.calib or 512
// recorded ones; compiled into a temporary directory unless o.code_dir holds the code.
EvalPolicy prepare_policy(const EvalOptions& o, const frontend::ModelInfo& model_info, const envs::EnvOptions& eo,
                          std::ostream& log) {
  EvalPolicy p;
  const bool prebuilt = o.policy == "compiled" && !o.code_dir.empty();
  tools::CommonOptions common;
  common.model = o.model;
  common.quant = o.policy == "float" ? "float" : "int8";
  common.fc_density = o.fc_density;
  std::string& scratch = p.scratch;
  if (o.policy != "float" && !prebuilt) {
    common.calib = o.calib;
    if (common.calib.empty() && !model_info.calibration.empty()) {
      log << "eval: int8 calibrated on the model's own frames (" << model_info.calibration << ")\n";
    } else if (common.calib.empty()) {
      scratch = tools::make_temp_dir("glider-rl-eval");
      RecordOptions r;
      r.env = o.env;
      r.env_options = eo;
      r.episodes = 256;
      r.max_frames = 512;
      r.seed = 7;  // not the evaluation's seeds
      r.out_file = scratch + "/calib.npy";
      record(r, log);
      common.calib = r.out_file;
    }
  }
  if (!prebuilt) {
    p.deployed = tools::deploy_graph(common, log);
    p.out_name = p.deployed.outputs.at(0).name;
    if (const ir::QuantInfo* q = ir::value_quant(p.deployed, p.out_name)) p.logit_scale = q->scale;
  }

  if (o.policy == "compiled") {
    std::string dir = o.code_dir;
    if (prebuilt) {
      // The code's own logit scale, from the manifest glider compile wrote beside it.
      const backends::EmitResult meta = backends::read_manifest(dir, backends::native_backend().name);
      if (meta.logit_scale <= 0) throw std::invalid_argument(dir + ": not int8 code (its manifest has no logit scale)");
      p.logit_scale = static_cast<float>(meta.logit_scale);
    } else {
      if (scratch.empty()) scratch = tools::make_temp_dir("glider-rl-eval");
      dir = scratch + "/code";
      backends::EmitOptions emit;
      std::ostringstream quiet;
      tools::cmd_compile(common, backends::native_backend().name, dir, emit, quiet);
    }
    p.compiled = std::make_unique<CompiledPolicy>(dir);
    log << "eval: running the emitted x86 int8 code" << (prebuilt ? " from " + dir : std::string(" (compiled for this run)"))
        << "\n";
  }
  return p;
}

// The episode's instruction as the GRU reads it: its words (scrambled, or with the colour
// rotated, for --probe) as vocabulary ids, 0 for unknown words, padded to a fixed-length
// token input.
std::vector<int32_t> gru_tokens(const EvalOptions& o, const ir::Graph& source, const ir::Input& tokens_in,
                                const std::vector<std::string>& colors, const std::string& text, int ep) {
  std::vector<int32_t> ids;
  std::vector<std::string> words;
  {
    std::istringstream is(text);
    for (std::string w; is >> w;) words.push_back(w);
  }
  envs::Rng scramble(envs::derive_seed(o.seed, 2, static_cast<uint64_t>(ep)));
  std::vector<std::string> pool;  // scramble: vocabulary words that name no colour
  for (size_t k = 1; k < source.vocabulary.size(); ++k)
    if (std::find(colors.begin(), colors.end(), source.vocabulary[k]) == colors.end()) pool.push_back(source.vocabulary[k]);
  for (std::string& w : words) {
    for (char& ch : w) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
    const bool color = std::find(colors.begin(), colors.end(), w) != colors.end();
    if (o.probe == "scramble" && !color && !pool.empty())
      w = pool[static_cast<size_t>(scramble.uniform_int(0, static_cast<int>(pool.size())))];
    if (o.probe == "rotate-colors" && color)  // the control: name the next colour instead
      w = colors[static_cast<size_t>((std::find(colors.begin(), colors.end(), w) - colors.begin() + 1) % colors.size())];
    const auto it = std::find(source.vocabulary.begin(), source.vocabulary.end(), w);
    ids.push_back(it == source.vocabulary.end() ? 0 : static_cast<int32_t>(it - source.vocabulary.begin()));
  }
  if (tokens_in.shape.size() == 1 && tokens_in.shape[0] != ir::kDynamic) ids.resize(static_cast<size_t>(tokens_in.shape[0]), tokens_in.pad_id);
  return ids;
}

// --sample: an action drawn from softmax(logits / temperature).
int sample_action(const std::vector<float>& logits, double temperature, envs::Rng& sampler) {
  const float top = logits[static_cast<size_t>(ir::argmax(logits))];
  double total = 0;
  const double inv_t = 1.0 / temperature;
  for (float v : logits) total += std::exp(static_cast<double>(v - top) * inv_t);
  double u = sampler.uniform01() * total;
  int action = static_cast<int>(logits.size()) - 1;
  for (size_t a = 0; a < logits.size(); ++a) {
    u -= std::exp(static_cast<double>(logits[a] - top) * inv_t);
    if (u < 0) {
      action = static_cast<int>(a);
      break;
    }
  }
  return action;
}

// An ended episode into the result: its success (per target word too), what ended a
// failure (the rules, or the step limit and the actions it ended on) and its length.
void count_episode(EvalResult& res, const envs::StepResult& r, const envs::Env& env, const std::vector<int>& taken) {
  res.successes += r.success;
  const int named = env.instruction().target;
  if (named >= 0 && named < static_cast<int>(res.by_target.size())) {
    ++res.by_target[static_cast<size_t>(named)].second.first;
    res.by_target[static_cast<size_t>(named)].second.second += r.success;
  }
  if (!r.success && r.terminated) {
    ++res.ended_early;
    ++res.ended_by[r.ended_by ? r.ended_by : "the rules"];
  } else if (!r.success) {
    ++res.timed_out;
    const size_t from = taken.size() > EvalResult::kTailActions ? taken.size() - EvalResult::kTailActions : 0;
    bool one = true;
    for (size_t k = from; k < taken.size(); ++k) {
      if (taken[k] >= 0 && taken[k] < static_cast<int>(res.timeout_tail_actions.size()))
        ++res.timeout_tail_actions[static_cast<size_t>(taken[k])];
      one = one && taken[k] == taken[from];
    }
    res.timeouts_stuck += one && from < taken.size();
  }
  res.mean_length += env.step_count();
}

}  // namespace

EvalResult evaluate_policy(const EvalOptions& o, std::ostream& log) {
  check_eval_options(o);
  frontend::ModelInfo model_info;
  const ir::Graph source = frontend::load_model(o.model, &model_info);
  envs::EnvOptions eo = options_for(source, o.env, o.model);
  eo.split = o.split;
  eo.domain_randomization = o.domain_randomization;
  auto env = envs::make_env(o.env, eo);
  if (source.actions.size() != env->info().action_names.size())
    throw std::invalid_argument(o.model + ": " + std::to_string(source.actions.size()) + " actions, but " + o.env +
                                " has " + std::to_string(env->info().action_names.size()));

  // Instructions outside the declared set (novel wordings, scrambled words) need the GRU:
  // the float model as trained, with unknown words mapped to id 0 (the unknown token).
  const bool run_gru = o.split == envs::InstructionSplit::Novel || !o.probe.empty();
  if (run_gru && o.policy != "float")
    throw std::invalid_argument(std::string(o.probe.empty() ? "--instructions novel" : "--probe " + o.probe) +
                                " evaluates instructions outside the declared set, so it runs the float model with its GRU: "
                                "use --policy float (the deployed code has only the declared instructions' table)");
  const ir::Input* tokens_in = source.find_input_of_kind(ir::InputKind::Tokens);
  if (run_gru && !tokens_in)
    throw std::invalid_argument(o.model + ": no token input (a --no-language model or a deployed graph): novel instructions need the GRU");
  const std::vector<std::string> colors = env->info().instructions->colors();
  EvalPolicy policy = prepare_policy(o, model_info, eo, log);
  policy.source = &source;
  policy.tokens_in = tokens_in;
  policy.run_gru = run_gru;
  policy.ilogits.assign(source.actions.size(), 0);

  EvalResult res;
  for (const std::string& c : colors) res.by_target.push_back({c, {0, 0}});
  res.action_names = env->info().action_names;
  res.timeout_tail_actions.assign(res.action_names.size(), 0);
  std::vector<int> taken;  // the episode's actions
  std::vector<float> logits;
  envs::Rng sampler;
  for (int ep = 0; ep < o.episodes; ++ep) {
    env->reset(envs::derive_seed(o.seed, 0, static_cast<uint64_t>(ep)));
    const int id = run_gru ? -1 : ir::instruction_index(source, env->instruction().text);
    sampler.reseed(envs::derive_seed(o.seed, 1, static_cast<uint64_t>(ep)));
    std::vector<int32_t> ids;  // run_gru: the episode's instruction as the GRU sees it
    if (run_gru) ids = gru_tokens(o, source, *tokens_in, colors, env->instruction().text, ep);
    float ret = 0;
    taken.clear();
    int previous = 0;  // what a previous-action policy reads: 0 at the episode's start
    if (policy.compiled) policy.compiled->set_previous_action(0);
    for (;;) {
      const std::vector<uint8_t>& img = env->observation().pixels;
      int action = policy.act(img, id, previous, ids, logits);
      if (o.sample) action = sample_action(logits, o.temperature, sampler);
      const envs::StepResult r = env->step(action);
      taken.push_back(action);
      previous = action;
      if (policy.compiled && o.sample) policy.compiled->set_previous_action(action);
      ret += r.reward;
      if (r.terminated || r.truncated) {
        count_episode(res, r, *env, taken);
        break;
      }
    }
    res.mean_reward += ret;
    ++res.episodes;
  }
  res.mean_reward /= res.episodes;
  res.mean_length /= res.episodes;
  if (!policy.scratch.empty() && o.code_dir.empty()) {
    std::error_code ec;
    fs::remove_all(policy.scratch, ec);
  }
  return res;
}

namespace {
std::string fmt_t(double t) {
  char b[32];
  std::snprintf(b, sizeof b, "%g", t);
  return b;
}
}  // namespace

int eval(const EvalOptions& o, std::ostream& out) {
  const EvalResult r = evaluate_policy(o, out);
  // "ended by the rules" with what ended them: "(12 obstacle, 30 distractor)"
  std::string why;
  for (const auto& [what, n] : r.ended_by) why += (why.empty() ? " (" : ", ") + std::to_string(n) + " " + what;
  if (!why.empty()) why += ")";
  // Per named target, before the summary (which stays the last line).
  std::string targets;
  for (const auto& [word, n] : r.by_target) {
    if (n.first == 0) continue;
    char t[96];
    std::snprintf(t, sizeof t, "%s%s %.1f%% (%d/%d)", targets.empty() ? "" : ", ", word.c_str(),
                  100.0 * n.second / n.first, n.second, n.first);
    targets += t;
  }
  if (!targets.empty()) out << "by the instruction's target: " << targets << "\n";
  // How the timed-out episodes ended: their last actions.
  int64_t tail = 0;
  for (int64_t n : r.timeout_tail_actions) tail += n;
  if (r.timed_out > 0 && tail > 0) {
    std::string acts;
    for (size_t a = 0; a < r.timeout_tail_actions.size(); ++a) {
      if (r.timeout_tail_actions[a] == 0) continue;
      char t[96];
      std::snprintf(t, sizeof t, "%s%s %.1f%%", acts.empty() ? "" : ", ",
                    a < r.action_names.size() ? r.action_names[a].c_str() : "?", 100.0 * r.timeout_tail_actions[a] / tail);
      acts += t;
    }
    out << "timed out: " << r.timed_out << " episodes, " << r.timeouts_stuck << " of them repeating one action for their last "
        << EvalResult::kTailActions << " steps; their last " << EvalResult::kTailActions << " actions: " << acts << "\n";
  }
  char line[512];
  std::snprintf(line, sizeof line,
                "%s on %s (%s, %s policy, %s): success %.1f%% (%d/%d), mean reward %.4f, mean length %.1f; "
                "failures: %d ended by the rules%s, %d timed out\n",
                o.model.c_str(), o.env.c_str(),
                (std::string(envs::split_name(o.split)) + " instructions" + (o.probe.empty() ? "" : ", probe " + o.probe) +
                 (o.domain_randomization ? ", domain randomisation" : ""))
                    .c_str(),
                o.policy.c_str(), (o.sample ? (o.temperature != 1.0 ? "sampled actions, temperature " + fmt_t(o.temperature) : std::string("sampled actions")) : std::string("greedy")).c_str(), 100.0 * r.successes / r.episodes, r.successes, r.episodes, r.mean_reward,
                r.mean_length, r.ended_early, why.c_str(), r.timed_out);
  out << line;
  return 0;
}

std::map<std::string, std::pair<std::vector<int64_t>, std::vector<float>>> read_weights(const std::string& model) {
  const ir::Graph g = frontend::load_model(model);
  std::map<std::string, std::pair<std::vector<int64_t>, std::vector<float>>> out;
  for (const auto& [name, t] : g.constants)
    if (t.dtype == ir::DType::F32) out[name] = {t.shape, t.f32};
  return out;
}

}  // namespace glider::rl_tools
