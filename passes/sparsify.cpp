#include "passes/sparsify.h"

#include <suitesparse/cs.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <numeric>
#include <set>
#include <sstream>

#include "ir/ops.h"
#include "ir/support.h"

namespace glider::passes {
namespace {

struct CsFree {
  void operator()(cs_di* m) const { cs_di_spfree(m); }
};
using CsPtr = std::unique_ptr<cs_di, CsFree>;

bool is_fc(const ir::Node& n) { return ir::op_traits(n.op).tiled == ir::TiledKind::Dense; }

// The weight entries to keep: the `keep` largest magnitudes, ties by position.
std::vector<uint8_t> keep_mask(const std::vector<float>& w, int64_t keep) {
  std::vector<int64_t> order(w.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&w](int64_t a, int64_t b) { return std::fabs(w[a]) > std::fabs(w[b]); });
  std::vector<uint8_t> mask(w.size(), 0);
  for (int64_t i = 0; i < keep; ++i) mask[static_cast<size_t>(order[static_cast<size_t>(i)])] = 1;
  return mask;
}

// W [N, K] as the compressed columns of W^T (= compressed rows of W), sorted, checked.
CsPtr rows_of(const std::vector<double>& values, int64_t n, int64_t k, const std::string& name) {
  int64_t nz = 0;
  for (double v : values) nz += v != 0.0;
  CsPtr t(cs_di_spalloc(static_cast<int>(k), static_cast<int>(n), static_cast<int>(std::max<int64_t>(1, nz)), 1, 1));
  if (!t) internal_error(__FILE__, __LINE__, "sparsify: CXSparse could not allocate " + name);
  for (int64_t r = 0; r < n; ++r)
    for (int64_t c = 0; c < k; ++c) {
      const double v = values[static_cast<size_t>(r * k + c)];
      if (v != 0.0 && !cs_di_entry(t.get(), static_cast<int>(c), static_cast<int>(r), v))
        internal_error(__FILE__, __LINE__, "sparsify: cs_entry failed for " + name);
    }
  CsPtr a(cs_di_compress(t.get()));
  if (!a || !cs_di_dupl(a.get())) internal_error(__FILE__, __LINE__, "sparsify: cs_compress/cs_dupl failed for " + name);
  cs_di_dropzeros(a.get());
  CsPtr at(cs_di_transpose(a.get(), 1));  // a double transpose sorts each column's entries
  CsPtr sorted(at ? cs_di_transpose(at.get(), 1) : nullptr);
  if (!sorted) internal_error(__FILE__, __LINE__, "sparsify: cs_transpose failed for " + name);
  if (sorted->p[n] != nz)
    internal_error(__FILE__, __LINE__, "sparsify: " + name + ": " + std::to_string(nz) + " nonzeros in, " +
                                           std::to_string(sorted->p[n]) + " after compression");
  return sorted;
}

}  // namespace

SparsifyOptions parse_fc_density(const std::string& text) {
  SparsifyOptions o;
  auto number = [&](const std::string& s) {
    size_t used = 0;
    double d = -1;
    try {
      d = std::stod(s, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != s.size() || !(d > 0.0 && d <= 1.0))
      user_error("--fc-density " + quote(text) + ": a density is a number in (0, 1], e.g. 0.25 or fc1=0.25,dense2=0.5");
    return d;
  };
  if (text.find('=') == std::string::npos) {
    o.density = number(text);
    return o;
  }
  std::stringstream ss(text);
  for (std::string item; std::getline(ss, item, ',');) {
    const size_t eq = item.find('=');
    if (eq == std::string::npos || eq == 0) user_error("--fc-density " + quote(text) + ": expected LAYER=DENSITY pairs");
    o.layers[item.substr(0, eq)] = number(item.substr(eq + 1));
  }
  return o;
}

ir::Graph sparsify(const ir::Graph& graph, const SparsifyOptions& options, std::string* why_not) {
  auto skip = [&](const std::string& why) {
    if (why_not) *why_not = why;
    return graph;
  };
  if (options.density >= 1.0 && options.layers.empty()) return skip("no --fc-density given");
  if (ir::is_quantized(graph)) user_error("sparsify runs on float graphs, before quantize");
  for (const auto& [name, d] : options.layers) {
    const ir::Node* n = graph.find_node(name);
    if (!n || !is_fc(*n)) user_error("--fc-density names " + quote(name) + ", which is not a dense layer of " + graph.name);
  }
  std::set<std::string> outputs;
  for (const ir::Output& o : graph.outputs) outputs.insert(o.name);
  ir::Graph g = graph;
  bool changed = false;
  for (ir::Node& n : g.nodes) {
    if (!is_fc(n)) continue;
    double density = options.density;
    if (const auto it = options.layers.find(n.name); it != options.layers.end()) density = it->second;
    else if (outputs.count(n.name)) continue;  // heads stay dense unless named
    if (density >= 1.0) continue;
    ir::Tensor& w = g.constants.at(n.inputs[1]);
    const int64_t rows = w.shape[0], cols = w.shape[1];
    if (cols > 65536)
      user_error("--fc-density: layer " + quote(n.name) + " has " + std::to_string(cols) +
                 " inputs; compressed rows use 16-bit column indices (at most 65536)");
    const int64_t keep = std::max<int64_t>(1, std::llround(density * static_cast<double>(rows * cols)));
    const std::vector<uint8_t> mask = keep_mask(w.f32, keep);
    std::vector<double> kept(w.f32.size());
    for (size_t i = 0; i < w.f32.size(); ++i) {
      if (!mask[i]) w.f32[i] = 0.0f;
      kept[i] = w.f32[i];
    }
    rows_of(kept, rows, cols, n.name);  // compresses and checks the pruned matrix
    ir::set_pass_attr(n, "sparse", {1}, "sparsify");
    changed = true;
  }
  if (!changed) return skip("no dense layer to prune (the output heads are kept dense unless named)");
  return g;
}

CsrI8 compress_rows_i8(const ir::Tensor& weight, const std::string& name) {
  if (weight.dtype != ir::DType::I8 || weight.shape.size() != 2)
    internal_error(__FILE__, __LINE__, "compress_rows_i8: " + name + " is not an int8 matrix");
  const int64_t n = weight.shape[0], k = weight.shape[1];
  std::vector<double> values(weight.i8.begin(), weight.i8.end());
  const CsPtr a = rows_of(values, n, k, name);
  CsrI8 out;
  out.rows = n;
  out.cols = k;
  out.row_ptr.assign(a->p, a->p + n + 1);
  const int nz = a->p[n];
  for (int j = 0; j < nz; ++j) {
    out.col.push_back(static_cast<uint16_t>(a->i[j]));
    out.val.push_back(static_cast<int8_t>(a->x[j]));
  }
  return out;
}

}  // namespace glider::passes
