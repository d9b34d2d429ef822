#include "ir/analysis.h"

#include <algorithm>
#include <cstdio>
#include <map>
#include <set>

#include "ir/ops.h"

namespace glider::ir {

namespace {

enum Source : unsigned { kImage = 1, kText = 2 };

// Which kinds of graph input each value depends on.
std::map<std::string, unsigned> sources(const Graph& g) {
  std::map<std::string, unsigned> src;
  for (const Input& in : g.inputs) src[in.name] = in.kind == InputKind::Image ? kImage : kText;
  for (const Node& n : g.nodes) {
    unsigned s = 0;
    for (const std::string& in : n.inputs) {
      auto it = src.find(in);
      if (it != src.end()) s |= it->second;
    }
    src[n.name] = s;
  }
  return src;
}

std::string with_commas(int64_t v) {
  std::string s = std::to_string(v);
  for (int i = static_cast<int>(s.size()) - 3; i > (s[0] == '-' ? 1 : 0); i -= 3) s.insert(static_cast<size_t>(i), ",");
  return s;
}

}  // namespace

GraphStats analyze(const Graph& g) {
  GraphStats st;
  st.seq_len = 1;
  for (const std::string& text : g.instructions) {
    int64_t words = 0;
    bool in_word = false;
    for (char c : text) {
      const bool space = c == ' ' || c == '\t' || c == '\n';
      words += !space && !in_word;
      in_word = !space;
    }
    st.seq_len = std::max(st.seq_len, words);
  }
  // A padded model's GRU runs over all T tokens, whatever the instruction.
  if (const Input* t = g.find_input_of_kind(InputKind::Tokens); t && t->shape.size() == 1 && t->shape[0] != kDynamic)
    st.seq_len = t->shape[0];
  const auto src = sources(g);
  for (const Node& n : g.nodes) {
    LayerStats l;
    l.name = n.name;
    l.op = n.op;
    l.shape = n.shape;
    std::vector<ValueType> types;
    for (const std::string& in : n.inputs) {
      types.push_back(*value_type(g, in));
      if (const Tensor* t = g.find_constant(in)) {
        l.params += t->size();
        l.weight_bytes += static_cast<int64_t>(t->byte_size());
      }
    }
    const ValueType out{n.dtype, n.shape};
    l.macs = op_info(n.op).macs(n, types, out, st.seq_len);
    Shape concrete = n.shape;
    for (int64_t& d : concrete) d = d == kDynamic ? st.seq_len : d;
    l.activation_bytes = num_elements(concrete) * static_cast<int64_t>(dtype_size(n.dtype));
    if (src.at(n.name) == kText) {
      l.text_macs = l.macs;
    } else if (n.op == OpKind::Dense) {
      // A dense layer over concat(image, text) spends N * width(text part) MACs on text.
      if (const Node* cat = g.find_node(n.inputs[0]); cat && cat->op == OpKind::Concat) {
        for (const std::string& in : cat->inputs) {
          if (src.count(in) && src.at(in) == kText) l.text_macs += n.shape[0] * num_elements(value_type(g, in)->shape);
        }
      }
    }
    st.params += l.params;
    st.macs += l.macs;
    st.text_macs += l.text_macs;
    st.weight_bytes += l.weight_bytes;
    st.activation_bytes += l.activation_bytes;
    st.layers.push_back(std::move(l));
  }
  return st;
}

std::string format_stats(const GraphStats& st) {
  std::string out;
  char line[256];
  std::snprintf(line, sizeof line, "%-16s %-16s %-16s %12s %14s %14s %12s %14s\n", "layer", "op", "output", "params",
                "MACs", "text MACs", "weight B", "activation B");
  out += line;
  for (const LayerStats& l : st.layers) {
    std::snprintf(line, sizeof line, "%-16s %-16s %-16s %12s %14s %14s %12s %14s\n", l.name.c_str(), op_name(l.op),
                  shape_str(l.shape).c_str(), with_commas(l.params).c_str(), with_commas(l.macs).c_str(),
                  with_commas(l.text_macs).c_str(), with_commas(l.weight_bytes).c_str(),
                  with_commas(l.activation_bytes).c_str());
    out += line;
  }
  std::snprintf(line, sizeof line, "%-16s %-16s %-16s %12s %14s %14s %12s %14s\n", "total", "", "",
                with_commas(st.params).c_str(), with_commas(st.macs).c_str(), with_commas(st.text_macs).c_str(),
                with_commas(st.weight_bytes).c_str(), with_commas(st.activation_bytes).c_str());
  out += line;
  return out;
}

}  // namespace glider::ir
