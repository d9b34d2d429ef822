#include "passes/fold_vector_map_into_fc.h"

#include <cmath>

#include "ir/support.h"
#include "passes/graph_rewrite.h"

namespace glider::passes {

namespace {

struct Match {
  const ir::Node* concat = nullptr;
  const ir::Node* dense = nullptr;
  std::vector<size_t> others;    // indices in concat.inputs of the other inputs (the image features, and
                                 // the previous action's map if the model reads it), in order
  std::vector<size_t> tables;    // indices in concat.inputs that are vector maps of the instruction id
};

// A vector_map of the instruction id: a function of the instruction alone.
bool instruction_map(const ir::Graph& g, const ir::Node* n) {
  if (!n || n->op != ir::OpKind::VectorMap) return false;
  const ir::Input* id = g.find_input(n->inputs[0]);
  return id && id->kind == ir::InputKind::InstructionId;
}

// concat(x, vector_map...) read only by a dense node as its input x.
std::optional<Match> find_match(const ir::Graph& g, std::string* reason) {
  for (const ir::Node& concat : g.nodes) {
    if (concat.op != ir::OpKind::Concat) continue;
    Match m;
    m.concat = &concat;
    for (size_t i = 0; i < concat.inputs.size(); ++i)
      (instruction_map(g, g.find_node(concat.inputs[i])) ? m.tables : m.others).push_back(i);
    if (m.tables.empty()) continue;
    if (m.others.empty()) {
      *reason = "concat " + quote(concat.name) + " has only instruction tables; the fold needs an image input";
      continue;
    }
    const std::vector<const ir::Node*> users = g.users(concat.name);
    if (users.size() != 1 || users[0]->op != ir::OpKind::Dense || users[0]->inputs[0] != concat.name) {
      *reason = "concat " + quote(concat.name) + " is not read by exactly one dense layer";
      continue;
    }
    bool is_output = false;
    for (const ir::Output& o : g.outputs) is_output = is_output || o.name == concat.name;
    if (is_output) {
      *reason = "concat " + quote(concat.name) + " is itself an output";
      continue;
    }
    m.dense = users[0];
    return m;
  }
  if (reason->empty()) *reason = "no concat of a vector map feeds a dense layer";
  return std::nullopt;
}

int64_t width(const ir::Graph& g, const std::string& value) { return ir::num_elements(ir::value_type(g, value)->shape); }

}  // namespace

ir::Graph fold_vector_map_into_fc(const ir::Graph& g, const FoldVectorMapOptions& options, std::string* why_not) {
  std::string reason;
  if (options.policy == FoldPolicy::Never) reason = "disabled (--fold never)";
  const std::optional<Match> m = reason.empty() ? find_match(g, &reason) : std::nullopt;
  if (!m) {
    if (why_not) *why_not = reason;
    return g;
  }
  const ir::Tensor& w = *g.find_constant(m->dense->inputs[1]);
  const ir::Tensor& b = *g.find_constant(m->dense->inputs[2]);
  const int64_t n = w.shape[0], k = w.shape[1];
  const int64_t rows = static_cast<int64_t>(g.instructions.size());

  // Column offset of each concat input within FC1's K.
  std::vector<int64_t> offset(m->concat->inputs.size() + 1, 0);
  for (size_t i = 0; i < m->concat->inputs.size(); ++i) offset[i + 1] = offset[i] + width(g, m->concat->inputs[i]);
  int64_t text_width = 0;
  for (size_t t : m->tables) text_width += offset[t + 1] - offset[t];

  if (options.policy == FoldPolicy::Cost) {
    // Both forms read one row per inference; the folded one saves N*H MACs. Fold unless
    // the [I, N] table needs more memory than W_txt [N, H] plus the [I, H] maps.
    const int64_t before = n * text_width + rows * text_width;
    const int64_t after = rows * n;
    if (after > before) {
      if (why_not) {
        *why_not = "the bias table (" + std::to_string(rows) + "x" + std::to_string(n) + " floats) would be larger than " +
                   "the text weights and maps it replaces (" + std::to_string(before) +
                   " floats); pass --fold always to fold anyway";
      }
      return g;
    }
  }

  // B[r] = b + sum over table inputs t of W[:, cols(t)] . table_t[r]
  std::vector<float> bias_table(static_cast<size_t>(rows * n));
  for (int64_t r = 0; r < rows; ++r) {
    for (int64_t o = 0; o < n; ++o) {
      double acc = b.f32[static_cast<size_t>(o)];
      for (size_t t : m->tables) {
        const ir::Node* vm = g.find_node(m->concat->inputs[t]);
        const ir::Tensor& table = *g.find_constant(vm->inputs[1]);
        const int64_t h = table.shape[1];
        for (int64_t j = 0; j < h; ++j) {
          acc += static_cast<double>(w.f32[static_cast<size_t>(o * k + offset[t] + j)]) *
                 table.f32[static_cast<size_t>(r * h + j)];
        }
      }
      if (!std::isfinite(static_cast<float>(acc))) {
        user_error("fold_vector_map_into_fc: the bias table of " + quote(m->dense->name) + " overflows float for instruction " +
                   quote(g.instructions[static_cast<size_t>(r)]) + "; its weights are out of range");
      }
      bias_table[static_cast<size_t>(r * n + o)] = static_cast<float>(acc);
    }
  }
  // W_img = the columns of the other inputs, in their order.
  int64_t kimg = 0;
  for (size_t i : m->others) kimg += offset[i + 1] - offset[i];
  std::vector<float> w_img(static_cast<size_t>(n * kimg));
  for (int64_t o = 0; o < n; ++o) {
    int64_t col = 0;
    for (size_t i : m->others) {
      for (int64_t j = offset[i]; j < offset[i + 1]; ++j) {
        w_img[static_cast<size_t>(o * kimg + col++)] = w.f32[static_cast<size_t>(o * k + j)];
      }
    }
  }

  ir::Graph out = g;
  const std::string dense = m->dense->name;
  std::string image_value = m->concat->inputs[m->others[0]];
  if (m->others.size() > 1) {
    // The image features and the previous action's map stay a concat (the action's
    // one-hot is an activation, not a per-instruction constant).
    std::vector<std::string> rest;
    for (size_t i : m->others) rest.push_back(m->concat->inputs[i]);
    image_value = fresh_name(out, m->concat->name + ".rest");
    for (size_t i = 0; i < out.nodes.size(); ++i) {
      if (out.nodes[i].name != m->concat->name) continue;
      out.nodes.insert(out.nodes.begin() + static_cast<std::ptrdiff_t>(i),
                       ir::make_node(image_value, ir::OpKind::Concat, rest));
      out.nodes[i].dtype = ir::DType::F32;
      out.nodes[i].shape = {kimg};
      break;
    }
  }
  const std::string w_name = fresh_name(out, dense + ".weight_image");
  out.constants[w_name] = ir::Tensor::from_f32({n, kimg}, std::move(w_img));
  const std::string t_name = fresh_name(out, dense + ".bias_table");
  out.constants[t_name] = ir::Tensor::from_f32({rows, n}, std::move(bias_table));
  const std::string id = ensure_instruction_id_input(out);
  for (ir::Node& node : out.nodes) {
    if (node.name != dense) continue;
    node.op = ir::OpKind::DenseBiasTable;
    node.inputs = {image_value, w_name, t_name, id};
  }
  ir::remove_unused(out);
  return out;
}

}  // namespace glider::passes
