// Proximal Policy Optimisation (Schulman et al. 2017, arXiv:1707.06347) on libtorch, after
// cleanrl's ppo.py: vectorised environments, GAE(lambda) (arXiv:1506.02438), the clipped
// surrogate, value clipping, advantage normalisation, an entropy bonus, gradient-norm
// clipping, Adam with linear learning-rate annealing, orthogonal initialisation.
//
// A run lives in one directory: config.json, log.csv (one row per update), curves.png
// (success rate and value loss against steps), checkpoint/ (network, optimiser, counters
// and the sampler's random state) and model/ (the latest policy in glider's model format).
// The environments and the action sampler run on through the whole run (no episode is cut
// at a checkpoint); a checkpoint holds their position, and a resume replays the environments
// to it, so a resumed run continues exactly as the uninterrupted run would have.
//
// Data-parallel (world_size > 1, docs/distributed-training.md): rank r steps environments
// [r E/W, (r+1) E/W) of the single-process run, with their seeds; every rank draws the whole
// sampler stream, so actions and minibatch indices are the single-process ones; each rank
// computes the loss terms of its samples in each minibatch, scaled by the whole minibatch's
// size, and the gradients (and advantage-normalisation sums, and logged statistics) are
// summed over the ranks before the identical optimiser step on every rank. The result is
// the single process's up to floating-point summation order.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "models/envs/env.h"

namespace glider::rl {

struct PpoConfig {
  std::string env = "gotodoor";    // environment name (models/envs)
  int64_t total_steps = 2000000;   // environment steps to train for (all environments together), rounded
                                   // up to whole rollouts of num_envs x num_steps
  uint64_t seed = 1;               // seeds environments, initialisation and action sampling
  int num_envs = 16;               // environments stepped together
  int num_steps = 128;             // rollout length per environment per update
  float learning_rate = 2.5e-4f;   // Adam's step size at the start
  bool anneal_lr = true;           // decay the learning rate linearly to 0 over the run
  float adam_eps = 1e-5f;          // Adam's epsilon (cleanrl's value)
  float gamma = 0.99f;             // discount factor
  float gae_lambda = 0.95f;        // GAE's bias/variance trade-off
  int num_minibatches = 4;         // minibatches per epoch
  int update_epochs = 4;           // passes over each rollout
  bool norm_adv = true;            // normalise advantages per minibatch
  float clip_coef = 0.2f;          // surrogate clipping range
  bool clip_vloss = true;          // clip the value update like the policy's
  float ent_coef = 0.01f;          // entropy bonus weight
  float vf_coef = 0.5f;            // value loss weight
  float max_grad_norm = 0.5f;      // global gradient-norm clip
  int threads = 1;                 // libtorch intra-op threads (1: faster than 2 on a busy 2-core machine,
                                   // docs/training-speed.md)
  int width = 0, height = 0;       // observation size; 0 = the environment's training default
  bool symbolic = true;            // gotodoor: train on the 7x7x3 symbolic view
  bool domain_randomization = false;  // boxroom/drone: train under random colours, light, textures
  double randomized_fraction = 1.0;   // with domain_randomization: the share of the environments randomised
                                      // (spread evenly over the batch; the others are plain), e.g. 0.5 to
                                      // keep the plain arena in training while learning the randomised one
  double instruction_noise = 0;    // the share of the episodes whose instruction the policy reads corrupted
                                   // (instruction_variants): unknown words and another word order, so that
                                   // it learns to find the target word among words it does not know
  bool previous_action = false;    // the network also reads the previous step's action (NetConfig::previous_action);
                                   // --init-from a network without it starts those FC1 columns at zero
  double greedy_fraction = 0;      // the share of the environments that act greedily (the argmax) in the rollouts,
                                   // spread evenly over the batch: the update then also sees what the deployed
                                   // greedy policy does (its loops), its log-probabilities taken as if sampled
  int text_dim = 128;              // GRU hidden width (the paper's text size)
  int word_dim = 32;               // word-embedding width
  bool language = true;            // false: the paper's no-language baseline
  int checkpoint_every = 20;       // updates between checkpoints (does not change the run)
  std::string init_from;           // a run directory whose checkpoint initialises the network (fine-tuning),
                                   // or a model.json glider-rl exported, whose weights the caller has read
                                   // into init_weights (the trainer does not read the model format)
  struct Weight {
    std::vector<int64_t> shape;
    std::vector<float> values;
  };
  std::map<std::string, Weight> init_weights;  // by model.safetensors name; not part of the run's identity
  double fc_density = 1.0;         // keep this share of FC1's image weights (largest magnitudes), pruned
                                   // at the start and held at zero through training (glider --fc-density)
  std::string out_dir;             // the run directory
  bool quiet = false;              // no progress lines
  int world_size = 1;              // data-parallel processes; each steps num_envs / world_size of the environments
                                   // and the gradients are summed (gloo); not part of the run's identity
  int rank = 0;                    // this process's rank in 0..world_size-1; rank 0 writes the run directory
  std::string store = "127.0.0.1:29500";  // world_size > 1: HOST:PORT of the rendezvous that rank 0 serves
  int64_t stop_after = 0;          // stop (and checkpoint) after this many updates in this invocation (0: run
                                   // to the end); not part of the run's identity: a later call resumes
};

struct TrainResult {
  int64_t steps = 0;  // environment steps trained: whole rollouts (a complete run: total_steps rounded up)
  double seconds = 0;
  double success_rate = 0;  // over the last 100 finished episodes
  int updates = 0;
};

// True when --init-from names an exported model (MODEL.json) rather than a run directory.
inline bool init_from_model(const PpoConfig& c) {
  return c.init_from.size() > 5 && c.init_from.compare(c.init_from.size() - 5, 5, ".json") == 0;
}

// Trains (or resumes, when out_dir holds a checkpoint of the same config) and exports the
// policy to out_dir/model. Throws std::invalid_argument on a bad config.
TrainResult train(const PpoConfig& config);

// The observation size a config trains on (its defaults resolved), and the environment
// options that produce it.
// Corrupted copies of every training instruction (--instruction-noise): for instruction i
// of ins.enumerate(Train) (target colour i % colors), variants[i][k] has the same length,
// keeps the target word, replaces each other word by the unknown token (0) with probability
// 1/2 and puts the words in a random order. Drawn from `seed` alone.
std::vector<std::vector<std::vector<int>>> instruction_variants(const envs::InstructionSet& ins, uint64_t seed,
                                                                int per_instruction);

envs::EnvOptions env_options(const PpoConfig& config);

// GAE(lambda) over a rollout of T steps x N environments, time-major. dones[t] says the
// observation at t began a new episode (so nothing bootstraps across it); next_value and
// next_done describe the observation after the rollout. Fills advantages and returns
// (= advantages + values), each T x N.
void compute_gae(const std::vector<float>& rewards, const std::vector<float>& values, const std::vector<float>& dones,
                 const std::vector<float>& next_value, const std::vector<float>& next_done, int steps, int envs,
                 float gamma, float lambda, std::vector<float>& advantages, std::vector<float>& returns);

}  // namespace glider::rl
