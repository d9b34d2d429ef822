// The policy network, exactly the compiler's architecture (docs/model-format.md):
// Embedding + GRU over the instruction's tokens; convolutions (+ ReLU, optional 2x2 max
// pool) over the HWC image; flatten in HWC order; concat(image features, GRU state);
// FC + ReLU; an action head and a value head. With previous_action, FC1's input ends with
// a one-hot of the previous step's action (the exported graph reads it as a vector_map of
// the `previous_action` input over an identity table).
//
// The image is uint8 [B, H, W, C] and the network sees pixel * input_scale, as the compiled
// policy does. Convolutions run in NCHW (libtorch's layout) and their output is permuted
// back to HWC before flattening, so FC1's columns are in the order glider's `flatten`
// produces: the exported weights need no permutation.
#pragma once

#include <torch/torch.h>

#include <string>
#include <vector>

namespace glider::rl {

struct ConvSpec {
  int out = 16;        // output channels
  int kernel = 2;      // square kernel
  int stride = 1;
  bool pool = false;   // a 2x2/2 max pool after the ReLU
};

struct NetConfig {
  int width = 7, height = 7, channels = 3;  // the observation
  float input_scale = 1.0f / 255.0f;        // what one pixel step is worth to the network
  int vocab = 1;                             // instruction vocabulary size (id 0: padding / unknown)
  int word_dim = 32;                         // word-embedding width
  int text_dim = 128;                        // GRU hidden width
  std::vector<ConvSpec> convs;               // the image encoder
  int hidden = 64;                           // FC1 width
  int actions = 7;
  bool language = true;                      // false: the GRU's output is replaced by zeros (the paper's baseline)
  bool previous_action = false;              // FC1 also reads a one-hot of the action taken at the previous step
                                             // (action 0 at an episode's first step): one step of memory
};

// The image encoder the companion module uses for an environment and observation size:
// gotodoor's symbolic 7x7 view gets the compiler's "minigrid" architecture; RGB views get
// the seed paper's (32@8x8/4, 64@4x4/2, 64@3x3/1, FC 512) when the image is large enough,
// otherwise a smaller stack that still fits.
NetConfig default_net(const std::string& env, int width, int height, int channels, int vocab, int actions,
                      int text_dim);

class PolicyNetImpl : public torch::nn::Module {
 public:
  explicit PolicyNetImpl(const NetConfig& config);

  struct Output {
    torch::Tensor logits;  // [B, actions]
    torch::Tensor value;   // [B]
  };
  // images: uint8 [B, H, W, C]; tokens: int64 [B, T] (0-padded); lengths: int64 [B] (>= 1);
  // previous: int64 [B], the previous step's actions (required with previous_action, else unused).
  Output forward(const torch::Tensor& images, const torch::Tensor& tokens, const torch::Tensor& lengths,
                 const torch::Tensor& previous = {});
  // The same, with the instruction already encoded: text [B, text_dim]. Training encodes each
  // distinct instruction once per batch and gathers (the GRU dominates the cost otherwise).
  Output forward_encoded(const torch::Tensor& images, const torch::Tensor& text, const torch::Tensor& previous = {});
  // The GRU's last hidden state for each instruction: [B, text_dim] (zeros without language).
  torch::Tensor encode_text(const torch::Tensor& tokens, const torch::Tensor& lengths);

  const NetConfig& config() const { return config_; }
  int image_features() const { return image_features_; }

  torch::nn::Embedding embed{nullptr};
  torch::nn::GRU gru{nullptr};
  std::vector<torch::nn::Conv2d> convs;
  torch::nn::Linear fc1{nullptr}, actor{nullptr}, critic{nullptr};

 private:
  NetConfig config_;
  int image_features_ = 0;
};
TORCH_MODULE(PolicyNet);

// cleanrl's initialisation: orthogonal weights (gain sqrt 2; actor 0.01, critic 1), zero
// biases; embedding N(0, 1); the GRU keeps PyTorch's default.
void orthogonal_init(PolicyNet& net, uint64_t seed);

}  // namespace glider::rl
