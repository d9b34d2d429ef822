#include "models/rl/policy_net.h"

#include <cmath>
#include <stdexcept>

namespace glider::rl {

NetConfig default_net(const std::string& env, int width, int height, int channels, int vocab, int actions,
                      int text_dim) {
  NetConfig c;
  c.width = width;
  c.height = height;
  c.channels = channels;
  c.vocab = vocab;
  c.actions = actions;
  c.text_dim = text_dim;
  if (env == "gotodoor" && width == 7 && height == 7) {
    c.input_scale = 0.1f;  // Minigrid indices run 0..10
    c.convs = {{16, 2, 1, true}, {32, 2, 1, false}, {64, 2, 1, false}};
    c.hidden = 64;
  } else if (width >= 36 && height >= 36) {
    c.convs = {{32, 8, 4, false}, {64, 4, 2, false}, {64, 3, 1, false}};  // the seed paper's encoder
    c.hidden = 512;
  } else {
    c.convs = {{16, 3, 2, false}, {32, 3, 2, false}, {32, 3, 1, false}};
    c.hidden = 256;
  }
  return c;
}

PolicyNetImpl::PolicyNetImpl(const NetConfig& config) : config_(config) {
  embed = register_module("embed", torch::nn::Embedding(config.vocab, config.word_dim));
  gru = register_module("gru", torch::nn::GRU(torch::nn::GRUOptions(config.word_dim, config.text_dim).batch_first(true)));
  int h = config.height, w = config.width, cin = config.channels;
  for (size_t i = 0; i < config.convs.size(); ++i) {
    const ConvSpec& s = config.convs[i];
    convs.push_back(register_module("conv" + std::to_string(i + 1),
                                    torch::nn::Conv2d(torch::nn::Conv2dOptions(cin, s.out, s.kernel).stride(s.stride))));
    h = (h - s.kernel) / s.stride + 1;
    w = (w - s.kernel) / s.stride + 1;
    if (s.pool) {
      h /= 2;
      w /= 2;
    }
    if (h < 1 || w < 1)
      throw std::invalid_argument("image " + std::to_string(config.width) + "x" + std::to_string(config.height) +
                                  " is too small for conv" + std::to_string(i + 1));
    cin = s.out;
  }
  image_features_ = h * w * cin;
  fc1 = register_module("fc1", torch::nn::Linear(image_features_ + config.text_dim + (config.previous_action ? config.actions : 0), config.hidden));
  actor = register_module("actor", torch::nn::Linear(config.hidden, config.actions));
  critic = register_module("critic", torch::nn::Linear(config.hidden, 1));
}

torch::Tensor PolicyNetImpl::encode_text(const torch::Tensor& tokens, const torch::Tensor& lengths) {
  const int64_t b = tokens.size(0);
  if (!config_.language) return torch::zeros({b, config_.text_dim});
  // The GRU is causal, so its output at step length-1 of the padded batch is the last
  // hidden state of the unpadded instruction: what the compiler's `gru` op returns.
  const torch::Tensor out = std::get<0>(gru->forward(embed->forward(tokens)));  // [B, T, H]
  const torch::Tensor last = (lengths - 1).view({b, 1, 1}).expand({b, 1, config_.text_dim});
  return out.gather(1, last).squeeze(1);
}

PolicyNetImpl::Output PolicyNetImpl::forward(const torch::Tensor& images, const torch::Tensor& tokens,
                                             const torch::Tensor& lengths, const torch::Tensor& previous) {
  return forward_encoded(images, encode_text(tokens, lengths), previous);
}

PolicyNetImpl::Output PolicyNetImpl::forward_encoded(const torch::Tensor& images, const torch::Tensor& text,
                                                     const torch::Tensor& previous) {
  // A copy in float (copy = true: never the caller's tensor), scaled in place: one 4-byte
  // image buffer per batch instead of two.
  torch::Tensor x = images.to(torch::kFloat32, /*non_blocking=*/false, /*copy=*/true)
                        .mul_(config_.input_scale)
                        .permute({0, 3, 1, 2});  // NCHW
  for (size_t i = 0; i < convs.size(); ++i) {
    x = torch::relu(convs[i]->forward(x));
    if (config_.convs[i].pool) x = torch::max_pool2d(x, 2, 2);
  }
  x = x.permute({0, 2, 3, 1}).flatten(1);  // HWC order, as glider's flatten
  torch::Tensor in = torch::cat({x, text}, 1);
  if (config_.previous_action) {
    if (!previous.defined() || previous.dim() != 1 || previous.size(0) != in.size(0))
      throw std::invalid_argument("PolicyNet: a previous-action network needs one previous action per image");
    in = torch::cat({in, torch::one_hot(previous.to(torch::kInt64), config_.actions).to(torch::kFloat32)}, 1);
  }
  const torch::Tensor h = torch::relu(fc1->forward(in));
  return {actor->forward(h), critic->forward(h).squeeze(1)};
}

void orthogonal_init(PolicyNet& net, uint64_t seed) {
  torch::manual_seed(seed);
  torch::NoGradGuard guard;
  const double relu_gain = std::sqrt(2.0);
  for (auto& conv : net->convs) {
    torch::nn::init::orthogonal_(conv->weight, relu_gain);
    torch::nn::init::zeros_(conv->bias);
  }
  torch::nn::init::orthogonal_(net->fc1->weight, relu_gain);
  torch::nn::init::zeros_(net->fc1->bias);
  torch::nn::init::orthogonal_(net->actor->weight, 0.01);
  torch::nn::init::zeros_(net->actor->bias);
  torch::nn::init::orthogonal_(net->critic->weight, 1.0);
  torch::nn::init::zeros_(net->critic->bias);
  torch::nn::init::normal_(net->embed->weight);
}

}  // namespace glider::rl
