#include "passes/quantize.h"

#include <algorithm>
#include <cmath>
#include <map>

#include "ir/interpreter.h"
#include "ir/ops.h"
#include "ir/support.h"
#include "ir/verifier.h"

namespace glider::passes {

namespace {

using ir::DType;
using ir::Node;
using ir::OpKind;
using ir::QuantInfo;
using ir::Tensor;

bool requantising(OpKind op) { return ir::op_traits(op).requantises; }

// Activation statistics of one value over the calibration run.
struct Range {
  float lo = INFINITY, hi = -INFINITY;
  std::vector<float> samples;  // kept only for percentile ranges
};

constexpr size_t kSamplesPerTensor = 65536;

std::map<std::string, Range> calibrate(const ir::Graph& g, const QuantizeOptions& opt) {
  std::vector<std::string> names;
  for (const Node& n : g.nodes) names.push_back(n.name);
  std::map<std::string, Range> ranges;
  const bool keep = opt.percentile < 100.0;
  const int instructions = std::max<int>(1, static_cast<int>(g.instructions.size()));
  // A graph that reads the previous action sees each of them in turn over the calibration
  // runs (frame f, instruction k: action (f I + k) mod A), every row of its table at the
  // cost of no extra run.
  const int actions = g.find_input_of_kind(ir::InputKind::PreviousAction) ? static_cast<int>(g.actions.size()) : 1;
  int run = 0;
  for (const std::vector<uint8_t>& image : opt.calibration) {
    for (int k = 0; k < instructions; ++k, ++run) {
      const ir::Values values = ir::evaluate(g, ir::make_feeds(g, image, k, run % actions), names);
      for (const auto& [name, t] : values) {
        Range& r = ranges[name];
        for (float v : t.f32) {
          r.lo = std::min(r.lo, v);
          r.hi = std::max(r.hi, v);
        }
        if (keep) {
          const size_t step = std::max<size_t>(1, t.f32.size() / kSamplesPerTensor);
          for (size_t i = 0; i < t.f32.size(); i += step) r.samples.push_back(t.f32[i]);
        }
      }
    }
  }
  if (keep) {
    for (auto& [name, r] : ranges) {
      std::vector<float>& s = r.samples;
      if (s.empty()) continue;
      auto at = [&](double p) {
        const size_t i = std::min(s.size() - 1, static_cast<size_t>(std::llround(p / 100.0 * static_cast<double>(s.size() - 1))));
        std::nth_element(s.begin(), s.begin() + static_cast<std::ptrdiff_t>(i), s.end());
        return s[i];
      };
      r.lo = at(100.0 - opt.percentile);
      r.hi = at(opt.percentile);
      s.clear();
      s.shrink_to_fit();
    }
  }
  return ranges;
}

// A u8 activation: ReLU outputs start at 0 (zero point 0); others span [min(lo,0), max(hi,0)].
QuantInfo activation(const Range& r, bool relu) {
  QuantInfo q;
  q.dtype = DType::U8;
  const double lo = relu ? 0.0 : std::min<double>(r.lo, 0.0);
  const double hi = std::max<double>(r.hi, 0.0);
  const double span = std::max(hi - lo, 1e-8);  // a constant-zero tensor still needs a scale
  q.scale = static_cast<float>(span / 255.0);
  q.zero_point = relu ? 0 : static_cast<int32_t>(std::clamp<long long>(std::llround(-lo / q.scale), 0, 255));
  return q;
}

// i8 symmetric per output channel (dimension 0): scale = max |w| / 127.
Tensor quantize_weights(const Tensor& w) {
  const int64_t channels = w.shape[0];
  const int64_t per = w.size() / std::max<int64_t>(channels, 1);
  Tensor q = Tensor::zeros(DType::I8, w.shape);
  q.scales.resize(static_cast<size_t>(channels));
  for (int64_t c = 0; c < channels; ++c) {
    float peak = 0;
    for (int64_t i = 0; i < per; ++i) peak = std::max(peak, std::fabs(w.f32[static_cast<size_t>(c * per + i)]));
    const float scale = peak > 0 ? peak / 127.0f : 1.0f;
    q.scales[static_cast<size_t>(c)] = scale;
    for (int64_t i = 0; i < per; ++i) {
      const size_t k = static_cast<size_t>(c * per + i);
      q.i8[k] = static_cast<int8_t>(std::clamp<long>(std::lround(w.f32[k] / scale), -127, 127));
    }
  }
  return q;
}

// Biases (one row, or the [I, N] table) in the accumulator's scale s_in * s_w[c].
Tensor quantize_bias(const Node& node, const Tensor& b, float in_scale, const std::vector<float>& w_scales) {
  Tensor q = Tensor::zeros(DType::I32, b.shape);
  const size_t n = w_scales.size();
  for (size_t i = 0; i < b.f32.size(); ++i) {
    const double v = std::round(b.f32[i] / (static_cast<double>(in_scale) * w_scales[i % n]));
    if (std::fabs(v) > 2147483647.0) {
      user_error("quantize: node " + quote(node.name) + ": bias " + std::to_string(i) +
                 " does not fit int32 in the accumulator's scale (the input range is tiny against the bias); "
                 "calibrate on more representative images");
    }
    q.i32[i] = static_cast<int32_t>(v);
  }
  return q;
}

// Worst-case |accumulator| for any u8 input must stay below 2^31: the emitted kernels
// accumulate in int32.
void check_accumulator(const Node& node, const Tensor& w, const Tensor& bias, int32_t zin) {
  const int64_t channels = w.shape[0], per = w.size() / channels;
  const int64_t xmax = std::max(zin, 255 - zin);
  const int64_t bias_rows = bias.size() / channels;
  for (int64_t c = 0; c < channels; ++c) {
    int64_t sum = 0;
    for (int64_t i = 0; i < per; ++i) sum += std::abs(static_cast<int64_t>(w.i8[static_cast<size_t>(c * per + i)]));
    int64_t worst_bias = 0;
    for (int64_t r = 0; r < bias_rows; ++r) {
      worst_bias = std::max<int64_t>(worst_bias, std::abs(static_cast<int64_t>(bias.i32[static_cast<size_t>(r * channels + c)])));
    }
    if (sum * xmax + worst_bias > INT32_MAX) {
      user_error("quantize: node " + quote(node.name) + ": channel " + std::to_string(c) +
                 " could overflow the int32 accumulator (sum |w| = " + std::to_string(sum) +
                 " x 255); the layer is too wide for int32 accumulation");
    }
  }
}

}  // namespace

void quantize_multiplier(double m, int32_t* multiplier, int32_t* shift) {
  *multiplier = 0;
  *shift = 0;
  if (!(m > 0)) return;
  int e = 0;
  const double f = std::frexp(m, &e);  // m = f * 2^e, f in [0.5, 1)
  int64_t q = std::llround(std::ldexp(f, 31));
  if (q == (int64_t{1} << 31)) {
    q >>= 1;
    ++e;
  }
  int s = 31 - e;
  if (s < 0) user_error("quantize: requantisation multiplier " + std::to_string(m) + " is 2^31 or more");
  if (s > 62) {
    // Below 2^-31: fewer significant bits at the largest shift.
    q = std::llround(std::ldexp(m, 62));
    s = 62;
    if (q == 0) return;
  }
  *multiplier = static_cast<int32_t>(q);
  *shift = s;
}

ir::Graph quantize(const ir::Graph& g, const QuantizeOptions& opt, std::string* why_not) {
  if (!opt.enabled) {
    if (why_not) *why_not = "float output requested (--quant float)";
    return g;
  }
  if (ir::is_quantized(g)) {
    if (why_not) *why_not = "the graph is already quantised";
    return g;
  }
  for (const Node& n : g.nodes) {
    if (!ir::op_info(n.op).eval_q) {
      user_error("quantize: node " + quote(n.name) + " (" + ir::op_name(n.op) +
                 ") has no integer form; run the vector-map passes first (declare the instructions)");
    }
  }
  if (opt.calibration.empty()) user_error("quantize: no calibration images");
  if (!(opt.percentile > 50.0 && opt.percentile <= 100.0)) user_error("--calib-percentile must be in (50, 100]");
  const ir::Input* image = g.find_input_of_kind(ir::InputKind::Image);
  if (!image) user_error("quantize: the graph has no image input");
  std::string logits;
  for (const ir::Output& o : g.outputs) {
    if (o.role == "action_logits") logits = o.name;
  }
  const Node* head = g.find_node(logits);
  if (!head || ir::op_traits(head->op).tiled != ir::TiledKind::Dense) {
    user_error("quantize: the action logits must come from a dense layer");
  }

  const std::map<std::string, Range> ranges = calibrate(g, opt);
  // A concat (the vector map kept beside the image features, --fold never) needs all its
  // inputs in one quantisation: the union of their ranges, imposed on the producers
  // (through flatten views) so the concat itself is a byte copy.
  std::map<std::string, QuantInfo> forced;
  for (const Node& n : g.nodes) {
    if (n.op != OpKind::Concat) continue;
    Range all;
    for (const std::string& in : n.inputs) {
      all.lo = std::min(all.lo, ranges.at(in).lo);
      all.hi = std::max(all.hi, ranges.at(in).hi);
    }
    const QuantInfo q = activation(all, false);
    forced[n.name] = q;
    for (std::string in : n.inputs) {
      for (const Node* p = g.find_node(in); p && ir::op_traits(p->op).role == ir::OpRole::View; p = g.find_node(in)) in = p->inputs[0];
      const Node* p = g.find_node(in);
      if (!p || !(requantising(p->op) || p->op == OpKind::VectorMap) || g.users(p->name).size() != 1) {
        user_error("quantize: concat " + quote(n.name) + " reads " + quote(in) +
                   ", which is not a layer only the concat reads; it cannot share the concat's quantisation");
      }
      forced[p->name] = q;
    }
  }
  ir::Graph out = g;
  for (ir::Input& in : out.inputs) {
    if (in.kind == ir::InputKind::Image) in.quant = QuantInfo{DType::U8, in.scale, 0, {}, {}};
  }
  for (Node& n : out.nodes) {
    if (n.op == OpKind::VectorMap) {
      // The table in the output's quantisation: a row lookup is the quantised value.
      const QuantInfo q = forced.count(n.name) ? forced.at(n.name) : activation(ranges.at(n.name), false);
      const Tensor& table = *g.find_constant(n.inputs[1]);
      Tensor t = Tensor::zeros(DType::U8, table.shape);
      for (size_t i = 0; i < table.f32.size(); ++i) {
        t.u8[i] = static_cast<uint8_t>(std::clamp<long long>(std::llround(table.f32[i] / q.scale) + q.zero_point, 0, 255));
      }
      out.constants[n.inputs[1]] = t;
      n.quant = q;
      continue;
    }
    if (n.op == OpKind::Concat) {
      n.quant = forced.at(n.name);
      continue;
    }
    const QuantInfo* src = ir::value_quant(out, n.inputs[0]);
    GLIDER_INTERNAL_CHECK(src != nullptr, "quantize: input of " + n.name + " is not quantised yet");
    if (!requantising(n.op)) {
      n.quant = QuantInfo{src->dtype, src->scale, src->zero_point, {}, {}};
      continue;
    }
    const Tensor w = quantize_weights(*g.find_constant(n.inputs[1]));
    const std::vector<float>& sw = w.scales;
    QuantInfo q;
    if (n.name == logits) {
      // i32 logits in the largest accumulator scale: every channel's multiplier <= 1.
      q.dtype = DType::I32;
      q.scale = 0;
      for (float s : sw) q.scale = std::max(q.scale, src->scale * s);
      q.zero_point = 0;
    } else if (forced.count(n.name)) {
      q = forced.at(n.name);  // a concat's input: its quantisation (a fused ReLU clamps at its zero point)
    } else {
      q = activation(ranges.at(n.name), ir::has_relu(n));
    }
    const Tensor b = quantize_bias(n, *g.find_constant(n.inputs[2]), src->scale, sw);
    check_accumulator(n, w, b, src->zero_point);
    for (float s : sw) {
      int32_t m = 0, sh = 0;
      quantize_multiplier(static_cast<double>(src->scale) * s / q.scale, &m, &sh);
      q.multiplier.push_back(m);
      q.shift.push_back(sh);
    }
    out.constants[n.inputs[1]] = w;
    out.constants[n.inputs[2]] = b;
    n.quant = q;
  }
  ir::infer_types(out);
  return out;
}

}  // namespace glider::passes
