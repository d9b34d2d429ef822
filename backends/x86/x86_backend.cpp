#include "backends/x86/x86_backend.h"

#include <algorithm>
#include <cctype>
#include <map>
#include <set>
#include <sstream>

#include "ir/ops.h"
#include "ir/printer.h"
#include "ir/support.h"
#include "runtime/embedded.h"

namespace glider::backends::x86 {

namespace {

using ir::Node;
using ir::OpKind;

std::string c_float(float v) {
  std::string s = ir::format_float(v);
  if (s.find_first_of(".e") == std::string::npos) s += ".0";
  return s + "f";
}

std::string upper(std::string s) {
  for (char& c : s) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return s;
}

// A C string literal of arbitrary text.
std::string c_string(std::string_view text) { return quote(text); }

// Text safe inside a /* */ comment.
std::string comment_safe(std::string_view text) {
  std::string s;
  for (unsigned char c : text) s += (c >= 0x20 && c < 0x7f) ? static_cast<char>(c) : '?';
  size_t pos;
  while ((pos = s.find("*/")) != std::string::npos) s.replace(pos, 2, "* /");
  return s;
}

struct Ctx {
  const ir::Graph& g;
  const EmitOptions& opt;
  std::map<std::string, std::string> ident;    // IR name -> C identifier stem
  std::map<std::string, std::string> storage;  // value -> buffer expression
  std::map<std::string, std::string> weight;   // constant -> pointer expression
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
  c.body << "  memcpy(" << c.buf(n.name) << ", " << c.w(n.inputs[1]) << " + (long)instruction_id * " << h << ", " << h
         << " * sizeof(float));\n";
}

void emit_dense_bias_table(Ctx& c, const Node& n) {
  const ir::Shape& w = c.g.find_constant(n.inputs[1])->shape;
  c.body << "  glider_f32_dense_ref(" << c.buf(n.inputs[0]) << ", " << c.w(n.inputs[1]) << ", " << c.w(n.inputs[2])
         << " + (long)instruction_id * " << w[0] << ", " << c.buf(n.name) << ", " << w[1] << ", " << w[0] << ");\n";
  emit_fused_relu(c, n);
}

using Emitter = void (*)(Ctx&, const Node&);

// Indexed by OpKind; nullptr: the op must be removed by a pass before this backend.
constexpr Emitter kEmitters[] = {
    nullptr,                // embedding: gru_to_vector_map removes it
    nullptr,                // gru: gru_to_vector_map replaces it
    emit_conv2d,            // conv2d
    emit_relu,              // relu
    emit_maxpool2d,         // maxpool2d
    emit_flatten,           // flatten
    emit_concat,            // concat
    emit_dense,             // dense
    emit_vector_map,        // vector_map
    emit_dense_bias_table,  // dense_bias_table
};
static_assert(sizeof(kEmitters) / sizeof(kEmitters[0]) == static_cast<size_t>(ir::kNumOps),
              "every op needs an x86 emitter entry (nullptr if a pass must remove it)");

void check_deployable(const ir::Graph& g) {
  for (const Node& n : g.nodes) {
    if (!kEmitters[static_cast<int>(n.op)]) {
      user_error("x86 backend: node " + quote(n.name) + " (" + ir::op_name(n.op) +
                 ") cannot be emitted; it encodes free text at run time. Run the passes (gru_to_vector_map) so the "
                 "declared instructions become a table");
    }
    if (n.dtype != ir::DType::F32) {
      user_error("x86 backend: node " + quote(n.name) + " is " + ir::dtype_name(n.dtype) +
                 "; this backend emits the float path only (--quant float)");
    }
  }
  for (const auto& [name, t] : g.constants) {
    if (t.elided) user_error("x86 backend: constant " + quote(name) + " has no data (elided IR text)");
    if (t.dtype != ir::DType::F32) user_error("x86 backend: constant " + quote(name) + " is not f32");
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
}

// Unique C identifiers for IR names ('.' and '-' become '_').
std::map<std::string, std::string> make_idents(const ir::Graph& g) {
  std::vector<std::string> names;
  for (const ir::Input& in : g.inputs) names.push_back(in.name);
  for (const auto& [name, t] : g.constants) names.push_back(name);
  for (const Node& n : g.nodes) names.push_back(n.name);
  std::map<std::string, std::string> out;
  std::set<std::string> used;
  for (const std::string& name : names) {
    std::string id = name;
    for (char& ch : id) {
      if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '_';
    }
    std::string unique = id;
    for (int i = 2; used.count(unique); ++i) unique = id + "_" + std::to_string(i);
    used.insert(unique);
    out[name] = unique;
  }
  return out;
}

std::string file_header(const ir::Graph& g, const EmitOptions& opt, const std::string& file) {
  std::ostringstream os;
  os << "/* " << file << " -- generated by glider " << glider_version() << "; do not edit.\n"
     << " * command: " << comment_safe(opt.command_line.empty() ? "(library call)" : opt.command_line) << "\n"
     << " * model:   " << comment_safe(g.name) << " (" << comment_safe(opt.model_hash) << ")\n"
     << " * target:  x86, quant float\n */\n";
  return os.str();
}

// Weights blob: "GLIDERW1", payload bytes (u64 LE), payload FNV-1a 64 (u64 LE), then the
// payload: every constant's floats, in name order.
std::string make_blob(const ir::Graph& g) {
  std::string payload;
  for (const auto& [name, t] : g.constants) payload.append(static_cast<const char*>(t.raw()), t.byte_size());
  std::string blob = "GLIDERW1";
  auto put64 = [&](uint64_t v) {
    for (int i = 0; i < 8; ++i) blob += static_cast<char>((v >> (8 * i)) & 0xff);
  };
  put64(payload.size());
  put64(fnv1a64(payload.data(), payload.size()));
  return blob + payload;
}

}  // namespace

std::vector<EmittedFile> emit(const ir::Graph& g, const EmitOptions& opt) {
  if (!ir::is_valid_name(opt.prefix) || opt.prefix.find_first_of(".-") != std::string::npos) {
    user_error("--prefix " + quote(opt.prefix) + " must be a C identifier");
  }
  check_deployable(g);
  const std::string P = opt.prefix, PU = upper(opt.prefix);
  Ctx c{g, opt, make_idents(g), {}, {}, {}, {}};

  uint64_t weight_bytes = 0;
  for (const auto& [name, t] : g.constants) weight_bytes += t.byte_size();
  const bool external = weight_bytes > opt.embed_limit_bytes;

  // Weight pointers: const arrays, or offsets into the loaded blob.
  uint64_t offset = 0;
  for (const auto& [name, t] : g.constants) {
    c.weight[name] = external ? "(" + P + "_blob + " + std::to_string(offset) + ")" : P + "_w_" + c.id(name);
    offset += static_cast<uint64_t>(t.size());
  }
  const uint64_t blob_floats = offset;

  // Activation storage. Flatten is a view; ReLU works in place on a value only it reads.
  std::ostringstream buffers;
  const ir::Input* image = g.find_input_of_kind(ir::InputKind::Image);
  for (const ir::Input& in : g.inputs) {
    if (in.kind == ir::InputKind::Image) {
      c.storage[in.name] = P + "_v_" + c.id(in.name);
      buffers << "static float " << c.storage[in.name] << "[" << ir::num_elements(in.shape) << "];\n";
    }
  }
  const std::string logits = g.outputs[0].name;
  for (const Node& n : g.nodes) {
    const bool view = n.op == OpKind::Flatten;
    const Node* src = g.find_node(n.inputs[0]);
    const bool in_place = n.op == OpKind::Relu && src && src->op != OpKind::Flatten &&
                          g.users(n.inputs[0]).size() == 1 && n.inputs[0] != logits;
    if (view || in_place) {
      c.storage[n.name] = c.storage.at(n.inputs[0]);
    } else {
      c.storage[n.name] = P + "_v_" + c.id(n.name);
      buffers << "static float " << c.storage[n.name] << "[" << ir::num_elements(n.shape) << "];\n";
    }
  }

  c.body << "  glider_f32_from_u8(image, " << c_float(image->scale) << ", " << c.buf(image->name) << ", "
         << ir::num_elements(image->shape) << ");\n";
  for (const Node& n : g.nodes) {
    c.body << "  /* " << n.name << ": " << ir::op_name(n.op) << " -> f32" << ir::shape_str(n.shape) << " */\n";
    kEmitters[static_cast<int>(n.op)](c, n);
  }
  const int64_t num_actions = c.size(logits);
  const int64_t num_instructions = static_cast<int64_t>(g.instructions.size());

  std::vector<EmittedFile> files;

  // ---- PREFIX.h ----
  {
    std::ostringstream h;
    h << file_header(g, opt, P + ".h") << "#ifndef " << PU << "_H\n#define " << PU << "_H\n\n#include <stdint.h>\n\n"
      << "#define " << PU << "_IMAGE_HEIGHT " << image->shape[0] << "\n"
      << "#define " << PU << "_IMAGE_WIDTH " << image->shape[1] << "\n"
      << "#define " << PU << "_IMAGE_CHANNELS " << image->shape[2] << "\n"
      << "#define " << PU << "_IMAGE_BYTES " << ir::num_elements(image->shape) << " /* HWC, uint8 */\n"
      << "#define " << PU << "_NUM_INSTRUCTIONS " << num_instructions << "\n"
      << "#define " << PU << "_NUM_ACTIONS " << num_actions << "\n";
    if (external) h << "#define " << PU << "_WEIGHTS_EXTERNAL 1 /* weights load from " << P << "_weights.bin */\n";
    h << "\n#ifdef __cplusplus\nextern \"C\" {\n#endif\n\n";
    if (external) {
      h << "/* Loads and checks the weights blob. Returns 0, or -1 if the file cannot be read or is not the\n"
        << " * blob this code was generated with. */\n"
        << "int " << P << "_init_from_file(const char *path);\n"
        << "/* " << P << "_init_from_file(" << PU << "_WEIGHTS_FILE), default \"" << P << "_weights.bin\". */\n";
    } else {
      h << "/* Nothing to load: the weights are const arrays. Returns 0. */\n";
    }
    h << "int " << P << "_init(void);\n\n"
      << "/* Runs the policy on one HWC uint8 image for declared instruction `instruction_id`\n"
      << " * (0 <= id < " << PU << "_NUM_INSTRUCTIONS). Writes " << PU
      << "_NUM_ACTIONS logits if `logits` is not NULL.\n"
      << " * Returns the action (argmax of the logits), or -1 for a bad argument"
      << (external ? ", -2 if the weights are not loaded" : "") << ". Not reentrant. */\n"
      << "int " << P << "_run(const uint8_t *image, int instruction_id, float *logits);\n\n"
      << "/* The declared instruction with this id, or NULL. */\n"
      << "const char *" << P << "_instruction(int instruction_id);\n"
      << "/* The name of an action, or NULL. */\n"
      << "const char *" << P << "_action_name(int action);\n\n"
      << "#ifdef __cplusplus\n}\n#endif\n\n#endif /* " << PU << "_H */\n";
    files.push_back({P + ".h", h.str()});
  }

  // ---- PREFIX.c ----
  {
    std::ostringstream s;
    s << file_header(g, opt, P + ".c") << "#include \"" << P << ".h\"\n\n";
    if (external) s << "#include <stdio.h>\n";
    s << "#include <string.h>\n\n#include \"glider_f32.h\"\n\n";
    if (external) {
      s << "#ifndef " << PU << "_WEIGHTS_FILE\n#define " << PU << "_WEIGHTS_FILE \"" << P << "_weights.bin\"\n#endif\n\n"
        << "static float " << P << "_blob[" << blob_floats << "];\nstatic int " << P << "_loaded;\n\n";
    } else {
      s << "/* Weights (" << P << "_weights.c) */\n";
      for (const auto& [name, t] : g.constants) {
        s << "extern const float " << c.w(name) << "[" << t.size() << "];\n";
      }
      s << "\n";
    }
    s << "/* Activations */\n" << buffers.str() << "\n/* Kernel parameters */\n" << c.params.str() << "\n";
    s << "static const char *const " << P << "_instructions[" << std::max<int64_t>(num_instructions, 1) << "] = {";
    for (int64_t i = 0; i < num_instructions; ++i) s << (i ? ", " : "") << c_string(g.instructions[static_cast<size_t>(i)]);
    if (num_instructions == 0) s << "0";
    s << "};\nstatic const char *const " << P << "_actions[" << num_actions << "] = {";
    for (int64_t i = 0; i < num_actions; ++i) {
      const std::string name = i < static_cast<int64_t>(g.actions.size()) ? g.actions[static_cast<size_t>(i)]
                                                                           : "action" + std::to_string(i);
      s << (i ? ", " : "") << c_string(name);
    }
    s << "};\n\n";
    if (external) {
      s << "static uint64_t " << P << "_le64(const unsigned char *p) {\n  uint64_t v = 0;\n  int i;\n"
        << "  for (i = 7; i >= 0; --i) v = (v << 8) | p[i];\n  return v;\n}\n\n"
        << "int " << P << "_init_from_file(const char *path) {\n"
        << "  unsigned char head[24];\n  FILE *f;\n  uint64_t hash = 0xcbf29ce484222325ULL;\n  size_t i;\n"
        << "  const unsigned char *bytes = (const unsigned char *)" << P << "_blob;\n"
        << "  " << P << "_loaded = 0;\n"
        << "  if (path == NULL || (f = fopen(path, \"rb\")) == NULL) return -1;\n"
        << "  if (fread(head, 1, sizeof head, f) != sizeof head || memcmp(head, \"GLIDERW1\", 8) != 0 ||\n"
        << "      " << P << "_le64(head + 8) != (uint64_t)sizeof " << P << "_blob ||\n"
        << "      fread(" << P << "_blob, 1, sizeof " << P << "_blob, f) != sizeof " << P << "_blob) {\n"
        << "    fclose(f);\n    return -1;\n  }\n  fclose(f);\n"
        << "  for (i = 0; i < sizeof " << P << "_blob; ++i) {\n    hash ^= bytes[i];\n    hash *= 0x100000001b3ULL;\n  }\n"
        << "  if (hash != " << P << "_le64(head + 16)) return -1;\n"
        << "  " << P << "_loaded = 1;\n  return 0;\n}\n\n"
        << "int " << P << "_init(void) { return " << P << "_init_from_file(" << PU << "_WEIGHTS_FILE); }\n\n";
    } else {
      s << "int " << P << "_init(void) { return 0; }\n\n";
    }
    s << "const char *" << P << "_instruction(int instruction_id) {\n"
      << "  return instruction_id >= 0 && instruction_id < " << PU << "_NUM_INSTRUCTIONS ? " << P
      << "_instructions[instruction_id] : NULL;\n}\n\n"
      << "const char *" << P << "_action_name(int action) {\n"
      << "  return action >= 0 && action < " << PU << "_NUM_ACTIONS ? " << P << "_actions[action] : NULL;\n}\n\n"
      << "int " << P << "_run(const uint8_t *image, int instruction_id, float *logits) {\n"
      << "  if (image == NULL || instruction_id < 0 || instruction_id >= " << PU << "_NUM_INSTRUCTIONS) return -1;\n";
    if (external) s << "  if (!" << P << "_loaded) return -2;\n";
    s << c.body.str() << "  if (logits != NULL) memcpy(logits, " << c.buf(logits) << ", " << num_actions
      << " * sizeof(float));\n"
      << "  return (int)glider_f32_argmax(" << c.buf(logits) << ", " << num_actions << ");\n}\n";
    files.push_back({P + ".c", s.str()});
  }

  // ---- weights ----
  if (external) {
    files.push_back({P + "_weights.bin", make_blob(g)});
  } else {
    std::ostringstream s;
    s << file_header(g, opt, P + "_weights.c");
    for (const auto& [name, t] : g.constants) {
      s << "\n/* " << name << ": f32" << ir::shape_str(t.shape) << " */\n"
        << "extern const float " << c.w(name) << "[" << t.size() << "];\n"
        << "const float " << c.w(name) << "[" << t.size() << "] = {";
      for (int64_t i = 0; i < t.size(); ++i) {
        s << (i % 8 == 0 ? "\n  " : " ") << c_float(t.f32[static_cast<size_t>(i)]) << ",";
      }
      s << "\n};\n";
    }
    files.push_back({P + "_weights.c", s.str()});
  }

  for (const char* name : {"glider_f32.h", "glider_f32.c"}) {
    const std::string_view text = runtime::embedded_file(name);
    GLIDER_INTERNAL_CHECK(!text.empty(), std::string("runtime file not embedded: ") + name);
    files.push_back({name, std::string(text)});
  }
  return files;
}

}  // namespace glider::backends::x86
