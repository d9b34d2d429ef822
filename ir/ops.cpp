#include "ir/ops.h"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <limits>

#include "ir/support.h"

namespace glider::ir {

namespace {

using RowMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using ConstRowMap = Eigen::Map<const RowMatrix>;
using RowMap = Eigen::Map<RowMatrix>;
using ConstVecMap = Eigen::Map<const Eigen::VectorXf>;
using VecMap = Eigen::Map<Eigen::VectorXf>;

[[noreturn]] void fail(const Node& node, const std::string& what) {
  user_error("node " + quote(node.name) + " (" + op_name(node.op) + "): " + what);
}

std::string type_str(const ValueType& t) { return std::string(dtype_name(t.dtype)) + shape_str(t.shape); }

void expect(const Node& node, const std::vector<ValueType>& in, size_t i, DType dtype, size_t rank,
            const char* role) {
  if (in[i].dtype != dtype || in[i].shape.size() != rank) {
    fail(node, std::string("input ") + std::to_string(i) + " (" + role + ", " + quote(node.inputs[i]) +
                   ") must be " + dtype_name(dtype) + " of rank " + std::to_string(rank) + ", got " +
                   type_str(in[i]));
  }
}

void expect_dim(const Node& node, int64_t got, int64_t want, const std::string& what) {
  if (got != want) {
    fail(node, what + " is " + std::to_string(got) + " but must be " + std::to_string(want));
  }
}

bool quantized(const Node& node) { return node.quant.has_value(); }

// Quantised ops compute on u8 activations, i8 weights and i32 biases.
DType act(const Node& node) { return quantized(node) ? DType::U8 : DType::F32; }
DType wgt(const Node& node) { return quantized(node) ? DType::I8 : DType::F32; }
DType acc(const Node& node) { return quantized(node) ? DType::I32 : DType::F32; }

// The output type of a requantising op, after checking its per-channel parameters.
DType requant_out(const Node& node, int64_t channels, bool allow_i32) {
  if (!quantized(node)) return DType::F32;
  const QuantInfo& q = *node.quant;
  if (q.dtype != DType::U8 && !(allow_i32 && q.dtype == DType::I32)) {
    fail(node, std::string("a quantised output must be u8") + (allow_i32 ? " or i32" : "") + ", not " + dtype_name(q.dtype));
  }
  if (static_cast<int64_t>(q.multiplier.size()) != channels || static_cast<int64_t>(q.shift.size()) != channels) {
    fail(node, "needs one requantisation multiplier and shift per output channel (" + std::to_string(channels) +
                   "), has " + std::to_string(q.multiplier.size()) + " and " + std::to_string(q.shift.size()));
  }
  for (size_t c = 0; c < q.multiplier.size(); ++c) {
    if (q.multiplier[c] < 0 || q.shift[c] < 0 || q.shift[c] > 62) {
      fail(node, "channel " + std::to_string(c) + ": multiplier must be >= 0 and shift in 0..62 (got " +
                     std::to_string(q.multiplier[c]) + ", " + std::to_string(q.shift[c]) + ")");
    }
  }
  if (q.dtype == DType::U8 && (q.zero_point < 0 || q.zero_point > 255)) fail(node, "a u8 zero point must be in 0..255");
  return q.dtype;
}

// Ops that pass values through (relu, maxpool, flatten) keep the input's type; a
// quantised input needs a quantised node.
DType passthrough(const Node& node, const ValueType& in) {
  if (in.dtype == DType::U8 && !quantized(node)) fail(node, "reads a quantised u8 value but carries no quantisation");
  if (in.dtype != DType::U8 && in.dtype != DType::F32) fail(node, std::string("input must be f32 or u8, got ") + dtype_name(in.dtype));
  if (in.dtype == DType::F32 && quantized(node)) fail(node, "is quantised but reads an f32 value");
  return in.dtype;
}

// Output spatial size of a window op; fails when the window does not fit.
int64_t window_out(const Node& node, int64_t in, int64_t pad_lo, int64_t pad_hi, int64_t k, int64_t s,
                   const char* axis) {
  if (k < 1 || s < 1) fail(node, std::string("kernel and stride must be >= 1 along ") + axis);
  if (pad_lo < 0 || pad_hi < 0 || pad_lo >= k || pad_hi >= k) {
    fail(node, std::string("padding along ") + axis + " must be in [0, kernel)");
  }
  const int64_t span = in + pad_lo + pad_hi - k;
  if (span < 0) {
    fail(node, std::string("the ") + std::to_string(k) + "-wide window does not fit the padded " +
                   std::to_string(in + pad_lo + pad_hi) + "-wide input along " + axis +
                   " (use a smaller kernel or a larger image)");
  }
  return span / s + 1;
}

// ---- embedding: tokens i32[T], weight [V, E] -> [T, E] ----

ValueType infer_embedding(const Node& node, const std::vector<ValueType>& in) {
  expect(node, in, 0, DType::I32, 1, "tokens");
  expect(node, in, 1, DType::F32, 2, "weight [V, E]");
  return {DType::F32, {in[0].shape[0], in[1].shape[1]}};
}

void eval_embedding(const Node& node, const std::vector<const Tensor*>& in, Tensor& out) {
  const Tensor& tokens = *in[0];
  const Tensor& w = *in[1];
  const int64_t vocab = w.shape[0], dim = w.shape[1];
  out = Tensor::zeros(DType::F32, {tokens.size(), dim});
  for (int64_t t = 0; t < tokens.size(); ++t) {
    const int32_t id = tokens.i32[static_cast<size_t>(t)];
    if (id < 0 || id >= vocab) {
      fail(node, "token id " + std::to_string(id) + " is outside the vocabulary of " + std::to_string(vocab));
    }
    std::copy_n(w.f32.begin() + id * dim, dim, out.f32.begin() + t * dim);
  }
}

// ---- gru: x [T, E], w_ih [3H, E], w_hh [3H, H], b_ih [3H], b_hh [3H] -> h_T [H] ----

ValueType infer_gru(const Node& node, const std::vector<ValueType>& in) {
  expect(node, in, 0, DType::F32, 2, "sequence [T, E]");
  expect(node, in, 1, DType::F32, 2, "w_ih [3H, E]");
  expect(node, in, 2, DType::F32, 2, "w_hh [3H, H]");
  expect(node, in, 3, DType::F32, 1, "b_ih [3H]");
  expect(node, in, 4, DType::F32, 1, "b_hh [3H]");
  const int64_t h3 = in[1].shape[0];
  if (h3 % 3 != 0 || h3 == 0) fail(node, "w_ih has " + std::to_string(h3) + " rows, not a positive multiple of 3");
  const int64_t h = h3 / 3;
  expect_dim(node, in[1].shape[1], in[0].shape[1], "w_ih's column count (the input width E)");
  expect_dim(node, in[2].shape[0], h3, "w_hh's row count");
  expect_dim(node, in[2].shape[1], h, "w_hh's column count (the hidden width H)");
  expect_dim(node, in[3].shape[0], h3, "b_ih's length");
  expect_dim(node, in[4].shape[0], h3, "b_hh's length");
  return {DType::F32, {h}};
}

float sigmoid(float x) { return 1.0f / (1.0f + std::exp(-x)); }

// PyTorch nn.GRU, one layer, h0 = 0, gates ordered r, z, n.
void eval_gru(const Node&, const std::vector<const Tensor*>& in, Tensor& out) {
  const Tensor& x = *in[0];
  const int64_t steps = x.shape[0], e = x.shape[1];
  const int64_t h = in[2]->shape[1];
  ConstRowMap w_ih(in[1]->f32.data(), 3 * h, e);
  ConstRowMap w_hh(in[2]->f32.data(), 3 * h, h);
  ConstVecMap b_ih(in[3]->f32.data(), 3 * h);
  ConstVecMap b_hh(in[4]->f32.data(), 3 * h);
  Eigen::VectorXf state = Eigen::VectorXf::Zero(h);
  for (int64_t t = 0; t < steps; ++t) {
    ConstVecMap xt(x.f32.data() + t * e, e);
    const Eigen::VectorXf gi = w_ih * xt + b_ih;
    const Eigen::VectorXf gh = w_hh * state + b_hh;
    Eigen::VectorXf next(h);
    for (int64_t j = 0; j < h; ++j) {
      const float r = sigmoid(gi[j] + gh[j]);
      const float z = sigmoid(gi[h + j] + gh[h + j]);
      const float n = std::tanh(gi[2 * h + j] + r * gh[2 * h + j]);
      next[j] = (1.0f - z) * n + z * state[j];
    }
    state = next;
  }
  out = Tensor::from_f32({h}, std::vector<float>(state.data(), state.data() + h));
}

int64_t macs_gru(const Node&, const std::vector<ValueType>& in, const ValueType& out, int64_t seq_len) {
  const int64_t steps = in[0].shape[0] == kDynamic ? seq_len : in[0].shape[0];
  const int64_t h = out.shape[0], e = in[0].shape[1];
  return steps * (3 * h * e + 3 * h * h);
}

// ---- conv2d: x [H, W, Cin], weight [Cout, Kh, Kw, Cin], bias [Cout] -> [Ho, Wo, Cout] ----

}  // namespace

Window conv_window(const Node& node, const Shape& weight) {
  const auto stride = attr_or(node, "stride", {1, 1});
  const auto pad = attr_or(node, "pad", {0, 0, 0, 0});
  return {weight[1], weight[2], stride[0], stride[1], pad[0], pad[1], pad[2], pad[3]};
}

namespace {

ValueType infer_conv2d(const Node& node, const std::vector<ValueType>& in) {
  expect(node, in, 0, act(node), 3, "input [H, W, Cin]");
  expect(node, in, 1, wgt(node), 4, "weight [Cout, Kh, Kw, Cin]");
  expect(node, in, 2, acc(node), 1, "bias [Cout]");
  const Shape& x = in[0].shape;
  const Shape& w = in[1].shape;
  expect_dim(node, w[3], x[2], "the weight's Cin (last dimension)");
  expect_dim(node, in[2].shape[0], w[0], "the bias length");
  const Window win = conv_window(node, w);
  const int64_t ho = window_out(node, x[0], win.pt, win.pb, win.kh, win.sh, "height");
  const int64_t wo = window_out(node, x[1], win.pl, win.pr, win.kw, win.sw, "width");
  return {requant_out(node, w[0], false), {ho, wo, w[0]}};
}

// im2col + one GEMM: clear, and fast enough to be the oracle for the paper's models.
void eval_conv2d(const Node& node, const std::vector<const Tensor*>& in, Tensor& out) {
  const Tensor& x = *in[0];
  const Tensor& w = *in[1];
  const Window win = conv_window(node, w.shape);
  const int64_t h = x.shape[0], wd = x.shape[1], cin = x.shape[2], cout = w.shape[0];
  const int64_t ho = (h + win.pt + win.pb - win.kh) / win.sh + 1;
  const int64_t wo = (wd + win.pl + win.pr - win.kw) / win.sw + 1;
  const int64_t k = win.kh * win.kw * cin;
  RowMatrix cols = RowMatrix::Zero(ho * wo, k);
  for (int64_t oy = 0; oy < ho; ++oy) {
    for (int64_t ox = 0; ox < wo; ++ox) {
      float* col = cols.data() + (oy * wo + ox) * k;
      for (int64_t ky = 0; ky < win.kh; ++ky) {
        const int64_t iy = oy * win.sh + ky - win.pt;
        if (iy < 0 || iy >= h) continue;
        for (int64_t kx = 0; kx < win.kw; ++kx) {
          const int64_t ix = ox * win.sw + kx - win.pl;
          if (ix < 0 || ix >= wd) continue;
          std::copy_n(x.f32.data() + (iy * wd + ix) * cin, cin, col + (ky * win.kw + kx) * cin);
        }
      }
    }
  }
  out = Tensor::zeros(DType::F32, {ho, wo, cout});
  RowMap y(out.f32.data(), ho * wo, cout);
  y.noalias() = cols * ConstRowMap(w.f32.data(), cout, k).transpose();
  y.rowwise() += ConstVecMap(in[2]->f32.data(), cout).transpose();
  if (has_relu(node)) y = y.cwiseMax(0.0f);
}

int64_t macs_conv2d(const Node&, const std::vector<ValueType>& in, const ValueType& out, int64_t) {
  const Shape& w = in[1].shape;
  return out.shape[0] * out.shape[1] * w[0] * w[1] * w[2] * w[3];
}

// ---- relu ----

ValueType infer_relu(const Node& node, const std::vector<ValueType>& in) {
  return {passthrough(node, in[0]), in[0].shape};
}

void eval_relu(const Node&, const std::vector<const Tensor*>& in, Tensor& out) {
  out = *in[0];
  for (float& v : out.f32) v = std::max(v, 0.0f);
}

// ---- maxpool2d: x [H, W, C] -> [Ho, Wo, C] ----

}  // namespace

Window pool_window(const Node& node) {
  const auto kernel = attr_or(node, "kernel", {});
  const auto stride = attr_or(node, "stride", kernel);
  const auto pad = attr_or(node, "pad", {0, 0, 0, 0});
  return {kernel[0], kernel[1], stride[0], stride[1], pad[0], pad[1], pad[2], pad[3]};
}

namespace {

ValueType infer_maxpool2d(const Node& node, const std::vector<ValueType>& in) {
  if (in[0].shape.size() != 3) fail(node, "input must be [H, W, C], got " + type_str(in[0]));
  const DType dtype = passthrough(node, in[0]);
  if (node.attrs.count("kernel") == 0) fail(node, "missing attribute 'kernel' ([kh, kw])");
  const Window win = pool_window(node);
  const Shape& x = in[0].shape;
  const int64_t ho = window_out(node, x[0], win.pt, win.pb, win.kh, win.sh, "height");
  const int64_t wo = window_out(node, x[1], win.pl, win.pr, win.kw, win.sw, "width");
  return {dtype, {ho, wo, x[2]}};
}

// Max over each window, padded positions ignored (pad < kernel, so every window holds an
// input). Shared by the float and the integer forms through the tensor's data member.
template <typename T>
void maxpool_windows(const Node& node, const Tensor& x, std::vector<T> Tensor::*data, DType dtype, Tensor& out) {
  const Window win = pool_window(node);
  const int64_t h = x.shape[0], wd = x.shape[1], c = x.shape[2];
  const int64_t ho = (h + win.pt + win.pb - win.kh) / win.sh + 1;
  const int64_t wo = (wd + win.pl + win.pr - win.kw) / win.sw + 1;
  out = Tensor::zeros(dtype, {ho, wo, c});
  const std::vector<T>& src = x.*data;
  std::vector<T>& dst = out.*data;
  for (int64_t oy = 0; oy < ho; ++oy) {
    for (int64_t ox = 0; ox < wo; ++ox) {
      for (int64_t ch = 0; ch < c; ++ch) {
        T best = std::numeric_limits<T>::lowest();
        for (int64_t ky = 0; ky < win.kh; ++ky) {
          const int64_t iy = oy * win.sh + ky - win.pt;
          if (iy < 0 || iy >= h) continue;
          for (int64_t kx = 0; kx < win.kw; ++kx) {
            const int64_t ix = ox * win.sw + kx - win.pl;
            if (ix < 0 || ix >= wd) continue;
            best = std::max(best, src[static_cast<size_t>((iy * wd + ix) * c + ch)]);
          }
        }
        dst[static_cast<size_t>((oy * wo + ox) * c + ch)] = best;
      }
    }
  }
}

void eval_maxpool2d(const Node& node, const std::vector<const Tensor*>& in, Tensor& out) {
  maxpool_windows(node, *in[0], &Tensor::f32, DType::F32, out);
}

// ---- flatten: any static shape -> [N], row-major (HWC order for images) ----

ValueType infer_flatten(const Node& node, const std::vector<ValueType>& in) {
  if (!is_static(in[0].shape)) fail(node, "input must have a static shape, got " + type_str(in[0]));
  return {passthrough(node, in[0]), {num_elements(in[0].shape)}};
}

void eval_flatten(const Node&, const std::vector<const Tensor*>& in, Tensor& out) {
  out = *in[0];
  out.shape = {in[0]->size()};
}

// ---- concat of 1-D vectors ----

ValueType infer_concat(const Node& node, const std::vector<ValueType>& in) {
  int64_t total = 0;
  for (size_t i = 0; i < in.size(); ++i) {
    expect(node, in, i, act(node), 1, "vector");
    total += in[i].shape[0];
  }
  return {act(node), {total}};
}

void eval_concat(const Node&, const std::vector<const Tensor*>& in, Tensor& out) {
  std::vector<float> data;
  for (const Tensor* t : in) data.insert(data.end(), t->f32.begin(), t->f32.end());
  const int64_t n = static_cast<int64_t>(data.size());
  out = Tensor::from_f32({n}, std::move(data));
}

// ---- dense: x [K], weight [N, K], bias [N] -> [N] ----

ValueType infer_dense(const Node& node, const std::vector<ValueType>& in) {
  expect(node, in, 0, act(node), 1, "input [K]");
  expect(node, in, 1, wgt(node), 2, "weight [N, K]");
  expect(node, in, 2, acc(node), 1, "bias [N]");
  expect_dim(node, in[1].shape[1], in[0].shape[0], "the weight's K (column count)");
  expect_dim(node, in[2].shape[0], in[1].shape[0], "the bias length");
  return {requant_out(node, in[1].shape[0], true), {in[1].shape[0]}};
}

void eval_dense(const Node& node, const std::vector<const Tensor*>& in, Tensor& out) {
  const int64_t n = in[1]->shape[0], k = in[1]->shape[1];
  out = Tensor::zeros(DType::F32, {n});
  VecMap(out.f32.data(), n).noalias() =
      ConstRowMap(in[1]->f32.data(), n, k) * ConstVecMap(in[0]->f32.data(), k) + ConstVecMap(in[2]->f32.data(), n);
  if (has_relu(node)) for (float& v : out.f32) v = std::max(v, 0.0f);
}

int64_t macs_dense(const Node&, const std::vector<ValueType>& in, const ValueType&, int64_t) {
  return in[1].shape[0] * in[1].shape[1];
}

// ---- vector_map: instruction_id i32[1], table [I, H] -> [H] ----

ValueType infer_vector_map(const Node& node, const std::vector<ValueType>& in) {
  expect(node, in, 0, DType::I32, 1, "instruction id");
  expect(node, in, 1, act(node), 2, "table [I, H]");  // quantised: u8 in the node's scale
  return {act(node), {in[1].shape[1]}};
}

int32_t checked_instruction(const Node& node, const Tensor& id, int64_t rows) {
  const int32_t k = id.i32.at(0);
  if (k < 0 || k >= rows) {
    fail(node, "instruction id " + std::to_string(k) + " is outside [0, " + std::to_string(rows) + ")");
  }
  return k;
}

void eval_vector_map(const Node& node, const std::vector<const Tensor*>& in, Tensor& out) {
  const Tensor& table = *in[1];
  const int32_t k = checked_instruction(node, *in[0], table.shape[0]);
  const int64_t h = table.shape[1];
  out = Tensor::from_f32({h}, std::vector<float>(table.f32.begin() + k * h, table.f32.begin() + (k + 1) * h));
}

// ---- dense_bias_table: x [K], weight [N, K], table [I, N], instruction_id -> [N] ----

ValueType infer_dense_bias_table(const Node& node, const std::vector<ValueType>& in) {
  expect(node, in, 0, act(node), 1, "input [K]");
  expect(node, in, 1, wgt(node), 2, "weight [N, K]");
  expect(node, in, 2, acc(node), 2, "bias table [I, N]");
  expect(node, in, 3, DType::I32, 1, "instruction id");
  expect_dim(node, in[1].shape[1], in[0].shape[0], "the weight's K (column count)");
  expect_dim(node, in[2].shape[1], in[1].shape[0], "the bias table's width");
  return {requant_out(node, in[1].shape[0], true), {in[1].shape[0]}};
}

void eval_dense_bias_table(const Node& node, const std::vector<const Tensor*>& in, Tensor& out) {
  const int64_t n = in[1]->shape[0], k = in[1]->shape[1];
  const int32_t row = checked_instruction(node, *in[3], in[2]->shape[0]);
  out = Tensor::zeros(DType::F32, {n});
  VecMap(out.f32.data(), n).noalias() = ConstRowMap(in[1]->f32.data(), n, k) * ConstVecMap(in[0]->f32.data(), k) +
                                        ConstVecMap(in[2]->f32.data() + row * n, n);
  if (has_relu(node)) for (float& v : out.f32) v = std::max(v, 0.0f);
}

// ---- integer semantics (docs/quantisation.md) ----

// zero_point + requantize(acc), saturated to the output type; a fused ReLU clamps at the
// zero point (real 0).
int32_t finish(const Node& node, size_t channel, int64_t accumulator) {
  const QuantInfo& q = *node.quant;
  int64_t lo = q.dtype == DType::U8 ? 0 : INT32_MIN;
  const int64_t hi = q.dtype == DType::U8 ? 255 : INT32_MAX;
  if (has_relu(node)) lo = std::max<int64_t>(lo, q.zero_point);
  const int64_t v = q.zero_point + requantize(accumulator, q.multiplier[channel], q.shift[channel]);
  return static_cast<int32_t>(std::clamp(v, lo, hi));
}

void check_accumulator(const Node& node, int64_t accumulator) {
  GLIDER_INTERNAL_CHECK(accumulator >= INT32_MIN && accumulator <= INT32_MAX,
                        "node " + node.name + ": int32 accumulator overflow (quantize must bound it)");
}

Tensor quantized_output(const Node& node, const Shape& shape) {
  return Tensor::zeros(node.quant->dtype, shape);
}

void store(Tensor& out, size_t i, int32_t v) {
  if (out.dtype == DType::U8) {
    out.u8[i] = static_cast<uint8_t>(v);
  } else {
    out.i32[i] = v;
  }
}

void evalq_conv2d(const Node& node, const std::vector<const Tensor*>& in, const std::vector<const QuantInfo*>& quant,
                  Tensor& out) {
  const Tensor& x = *in[0];
  const Tensor& w = *in[1];
  const Tensor& b = *in[2];
  const int32_t zin = quant[0]->zero_point;
  const Window win = conv_window(node, w.shape);
  const int64_t h = x.shape[0], wd = x.shape[1], cin = x.shape[2], cout = w.shape[0];
  const int64_t ho = (h + win.pt + win.pb - win.kh) / win.sh + 1;
  const int64_t wo = (wd + win.pl + win.pr - win.kw) / win.sw + 1;
  out = quantized_output(node, {ho, wo, cout});
  for (int64_t oy = 0; oy < ho; ++oy) {
    for (int64_t ox = 0; ox < wo; ++ox) {
      for (int64_t co = 0; co < cout; ++co) {
        int64_t sum = b.i32[static_cast<size_t>(co)];
        for (int64_t ky = 0; ky < win.kh; ++ky) {
          const int64_t iy = oy * win.sh + ky - win.pt;
          if (iy < 0 || iy >= h) continue;  // padding is real 0, i.e. q == zin: adds nothing
          for (int64_t kx = 0; kx < win.kw; ++kx) {
            const int64_t ix = ox * win.sw + kx - win.pl;
            if (ix < 0 || ix >= wd) continue;
            for (int64_t ci = 0; ci < cin; ++ci) {
              const int32_t xv = x.u8[static_cast<size_t>((iy * wd + ix) * cin + ci)] - zin;
              const int32_t wv = w.i8[static_cast<size_t>(((co * win.kh + ky) * win.kw + kx) * cin + ci)];
              sum += xv * wv;
            }
          }
        }
        check_accumulator(node, sum);
        store(out, static_cast<size_t>((oy * wo + ox) * cout + co), finish(node, static_cast<size_t>(co), sum));
      }
    }
  }
}

void evalq_relu(const Node&, const std::vector<const Tensor*>& in, const std::vector<const QuantInfo*>& quant,
                Tensor& out) {
  out = *in[0];
  const auto zero = static_cast<uint8_t>(quant[0]->zero_point);
  for (uint8_t& v : out.u8) v = std::max(v, zero);
}

void evalq_maxpool2d(const Node& node, const std::vector<const Tensor*>& in, const std::vector<const QuantInfo*>&,
                     Tensor& out) {
  // Affine quantisation with a positive scale is monotonic: max commutes with it.
  maxpool_windows(node, *in[0], &Tensor::u8, DType::U8, out);
}

void evalq_flatten(const Node&, const std::vector<const Tensor*>& in, const std::vector<const QuantInfo*>&, Tensor& out) {
  out = *in[0];
  out.shape = {in[0]->size()};
}

// dense and dense_bias_table: `bias` points at the row of int32 biases to add.
void dense_q(const Node& node, const Tensor& x, int32_t zin, const Tensor& w, const int32_t* bias, Tensor& out) {
  const int64_t n = w.shape[0], k = w.shape[1];
  out = quantized_output(node, {n});
  for (int64_t o = 0; o < n; ++o) {
    int64_t sum = bias[o];
    for (int64_t j = 0; j < k; ++j) {
      sum += (static_cast<int32_t>(x.u8[static_cast<size_t>(j)]) - zin) * w.i8[static_cast<size_t>(o * k + j)];
    }
    check_accumulator(node, sum);
    store(out, static_cast<size_t>(o), finish(node, static_cast<size_t>(o), sum));
  }
}

void evalq_dense(const Node& node, const std::vector<const Tensor*>& in, const std::vector<const QuantInfo*>& quant,
                 Tensor& out) {
  dense_q(node, *in[0], quant[0]->zero_point, *in[1], in[2]->i32.data(), out);
}

void evalq_dense_bias_table(const Node& node, const std::vector<const Tensor*>& in,
                            const std::vector<const QuantInfo*>& quant, Tensor& out) {
  const int32_t row = checked_instruction(node, *in[3], in[2]->shape[0]);
  dense_q(node, *in[0], quant[0]->zero_point, *in[1], in[2]->i32.data() + row * in[1]->shape[0], out);
}

// vector_map: the table is stored in the output's quantisation, so a row is the value.
void evalq_vector_map(const Node& node, const std::vector<const Tensor*>& in, const std::vector<const QuantInfo*>&,
                      Tensor& out) {
  const Tensor& table = *in[1];
  const int32_t k = checked_instruction(node, *in[0], table.shape[0]);
  const int64_t h = table.shape[1];
  out = Tensor::zeros(DType::U8, {h});
  std::copy_n(table.u8.begin() + k * h, h, out.u8.begin());
}

// concat: every input shares the output's quantisation (the quantize pass sees to it).
void evalq_concat(const Node&, const std::vector<const Tensor*>& in, const std::vector<const QuantInfo*>&, Tensor& out) {
  std::vector<uint8_t> data;
  for (const Tensor* t : in) data.insert(data.end(), t->u8.begin(), t->u8.end());
  out = Tensor::zeros(DType::U8, {static_cast<int64_t>(data.size())});
  out.u8 = std::move(data);
}

int64_t no_macs(const Node&, const std::vector<ValueType>&, const ValueType&, int64_t) { return 0; }

constexpr OpInfo::AttrSpec kNoAttrs[] = {{nullptr, 0, nullptr}};
// "tile" = [rows, cols, channels, loop order, core split] and "mem" = [weights, input,
// output in L3] are written by the tile pass (passes/tile.h); "relu" = [1] by fuse.
constexpr OpInfo::AttrSpec kConvAttrs[] = {{"mem", 3, "tile"},    {"pad", 4, nullptr},  {"relu", 1, "fuse"},
                                           {"stride", 2, nullptr}, {"tile", 5, "tile"}, {nullptr, 0, nullptr}};
// "sparse" = [1]: the weights were pruned (passes/sparsify.h); backends store them compressed.
constexpr OpInfo::AttrSpec kDenseAttrs[] = {{"mem", 3, "tile"},  {"relu", 1, "fuse"},  {"sparse", 1, "sparsify"},
                                            {"tile", 5, "tile"}, {nullptr, 0, nullptr}};
constexpr OpInfo::AttrSpec kPoolAttrs[] = {{"kernel", 2, nullptr}, {"mem", 3, "tile"},  {"pad", 4, nullptr},
                                           {"stride", 2, nullptr}, {"tile", 5, "tile"}, {nullptr, 0, nullptr}};

// Traits: tiled kind, role, requantises, fused ReLU, keeps its input's quantisation.
constexpr OpTraits kText{TiledKind::None, OpRole::TextEncoder, false, false, false};
constexpr OpTraits kConvTraits{TiledKind::Conv, OpRole::Compute, true, true, false};
constexpr OpTraits kReluTraits{TiledKind::None, OpRole::Compute, false, false, true};
constexpr OpTraits kPoolTraits{TiledKind::Pool, OpRole::Compute, false, false, true};
constexpr OpTraits kView{TiledKind::None, OpRole::View, false, false, true};
constexpr OpTraits kCopy{TiledKind::None, OpRole::Copy, false, false, false};
constexpr OpTraits kDenseTraits{TiledKind::Dense, OpRole::Compute, true, true, false};

// Indexed by OpKind; the static_assert and the kind check in op_info() keep it complete.
constexpr OpInfo kOps[] = {
    {OpKind::Embedding, "embedding", 2, 2, kNoAttrs, infer_embedding, eval_embedding, nullptr, no_macs, kText},
    {OpKind::Gru, "gru", 5, 5, kNoAttrs, infer_gru, eval_gru, nullptr, macs_gru, kText},
    {OpKind::Conv2d, "conv2d", 3, 3, kConvAttrs, infer_conv2d, eval_conv2d, evalq_conv2d, macs_conv2d, kConvTraits},
    {OpKind::Relu, "relu", 1, 1, kNoAttrs, infer_relu, eval_relu, evalq_relu, no_macs, kReluTraits},
    {OpKind::MaxPool2d, "maxpool2d", 1, 1, kPoolAttrs, infer_maxpool2d, eval_maxpool2d, evalq_maxpool2d, no_macs, kPoolTraits},
    {OpKind::Flatten, "flatten", 1, 1, kNoAttrs, infer_flatten, eval_flatten, evalq_flatten, no_macs, kView},
    {OpKind::Concat, "concat", 1, -1, kNoAttrs, infer_concat, eval_concat, evalq_concat, no_macs, kCopy},
    {OpKind::Dense, "dense", 3, 3, kDenseAttrs, infer_dense, eval_dense, evalq_dense, macs_dense, kDenseTraits},
    {OpKind::VectorMap, "vector_map", 2, 2, kNoAttrs, infer_vector_map, eval_vector_map, evalq_vector_map, no_macs, kCopy},
    {OpKind::DenseBiasTable, "dense_bias_table", 4, 4, kDenseAttrs, infer_dense_bias_table, eval_dense_bias_table,
     evalq_dense_bias_table, macs_dense, kDenseTraits},
};
static_assert(sizeof(kOps) / sizeof(kOps[0]) == static_cast<size_t>(OpKind::kCount),
              "every OpKind needs a row in kOps");

constexpr bool table_in_kind_order() {
  for (int i = 0; i < kNumOps; ++i) {
    if (static_cast<int>(kOps[i].kind) != i) return false;
  }
  return true;
}
static_assert(table_in_kind_order(), "kOps rows must be in OpKind order");

}  // namespace

const char* attr_writer(OpKind kind, std::string_view attr) {
  for (const OpInfo::AttrSpec* a = op_info(kind).attrs; a->name; ++a) {
    if (attr == a->name) return a->written_by;
  }
  return nullptr;
}

void set_pass_attr(Node& node, const char* attr, std::vector<int64_t> value, const char* pass) {
  const char* writer = attr_writer(node.op, attr);
  GLIDER_INTERNAL_CHECK(writer != nullptr && std::string_view(writer) == pass,
                        std::string("pass ") + pass + " writes attribute " + attr + " on " + op_info(node.op).name +
                            " node " + node.name + ", which the op table does not allow");
  node.attrs[attr] = std::move(value);
}

const OpInfo& op_info(OpKind kind) {
  GLIDER_INTERNAL_CHECK(static_cast<int>(kind) < kNumOps, "op_info: bad OpKind");
  return kOps[static_cast<int>(kind)];
}

std::optional<OpKind> parse_op(std::string_view name) {
  for (const OpInfo& info : kOps) {
    if (name == info.name) return info.kind;
  }
  return std::nullopt;
}

bool has_relu(const Node& node) {
  auto it = node.attrs.find("relu");
  return it != node.attrs.end() && !it->second.empty() && it->second[0] != 0;
}

int64_t requantize(int64_t acc, int32_t multiplier, int32_t shift) {
  const int64_t product = acc * multiplier;  // |acc| < 2^31, multiplier < 2^31: fits
  if (shift == 0) return product;
  return (product + (int64_t{1} << (shift - 1))) >> shift;
}

std::vector<int64_t> attr_or(const Node& node, const char* name, std::vector<int64_t> fallback) {
  auto it = node.attrs.find(name);
  return it == node.attrs.end() ? fallback : it->second;
}

}  // namespace glider::ir
