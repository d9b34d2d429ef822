#include "backends/x86/x86_backend.h"

#include <algorithm>
#include <cctype>
#include <map>
#include <set>
#include <sstream>

#include "backends/c_emit.h"
#include "ir/ops.h"
#include "ir/printer.h"
#include "ir/support.h"
#include "passes/sparsify.h"
#include "runtime/embedded.h"
#include "glider_q8_x86.h"

namespace glider::backends::x86 {

namespace {

using ir::Node;
using ir::OpKind;

struct Ctx {
  const ir::Graph& g;
  const EmitOptions& opt;
  bool q8;  // quantised graph: integer kernels only
  std::map<std::string, std::string> ident;    // IR name -> C identifier stem
  std::map<std::string, std::string> storage;  // value -> buffer expression
  std::map<std::string, std::string> weight;   // constant -> pointer expression
  std::map<std::string, std::string> x86_bias;  // node -> its corrected bias constant (glider_q8_x86.h)
  std::set<std::string> x86_cols;               // dense nodes with weights in the column layout
  std::ostringstream params;                   // static const kernel parameters
  std::ostringstream body;                     // statements of PREFIX_run

  std::string buf(const std::string& value) const { return storage.at(value); }
  std::string w(const std::string& constant) const { return weight.at(constant); }
  int64_t size(const std::string& value) const { return ir::num_elements(ir::value_type(g, value)->shape); }
  const std::string& id(const std::string& name) const { return ident.at(name); }
};

void emit_window(Ctx& c, const Node& n, const ir::Shape& in, int64_t kh, int64_t kw) {
  const auto stride = ir::attr_or(n, "stride", n.op == OpKind::MaxPool2d ? ir::attr_or(n, "kernel", {}) : std::vector<int64_t>{1, 1});
  const auto pad = ir::attr_or(n, "pad", {0, 0, 0, 0});
  c.params << "static const glider_window_params " << c.opt.prefix << "_p_" << c.id(n.name) << " = {" << in[0] << ", "
           << in[1] << ", " << in[2] << ", " << n.shape[0] << ", " << n.shape[1] << ", " << n.shape[2] << ", " << kh
           << ", " << kw << ", " << stride[0] << ", " << stride[1] << ", " << pad[0] << ", " << pad[1] << "};\n";
}

// A fused ReLU (attribute relu=[1]) runs in place on the layer's output.
void emit_fused_relu(Ctx& c, const Node& n) {
  if (ir::has_relu(n)) c.body << "  glider_f32_relu_ref(" << c.buf(n.name) << ", " << c.buf(n.name) << ", " << c.size(n.name) << ");\n";
}

void emit_conv2d(Ctx& c, const Node& n) {
  const ir::Shape& wshape = c.g.find_constant(n.inputs[1])->shape;
  emit_window(c, n, ir::value_type(c.g, n.inputs[0])->shape, wshape[1], wshape[2]);
  c.body << "  glider_f32_conv2d_hwc_ref(" << c.buf(n.inputs[0]) << ", " << c.w(n.inputs[1]) << ", " << c.w(n.inputs[2])
         << ", " << c.buf(n.name) << ", &" << c.opt.prefix << "_p_" << c.id(n.name) << ");\n";
  emit_fused_relu(c, n);
}

void emit_maxpool2d(Ctx& c, const Node& n) {
  const auto kernel = ir::attr_or(n, "kernel", {});
  emit_window(c, n, ir::value_type(c.g, n.inputs[0])->shape, kernel[0], kernel[1]);
  c.body << "  glider_f32_maxpool2d_hwc_ref(" << c.buf(n.inputs[0]) << ", " << c.buf(n.name) << ", &" << c.opt.prefix
         << "_p_" << c.id(n.name) << ");\n";
}

void emit_relu(Ctx& c, const Node& n) {
  c.body << "  glider_f32_relu_ref(" << c.buf(n.inputs[0]) << ", " << c.buf(n.name) << ", " << c.size(n.name) << ");\n";
}

void emit_flatten(Ctx& c, const Node& n) {
  c.body << "  /* " << n.name << ": flatten is a view of " << n.inputs[0] << " (HWC order) */\n";
}

void emit_concat(Ctx& c, const Node& n) {
  int64_t offset = 0;
  for (const std::string& in : n.inputs) {
    c.body << "  memcpy(" << c.buf(n.name) << " + " << offset << ", " << c.buf(in) << ", " << c.size(in)
           << " * sizeof(float));\n";
    offset += c.size(in);
  }
}

void emit_dense(Ctx& c, const Node& n) {
  const ir::Shape& w = c.g.find_constant(n.inputs[1])->shape;
  c.body << "  glider_f32_dense_ref(" << c.buf(n.inputs[0]) << ", " << c.w(n.inputs[1]) << ", " << c.w(n.inputs[2])
         << ", " << c.buf(n.name) << ", " << w[1] << ", " << w[0] << ");\n";
  emit_fused_relu(c, n);
}

void emit_vector_map(Ctx& c, const Node& n) {
  const int64_t h = c.g.find_constant(n.inputs[1])->shape[1];
  c.body << "  memcpy(" << c.buf(n.name) << ", " << c.w(n.inputs[1]) << " + (long)"
         << table_index(c.g, n, "instruction_id", c.opt.prefix + "_previous_action") << " * " << h << ", " << h << " * sizeof(float));\n";
}

void emit_dense_bias_table(Ctx& c, const Node& n) {
  const ir::Shape& w = c.g.find_constant(n.inputs[1])->shape;
  c.body << "  glider_f32_dense_ref(" << c.buf(n.inputs[0]) << ", " << c.w(n.inputs[1]) << ", " << c.w(n.inputs[2])
         << " + (long)instruction_id * " << w[0] << ", " << c.buf(n.name) << ", " << w[1] << ", " << w[0] << ");\n";
  emit_fused_relu(c, n);
}

// ---- integer kernels (quantised graphs) ----

// The requantisation parameters of a node: its zero points, clamp and per-channel arrays
// (emitted as constants NAME.multiplier / NAME.shift by requant_constants()).
void emit_requant(Ctx& c, const Node& n) {
  const ir::QuantInfo& q = *n.quant;
  const int32_t in_zp = ir::value_quant(c.g, n.inputs[0])->zero_point;
  const bool u8 = q.dtype == ir::DType::U8;
  const std::string lo = u8 ? std::to_string(ir::has_relu(n) ? q.zero_point : 0) : "INT32_MIN";
  const std::string hi = u8 ? "255" : "INT32_MAX";
  c.params << "static const glider_q8_requant " << c.opt.prefix << "_q_" << c.id(n.name) << " = {" << in_zp << ", "
           << q.zero_point << ", " << lo << ", " << hi << ", " << c.w(n.name + ".multiplier") << ", "
           << c.w(n.name + ".shift") << "};\n";
}

std::string requant_ref(Ctx& c, const Node& n) { return "&" + c.opt.prefix + "_q_" + c.id(n.name); }

void emit_q_conv2d(Ctx& c, const Node& n) {
  const ir::Shape& wshape = c.g.find_constant(n.inputs[1])->shape;
  emit_window(c, n, ir::value_type(c.g, n.inputs[0])->shape, wshape[1], wshape[2]);
  emit_requant(c, n);
  const auto fast = c.x86_bias.find(n.name);
  if (fast != c.x86_bias.end()) {
    c.body << "  glider_q8_conv2d_hwc_x86(" << c.buf(n.inputs[0]) << ", " << c.w(n.inputs[1] + ".x86") << ", "
           << c.w(fast->second) << ", " << c.buf(n.name) << ", &" << c.opt.prefix << "_p_" << c.id(n.name) << ", "
           << requant_ref(c, n) << ");\n";
    return;
  }
  c.body << "  /* partial sums could leave int32 with the zero point in the bias: reference kernel */\n";
  c.body << "  glider_q8_conv2d_hwc_ref(" << c.buf(n.inputs[0]) << ", " << c.w(n.inputs[1]) << ", " << c.w(n.inputs[2])
         << ", " << c.buf(n.name) << ", &" << c.opt.prefix << "_p_" << c.id(n.name) << ", " << requant_ref(c, n) << ");\n";
}

void emit_q_maxpool2d(Ctx& c, const Node& n) {
  const auto kernel = ir::attr_or(n, "kernel", {});
  emit_window(c, n, ir::value_type(c.g, n.inputs[0])->shape, kernel[0], kernel[1]);
  c.body << "  glider_q8_maxpool2d_hwc_x86(" << c.buf(n.inputs[0]) << ", " << c.buf(n.name) << ", &" << c.opt.prefix
         << "_p_" << c.id(n.name) << ");\n";
}

void emit_q_relu(Ctx& c, const Node& n) {
  c.body << "  glider_q8_relu_ref(" << c.buf(n.inputs[0]) << ", " << c.buf(n.name) << ", " << c.size(n.name) << ", "
         << n.quant->zero_point << ");\n";
}

template <typename T>
void emit_int_array(std::ostream& os, const char* type, const std::string& name, const std::vector<T>& v) {
  os << "static const " << type << " " << name << "[" << std::max<size_t>(1, v.size()) << "] = {";
  for (size_t i = 0; i < v.size(); ++i) os << (i % 16 == 0 ? "\n  " : " ") << static_cast<int64_t>(v[i]) << ",";
  if (v.empty()) os << "0";
  os << "\n};\n";
}

// A pruned layer (sparse=[1]): its int8 weights as compressed rows (passes/sparsify.h).
void emit_q_dense_csr(Ctx& c, const Node& n, const std::string& bias) {
  const passes::CsrI8 csr = passes::compress_rows_i8(*c.g.find_constant(n.inputs[1]), n.name);
  const std::string stem = c.opt.prefix + "_csr_" + c.id(n.name);
  c.params << "/* " << n.name << ": " << csr.nnz() << " of " << csr.rows * csr.cols << " weights nonzero ("
           << csr.bytes() << " bytes compressed, " << csr.rows * csr.cols << " dense) */\n";
  emit_int_array(c.params, "int32_t", stem + "_row_ptr", csr.row_ptr);
  emit_int_array(c.params, "uint16_t", stem + "_col", csr.col);
  emit_int_array(c.params, "int8_t", stem + "_val", csr.val);
  const char* kernel = n.quant->dtype == ir::DType::I32 ? "glider_q8_dense_csr_i32_x86" : "glider_q8_dense_csr_x86";
  c.body << "  " << kernel << "(" << c.buf(n.inputs[0]) << ", " << stem << "_row_ptr, " << stem << "_col, " << stem
         << "_val, " << bias << ", " << c.buf(n.name) << ", " << csr.rows << ", " << requant_ref(c, n) << ");\n";
}

// dense and dense_bias_table; `row` offsets the bias pointer to the instruction's row
// (empty for dense).
void emit_q_dense_common(Ctx& c, const Node& n, const std::string& row) {
  const ir::Shape& w = c.g.find_constant(n.inputs[1])->shape;
  emit_requant(c, n);
  if (ir::attr_or(n, "sparse", {0})[0] == 1) {
    emit_q_dense_csr(c, n, c.w(n.inputs[2]) + row);
    return;
  }
  const bool i32 = n.quant->dtype == ir::DType::I32;
  const auto fast = c.x86_bias.find(n.name);
  const bool cols = c.x86_cols.count(n.name) > 0;
  std::string kernel = std::string(cols ? "glider_q8_dense_cols_" : "glider_q8_dense_") + (i32 ? "i32_" : "");
  std::string b;
  if (fast != c.x86_bias.end()) {
    kernel += "x86";
    b = c.w(fast->second) + row;
  } else {
    b = c.w(n.inputs[2]) + row;
    c.body << "  /* partial sums could leave int32 with the zero point in the bias: reference kernel */\n";
    kernel += "ref";
  }
  const std::string weight = fast != c.x86_bias.end() ? c.w(n.inputs[1] + ".x86") : c.w(n.inputs[1]);
  if (cols) c.body << "  /* weights by column: only the columns of nonzero inputs are read */\n";
  c.body << "  " << kernel << "(" << c.buf(n.inputs[0]) << ", " << weight << ", " << b << ", "
         << c.buf(n.name) << ", " << w[1] << ", " << w[0] << ", " << requant_ref(c, n) << ");\n";
}

void emit_q_dense(Ctx& c, const Node& n) { emit_q_dense_common(c, n, ""); }

// The quantised vector map's table is stored in its output's quantisation; a concat's
// inputs share its quantisation: both are byte copies.
void emit_q_vector_map(Ctx& c, const Node& n) {
  const int64_t h = c.g.find_constant(n.inputs[1])->shape[1];
  c.body << "  memcpy(" << c.buf(n.name) << ", " << c.w(n.inputs[1]) << " + (long)"
         << table_index(c.g, n, "instruction_id", c.opt.prefix + "_previous_action") << " * " << h << ", " << h << ");\n";
}

void emit_q_concat(Ctx& c, const Node& n) {
  int64_t offset = 0;
  for (const std::string& in : n.inputs) {
    c.body << "  memcpy(" << c.buf(n.name) << " + " << offset << ", " << c.buf(in) << ", " << c.size(in) << ");\n";
    offset += c.size(in);
  }
}

void emit_q_dense_bias_table(Ctx& c, const Node& n) {
  const ir::Shape& w = c.g.find_constant(n.inputs[1])->shape;
  emit_q_dense_common(c, n, " + (long)instruction_id * " + std::to_string(w[0]));
}

using Emitter = void (*)(Ctx&, const Node&);

struct Emitters {
  Emitter f32;  // float graphs
  Emitter q8;   // quantised graphs
};

// Indexed by OpKind; nullptr: the op must be removed by a pass before this backend.
constexpr Emitters kEmitters[] = {
    {nullptr, nullptr},                              // embedding: gru_to_vector_map removes it
    {nullptr, nullptr},                              // gru: gru_to_vector_map replaces it
    {emit_conv2d, emit_q_conv2d},                    // conv2d
    {emit_relu, emit_q_relu},                        // relu
    {emit_maxpool2d, emit_q_maxpool2d},              // maxpool2d
    {emit_flatten, emit_flatten},                    // flatten (a view either way)
    {emit_concat, emit_q_concat},                    // concat
    {emit_dense, emit_q_dense},                      // dense
    {emit_vector_map, emit_q_vector_map},            // vector_map
    {emit_dense_bias_table, emit_q_dense_bias_table},  // dense_bias_table
};
static_assert(sizeof(kEmitters) / sizeof(kEmitters[0]) == static_cast<size_t>(ir::kNumOps),
              "every op needs an x86 emitter entry (nullptr if a pass must remove it)");

Emitter emitter_for(const Node& n, bool q8) {
  const Emitters& e = kEmitters[static_cast<int>(n.op)];
  return q8 ? e.q8 : e.f32;
}

void check_deployable(const ir::Graph& g, bool q8) {
  for (const Node& n : g.nodes) {
    if (!emitter_for(n, q8)) {
      if (ir::op_traits(n.op).role == ir::OpRole::TextEncoder) {
        user_error("x86 backend: node " + quote(n.name) + " (" + ir::op_name(n.op) +
                   ") cannot be emitted; it encodes free text at run time. Run the passes (gru_to_vector_map) so the "
                   "declared instructions become a table");
      }
      user_error("x86 backend: node " + quote(n.name) + " (" + ir::op_name(n.op) + ") has no " +
                 (q8 ? "integer" : "float") + " kernel");
    }
    const bool ok = q8 ? (n.dtype == ir::DType::U8 || n.dtype == ir::DType::I32) : n.dtype == ir::DType::F32;
    if (!ok) user_error("x86 backend: node " + quote(n.name) + " has type " + ir::dtype_name(n.dtype) + " in a " + (q8 ? "quantised" : "float") + " graph");
  }
  for (const auto& [name, t] : g.constants) {
    if (t.elided) user_error("x86 backend: constant " + quote(name) + " has no data (elided IR text)");
    const bool ok = q8 ? (t.dtype == ir::DType::I8 || t.dtype == ir::DType::I32 || t.dtype == ir::DType::U8)
                       : t.dtype == ir::DType::F32;
    if (!ok) user_error("x86 backend: constant " + quote(name) + " is " + ir::dtype_name(t.dtype) + " in a " + (q8 ? "quantised" : "float") + " graph");
  }
  int images = 0;
  for (const ir::Input& in : g.inputs) {
    if (in.kind == ir::InputKind::Tokens) user_error("x86 backend: the graph still reads instruction tokens");
    images += in.kind == ir::InputKind::Image;
  }
  if (images != 1) user_error("x86 backend: the graph must have exactly one image input, it has " + std::to_string(images));
  int logits = 0;
  for (const ir::Output& o : g.outputs) logits += o.role == "action_logits";
  if (logits != 1 || g.outputs.size() != 1) {
    user_error("x86 backend: the graph must have exactly one output, the action logits (run prune_outputs)");
  }
  if (q8 && g.find_node(g.outputs[0].name)->dtype != ir::DType::I32) {
    user_error("x86 backend: the quantised logits must be i32");
  }
}

// Weights blob: "GLIDERW1", payload bytes (u64 LE), payload FNV-1a 64 (u64 LE), then the
// payload: every constant in name order, each at a 64-byte-aligned offset. The blob and the
// activations are 64-byte aligned too (GLIDER_ALIGNED): a 64-byte vector load that
// straddles two cache lines costs two, and the paper model's FC1, reading 18 MB of
// weights, took 0.30 ms instead of 0.25 when the linker happened to place the blob off a
// line (bench/x86).
constexpr uint64_t kHugePage = uint64_t{2} << 20;  // the 2 MiB page a large blob asks for
uint64_t aligned(uint64_t n) { return (n + 63) & ~uint64_t{63}; }

std::string make_blob(const std::map<std::string, ir::Tensor>& consts) {
  std::string payload;
  for (const auto& [name, t] : consts) {
    payload.append(static_cast<const char*>(t.raw()), t.byte_size());
    payload.resize(aligned(payload.size()), '\0');
  }
  std::string blob = "GLIDERW1";
  auto put64 = [&](uint64_t v) {
    for (int i = 0; i < 8; ++i) blob += static_cast<char>((v >> (8 * i)) & 0xff);
  };
  put64(payload.size());
  put64(fnv1a64(payload.data(), payload.size()));
  return blob + payload;
}

// Whether `value` is a ReLU's output, through flattens: then about half of it is zero. A
// concat counts when each of its inputs is one, or the one-hot map of the previous action
// (7 zeros in 8): a previous-action model's FC1 reads concat(image features, one-hot).
bool after_relu(const ir::Graph& g, const std::string& value) {
  if (const Node* c = g.find_node(value); c != nullptr && c->op == OpKind::Concat) {
    for (const std::string& in : c->inputs) {
      const Node* src = g.find_node(in);
      const ir::Input* id = src && src->op == OpKind::VectorMap ? g.find_input(src->inputs[0]) : nullptr;
      if (!(id && id->kind == ir::InputKind::PreviousAction) && !after_relu(g, in)) return false;
    }
    return true;
  }
  for (const Node* p = g.find_node(value); p != nullptr; p = g.find_node(p->inputs[0])) {
    if (p->op == OpKind::Relu || ir::has_relu(*p)) return true;
    if (ir::op_traits(p->op).role != ir::OpRole::View) return false;
  }
  return false;
}

// Dense weights go in the column layout (glider_q8_dense_cols_x86 skips the columns of zero
// inputs) where the layer streams them, at least 1 MiB and 64 rows, and its inputs are a
// ReLU's with zero point 0, so that a zero input is a zero byte. On the paper model's FC1
// (18 MB, 49% of its inputs nonzero on the bench frame) it took 0.116-0.122 ms against the
// row layout's 0.170-0.174. It gains from about 80% nonzero down; with no zero input it is
// slower, 0.19 against 0.17 ms (docs/results.md, "Dense on the column layout").
constexpr int64_t kColsMinWeightBytes = int64_t{1} << 20;
bool use_cols_layout(const ir::Graph& g, const Node& n, int32_t rows, int32_t k, int32_t zp) {
  return n.op != OpKind::Conv2d && zp == 0 && rows >= 64 && int64_t{rows} * k >= kColsMinWeightBytes &&
         after_relu(g, n.inputs[0]);
}

// The host kernels' constants (glider_q8_x86.h): packed conv and dense weights NAME.x86 and
// corrected biases (dense_bias_table: the corrected table) BIAS.x86. A layer whose partial sums could
// leave int32 once the zero point moves into the bias keeps the reference kernel and its
// constants. Returns node -> corrected bias constant, and in `cols` the dense nodes packed
// in the column layout; replaced constants leave `consts`.
std::map<std::string, std::string> add_host_kernel_constants(const ir::Graph& g, std::map<std::string, ir::Tensor>& consts,
                                                             std::set<std::string>& cols) {
  std::map<std::string, std::string> fast;
  std::set<std::string> replaced, kept;
  for (const Node& n : g.nodes) {
    const bool conv = n.op == OpKind::Conv2d, table = n.op == OpKind::DenseBiasTable;
    const bool sparse = ir::attr_or(n, "sparse", {0})[0] == 1;
    if (!(conv || n.op == OpKind::Dense || table) || sparse) {
      for (const std::string& in : n.inputs) kept.insert(in);
      continue;
    }
    const ir::Tensor& w = *g.find_constant(n.inputs[1]);
    const ir::Tensor& b = *g.find_constant(n.inputs[2]);
    const int32_t rows = static_cast<int32_t>(w.shape[0]);
    const int32_t k = static_cast<int32_t>(w.size() / w.shape[0]);
    const int32_t zp = ir::value_quant(g, n.inputs[0])->zero_point;
    std::vector<int32_t> bc(b.i32.size());
    bool ok = true;
    for (size_t row = 0; ok && row < b.i32.size(); row += rows) {  // one row per instruction for a table
      ok = glider_q8x86_correct_bias(w.i8.data(), b.i32.data() + row, rows, k, zp, bc.data() + row) == 0;
    }
    if (!ok) {
      for (const std::string& in : n.inputs) kept.insert(in);
      continue;
    }
    consts[n.inputs[2] + ".x86"] = ir::Tensor::from_i32(b.shape, bc);
    replaced.insert(n.inputs[2]);
    fast[n.name] = n.inputs[2] + ".x86";
    ir::Tensor packed;
    packed.dtype = ir::DType::I8;
    if (conv) {
      const int32_t kh = static_cast<int32_t>(w.shape[1]), kw = static_cast<int32_t>(w.shape[2]);
      const int32_t cin = static_cast<int32_t>(w.shape[3]);
      packed.shape = {glider_q8x86_conv_packed_size(kh, kw, cin, rows)};
      packed.i8.resize(static_cast<size_t>(packed.shape[0]));
      glider_q8x86_pack_conv(w.i8.data(), rows, kh, kw, cin, packed.i8.data());
    } else if (use_cols_layout(g, n, rows, k, zp)) {
      packed.shape = {glider_q8x86_dense_cols_packed_size(k, rows)};
      packed.i8.resize(static_cast<size_t>(packed.shape[0]));
      glider_q8x86_pack_dense_cols(w.i8.data(), rows, k, packed.i8.data());
      cols.insert(n.name);
    } else {
      packed.shape = {glider_q8x86_dense_packed_size(k, rows)};
      packed.i8.resize(static_cast<size_t>(packed.shape[0]));
      glider_q8x86_pack_dense(w.i8.data(), rows, k, packed.i8.data());
    }
    consts[n.inputs[1] + ".x86"] = std::move(packed);
    replaced.insert(n.inputs[1]);
  }
  for (const std::string& name : replaced)
    if (!kept.count(name)) consts.erase(name);
  return fast;
}

// PREFIX_init_from_file: reads the weights blob (a "GLIDERW1" header with its size and
// FNV-1a hash) into the aligned array the code points into, and checks it.
std::string blob_loader(const std::string& P, const std::string& PU, uint64_t offset, bool huge) {
  const std::string page = std::to_string(kHugePage);
  std::ostringstream s;
  s << "static uint64_t " << P << "_le64(const unsigned char *p) {\n  uint64_t v = 0;\n  int i;\n"
    << "  for (i = 7; i >= 0; --i) v = (v << 8) | p[i];\n  return v;\n}\n\n"
    << "int " << P << "_init_from_file(const char *path) {\n"
    << "  unsigned char head[24];\n  FILE *f;\n  uint64_t hash = 0xcbf29ce484222325ULL;\n  size_t i;\n"
    << "  const unsigned char *bytes = (const unsigned char *)" << P << "_blob;\n"
    << "  const size_t size = " << offset << ";\n"
    << "  " << P << "_loaded = 0;\n"
    << "  if (path == NULL || (f = fopen(path, \"rb\")) == NULL) return -1;\n"
    << (huge ? "#if defined(__linux__) && defined(MADV_HUGEPAGE)\n  (void)madvise(" + P + "_blob, sizeof " + P +
                   "_blob / " + page + " * " + page + ", MADV_HUGEPAGE); /* 2 MiB pages, if the kernel has them */\n#endif\n"
             : "")
    << "  if (fread(head, 1, sizeof head, f) != sizeof head || memcmp(head, \"GLIDERW1\", 8) != 0 ||\n"
    << "      " << P << "_le64(head + 8) != (uint64_t)size || fread(" << P << "_blob, 1, size, f) != size) {\n"
    << "    fclose(f);\n    return -1;\n  }\n  fclose(f);\n"
    << "  for (i = 0; i < size; ++i) {\n    hash ^= bytes[i];\n    hash *= 0x100000001b3ULL;\n  }\n"
    << "  if (hash != " << P << "_le64(head + 16)) return -1;\n"
    << "  " << P << "_loaded = 1;\n  return 0;\n}\n\n"
    << "int " << P << "_init(void) { return " << P << "_init_from_file(" << PU << "_WEIGHTS_FILE); }\n\n";
  return s.str();
}

// Activation storage: a static array per value, except that Flatten is a view and a ReLU
// works in place on a value only it reads; a quantised graph reads the camera pixels where
// they are. Returns the arrays' declarations.
std::string place_activations(Ctx& c, const ir::Graph& g, const std::string& P, bool q8) {
  std::ostringstream buffers;
  const ir::Input* image = g.find_input_of_kind(ir::InputKind::Image);
  if (q8) {
    c.storage[image->name] = "image";
  } else {
    c.storage[image->name] = P + "_v_" + c.id(image->name);
    buffers << "static float " << c.storage[image->name] << "[" << ir::num_elements(image->shape)
            << "] GLIDER_ALIGNED(64);\n";
  }
  const std::string logits = g.outputs[0].name;
  for (const Node& n : g.nodes) {
    const Node* src = g.find_node(n.inputs[0]);
    const bool view = ir::op_traits(n.op).role == ir::OpRole::View;
    const bool in_place = n.op == OpKind::Relu && src && ir::op_traits(src->op).role != ir::OpRole::View &&
                          g.users(n.inputs[0]).size() == 1 && n.inputs[0] != logits;
    if (view || in_place) {
      c.storage[n.name] = c.storage.at(n.inputs[0]);
    } else {
      c.storage[n.name] = P + "_v_" + c.id(n.name);
      buffers << "static " << c_type(n.dtype) << " " << c.storage[n.name] << "[" << ir::num_elements(n.shape)
              << "] GLIDER_ALIGNED(64);\n";
    }
  }
  return buffers.str();
}

}  // namespace

EmitResult emit(const ir::Graph& g, const EmitOptions& opt) {
  if (!ir::is_valid_name(opt.prefix) || opt.prefix.find_first_of(".-") != std::string::npos) {
    user_error("--prefix " + quote(opt.prefix) + " must be a C identifier");
  }
  const bool q8 = ir::is_quantized(g);
  check_deployable(g, q8);
  std::map<std::string, ir::Tensor> consts = code_constants(g);
  if (q8) {  // pruned layers carry their weights compressed (emit_q_dense_csr), not dense
    for (const Node& n : g.nodes)
      if (ir::attr_or(n, "sparse", {0})[0] == 1) consts.erase(n.inputs[1]);
  }
  std::map<std::string, std::string> x86_bias;
  std::set<std::string> x86_cols;
  if (q8) x86_bias = add_host_kernel_constants(g, consts, x86_cols);
  const std::string P = opt.prefix, PU = upper(opt.prefix);
  Ctx c{g, opt, q8, make_idents(g, consts), {}, {}, std::move(x86_bias), std::move(x86_cols), {}, {}};

  uint64_t weight_bytes = 0;
  for (const auto& [name, t] : consts) weight_bytes += aligned(t.byte_size());
  const bool external = weight_bytes > opt.embed_limit_bytes;

  // Weight pointers: const arrays, or typed pointers into the loaded blob.
  uint64_t offset = 0;
  for (const auto& [name, t] : consts) {
    c.weight[name] = external ? "((const " + std::string(c_type(t.dtype)) + " *)((const unsigned char *)" + P +
                                    "_blob + " + std::to_string(offset) + "))"
                              : P + "_w_" + c.id(name);
    offset += aligned(t.byte_size());
  }
  const uint64_t blob_words = offset / 4;

  const std::string buffers = place_activations(c, g, P, q8);
  const ir::Input* image = g.find_input_of_kind(ir::InputKind::Image);
  const std::string logits = g.outputs[0].name;

  if (!q8) {
    c.body << "  glider_f32_from_u8(image, " << c_float(image->scale) << ", " << c.buf(image->name) << ", "
           << ir::num_elements(image->shape) << ");\n";
  }
  for (const Node& n : g.nodes) {
    c.body << "  /* " << n.name << ": " << ir::op_name(n.op) << " -> " << ir::dtype_name(n.dtype) << ir::shape_str(n.shape)
           << " */\n";
    emitter_for(n, q8)(c, n);
  }
  const int64_t num_actions = c.size(logits);
  const char* logit_type = q8 ? "int32_t" : "float";
  const std::string target_label = std::string("x86, quant ") + (q8 ? "int8 (integer-only code)" : "float");

  std::vector<EmittedFile> files;

  // ---- PREFIX.h ----
  {
    const std::string extra =
        external ? "#define " + PU + "_WEIGHTS_EXTERNAL 1 /* weights load from " + P + "_weights.bin */\n" : "";
    const std::string init_doc =
        external ? "/* Loads and checks the weights blob. Returns 0, or -1 if the file cannot be read or is not the\n"
                   " * blob this code was generated with. */\nint " + P + "_init_from_file(const char *path);\n/* " + P +
                       "_init_from_file(" + PU + "_WEIGHTS_FILE), default \"" + P + "_weights.bin\". */\n"
                 : "/* Nothing to load: the weights are const arrays. Returns 0. */\n";
    files.push_back({P + ".h", api_header(g, opt, target_label, logit_type, extra, init_doc,
                                          external ? ", -2 if the weights are not loaded" : "")});
  }

  // ---- PREFIX.c ----
  {
    std::ostringstream s;
    // A large blob asks Linux for 2 MiB pages before its first touch (transparent huge
    // pages in the usual "madvise" mode are only mapped on request): fewer TLB misses while
    // the weights stream. The paper model's FC1, 18 MB, went from 0.231 to 0.212 ms
    // (bench/x86, docs/results.md).
    const bool huge = external && offset >= 2 * kHugePage;
    s << file_header(g, opt, P + ".c", target_label);
    if (huge) s << "#if defined(__linux__) && !defined(_DEFAULT_SOURCE)\n#define _DEFAULT_SOURCE /* madvise */\n#endif\n";
    s << "#include \"" << P << ".h\"\n\n";
    if (external) s << "#include <stdio.h>\n";
    if (huge) s << "#if defined(__linux__)\n#include <sys/mman.h>\n#endif\n";
    s << "#include <string.h>\n\n#include \"" << (q8 ? "glider_q8_x86.h" : "glider_f32.h") << "\"\n\n";
    if (external) {
      s << "#ifndef " << PU << "_WEIGHTS_FILE\n#define " << PU << "_WEIGHTS_FILE \"" << P << "_weights.bin\"\n#endif\n\n"
        << "static int32_t " << P << "_blob[" << std::max<uint64_t>(blob_words, 1) << "] GLIDER_ALIGNED("
        << (huge ? std::to_string(kHugePage) : "64") << ");\nstatic int " << P
        << "_loaded;\n\n";
    } else {
      s << "/* Weights (" << P << "_weights.c) */\n";
      for (const auto& [name, t] : consts) {
        s << "extern const " << c_type(t.dtype) << " " << c.w(name) << "[" << t.size() << "];\n";
      }
      s << "\n";
    }
    s << "/* Activations */\n" << buffers << "\n/* Kernel parameters */\n" << c.params.str() << "\n";
    s << api_tables(g, P);
    if (external) {
      s << blob_loader(P, PU, offset, huge);
    } else {
      s << "int " << P << "_init(void) { return 0; }\n\n";
    }
    s << "int " << P << "_run(const uint8_t *image, int instruction_id, " << logit_type << " *logits) {\n"
      << "  if (image == NULL || instruction_id < 0 || instruction_id >= " << PU << "_NUM_INSTRUCTIONS) return -1;\n";
    if (external) s << "  if (!" << P << "_loaded) return -2;\n";
    s << c.body.str() << "  if (logits != NULL) memcpy(logits, " << c.buf(logits) << ", " << num_actions << " * sizeof("
      << logit_type << "));\n"
      << "  " << P << "_previous_action = (int)" << (q8 ? "glider_i32_argmax(" : "glider_f32_argmax(") << c.buf(logits)
      << ", " << num_actions << ");\n  return " << P << "_previous_action;\n}\n";
    files.push_back({P + ".c", s.str()});
  }

  // ---- weights ----
  if (external) {
    files.push_back({P + "_weights.bin", make_blob(consts)});
  } else {
    std::ostringstream s;
    s << file_header(g, opt, P + "_weights.c", target_label) << "#include <stdint.h>\n\n#include \"glider_types.h\"\n";
    for (const auto& [name, t] : consts) {
      s << "\n/* " << name << ": " << ir::dtype_name(t.dtype) << ir::shape_str(t.shape) << " */\n" << const_array("", c.w(name), t, " GLIDER_ALIGNED(64)");
    }
    files.push_back({P + "_weights.c", s.str()});
  }

  for (const char* name : runtime_files(q8)) {
    const std::string_view text = runtime::embedded_file(name);
    GLIDER_INTERNAL_CHECK(!text.empty(), std::string("runtime file not embedded: ") + name);
    files.push_back({name, std::string(text)});
  }
  EmitResult result;
  result.files = std::move(files);
  if (external) result.external_weights = P + "_weights.bin";
  result.entry_points = {P + "_init", P + "_run", P + "_instruction"};
  if (const ir::QuantInfo* q = ir::value_quant(g, g.outputs[0].name)) result.logit_scale = q->scale;
  return result;
}

std::vector<const char*> runtime_files(bool int8) {
  if (int8) {
    return {"glider_types.h",         "glider_q8.h",          "glider_q8.c",           "glider_q8_x86.h",
            "glider_q8_x86_internal.h", "glider_q8_x86_conv.c", "glider_q8_x86_dense.c", "glider_q8_x86_dense_cols.c",
            "glider_q8_x86_dense_csr.c", "glider_q8_x86_pack.c", "glider_q8_x86_pool.c"};
  }
  return {"glider_types.h", "glider_f32.h", "glider_f32.c"};
}

std::string unsupported(const ir::Graph& g, const ir::Node& n) {
  const bool q8 = ir::is_quantized(g);
  if (emitter_for(n, q8)) return "";
  if (ir::op_traits(n.op).role == ir::OpRole::TextEncoder) return "it encodes free text at run time (run gru_to_vector_map)";
  return std::string("no ") + (q8 ? "integer" : "float") + " kernel for " + ir::op_name(n.op);
}

}  // namespace glider::backends::x86
