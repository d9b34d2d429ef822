#include "frontend/onnx/onnx_import.h"

#include <onnx/onnx_pb.h>

#include <google/protobuf/io/coded_stream.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <set>

#include "frontend/onnx/const_fold.h"
#include "ir/support.h"
#include "support/checked.h"
#include "ir/verifier.h"

namespace glider::frontend {
namespace {

using ir::OpKind;

constexpr int kMinOpset = 13, kMaxOpset = 17;
constexpr uint64_t kMaxFileBytes = uint64_t{2} << 30;   // protobuf's own limit
constexpr int64_t kMaxElements = int64_t{1} << 31;

// The ops mapped onto glider's IR; on constants, the constant evaluator's table
// (const_fold.h) is the other half of the supported set.
const char* kNetworkOps = "Gather, GRU, Conv, Relu, MaxPool, Flatten, Reshape, Concat, Gemm, MatMul, Add, Constant, Shape, "
                          "Slice, Squeeze, Unsqueeze, Transpose, Cast, Identity";
std::string supported_ops() {
  return std::string(kNetworkOps) + "; on constants also " + onnx_fold::foldable_ops();
}

// What an ONNX value is, as far as the import is concerned.
enum class Kind {
  Known,     // a constant (initializer, Constant, or glue evaluated at import time)
  Image,     // an NCHW activation [1, C, H, W]; glider holds it as HWC
  Vector,    // a [1, K] (or [1, 1, K], [K]) activation; glider holds it as [K]
  Tokens,    // the instruction's token ids [1, T]
  Embedded,  // the embedded tokens [1, T, E] (time_major: [T, 1, E])
  GruY,      // the GRU's sequence output [T, 1, 1, H]
  GruYh,     // the GRU's last state [1, 1, H]
};

// shape: the ONNX shape (-1 for a dynamic token count); Known values also hold their data
// (is_int: int64 `i`, else float `f`).
struct Value : onnx_fold::Const {
  Kind kind = Kind::Known;
  std::string g;                // glider value name (activations)
  std::vector<int64_t> perm;    // Vector: glider index of each ONNX element (empty: identity)
  bool time_major = false;      // Embedded
  std::string bias;             // Vector made by MatMul: the dense's bias constant (Add folds into it)
};

// Spatial sizes and pads glider takes from an ONNX model: far above any camera (the
// AI-deck's is 324x244), and small enough that no product of them overflows.
constexpr int64_t kMaxSpatial = int64_t{1} << 16;
constexpr int64_t kMaxActions = 4096;

class Importer {
 public:
  Importer(const std::string& path, const onnx::ModelProto& model) : path_(path), model_(model) {}

  ir::Graph run() {
    check_opset();
    read_metadata();
    const onnx::GraphProto& graph = model_.graph();
    for (const onnx::TensorProto& t : graph.initializer()) values_[t.name()] = known_of(t, "initializer " + quote(t.name()));
    declare_inputs(graph);
    for (int n = 0; n < graph.node_size(); ++n) import_node(graph.node(n), n);
    declare_outputs(graph);
    finish_metadata();
    ir::infer_types(g_);
    return std::move(g_);
  }

 private:
  // ---- errors and attributes ----
  [[noreturn]] void fail(const onnx::NodeProto& node, const std::string& what) const {
    user_error(path_ + ": node " + node_label(node) + ": " + what);
  }
  std::string node_label(const onnx::NodeProto& node) const {
    return quote(node.name().empty() ? "#" + std::to_string(index_) : node.name()) + " (" + node.op_type() + ")";
  }
  const onnx::AttributeProto* attr(const onnx::NodeProto& node, const std::string& name) const {
    for (const auto& a : node.attribute())
      if (a.name() == name) return &a;
    return nullptr;
  }
  int64_t attr_int(const onnx::NodeProto& node, const std::string& name, int64_t def) const {
    const auto* a = attr(node, name);
    return a ? a->i() : def;
  }
  std::vector<int64_t> attr_ints(const onnx::NodeProto& node, const std::string& name, std::vector<int64_t> def) const {
    const auto* a = attr(node, name);
    return a ? std::vector<int64_t>(a->ints().begin(), a->ints().end()) : def;
  }
  std::string attr_string(const onnx::NodeProto& node, const std::string& name, const std::string& def) const {
    const auto* a = attr(node, name);
    return a ? a->s() : def;
  }
  const Value& in(const onnx::NodeProto& node, int k) const {
    if (k >= node.input_size() || node.input(k).empty()) fail(node, "input " + std::to_string(k) + " is missing");
    const auto it = values_.find(node.input(k));
    if (it == values_.end()) fail(node, "input " + quote(node.input(k)) + " is defined nowhere before this node");
    return it->second;
  }
  bool has_input(const onnx::NodeProto& node, int k) const { return k < node.input_size() && !node.input(k).empty(); }
  const Value& known(const onnx::NodeProto& node, int k, const std::string& role) const {
    const Value& v = in(node, k);
    if (v.kind != Kind::Known) fail(node, role + " (input " + std::to_string(k) + ") must be a constant");
    return v;
  }
  std::vector<int64_t> known_ints(const onnx::NodeProto& node, int k, const std::string& role) const {
    const Value& v = known(node, k, role);
    if (v.is_int) return v.i;
    std::vector<int64_t> out;
    for (float x : v.f) {
      int64_t i = 0;
      if (!checked::to_int64(x, &i)) fail(node, role + " holds " + std::to_string(x) + ", which is not an int64 value");
      out.push_back(i);
    }
    return out;
  }
  void set(const onnx::NodeProto& node, int k, Value v) {
    if (k < node.output_size() && !node.output(k).empty()) values_[node.output(k)] = std::move(v);
  }
  std::string fresh(const std::string& stem) {
    const int n = ++counters_[stem];
    return stem == "gru" || stem == "embed" || stem == "flatten" ? (n == 1 ? stem : stem + std::to_string(n))
                                                                  : stem + std::to_string(n);
  }
  // The element count of `shape`: -1 when a dimension is dynamic (or negative), an error
  // naming the node when the product overflows int64.
  int64_t numel(const onnx::NodeProto& node, const std::vector<int64_t>& shape) const {
    for (int64_t d : shape)
      if (d < 0) return -1;
    int64_t n = 0;
    if (!checked::product(shape, &n)) fail(node, "the element count of shape " + ir::shape_str(shape) + " overflows int64");
    return n;
  }
  int64_t axis_of(const onnx::NodeProto& node, int64_t axis, size_t rank) const {
    const int64_t r = static_cast<int64_t>(rank);
    if (axis < -r || axis >= r) fail(node, "axis " + std::to_string(axis) + " out of range for rank " + std::to_string(r));
    return axis < 0 ? axis + r : axis;
  }

  // ---- the model's header ----
  void check_opset() {
    int64_t opset = -1;
    for (const auto& o : model_.opset_import())
      if (o.domain().empty() || o.domain() == "ai.onnx") opset = o.version();
    if (opset < kMinOpset || opset > kMaxOpset)
      user_error(path_ + ": opset " + std::to_string(opset) + " is not supported (glider reads opsets " +
                 std::to_string(kMinOpset) + ".." + std::to_string(kMaxOpset) +
                 "; export with torch.onnx.export(..., opset_version=13..17))");
    opset_ = opset;
    for (const auto& o : model_.opset_import())
      if (!o.domain().empty() && o.domain() != "ai.onnx")
        user_error(path_ + ": operator domain " + quote(o.domain()) + " is not supported (only the default ONNX domain)");
  }

  void read_metadata() {
    std::map<std::string, std::string> meta;
    for (const auto& p : model_.metadata_props())
      if (p.key().rfind("glider.", 0) == 0) meta[p.key().substr(7)] = p.value();
    namespace fs = std::filesystem;
    const fs::path side = fs::path(path_).replace_extension(".glider.json");
    std::string source = "metadata_props";
    if (meta.empty() && fs::exists(side)) {
      source = side.string();
      nlohmann::json j;
      try {
        j = nlohmann::json::parse(read_text_file(side.string(), 16 << 20));
      } catch (const nlohmann::json::exception& e) {
        user_error(side.string() + ": not valid JSON (" + e.what() + ")");
      }
      if (!j.is_object()) user_error(side.string() + ": expected a JSON object with vocabulary, instructions, actions");
      for (auto it = j.begin(); it != j.end(); ++it) meta[it.key()] = it.value().dump();
    }
    side_ = side.string();
    auto strings = [&](const std::string& key) {
      const auto it = meta.find(key);
      std::vector<std::string> out;
      if (it == meta.end()) return out;
      try {
        const nlohmann::json j = nlohmann::json::parse(it->second);
        if (!j.is_array()) throw std::runtime_error("not an array");
        for (const auto& s : j) out.push_back(s.get<std::string>());
      } catch (const std::exception& e) {
        user_error(path_ + ": " + key + " (from " + source + ") must be a JSON array of strings: " + e.what());
      }
      return out;
    };
    g_.vocabulary = strings("vocabulary");
    g_.instructions = strings("instructions");
    g_.actions = strings("actions");
    auto integer = [&](const std::string& key, int64_t lo, int64_t hi) -> int64_t {
      const auto it = meta.find(key);
      if (it == meta.end()) return -1;
      int64_t v = -1;
      try {
        const nlohmann::json j = nlohmann::json::parse(it->second);
        if (j.is_number_integer()) v = j.get<int64_t>();
        else if (j.is_string()) v = std::stoll(j.get<std::string>());
        else throw std::runtime_error("not an integer");
      } catch (const std::exception&) {
        user_error(path_ + ": " + key + " (from " + source + ") must be an integer, got " + quote(it->second));
      }
      if (v < lo || v > hi)
        user_error(path_ + ": " + key + " (from " + source + ") must be in " + std::to_string(lo) + ".." + std::to_string(hi));
      return v;
    };
    pad_id_ = integer("pad_id", 0, INT32_MAX);
    max_tokens_ = integer("max_tokens", 1, 4096);
    if (const auto it = meta.find("calibration"); it != meta.end()) {
      try {
        calibration_ = nlohmann::json::parse(it->second).get<std::string>();
      } catch (const std::exception&) {
        calibration_ = it->second;
      }
    }
    if (const auto it = meta.find("image_scale"); it != meta.end()) {
      try {
        image_scale_ = std::stof(it->second);
      } catch (const std::exception&) {
        user_error(path_ + ": image_scale " + quote(it->second) + " is not a number");
      }
      if (!(image_scale_ > 0) || !std::isfinite(image_scale_)) user_error(path_ + ": image_scale must be a positive number");
    }
    g_.name = model_.graph().name().empty() ? "onnx-model" : model_.graph().name();
  }

  Value known_of(const onnx::TensorProto& t, const std::string& what) const {
    if (t.data_location() == onnx::TensorProto::EXTERNAL)
      user_error(path_ + ": " + what + " stores its data in an external file, which glider does not read; "
                 "export with the weights inside the model");
    Value v;
    v.shape.assign(t.dims().begin(), t.dims().end());
    int64_t n = 1;
    // The product of the nonzero dimensions is bounded too, so that strides of an empty
    // tensor ([0, 2^40, 2^40]) cannot overflow.
    if (v.shape.size() > onnx_fold::kMaxFoldedRank) user_error(path_ + ": " + what + " has rank " + std::to_string(v.shape.size()) + ", above the limit of 16");
    int64_t span = 1;
    for (int64_t d : v.shape) {
      if (d < 0 || d > kMaxElements || (d > 0 && span > kMaxElements / d)) user_error(path_ + ": " + what + " has a bad or huge shape " + ir::shape_str(v.shape));
      if (d > 0) span *= d;
      n *= d;
    }
    const std::string& raw = t.raw_data();
    auto need = [&](size_t bytes, size_t have) {
      if (have != bytes)
        user_error(path_ + ": " + what + " holds " + std::to_string(have) + " bytes of data, its shape needs " +
                   std::to_string(bytes));
    };
    switch (t.data_type()) {
      case onnx::TensorProto::FLOAT:
        if (!raw.empty()) {
          need(static_cast<size_t>(n) * 4, raw.size());
          v.f.resize(static_cast<size_t>(n));
          std::memcpy(v.f.data(), raw.data(), raw.size());
        } else {
          need(static_cast<size_t>(n), static_cast<size_t>(t.float_data_size()));
          v.f.assign(t.float_data().begin(), t.float_data().end());
        }
        for (float x : v.f)
          if (!std::isfinite(x)) user_error(path_ + ": " + what + " holds a NaN or infinite value");
        break;
      case onnx::TensorProto::INT64:
        v.is_int = true;
        if (!raw.empty()) {
          need(static_cast<size_t>(n) * 8, raw.size());
          v.i.resize(static_cast<size_t>(n));
          std::memcpy(v.i.data(), raw.data(), raw.size());
        } else {
          need(static_cast<size_t>(n), static_cast<size_t>(t.int64_data_size()));
          v.i.assign(t.int64_data().begin(), t.int64_data().end());
        }
        break;
      case onnx::TensorProto::INT32:
        v.is_int = true;
        if (!raw.empty()) {
          need(static_cast<size_t>(n) * 4, raw.size());
          std::vector<int32_t> tmp(static_cast<size_t>(n));
          std::memcpy(tmp.data(), raw.data(), raw.size());
          v.i.assign(tmp.begin(), tmp.end());
        } else {
          need(static_cast<size_t>(n), static_cast<size_t>(t.int32_data_size()));
          v.i.assign(t.int32_data().begin(), t.int32_data().end());
        }
        v.int_type = onnx_fold::IntType::I32;
        break;
      default:
        user_error(path_ + ": " + what + " has data type " + std::to_string(t.data_type()) +
                   ", glider reads float32, int64 and int32 tensors");
    }
    return v;
  }

  void declare_inputs(const onnx::GraphProto& graph) {
    for (const auto& vi : graph.input()) {
      if (values_.count(vi.name())) continue;  // an initializer listed as an input (old exporters)
      const auto& tt = vi.type().tensor_type();
      std::vector<int64_t> shape;
      for (const auto& d : tt.shape().dim()) shape.push_back(d.has_dim_value() ? d.dim_value() : -1);
      Value v;
      v.shape = shape;
      if (tt.elem_type() == onnx::TensorProto::FLOAT && shape.size() == 4) {
        if (shape[0] > 1) user_error(path_ + ": image input " + quote(vi.name()) + " has batch " + std::to_string(shape[0]) + "; glider compiles batch 1");
        for (int k = 1; k < 4; ++k)
          if (shape[k] < 1) user_error(path_ + ": image input " + quote(vi.name()) + " needs static C, H, W (got " + ir::shape_str(shape) + ")");
        for (int k = 2; k < 4; ++k)
          if (shape[k] > kMaxSpatial)
            user_error(path_ + ": image input " + quote(vi.name()) + " is " + std::to_string(shape[k]) + " pixels " +
                       (k == 2 ? "high" : "wide") + "; glider takes at most 65536");
        if (shape[1] > 16) user_error(path_ + ": image input " + quote(vi.name()) + " has " + std::to_string(shape[1]) + " channels; glider takes 1..16");
        v.kind = Kind::Image;
        v.shape[0] = 1;
        v.g = "image";
        g_.inputs.push_back(ir::make_input("image", ir::InputKind::Image, {shape[2], shape[3], shape[1]}, image_scale_));
        ++images_;
      } else if ((tt.elem_type() == onnx::TensorProto::INT64 || tt.elem_type() == onnx::TensorProto::INT32) &&
                 shape.size() == 2) {
        v.kind = Kind::Tokens;
        if (shape[0] > 1) user_error(path_ + ": token input " + quote(vi.name()) + " has batch " + std::to_string(shape[0]) + "; glider compiles batch 1");
        const int64_t t = shape[1] > 0 ? shape[1] : max_tokens_;
        if (shape[1] > 0 && max_tokens_ > 0 && shape[1] != max_tokens_)
          user_error(path_ + ": the token input " + quote(vi.name()) + " has static length " + std::to_string(shape[1]) +
                     " but glider.max_tokens says " + std::to_string(max_tokens_) + "; make them agree");
        v.shape = {1, t > 0 ? t : -1};
        v.g = "tokens";
        ir::Input in = ir::make_input("tokens", ir::InputKind::Tokens, {t > 0 ? t : ir::kDynamic});
        if (t > 0) {
          in.pad_id = pad_id_for(vi.name(), t);
          notes_.push_back("the token input " + quote(vi.name()) + " has a static length of " + std::to_string(t) +
                           (shape[1] > 0 ? "" : " (glider.max_tokens)") + ": instructions are right-padded with id " +
                           std::to_string(in.pad_id) + " (" + quote(g_.vocabulary.empty() ? "?" : g_.vocabulary[static_cast<size_t>(in.pad_id)]) +
                           ") to " + std::to_string(t) + " tokens, as the model was trained");
        }
        g_.inputs.push_back(std::move(in));
        ++tokens_;
      } else {
        user_error(path_ + ": input " + quote(vi.name()) + " (" + ir::shape_str(shape) +
                   ") is neither an image (float [1, C, H, W]) nor the instruction's tokens (int64 [1, T])");
      }
      values_[vi.name()] = v;
    }
    if (images_ != 1 || tokens_ != 1)
      user_error(path_ + ": a policy has one image input (float [1, C, H, W]) and one token input (int64 [1, T]); found " +
                 std::to_string(images_) + " and " + std::to_string(tokens_));
  }

  void declare_outputs(const onnx::GraphProto& graph) {
    bool have_logits = false;
    for (const auto& vo : graph.output()) {
      const auto it = values_.find(vo.name());
      if (it == values_.end()) user_error(path_ + ": output " + quote(vo.name()) + " is produced by no node");
      const Value& v = it->second;
      if (v.kind != Kind::Vector || !v.perm.empty())
        user_error(path_ + ": output " + quote(vo.name()) + " is not a dense layer's [1, N] output; glider compiles "
                   "policies whose outputs are the action logits and the value");
      std::string role = vo.name() == "value" ? "value" : (!have_logits ? "action_logits" : vo.name());
      if (role == "action_logits") have_logits = true;
      g_.outputs.push_back({v.g, role});
    }
    if (!have_logits) user_error(path_ + ": no output for the action logits");
  }

  // ---- nodes ----
  void import_node(const onnx::NodeProto& node, int index) {
    index_ = index;
    const std::string& op = node.op_type();
    if (!node.domain().empty() && node.domain() != "ai.onnx")
      fail(node, "operator domain " + quote(node.domain()) + " is not supported");
    if (op != "Shape" && op != "Constant" && onnx_fold::foldable(op) && all_inputs_known(node)) {
      fold_node(node);
      return;
    }
    using Handler = void (Importer::*)(const onnx::NodeProto&);
    static const std::map<std::string, Handler> handlers = {
        {"Add", &Importer::op_add},           {"Cast", &Importer::op_cast},
        {"Concat", &Importer::op_concat},     {"Constant", &Importer::op_constant},
        {"Conv", &Importer::op_conv},
        {"Flatten", &Importer::op_flatten},   {"Gather", &Importer::op_gather},
        {"Gemm", &Importer::op_gemm},         {"GRU", &Importer::op_gru},
        {"Identity", &Importer::op_identity}, {"MatMul", &Importer::op_matmul},
        {"MaxPool", &Importer::op_maxpool},   {"Relu", &Importer::op_relu},
        {"Reshape", &Importer::op_reshape},   {"Shape", &Importer::op_shape},
        {"Slice", &Importer::op_slice},       {"Squeeze", &Importer::op_squeeze},
        {"Transpose", &Importer::op_transpose}, {"Unsqueeze", &Importer::op_unsqueeze},
    };
    const auto it = handlers.find(op);
    if (it != handlers.end()) {
      (this->*(it->second))(node);
      return;
    }
    if (onnx_fold::foldable(op)) {
      for (int k = 0; k < node.input_size(); ++k)
        if (has_input(node, k) && in(node, k).kind != Kind::Known)
          fail(node, op + " is supported on constants only (evaluated at import time), but input " + std::to_string(k) +
                         " " + quote(node.input(k)) + " is an activation");
    }
    fail(node, "operator " + op + " is not supported (supported: " + supported_ops() + ")");
  }

  bool all_inputs_known(const onnx::NodeProto& node) const {
    bool any = false;
    for (int k = 0; k < node.input_size(); ++k) {
      if (!has_input(node, k)) continue;
      if (in(node, k).kind != Kind::Known) return false;
      any = true;
    }
    return any || node.op_type() == "Range";
  }

  // Every input a constant: the constant evaluator computes the outputs now.
  void fold_node(const onnx::NodeProto& node) {
    std::vector<const onnx_fold::Const*> inputs;
    for (int k = 0; k < node.input_size(); ++k) inputs.push_back(has_input(node, k) ? &in(node, k) : nullptr);
    std::vector<onnx_fold::Const> out =
        onnx_fold::fold(node, inputs, [&](const std::string& what) { fail(node, what); });
    for (size_t k = 0; k < out.size(); ++k) {
      folded_elements_ += static_cast<int64_t>(out[k].is_int ? out[k].i.size() : out[k].f.size());
      if (folded_elements_ > onnx_fold::kMaxFoldedTotal)
        fail(node, "the model's constant subgraphs fold to more than 2^24 elements in all; glider evaluates shape "
                   "arithmetic and small constants at import, not large tensors (export them as initializers)");
      Value v;
      static_cast<onnx_fold::Const&>(v) = std::move(out[k]);
      set(node, static_cast<int>(k), std::move(v));
    }
  }

  void op_constant(const onnx::NodeProto& node) {
    const auto* a = attr(node, "value");
    if (!a || !a->has_t()) fail(node, "only Constant with a tensor 'value' is supported");
    set(node, 0, known_of(a->t(), "the constant of node " + node_label(node)));
  }

  void op_identity(const onnx::NodeProto& node) { set(node, 0, in(node, 0)); }

  void op_cast(const onnx::NodeProto& node) {
    Value v = in(node, 0);
    if (v.kind != Kind::Tokens) {
      fail(node, "Cast is supported on constants and on the token input only");
    }
    set(node, 0, v);
  }

  void op_shape(const onnx::NodeProto& node) {
    const Value& x = in(node, 0);
    int64_t r = static_cast<int64_t>(x.shape.size());
    int64_t start = attr_int(node, "start", 0), end = attr_int(node, "end", r);
    if (start < 0) start += r;
    if (end < 0) end += r;
    start = std::clamp<int64_t>(start, 0, r);
    end = std::clamp<int64_t>(end, start, r);
    Value v;
    v.is_int = true;
    v.i.assign(x.shape.begin() + start, x.shape.begin() + end);
    v.shape = {end - start};
    set(node, 0, v);
  }

  void op_gather(const onnx::NodeProto& node) {
    const Value& data = in(node, 0);
    const Value& idx = in(node, 1);
    const int64_t axis = axis_of(node, attr_int(node, "axis", 0), std::max<size_t>(1, data.shape.size()));
    if (data.kind == Kind::Known && idx.kind == Kind::Tokens) {  // the word embedding
      if (data.is_int || data.shape.size() != 2 || axis != 0) fail(node, "an embedding is a float [V, E] table gathered on axis 0");
      embedding_rows_ = data.shape[0];
      embeddings_.push_back({node_label(node), data.shape[0]});
      const std::string name = fresh("embed");
      g_.constants[name + ".weight"] = ir::Tensor::from_f32({data.shape[0], data.shape[1]}, data.f);
      g_.nodes.push_back(ir::make_node(name, OpKind::Embedding, {"tokens", name + ".weight"}));
      Value v;
      v.kind = Kind::Embedded;
      v.g = name;
      v.shape = {1, idx.shape.size() == 2 ? idx.shape[1] : -1, data.shape[1]};
      set(node, 0, v);
      return;
    }
    if ((data.kind == Kind::GruYh || data.kind == Kind::GruY) && idx.kind == Kind::Known && idx.i.size() == 1 &&
        (data.kind == Kind::GruY ? is_time_axis(data, axis) : axis == 0)) {
      const int64_t k = idx.i[0], n = data.shape[static_cast<size_t>(axis)];
      if (k != -1 && k != n - 1 && !(data.kind == Kind::GruYh && k == 0))
        fail(node, "only the GRU's last state can be taken (index -1), got index " + std::to_string(k));
      Value v = data;
      v.kind = data.kind == Kind::GruYh ? Kind::GruYh : Kind::GruYh;  // both reduce to the last state
      v.shape = data.shape;
      v.shape.erase(v.shape.begin() + axis);
      if (!idx.shape.empty()) v.shape.insert(v.shape.begin() + axis, 1);
      settle_state(node, v);
      return;
    }
    fail(node, "Gather is supported as an embedding lookup (a [V, E] table by the token input), on constants, and "
               "to take the GRU's last state");
  }

  // The GRU's sequence output keeps its time axis wherever Squeeze/Transpose moved it: the
  // one axis other than the last whose size is not 1 (any but the last when T = 1).
  bool is_time_axis(const Value& y, int64_t axis) const {
    const int64_t last = static_cast<int64_t>(y.shape.size()) - 1;
    if (axis >= last) return false;
    if (y.shape[static_cast<size_t>(axis)] != 1) return true;
    for (int64_t k = 0; k < last; ++k)
      if (y.shape[static_cast<size_t>(k)] != 1) return false;
    return true;
  }

  // A GRU state reduced to [1, H] (or still [1, 1, H]): a Vector once it has two dims.
  void settle_state(const onnx::NodeProto& node, Value v) {
    const int64_t n = numel(node, v.shape);
    if (n != v.shape.back()) fail(node, "unexpected shape " + ir::shape_str(v.shape) + " of the GRU state");
    if (v.shape.size() <= 2) v.kind = Kind::Vector;
    set(node, 0, v);
  }

  std::vector<int64_t> axes_of(const onnx::NodeProto& node) {
    if (has_input(node, 1)) return known_ints(node, 1, "axes");
    return attr_ints(node, "axes", {});
  }

  void op_squeeze(const onnx::NodeProto& node) {
    Value v = in(node, 0);
    std::vector<int64_t> axes = axes_of(node);
    const size_t rank = v.shape.size();
    if (axes.empty())
      for (size_t k = 0; k < rank; ++k)
        if (v.shape[k] == 1) axes.push_back(static_cast<int64_t>(k));
    std::set<int64_t> drop;
    for (int64_t a : axes) {
      const int64_t aa = axis_of(node, a, rank);
      if (v.shape[aa] != 1) fail(node, "Squeeze of axis " + std::to_string(a) + " whose size is not 1");
      drop.insert(aa);
    }
    std::vector<int64_t> shape;
    for (size_t k = 0; k < rank; ++k)
      if (!drop.count(static_cast<int64_t>(k))) shape.push_back(v.shape[k]);
    v.shape = shape;
    reshaped(node, v);
  }

  void op_unsqueeze(const onnx::NodeProto& node) {
    Value v = in(node, 0);
    std::vector<int64_t> axes = axes_of(node);
    const size_t rank = v.shape.size() + axes.size();
    std::vector<int64_t> sorted;
    for (int64_t a : axes) sorted.push_back(axis_of(node, a, rank));
    std::sort(sorted.begin(), sorted.end());
    for (int64_t a : sorted) v.shape.insert(v.shape.begin() + a, 1);
    reshaped(node, v);
  }

  // After a pure reshape: constants keep their data, activations their glider value.
  void reshaped(const onnx::NodeProto& node, Value v) {
    switch (v.kind) {
      case Kind::Known:
      case Kind::Vector:
      case Kind::Tokens:
        break;
      case Kind::GruYh:
      case Kind::GruY:
        if (numel(node, v.shape) == v.shape.back() && v.shape.back() > 0) v.kind = Kind::Vector;
        break;
      case Kind::Embedded:
        if (v.shape.size() != 3) fail(node, "the embedded instruction must stay [1, T, E]");
        break;
      case Kind::Image:
        if (v.shape.size() != 4) fail(node, "reshaping an image activation is supported only as a flatten to [1, K]");
        break;
    }
    if (v.kind == Kind::Vector && numel(node, v.shape) < 0) fail(node, "a vector of unknown length");
    set(node, 0, v);
  }

  void op_reshape(const onnx::NodeProto& node) {
    Value v = in(node, 0);
    std::vector<int64_t> target = known_ints(node, 1, "shape");
    const int64_t total = numel(node, v.shape);
    int64_t known_part = 1, unknown = -1;
    for (size_t k = 0; k < target.size(); ++k) {
      if (target[k] == 0) target[k] = k < v.shape.size() ? v.shape[k] : 1;
      if (target[k] == -1) {
        if (unknown >= 0) fail(node, "two -1 entries in the target shape");
        unknown = static_cast<int64_t>(k);
      } else if (!checked::mul(known_part, target[k], &known_part)) {
        fail(node, "the product of the target shape " + ir::shape_str(target) + " overflows int64");
      }
    }
    if (unknown >= 0 && total >= 0) target[unknown] = known_part ? total / known_part : 0;
    if (v.kind == Kind::Image) {
      if (numel(node, target) != total || target.size() != 2 || target[0] != 1)
        fail(node, "an image activation can only be reshaped to [1, C*H*W] (a flatten), not " + ir::shape_str(target));
      set(node, 0, flatten_image(v));
      return;
    }
    if (total >= 0 && numel(node, target) != total) fail(node, "reshape to " + ir::shape_str(target) + " changes the element count");
    v.shape = target;
    reshaped(node, v);
  }

  void op_flatten(const onnx::NodeProto& node) {
    const Value& v = in(node, 0);
    const int64_t axis = attr_int(node, "axis", 1);
    if (v.kind == Kind::Image) {
      if (axis != 1) fail(node, "Flatten of an image activation must use axis 1");
      set(node, 0, flatten_image(v));
      return;
    }
    if (v.kind == Kind::Vector) {
      Value out = v;
      out.shape = {1, numel(node, v.shape)};
      set(node, 0, out);
      return;
    }
    fail(node, "Flatten is supported on image activations and vectors");
  }

  // glider flattens HWC; ONNX flattens CHW. The vector remembers where each ONNX element
  // sits in glider's order, and the dense layer that reads it reorders its columns.
  Value flatten_image(const Value& v) {
    const int64_t c = v.shape[1], h = v.shape[2], w = v.shape[3];
    const std::string name = fresh("flatten");
    g_.nodes.push_back(ir::make_node(name, OpKind::Flatten, {v.g}));
    Value out;
    out.kind = Kind::Vector;
    out.g = name;
    out.shape = {1, c * h * w};
    out.perm.resize(static_cast<size_t>(c * h * w));
    for (int64_t ci = 0; ci < c; ++ci)
      for (int64_t y = 0; y < h; ++y)
        for (int64_t x = 0; x < w; ++x) out.perm[static_cast<size_t>((ci * h + y) * w + x)] = (y * w + x) * c + ci;
    if (c == 1 || h * w == 1) out.perm.clear();  // the orders agree
    return out;
  }

  void op_concat(const onnx::NodeProto& node) {
    std::vector<const Value*> parts;
    for (int k = 0; k < node.input_size(); ++k) parts.push_back(&in(node, k));
    bool all_vectors = true;
    for (const Value* p : parts) all_vectors = all_vectors && p->kind == Kind::Vector;
    if (!all_vectors) fail(node, "Concat is supported on constants and on [1, K] vectors (image features and the GRU state)");
    const int64_t axis = attr_int(node, "axis", 1);
    const size_t rank = parts[0]->shape.size();
    if (axis_of(node, axis, rank) != static_cast<int64_t>(rank) - 1) fail(node, "Concat of vectors must be on the last axis");
    const std::string name = fresh("concat");
    std::vector<std::string> inputs;
    Value out;
    out.kind = Kind::Vector;
    out.g = name;
    int64_t offset = 0;
    bool any_perm = false;
    for (const Value* p : parts) any_perm = any_perm || !p->perm.empty();
    for (const Value* p : parts) {
      inputs.push_back(p->g);
      const int64_t n = numel(node, p->shape);
      if (any_perm)
        for (int64_t k = 0; k < n; ++k) out.perm.push_back(offset + (p->perm.empty() ? k : p->perm[static_cast<size_t>(k)]));
      offset += n;
    }
    out.shape = {1, offset};
    g_.nodes.push_back(ir::make_node(name, OpKind::Concat, inputs));
    set(node, 0, out);
  }

  // A dense layer W x + b reading vector `x`; W is [N, K] in ONNX's element order.
  Value dense(const onnx::NodeProto& node, const Value& x, std::vector<float> w, int64_t n, int64_t k,
              std::vector<float> b) {
    if (x.kind != Kind::Vector) fail(node, "the dense layer's input must be a [1, K] vector");
    if (numel(node, x.shape) != k)
      fail(node, "the weight has " + std::to_string(k) + " columns, the input " + std::to_string(numel(node, x.shape)) + " elements");
    if (!x.perm.empty()) {  // reorder the columns to glider's flatten order
      std::vector<float> p(w.size());
      for (int64_t r = 0; r < n; ++r)
        for (int64_t c = 0; c < k; ++c) p[static_cast<size_t>(r * k + x.perm[static_cast<size_t>(c)])] = w[static_cast<size_t>(r * k + c)];
      w.swap(p);
    }
    const std::string name = fresh("dense");
    g_.constants[name + ".weight"] = ir::Tensor::from_f32({n, k}, std::move(w));
    g_.constants[name + ".bias"] = ir::Tensor::from_f32({n}, std::move(b));
    g_.nodes.push_back(ir::make_node(name, OpKind::Dense, {x.g, name + ".weight", name + ".bias"}));
    Value out;
    out.kind = Kind::Vector;
    out.g = name;
    out.shape = {1, n};
    return out;
  }

  void op_gemm(const onnx::NodeProto& node) {
    const Value& a = in(node, 0);
    const Value& bw = known(node, 1, "the weight B");
    if (attr_int(node, "transA", 0) != 0) fail(node, "transA = 1 is not supported");
    if (attr(node, "alpha") && attr(node, "alpha")->f() != 1.0f) fail(node, "alpha != 1 is not supported");
    if (attr(node, "beta") && attr(node, "beta")->f() != 1.0f) fail(node, "beta != 1 is not supported");
    if (bw.shape.size() != 2 || bw.is_int) fail(node, "the weight B must be a float matrix");
    const bool trans_b = attr_int(node, "transB", 0) != 0;
    const int64_t n = trans_b ? bw.shape[0] : bw.shape[1], k = trans_b ? bw.shape[1] : bw.shape[0];
    std::vector<float> w(static_cast<size_t>(n * k));
    for (int64_t r = 0; r < n; ++r)
      for (int64_t c = 0; c < k; ++c)
        w[static_cast<size_t>(r * k + c)] = trans_b ? bw.f[static_cast<size_t>(r * k + c)] : bw.f[static_cast<size_t>(c * n + r)];
    std::vector<float> b(static_cast<size_t>(n), 0.0f);
    if (has_input(node, 2)) {
      const Value& c = known(node, 2, "the bias C");
      if (numel(node, c.shape) != n) fail(node, "bias C must have " + std::to_string(n) + " elements (broadcasting is not supported)");
      b = c.f;
    }
    set(node, 0, dense(node, a, std::move(w), n, k, std::move(b)));
  }

  void op_matmul(const onnx::NodeProto& node) {
    const Value& a = in(node, 0);
    const Value& bw = known(node, 1, "the weight");
    if (bw.shape.size() != 2 || bw.is_int) fail(node, "MatMul is supported as vector x constant [K, N] matrix");
    const int64_t k = bw.shape[0], n = bw.shape[1];
    std::vector<float> w(static_cast<size_t>(n * k));
    for (int64_t r = 0; r < n; ++r)
      for (int64_t c = 0; c < k; ++c) w[static_cast<size_t>(r * k + c)] = bw.f[static_cast<size_t>(c * n + r)];
    Value out = dense(node, a, std::move(w), n, k, std::vector<float>(static_cast<size_t>(n), 0.0f));
    out.shape = a.shape;
    out.shape.back() = n;
    out.bias = out.g + ".bias";
    set(node, 0, out);
  }

  void op_add(const onnx::NodeProto& node) {
    const Value& a = in(node, 0);
    const Value& b = in(node, 1);
    const Value* vec = a.kind == Kind::Vector ? &a : (b.kind == Kind::Vector ? &b : nullptr);
    const Value* con = a.kind == Kind::Known ? &a : (b.kind == Kind::Known ? &b : nullptr);
    if (!vec || !con || vec->bias.empty() || g_.users(vec->g).size() > 0)
      fail(node, "Add is supported as the bias of a MatMul (MatMul + Add = a dense layer)");
    ir::Tensor& bias = g_.constants.at(vec->bias);
    if (numel(node, con->shape) != bias.size() || con->is_int) fail(node, "the bias must have " + std::to_string(bias.size()) + " float elements");
    for (size_t k = 0; k < bias.f32.size(); ++k) bias.f32[k] += con->f[k];
    Value out = *vec;
    out.bias.clear();
    set(node, 0, out);
  }

  void op_relu(const onnx::NodeProto& node) {
    Value v = in(node, 0);
    if (v.kind != Kind::Image && v.kind != Kind::Vector) fail(node, "Relu is supported on image activations and vectors");
    const std::string name = fresh("relu");
    g_.nodes.push_back(ir::make_node(name, OpKind::Relu, {v.g}));
    v.g = name;
    v.bias.clear();
    set(node, 0, v);
  }

  std::vector<int64_t> spatial_pads(const onnx::NodeProto& node) {
    const std::string auto_pad = attr_string(node, "auto_pad", "NOTSET");
    if (auto_pad != "NOTSET" && auto_pad != "VALID")
      fail(node, "auto_pad " + auto_pad + " is not supported (use explicit pads; PyTorch's exporter writes them)");
    std::vector<int64_t> pads = attr_ints(node, "pads", {0, 0, 0, 0});
    if (auto_pad == "VALID") pads = {0, 0, 0, 0};
    if (pads.size() != 4) fail(node, "pads must have 4 entries for a 2-D operator");
    for (int64_t p : pads) {
      if (p < 0) fail(node, "negative pads are not supported");
      if (p > kMaxSpatial) fail(node, "pad " + std::to_string(p) + " is above the limit of 65536");
    }
    return pads;  // ONNX [top, left, bottom, right] is glider's order
  }

  void check_unit(const onnx::NodeProto& node, const std::string& name) {
    for (int64_t d : attr_ints(node, name, {1, 1}))
      if (d != 1) fail(node, name + " other than 1 are not supported");
  }

  void op_conv(const onnx::NodeProto& node) {
    const Value& x = in(node, 0);
    if (x.kind != Kind::Image) fail(node, "Conv is supported on image activations [1, C, H, W]");
    const Value& w = known(node, 1, "the weight");
    if (w.shape.size() != 4 || w.is_int) fail(node, "the weight must be a float [Cout, Cin, Kh, Kw] tensor");
    if (attr_int(node, "group", 1) != 1) fail(node, "group = " + std::to_string(attr_int(node, "group", 1)) + " (grouped or depthwise convolution) is not supported");
    check_unit(node, "dilations");
    const int64_t co = w.shape[0], ci = w.shape[1], kh = w.shape[2], kw = w.shape[3];
    if (co < 1 || kh < 1 || kw < 1) fail(node, "the weight has an empty dimension");
    if (ci != x.shape[1]) fail(node, "the weight expects " + std::to_string(ci) + " input channels, the input has " + std::to_string(x.shape[1]));
    const std::vector<int64_t> ks = attr_ints(node, "kernel_shape", {kh, kw});
    if (ks != std::vector<int64_t>{kh, kw}) fail(node, "kernel_shape disagrees with the weight");
    const std::vector<int64_t> st = attr_ints(node, "strides", {1, 1});
    if (st.size() != 2 || st[0] < 1 || st[1] < 1) fail(node, "strides must be two positive integers");
    const std::vector<int64_t> pads = spatial_pads(node);
    std::vector<float> gw(w.f.size());  // [Cout, Cin, Kh, Kw] -> [Cout, Kh, Kw, Cin]
    for (int64_t o = 0; o < co; ++o)
      for (int64_t c = 0; c < ci; ++c)
        for (int64_t y = 0; y < kh; ++y)
          for (int64_t z = 0; z < kw; ++z)
            gw[static_cast<size_t>(((o * kh + y) * kw + z) * ci + c)] = w.f[static_cast<size_t>(((o * ci + c) * kh + y) * kw + z)];
    std::vector<float> b(static_cast<size_t>(co), 0.0f);
    if (has_input(node, 2)) {
      const Value& bv = known(node, 2, "the bias");
      if (numel(node, bv.shape) != co || bv.is_int) fail(node, "the bias must have " + std::to_string(co) + " float elements");
      b = bv.f;
    }
    const std::string name = fresh("conv");
    g_.constants[name + ".weight"] = ir::Tensor::from_f32({co, kh, kw, ci}, std::move(gw));
    g_.constants[name + ".bias"] = ir::Tensor::from_f32({co}, std::move(b));
    g_.nodes.push_back(ir::make_node(name, OpKind::Conv2d, {x.g, name + ".weight", name + ".bias"},
                                     {{"stride", {st[0], st[1]}}, {"pad", pads}}));
    Value out;
    out.kind = Kind::Image;
    out.g = name;
    const int64_t ho = (x.shape[2] + pads[0] + pads[2] - kh) / st[0] + 1, wo = (x.shape[3] + pads[1] + pads[3] - kw) / st[1] + 1;
    if (ho < 1 || wo < 1) fail(node, "the output would be empty");
    out.shape = {1, co, ho, wo};
    set(node, 0, out);
  }

  void op_maxpool(const onnx::NodeProto& node) {
    const Value& x = in(node, 0);
    if (x.kind != Kind::Image) fail(node, "MaxPool is supported on image activations");
    if (attr_int(node, "ceil_mode", 0) != 0) fail(node, "ceil_mode = 1 is not supported");
    if (attr_int(node, "storage_order", 0) != 0) fail(node, "storage_order = 1 is not supported");
    if (node.output_size() > 1 && !node.output(1).empty()) fail(node, "the Indices output is not supported");
    check_unit(node, "dilations");
    const std::vector<int64_t> k = attr_ints(node, "kernel_shape", {});
    if (k.size() != 2 || k[0] < 1 || k[1] < 1) fail(node, "kernel_shape must be two positive integers");
    const std::vector<int64_t> st = attr_ints(node, "strides", {1, 1});
    if (st.size() != 2 || st[0] < 1 || st[1] < 1) fail(node, "strides must be two positive integers");
    const std::vector<int64_t> pads = spatial_pads(node);
    const std::string name = fresh("pool");
    g_.nodes.push_back(ir::make_node(name, OpKind::MaxPool2d, {x.g}, {{"kernel", k}, {"stride", st}, {"pad", pads}}));
    Value out;
    out.kind = Kind::Image;
    out.g = name;
    const int64_t ho = (x.shape[2] + pads[0] + pads[2] - k[0]) / st[0] + 1, wo = (x.shape[3] + pads[1] + pads[3] - k[1]) / st[1] + 1;
    if (ho < 1 || wo < 1) fail(node, "the output would be empty");
    out.shape = {1, x.shape[1], ho, wo};
    set(node, 0, out);
  }

  void op_transpose(const onnx::NodeProto& node) {
    Value v = in(node, 0);
    std::vector<int64_t> perm = attr_ints(node, "perm", {});
    if (v.kind == Kind::Embedded) {
      if (perm != std::vector<int64_t>{1, 0, 2}) fail(node, "the embedded instruction can only swap its batch and time axes");
      v.time_major = !v.time_major;
      std::swap(v.shape[0], v.shape[1]);
      set(node, 0, v);
      return;
    }
    // Transposes that only move size-1 axes are reshapes.
    std::vector<int64_t> moved;
    for (int64_t p : perm)
      if (p < 0 || p >= static_cast<int64_t>(v.shape.size())) fail(node, "bad perm");
    for (int64_t p : perm)
      if (v.shape[static_cast<size_t>(p)] != 1) moved.push_back(p);
    if (!std::is_sorted(moved.begin(), moved.end()) || v.kind == Kind::Image)
      fail(node, "Transpose is supported on the embedded instruction and where it only moves size-1 axes");
    std::vector<int64_t> shape;
    for (int64_t p : perm) shape.push_back(v.shape[static_cast<size_t>(p)]);
    v.shape = shape;
    reshaped(node, v);
  }

  void op_slice(const onnx::NodeProto& node) {
    Value v = in(node, 0);
    const std::vector<int64_t> starts = known_ints(node, 1, "starts"), ends = known_ints(node, 2, "ends");
    std::vector<int64_t> axes, steps;
    if (has_input(node, 3)) axes = known_ints(node, 3, "axes");
    if (has_input(node, 4)) steps = known_ints(node, 4, "steps");
    if (axes.empty())
      for (size_t k = 0; k < starts.size(); ++k) axes.push_back(static_cast<int64_t>(k));
    if (v.kind == Kind::GruY && axes.size() == 1 && is_time_axis(v, axis_of(node, axes[0], v.shape.size())) &&
        (starts[0] == -1 || (v.shape[static_cast<size_t>(axis_of(node, axes[0], v.shape.size()))] > 0 &&
                             starts[0] == v.shape[static_cast<size_t>(axis_of(node, axes[0], v.shape.size()))] - 1)) &&
        (steps.empty() || steps[0] == 1)) {
      v.kind = Kind::GruYh;
      v.shape[static_cast<size_t>(axis_of(node, axes[0], v.shape.size()))] = 1;
      settle_state(node, v);
      return;
    }
    fail(node, "Slice is supported on constants and to take the GRU's last time step");
  }

  void op_gru(const onnx::NodeProto& node) {
    const Value& x = in(node, 0);
    if (x.kind != Kind::Embedded) fail(node, "the GRU's input must be the embedded instruction");
    const std::string dir = attr_string(node, "direction", "forward");
    if (dir != "forward") fail(node, "direction " + quote(dir) + " is not supported (bidirectional and reverse GRUs are not; glider runs one forward layer)");
    if (attr_int(node, "linear_before_reset", 0) != 1)
      fail(node, "linear_before_reset = 0 is not supported (PyTorch's nn.GRU exports 1, which glider implements)");
    if (attr(node, "clip")) fail(node, "clip is not supported");
    const std::vector<std::string> acts = [&] {
      std::vector<std::string> a;
      if (const auto* p = attr(node, "activations"))
        for (const auto& s : p->strings()) a.push_back(s);
      return a;
    }();
    if (!acts.empty() && acts != std::vector<std::string>{"Sigmoid", "Tanh"})
      fail(node, "activations other than Sigmoid, Tanh are not supported");
    const int64_t layout = attr_int(node, "layout", 0);
    if ((layout == 0) != x.time_major)
      fail(node, "the input's layout does not match the GRU's layout attribute (time-major input needs layout 0)");
    const Value& w = known(node, 1, "W");
    const Value& r = known(node, 2, "R");
    if (w.shape.size() != 3 || w.shape[0] != 1 || r.shape.size() != 3 || r.shape[0] != 1)
      fail(node, "W and R must be [1, 3H, E] and [1, 3H, H] (one direction)");
    const int64_t h = r.shape[2], e = w.shape[2];
    if (w.shape[1] != 3 * h || r.shape[1] != 3 * h) fail(node, "W and R must have 3H rows");
    if (attr_int(node, "hidden_size", h) != h) fail(node, "hidden_size disagrees with R");
    if (e != x.shape[2]) fail(node, "W expects inputs of width " + std::to_string(e) + ", the embedding gives " + std::to_string(x.shape[2]));
    std::vector<float> b(static_cast<size_t>(6 * h), 0.0f);
    if (has_input(node, 3)) {
      const Value& bv = known(node, 3, "B");
      if (numel(node, bv.shape) != 6 * h) fail(node, "B must be [1, 6H]");
      b = bv.f;
    }
    if (has_input(node, 4)) fail(node, "sequence_lens is not supported (the instruction is one unpadded sequence)");
    if (has_input(node, 5)) {
      const Value& h0 = in(node, 5);
      if (h0.kind != Kind::Known) fail(node, "initial_h must be a constant zero state");
      for (float v : h0.f)
        if (v != 0.0f) fail(node, "initial_h must be zero (glider's GRU starts from h0 = 0)");
    }
    // ONNX orders the gates z, r, h; glider (PyTorch) r, z, n.
    auto reorder = [h](const std::vector<float>& src, int64_t cols, int64_t offset) {
      std::vector<float> out(static_cast<size_t>(3 * h * cols));
      const int64_t from[3] = {1, 0, 2};  // glider gate g comes from ONNX block from[g]
      for (int gate = 0; gate < 3; ++gate)
        std::copy_n(src.begin() + offset + from[gate] * h * cols, h * cols, out.begin() + gate * h * cols);
      return out;
    };
    const std::string name = fresh("gru");
    g_.constants[name + ".w_ih"] = ir::Tensor::from_f32({3 * h, e}, reorder(w.f, e, 0));
    g_.constants[name + ".w_hh"] = ir::Tensor::from_f32({3 * h, h}, reorder(r.f, h, 0));
    g_.constants[name + ".b_ih"] = ir::Tensor::from_f32({3 * h}, reorder(b, 1, 0));
    g_.constants[name + ".b_hh"] = ir::Tensor::from_f32({3 * h}, reorder(b, 1, 3 * h));
    g_.nodes.push_back(ir::make_node(name, OpKind::Gru, {x.g, name + ".w_ih", name + ".w_hh", name + ".b_ih", name + ".b_hh"}));
    Value y;
    y.kind = Kind::GruY;
    y.g = name;
    y.shape = {x.time_major ? x.shape[0] : x.shape[1], 1, 1, h};
    Value yh;
    yh.kind = Kind::GruYh;
    yh.g = name;
    yh.shape = {1, 1, h};
    set(node, 0, y);
    set(node, 1, yh);
  }

  // The pad id of a static-length token input: glider.pad_id, else a vocabulary word
  // that names padding (<pad>, [pad], pad, <PAD>, ...).
  int32_t pad_id_for(const std::string& input, int64_t t) const {
    if (pad_id_ >= 0) {
      if (!g_.vocabulary.empty() && pad_id_ >= static_cast<int64_t>(g_.vocabulary.size()))
        user_error(path_ + ": glider.pad_id " + std::to_string(pad_id_) + " is not a word id of the " +
                   std::to_string(g_.vocabulary.size()) + "-word vocabulary");
      return static_cast<int32_t>(pad_id_);
    }
    for (size_t k = 0; k < g_.vocabulary.size(); ++k) {
      std::string w;
      for (char ch : g_.vocabulary[k])
        if (std::isalnum(static_cast<unsigned char>(ch))) w += static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
      if (w == "pad" || w == "padding") return static_cast<int32_t>(k);
    }
    user_error(path_ + ": the token input " + quote(input) + " has a static length of " + std::to_string(t) +
               ", so the model was exported for instructions padded to " + std::to_string(t) +
               " tokens, but no pad id is given: add metadata_props key glider.pad_id (the word id padding "
               "used in training, e.g. 0) or a vocabulary word \"<pad>\" (docs/onnx.md, \"Padded exports\")");
  }

  // After the nodes: what the metadata must give, with defaults for what glider can infer.
  void finish_metadata() {
    if (g_.actions.empty()) {
      const Value* logits = nullptr;
      for (const auto& vo : model_.graph().output())
        if (vo.name() != "value" && values_.count(vo.name())) {
          logits = &values_.at(vo.name());
          break;
        }
      const int64_t n = logits && logits->shape.size() == 2 ? logits->shape[1] : 0;
      if (n > kMaxActions)
        user_error(path_ + ": the action logits have " + std::to_string(n) + " entries, above the limit of " +
                   std::to_string(kMaxActions) + " actions");
      for (int64_t k = 0; k < n; ++k) g_.actions.push_back("a" + std::to_string(k));
      notes_.push_back("no glider.actions: the " + std::to_string(n) + " actions are named a0..a" + std::to_string(n - 1) +
                       " in logit order");
    }
    if (g_.vocabulary.empty() || g_.instructions.empty()) {
      nlohmann::ordered_json side;
      std::vector<std::string> words;
      for (int64_t k = 0; k < embedding_rows_; ++k) words.push_back(k == 0 ? "<unk>" : "word" + std::to_string(k));
      side["vocabulary"] = words;
      side["instructions"] = {"an instruction of vocabulary words", "one per deployed instruction"};
      side["actions"] = g_.actions;
      side["image_scale"] = image_scale_;
      if (const ir::Input* t = g_.find_input_of_kind(ir::InputKind::Tokens); t && t->pad_id >= 0) side["pad_id"] = t->pad_id;
      user_error(path_ + ": no " + std::string(g_.vocabulary.empty() ? "vocabulary" : "instructions") +
                 " for the policy: add metadata_props keys glider.vocabulary and glider.instructions (JSON arrays of "
                 "strings; tools/glider_export.py writes them) or a side file " + side_ + " (docs/onnx.md). "
                 "Filled in with what glider could infer (the embedding has " + std::to_string(embedding_rows_) +
                 " rows: one word per row, in id order):\n" + side.dump(2));
    }
    for (const auto& [name, rows] : embeddings_)
      if (rows != static_cast<int64_t>(g_.vocabulary.size()))
        user_error(path_ + ": node " + name + ": the embedding has " + std::to_string(rows) + " rows but the vocabulary " +
                   std::to_string(g_.vocabulary.size()) + " words");
    if (const ir::Input* t = g_.find_input_of_kind(ir::InputKind::Tokens); t && t->pad_id >= static_cast<int64_t>(g_.vocabulary.size()))
      user_error(path_ + ": glider.pad_id " + std::to_string(t->pad_id) + " is not a word id of the " +
                 std::to_string(g_.vocabulary.size()) + "-word vocabulary");
  }

 public:
  std::vector<std::string> notes_;
  std::string calibration_;

 private:
  std::string path_;
  const onnx::ModelProto& model_;
  ir::Graph g_;
  std::map<std::string, Value> values_;
  std::map<std::string, int> counters_;
  int64_t opset_ = 0;
  float image_scale_ = 1.0f / 255.0f;
  int64_t pad_id_ = -1, max_tokens_ = -1;
  int64_t embedding_rows_ = 0;
  std::vector<std::pair<std::string, int64_t>> embeddings_;  // node label, rows: checked once the vocabulary is final
  std::string side_;
  int images_ = 0, tokens_ = 0;
  int index_ = 0;
  int64_t folded_elements_ = 0;  // produced by fold_node so far (kMaxFoldedTotal)
};

}  // namespace

ir::Graph read_onnx(const std::string& path, ModelInfo* info) { return parse_onnx(read_file(path, kMaxFileBytes), path, info); }

ir::Graph parse_onnx(const std::vector<uint8_t>& bytes, const std::string& path, ModelInfo* info) {
  if (bytes.size() > kMaxFileBytes) user_error(path + ": larger than the " + std::to_string(kMaxFileBytes >> 20) + " MiB an ONNX model may be");
  onnx::ModelProto model;
  google::protobuf::io::CodedInputStream stream(bytes.data(), static_cast<int>(bytes.size()));
  stream.SetTotalBytesLimit(static_cast<int>(std::min<uint64_t>(bytes.size() + 1, INT32_MAX)));
  if (!model.ParseFromCodedStream(&stream) || !model.has_graph())
    user_error(path + ": not a readable ONNX model (protobuf parse failed)");
  Importer importer(path, model);
  ir::Graph g = importer.run();
  if (info) {
    info->notes = importer.notes_;
    info->calibration.clear();
    namespace fs = std::filesystem;
    const fs::path dir = fs::path(path).parent_path();
    const fs::path beside = fs::path(path).replace_extension(".calibration.npy");
    if (!importer.calibration_.empty()) {
      const std::string& c = importer.calibration_;
      if (c.find("..") != std::string::npos || c[0] == '/')
        user_error(path + ": glider.calibration " + quote(c) + " must be a file name relative to the model's folder, without '..'");
      info->calibration = (dir / c).string();
      if (!fs::exists(info->calibration))
        user_error(path + ": glider.calibration names " + info->calibration + ", which does not exist");
    } else if (fs::exists(beside)) {
      info->calibration = beside.string();
    }
  }
  return g;
}

}  // namespace glider::frontend
