// sparsify: magnitude pruning of dense layers to a target density, before quantisation.
//
// Takes a float graph; for each pruned dense / dense_bias_table node, keeps the
// round(density * N * K) weights of largest magnitude (ties broken by position), zeroes
// the rest and marks the node sparse=[1]. The graph still holds the weights densely, so
// every evaluator computes the same function; backends store marked layers compressed
// (compress_rows_i8). By default the FC layers between the features and the heads are
// pruned (every dense layer whose output is not a graph output); per-layer densities name
// layers explicitly. Compression and its checks use SuiteSparse's CXSparse.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "ir/graph.h"

namespace glider::passes {

struct SparsifyOptions {
  double density = 1.0;                   // for every FC layer that is not an output head; 1 = off
  std::map<std::string, double> layers;   // per-layer densities, by node name (override `density`)
};

// Parses "--fc-density 0.25" or "fc1=0.25,dense2=0.5"; UserError on anything else.
SparsifyOptions parse_fc_density(const std::string& text);

ir::Graph sparsify(const ir::Graph& graph, const SparsifyOptions& options, std::string* why_not = nullptr);

// A [N, K] int8 weight in compressed sparse rows: row n's nonzeros are val[row_ptr[n] ..
// row_ptr[n+1]) at columns col[...], ascending. Built with CXSparse (compress, duplicate
// check, drop zeros, a double transpose to sort the columns).
struct CsrI8 {
  int64_t rows = 0, cols = 0;
  std::vector<int32_t> row_ptr;  // rows + 1
  std::vector<uint16_t> col;     // compact indices: K must be <= 65536
  std::vector<int8_t> val;
  int64_t nnz() const { return static_cast<int64_t>(val.size()); }
  // Bytes stored: values + indices + row pointers.
  int64_t bytes() const { return nnz() * 3 + (rows + 1) * 4; }
};
CsrI8 compress_rows_i8(const ir::Tensor& weight, const std::string& name);

}  // namespace glider::passes
