#include "ir/printer.h"

#include <charconv>
#include <sstream>

#include "ir/ops.h"
#include "ir/support.h"

namespace glider::ir {

std::string format_float(float value) {
  char buf[32];
  const auto res = std::to_chars(buf, buf + sizeof buf, value);
  return std::string(buf, res.ptr);
}

namespace {

std::string type_text(DType dtype, const Shape& shape) { return std::string(dtype_name(dtype)) + shape_str(shape); }

std::string constant_data(const Tensor& t, const PrintOptions& options) {
  if (t.elided || t.size() > options.inline_limit) {
    return "elided " + quote("fnv1a64:" + hex64(t.elided ? 0 : fnv1a64(t.raw(), t.byte_size())));
  }
  std::string s = "[";
  for (int64_t i = 0; i < t.size(); ++i) {
    if (i) s += ", ";
    const auto k = static_cast<size_t>(i);
    switch (t.dtype) {
      case DType::F32: s += format_float(t.f32[k]); break;
      case DType::I32: s += std::to_string(t.i32[k]); break;
      case DType::I8: s += std::to_string(t.i8[k]); break;
      case DType::U8: s += std::to_string(t.u8[k]); break;
    }
  }
  return s + "]";
}

std::string int_list(const std::vector<int32_t>& v) {
  std::string s = "[";
  for (size_t i = 0; i < v.size(); ++i) s += (i ? "," : "") + std::to_string(v[i]);
  return s + "]";
}

std::string quant_text(const QuantInfo& q) {
  std::string s = " quant(scale=" + format_float(q.scale) + ", zp=" + std::to_string(q.zero_point);
  if (!q.multiplier.empty()) s += ", multiplier=" + int_list(q.multiplier) + ", shift=" + int_list(q.shift);
  return s + ")";
}

}  // namespace

std::string print_graph(const Graph& graph, const PrintOptions& options) {
  std::ostringstream os;
  os << "graph " << quote(graph.name) << "\n";
  for (const Input& in : graph.inputs) {
    os << "input " << in.name << " : " << type_text(in.dtype, in.shape) << " " << input_kind_name(in.kind);
    if (in.kind == InputKind::Image) os << " scale=" << format_float(in.scale);
    if (in.kind == InputKind::Tokens && in.pad_id >= 0) os << " pad_id=" << in.pad_id;
    if (in.quant) os << quant_text(*in.quant);
    os << "\n";
  }
  if (!graph.vocabulary.empty()) {
    os << "vocabulary";
    for (const std::string& w : graph.vocabulary) os << " " << quote(w);
    os << "\n";
  }
  for (const std::string& text : graph.instructions) os << "instruction " << quote(text) << "\n";
  for (const std::string& a : graph.actions) os << "action " << quote(a) << "\n";
  for (const auto& [name, t] : graph.constants) {
    os << "const " << name << " : " << type_text(t.dtype, t.shape);
    if (!t.scales.empty()) {
      os << " scales=[";
      for (size_t i = 0; i < t.scales.size(); ++i) os << (i ? ", " : "") << format_float(t.scales[i]);
      os << "]";
    }
    os << " = " << constant_data(t, options) << "\n";
  }
  for (const Node& node : graph.nodes) {
    os << node.name << " = " << op_name(node.op) << "(";
    for (size_t i = 0; i < node.inputs.size(); ++i) os << (i ? ", " : "") << node.inputs[i];
    os << ")";
    if (!node.attrs.empty()) {
      os << " {";
      bool first = true;
      for (const auto& [key, values] : node.attrs) {
        os << (first ? "" : ", ") << key << "=[";
        for (size_t i = 0; i < values.size(); ++i) os << (i ? "," : "") << values[i];
        os << "]";
        first = false;
      }
      os << "}";
    }
    os << " : " << type_text(node.dtype, node.shape);
    if (node.quant) os << quant_text(*node.quant);
    os << "\n";
  }
  for (const Output& out : graph.outputs) os << "output " << out.name << " " << out.role << "\n";
  return os.str();
}

}  // namespace glider::ir
