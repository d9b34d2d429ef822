#include "fuzz/const_graph_gen.h"

#include <onnx/onnx_pb.h>

#include <cstring>
#include <limits>

#include "frontend/onnx/onnx_import.h"
#include "ir/support.h"

namespace glider::fuzz {

uint64_t Choices::below(uint64_t n) { return n <= 1 ? 0 : bits() % n; }

uint64_t Choices::bits() {
  if (!from_bytes_) return rng_();
  uint64_t v = 0;
  for (int k = 0; k < 8 && pos_ < size_; ++k) v = v << 8 | data_[pos_++];
  return v;
}

namespace {

using T = onnx::TensorProto;
constexpr int64_t kMin = std::numeric_limits<int64_t>::min(), kMax = std::numeric_limits<int64_t>::max();

// The values an overflow hides behind, and a few ordinary ones.
const int64_t kEdgeInts[] = {0, 1, -1, 2, -2, 3, 7, INT32_MIN, INT32_MAX, int64_t{1} << 31, -(int64_t{1} << 31) - 1,
                             int64_t{1} << 32, int64_t{1} << 62, kMax, kMax - 1, kMin, kMin + 1, int64_t{1} << 24};
const int64_t kEdgeDims[] = {0, 1, 2, 3, -1, -2, int64_t{1} << 12, int64_t{1} << 31, int64_t{1} << 62, kMax, kMin};
const float kEdgeFloats[] = {0.0f, 1.0f, -1.0f, 0.5f, 2.5f, -7.75f, 2147483648.0f, -2147483904.0f,
                             9.2233720e18f, -9.2233720e18f, 3.0e38f, -3.0e38f, 1e-38f};
const int kCastTargets[] = {T::FLOAT, T::DOUBLE, T::INT64, T::INT32, T::INT16, T::INT8, T::UINT8,
                            T::UINT16, T::UINT32, T::UINT64, T::BOOL, 999};

enum class Type { I64, I32, F32 };

struct PoolValue {
  std::string name;
  Type type;
};

class Builder {
 public:
  Builder(onnx::GraphProto& graph, Choices& c) : g_(graph), c_(c) {}

  // A fresh initializer of `type` holding edge values, rank 0..2.
  const PoolValue& constant(Type type, bool as_shape = false) {
    T* t = g_.add_initializer();
    const std::string name = "fz_c" + std::to_string(counter_++);
    t->set_name(name);
    std::vector<int64_t> dims;
    const uint64_t shape_kind = as_shape ? 1 + c_.below(2) : c_.below(5);
    if (shape_kind == 1) dims = {static_cast<int64_t>(1 + c_.below(3))};
    if (shape_kind == 2) dims = {static_cast<int64_t>(1 + c_.below(3))};
    if (shape_kind == 3) dims = {2, 2};
    if (shape_kind == 4) dims = {1, 2};
    int64_t n = 1;
    for (int64_t d : dims) {
      t->add_dims(d);
      n *= d;
    }
    t->set_data_type(type == Type::I64 ? T::INT64 : type == Type::I32 ? T::INT32 : T::FLOAT);
    const bool raw = c_.below(2) == 0;
    std::string bytes;
    for (int64_t k = 0; k < n; ++k) {
      if (type == Type::F32) {
        const float v = kEdgeFloats[c_.below(std::size(kEdgeFloats))];
        if (raw) bytes.append(reinterpret_cast<const char*>(&v), 4);
        else t->add_float_data(v);
      } else {
        const int64_t v = as_shape ? kEdgeDims[c_.below(std::size(kEdgeDims))] : edge_int();
        if (type == Type::I64) {
          if (raw) bytes.append(reinterpret_cast<const char*>(&v), 8);
          else t->add_int64_data(v);
        } else {
          const int32_t w = static_cast<int32_t>(static_cast<uint32_t>(v));  // int32: the low half
          if (raw) bytes.append(reinterpret_cast<const char*>(&w), 4);
          else t->add_int32_data(w);
        }
      }
    }
    if (raw) t->set_raw_data(bytes);
    pool_.push_back({name, type});
    return pool_.back();
  }

  // An earlier value of `type` or a new constant.
  std::string value(Type type) {
    std::vector<size_t> same;
    for (size_t k = 0; k < pool_.size(); ++k)
      if (pool_[k].type == type) same.push_back(k);
    if (same.empty() || c_.below(3) == 0) return constant(type).name;
    return pool_[same[c_.below(same.size())]].name;
  }
  std::string shape_value() { return c_.below(4) == 0 ? value(Type::I64) : constant(Type::I64, true).name; }
  Type any_type() { return static_cast<Type>(c_.below(3)); }
  int64_t edge_int() { return c_.below(4) == 0 ? static_cast<int64_t>(c_.bits()) : kEdgeInts[c_.below(std::size(kEdgeInts))]; }
  int64_t small_axis() {
    static const int64_t kAxes[] = {0, 1, -1, 2, -2, 5, kMax, kMin};
    return kAxes[c_.below(std::size(kAxes))];
  }

  // One node of a random op of the evaluator's table; returns its description.
  std::string node() {
    onnx::NodeProto n;
    const std::string out = "fz_n" + std::to_string(counter_++);
    std::vector<std::string> in;
    Type out_type = Type::I64;
    static const char* const kOps[] = {"Add",   "Sub",     "Mul",   "Div",       "Neg",       "Equal",
                                       "Less",  "Greater", "Not",   "Cast",      "Range",     "Reshape",
                                       "Expand", "Tile",   "ConstantOfShape", "Gather", "Slice", "Squeeze",
                                       "Unsqueeze", "Concat", "Transpose", "Where", "Identity"};
    const std::string op = kOps[c_.below(std::size(kOps))];
    n.set_op_type(op);
    n.set_name("fz/" + op + std::to_string(counter_));
    if (op == "Add" || op == "Sub" || op == "Mul" || op == "Div") {
      out_type = any_type();
      in = {value(out_type), value(out_type)};
    } else if (op == "Neg" || op == "Identity") {
      out_type = any_type();
      in = {value(out_type)};
    } else if (op == "Equal" || op == "Less" || op == "Greater") {
      const Type t = any_type();
      in = {value(t), value(t)};
    } else if (op == "Not") {
      in = {value(Type::I64)};
    } else if (op == "Cast") {
      in = {value(any_type())};
      const int to = kCastTargets[c_.below(std::size(kCastTargets))];
      int_attr(n, "to", to);
      out_type = to == T::FLOAT || to == T::DOUBLE ? Type::F32 : to == T::INT32 ? Type::I32 : Type::I64;
    } else if (op == "Range") {
      out_type = any_type();
      in = {scalar(out_type), scalar(out_type), scalar(out_type)};
    } else if (op == "Reshape" || op == "Expand" || op == "Tile") {
      out_type = any_type();
      in = {value(out_type), shape_value()};
    } else if (op == "ConstantOfShape") {
      in = {shape_value()};
      auto* a = n.add_attribute();
      a->set_name("value");
      a->set_type(onnx::AttributeProto::TENSOR);
      T* t = a->mutable_t();
      t->add_dims(1);
      if (c_.below(2) == 0) {
        t->set_data_type(T::INT64);
        t->add_int64_data(edge_int());
      } else {
        t->set_data_type(T::FLOAT);
        t->add_float_data(kEdgeFloats[c_.below(std::size(kEdgeFloats))]);
        out_type = Type::F32;
      }
    } else if (op == "Gather") {
      out_type = any_type();
      in = {value(out_type), value(Type::I64)};
      int_attr(n, "axis", small_axis());
    } else if (op == "Slice") {
      out_type = any_type();
      in = {value(out_type), value(Type::I64), value(Type::I64)};
      if (c_.below(2)) in.push_back(value(Type::I64));
      if (in.size() == 4 && c_.below(2)) in.push_back(value(Type::I64));
    } else if (op == "Squeeze" || op == "Unsqueeze") {
      out_type = any_type();
      in = {value(out_type), value(Type::I64)};
    } else if (op == "Concat") {
      out_type = any_type();
      in = {value(out_type), value(out_type)};
      if (c_.below(2)) in.push_back(value(out_type));
      int_attr(n, "axis", small_axis());
    } else if (op == "Transpose") {
      out_type = any_type();
      in = {value(out_type)};
      if (c_.below(2)) {
        auto* a = n.add_attribute();
        a->set_name("perm");
        a->set_type(onnx::AttributeProto::INTS);
        const uint64_t rank = c_.below(4);
        for (uint64_t k = 0; k < rank; ++k) a->add_ints(c_.below(3) == 0 ? small_axis() : static_cast<int64_t>(rank - 1 - k));
      }
    } else {  // Where
      out_type = any_type();
      in = {value(Type::I64), value(out_type), value(out_type)};
    }
    for (const std::string& i : in) n.add_input(i);
    n.add_output(out);
    nodes_.push_back(n);
    pool_.push_back({out, out_type});
    std::string text = op + "(";
    for (size_t k = 0; k < in.size(); ++k) text += (k ? ", " : "") + in[k];
    return text + ") -> " + out;
  }

  // Puts the built nodes in front of the graph's own.
  void finish() {
    google::protobuf::RepeatedPtrField<onnx::NodeProto> rest;
    rest.Swap(g_.mutable_node());
    for (onnx::NodeProto& n : nodes_) *g_.add_node() = std::move(n);
    for (onnx::NodeProto& n : rest) *g_.add_node() = std::move(n);
  }

 private:
  std::string scalar(Type type) {
    T* t = g_.add_initializer();
    const std::string name = "fz_c" + std::to_string(counter_++);
    t->set_name(name);
    if (type == Type::F32) {
      t->set_data_type(T::FLOAT);
      t->add_float_data(kEdgeFloats[c_.below(std::size(kEdgeFloats))]);
    } else if (type == Type::I32) {
      t->set_data_type(T::INT32);
      t->add_int32_data(static_cast<int32_t>(static_cast<uint32_t>(edge_int())));
    } else {
      t->set_data_type(T::INT64);
      t->add_int64_data(edge_int());
    }
    pool_.push_back({name, type});
    return name;
  }
  static void int_attr(onnx::NodeProto& n, const char* name, int64_t v) {
    auto* a = n.add_attribute();
    a->set_name(name);
    a->set_type(onnx::AttributeProto::INT);
    a->set_i(v);
  }

  onnx::GraphProto& g_;
  Choices& c_;
  std::vector<PoolValue> pool_;
  std::vector<onnx::NodeProto> nodes_;
  int counter_ = 0;
};

}  // namespace

Injected inject_constant_nodes(onnx::ModelProto& model, Choices& choices, int max_nodes) {
  Injected what;
  Builder b(*model.mutable_graph(), choices);
  const int count = 1 + static_cast<int>(choices.below(static_cast<uint64_t>(max_nodes)));
  for (int k = 0; k < count; ++k) what.nodes.push_back(b.node());
  b.finish();
  return what;
}

const onnx::ModelProto& base_policy() {
  static const onnx::ModelProto model = [] {
    const std::string path = std::string(GLIDER_SOURCE_DIR) + "/tests/onnx/maxtokens_timemajor_ylast_op14.onnx";
    const std::vector<uint8_t> bytes = read_file(path, 1 << 20);
    onnx::ModelProto m;
    if (!m.ParseFromArray(bytes.data(), static_cast<int>(bytes.size()))) internal_error(__FILE__, __LINE__, "cannot parse " + path);
    return m;
  }();
  return model;
}

bool import_with_injected_constants(Choices& choices, Injected* what, std::string* error) {
  onnx::ModelProto model = base_policy();
  Injected injected = inject_constant_nodes(model, choices, 6);
  if (what) *what = injected;
  std::string bytes;
  model.SerializeToString(&bytes);
  try {
    frontend::parse_onnx(std::vector<uint8_t>(bytes.begin(), bytes.end()), "/nonexistent/const_graph.onnx");
    return true;
  } catch (const UserError& e) {
    // a refused constant: the right answer for much of what the generator builds
    if (error) *error = e.what();
    return false;
  }
}

}  // namespace glider::fuzz
