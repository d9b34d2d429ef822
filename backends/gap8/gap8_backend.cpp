#include "backends/gap8/gap8_backend.h"

#include <algorithm>
#include <map>
#include <sstream>

#include "backends/c_emit.h"
#include "ir/ops.h"
#include "ir/support.h"
#include "passes/lower.h"
#include "passes/plan_memory.h"
#include "passes/sparsify.h"
#include "passes/tile.h"
#include "runtime/embedded.h"
#include "runtime/gap8/glider_gap8_q8.h"

namespace glider::backends::gap8 {

namespace {

using ir::TiledKind;
using passes::LoopOrder;

int64_t align4(int64_t n) { return (n + 3) & ~int64_t{3}; }
int64_t ceil_div(int64_t a, int64_t b) { return (a + b - 1) / b; }

// One tiled layer with its L1 layout, as lowered (passes/lower.h; blocking DMA: one
// buffer per tensor).
struct Layer {
  const ir::Node* node = nullptr;
  const passes::LoweredLayer* lowered = nullptr;
  passes::LayerShape l;
  passes::Tiling t;
  int64_t in_off = 0, w_off = 0, bias_off = 0, mult_off = 0, shift_off = 0, out_off = 0, acc_off = 0, col_off = 0, end = 0;
  int64_t in_bytes = 0, w_bytes = 0, ch_bytes = 0, out_bytes = 0, acc_bytes = 0, col_bytes = 0;
  int64_t l3_offset = -1;  // weights in the weights file, or -1 when resident in L2
  // A convolution whose im2col scratch would not fit L1 runs the portable kernel
  // (glider_gap8_conv_uses_im2col), with the zero point per term: its bias stays as is.
  bool portable = false;
  // A pruned dense layer (sparse=[1]): its weights as one blob of tiles, each either
  // compressed rows (u16 row pointers, u16 columns, i8 values) or, where that would not be
  // smaller, the dense block; `tiles` holds {offset, bytes, compressed} per tile, n-major.
  bool sparse = false;
  std::string blob;
  std::vector<uint32_t> tiles;
  std::map<std::string, int> copies;  // buffer -> 1, or 2 when double-buffered (overlapped DMA)
  // The L1 address of buffer `name` (offset `off`, `bytes` a copy) in copy `slot` (a C
  // expression), or its only copy.
  std::string at(const std::string& L1, const std::string& name, int64_t off, int64_t bytes, const std::string& slot) const {
    auto it = copies.find(name);
    if (it == copies.end() || it->second == 1) return "(" + L1 + " + " + std::to_string(off) + ")";
    return "(" + L1 + " + " + std::to_string(off) + " + " + slot + " * " + std::to_string(bytes) + ")";
  }
};

Layer layout(const ir::Node& n, const passes::LayerShape& l, const passes::Tiling& t, const passes::LoweredLayer& lowered) {
  Layer y;
  y.node = &n;
  y.lowered = &lowered;
  y.l = l;
  y.t = t;
  auto place = [&](const char* name, int64_t* off, int64_t* bytes) {
    if (const passes::Buffer* b = lowered.find_buffer(name)) {
      y.copies[name] = b->copies;
      *off = b->offset;
      if (bytes) *bytes = b->bytes;
    }
  };
  place("input", &y.in_off, &y.in_bytes);
  place("weights", &y.w_off, &y.w_bytes);
  place("bias", &y.bias_off, &y.ch_bytes);
  place("multiplier", &y.mult_off, nullptr);
  place("shift", &y.shift_off, nullptr);
  place("output", &y.out_off, &y.out_bytes);
  place("acc", &y.acc_off, &y.acc_bytes);
  place("im2col", &y.col_off, &y.col_bytes);
  y.end = lowered.l1_bytes;
  y.portable = lowered.kernel.kernel == passes::Kernel::Q8ConvPortable;
  return y;
}

std::string str(int64_t v) { return std::to_string(v); }

// The kernel whose worker runs layer `y`: the lowered kernel, except that a layer pruned
// with sparse=[1] always runs the compressed-tile worker (its tiles hold the blob's
// format even when no weight is zero, where the lowered IR still says dense).
passes::Kernel worker_kernel(const Layer& y) { return y.sparse ? passes::Kernel::Q8DenseCsr : y.lowered->kernel.kernel; }
const char* worker(const Layer& y) { return passes::kernel_info(worker_kernel(y)).worker; }

// The layer's lowered IR as a comment above its function: what the code below does.
std::string lowered_comment(const passes::LoweredLayer& lowered) {
  std::string text = passes::print_lowered(lowered), out = "/* lowered IR (passes/lowered.h):\n";
  size_t pos = 0;
  while (pos < text.size()) {
    const size_t end = text.find('\n', pos);
    out += " *   " + text.substr(pos, end - pos) + "\n";
    pos = end + 1;
  }
  return out + " */\n";
}

// An overlapped dense layer's weight tile `u` (a PREFIX_dtile variable): its offset in the
// weights (tile-major when from L3; a compressed tile's from the tile table) and its size.
std::string dense_w_offset(const Layer& y, const std::string& tinfo, int64_t ntk, const std::string& u) {
  return y.sparse ? tinfo + "[3 * (" + u + ".nt * " + str(ntk) + " + " + u + ".kt)]"
                  : "(uint32_t)" + u + ".n0 * " + str(y.l.in_c) + " + (uint32_t)" + u + ".nn * " + u + ".k0";
}
std::string dense_w_size(const Layer& y, const std::string& tinfo, int64_t ntk, const std::string& u) {
  return y.sparse ? tinfo + "[3 * (" + u + ".nt * " + str(ntk) + " + " + u + ".kt) + 1]" : "(uint32_t)(" + u + ".nn * " + u + ".nk)";
}

class Emitter {
 public:
  Emitter(const ir::Graph& g, const EmitOptions& opt, const ir::Target& target)
      : g_(g), opt_(opt), target_(target), P(opt.prefix), PU(upper(opt.prefix)) {}

  EmitResult run();

 private:
  void check();
  std::string l2(const std::string& value) const;  // (uint8_t *) expression of an activation buffer
  std::string dma(const std::string& what, const std::string& dir, const std::string& ext, const std::string& ext_base,
                  const std::string& ext_bytes, const std::string& loc, const std::string& loc_base, int64_t loc_bytes,
                  const std::string& size, const std::string& stride, const std::string& length, const std::string& indent);
  std::string ext_read(const Layer& y, const std::string& offset, const std::string& size, const std::string& indent) const;
  std::string ext_helpers(bool ram, bool flash) const;
  void emit_window_layer(const Layer& y);
  void emit_window_layer_overlapped(const Layer& y);
  void emit_dense_layer_overlapped(const Layer& y);
  void emit_dense_overlapped_run(const Layer& y);
  std::string async_dma(const std::string& what, const std::string& queue, const std::string& dir, const std::string& ext,
                        const std::string& ext_base, const std::string& ext_bytes, const std::string& loc,
                        const std::string& loc_base, int64_t loc_bytes, const std::string& size, const std::string& stride,
                        const std::string& length, const std::string& indent);
  void emit_dense_layer(const Layer& y);
  void build_sparse_blob(Layer& y) const;
  void correct_biases();
  std::string weight_ref(const std::string& constant) const { return P + "_w_" + ident_.at(constant); }

  // A layer's weights as they go into the weights file, and where the plan puts them.
  struct Image {
    size_t layer;
    std::string bytes;
    std::vector<int64_t> cuts;  // tile boundaries within `bytes`, in file order
    int64_t ram_cap = 0;        // the plan's HyperRAM share (split layers)
  };
  struct WeightImages {
    std::vector<Image> in_ram, split, in_flash;
  };
  WeightImages build_layers();
  void place_weights_file(WeightImages images);
  EmittedFile header_file() const;
  EmittedFile source_file() const;
  void source_declarations(std::ostringstream& s) const;
  void source_helpers(std::ostringstream& s) const;
  void cluster_entry(std::ostringstream& s) const;
  void init_function(std::ostringstream& s) const;
  void run_function(std::ostringstream& s) const;
  EmittedFile weights_source() const;

  const ir::Graph& g_;
  const EmitOptions& opt_;
  const ir::Target& target_;
  const std::string P, PU;
  passes::LoweredGraph lowered_;
  passes::MemoryPlan plan_;
  std::map<std::string, ir::Tensor> consts_;
  std::map<std::string, std::string> ident_;
  std::map<std::string, std::string> buffer_;  // value -> the activation holding it (flatten is a view)
  std::vector<Layer> layers_;
  std::string l3_image_;  // the weights file: [HyperRAM part | HyperFlash part]
  int64_t ram_bytes_ = 0;  // its first ram_bytes_ bytes are copied to HyperRAM at init
  int64_t stage_bytes_ = 0;
  int64_t l1_needed_ = 0;  // the largest layer's L1 bytes
  std::ostringstream fn_;  // layer functions
  std::ostringstream prefetch_fn_, prefetch_decl_;  // overlapped DMA: a later layer's weights read early
};

void Emitter::check() {
  if (!ir::is_quantized(g_)) user_error("gap8 backend: the graph must be quantised (--quant int8): GAP8's cluster has no FPU");
  for (const ir::Node& n : g_.nodes) {
    const std::string why = unsupported(g_, n);
    if (!why.empty()) user_error("gap8 backend: node " + quote(n.name) + " (" + ir::op_name(n.op) + "): " + why);
    if (ir::op_traits(n.op).role != ir::OpRole::Compute) continue;
    if (!passes::tiling_of(n)) {
      user_error("gap8 backend: layer " + quote(n.name) + " has no tiles; compile with --target-desc (and --tiles), "
                 "or run glider tune first");
    }
  }
  if (g_.outputs.size() != 1 || g_.find_node(g_.outputs[0].name)->dtype != ir::DType::I32) {
    user_error("gap8 backend: the graph must have one output, the int32 action logits");
  }
  for (const auto& [name, p] : plan_.tensors) {
    if (p.level != "l2" && name.find(".weights") == std::string::npos) {
      user_error("gap8 backend: activation " + quote(name) + " does not fit L2 and would stream from L3; this backend "
                 "keeps activations in L2 (use a smaller image)");
    }
  }
}

std::string Emitter::l2(const std::string& value) const {
  const passes::Placement& p = plan_.tensors.at(buffer_.at(value));
  return "(" + P + "_L2 + " + str(p.offset) + ")";
}

// A checked transfer: GLIDER_DMA_CHECK (a no-op with the GAP SDK) then the DMA helper,
// which keeps every command within the hardware's limits and waits for it.
std::string Emitter::dma(const std::string& what, const std::string& dir, const std::string& ext, const std::string& ext_base,
                         const std::string& ext_bytes, const std::string& loc, const std::string& loc_base,
                         int64_t loc_bytes, const std::string& size, const std::string& stride,
                         const std::string& length, const std::string& indent) {
  std::ostringstream s;
  s << indent << "GLIDER_DMA_CHECK(\"" << what << "\", " << ext << ", " << ext_base << ", " << ext_bytes << ", " << loc
    << ", " << loc_base << ", " << loc_bytes << ", " << size << ", " << (stride.empty() ? length : stride) << ", " << length
    << ");\n";
  if (stride.empty() || stride == length) {
    s << indent << P << "_dma_1d(GLIDER_ADDR(" << ext << "), GLIDER_ADDR(" << loc << "), " << size << ", " << dir << ");\n";
  } else {
    s << indent << P << "_dma_2d(GLIDER_ADDR(" << ext << "), GLIDER_ADDR(" << loc << "), " << size << ", " << stride << ", "
      << length << ", " << dir << ");\n";
  }
  return s.str();
}

// Reads weights of layer `y` from outside L2 into the staging buffer: HyperRAM, or the
// weights file in HyperFlash's read-only file system.
std::string Emitter::ext_read(const Layer& y, const std::string& offset, const std::string& size,
                              const std::string& indent) const {
  return indent + P + "_ext_read(" + str(y.l3_offset) + " + " + offset + ", " + P + "_STAGE, " + size + ");\n";
}

// The reads of weights from outside L2, by offset in the weights file: below its HyperRAM
// part from HyperRAM (pi_cl_ram_read), beyond it from the file in HyperFlash
// (pi_cl_fs_copy, a remote call to the FC). Started and waited for apart; a failed file
// read sets the fault policy_run returns.
std::string Emitter::ext_helpers(bool ram, bool flash) const {
  std::ostringstream s;
  s << "/* A weights read from outside L2 (" << (ram && flash ? "HyperRAM below offset " + PU + "_HYPERRAM_BYTES, HyperFlash beyond"
                                                 : ram   ? "HyperRAM"
                                                         : "HyperFlash")
    << "). */\ntypedef struct {\n";
  if (ram) s << "  pi_cl_ram_req_t ram;\n";
  if (flash) s << "  pi_cl_fs_req_t fs;\n";
  s << "  uint32_t size;\n  int32_t flash;\n} " << P << "_ext_req;\n\n"
    << "static void " << P << "_ext_start(uint32_t offset, uint8_t *dst, uint32_t size, " << P << "_ext_req *r) {\n"
    << "  r->size = size;\n";
  const std::string ram_call = "pi_cl_ram_read(&" + P + "_ram, " + P + "_ram_base + offset, dst, size, &r->ram);";
  const std::string fs_call = "pi_cl_fs_copy(" + P + "_file, offset, dst, size, 1, &r->fs);";
  if (ram && flash) {
    s << "  r->flash = offset >= " << PU << "_HYPERRAM_BYTES;\n  if (r->flash) {\n    " << fs_call << "\n  } else {\n    "
      << ram_call << "\n  }\n";
  } else {
    s << "  r->flash = " << (flash ? 1 : 0) << ";\n  " << (flash ? fs_call : ram_call) << "\n";
  }
  s << "}\n\nstatic void " << P << "_ext_wait(" << P << "_ext_req *r) {\n";
  const std::string ram_wait = "pi_cl_ram_read_wait(&r->ram);";
  const std::string fs_wait = "if (pi_cl_fs_wait(&r->fs) != (int32_t)r->size) " + P + "_fault = -7;";
  if (ram && flash) {
    s << "  if (r->flash) {\n    " << fs_wait << "\n  } else {\n    " << ram_wait << "\n  }\n";
  } else {
    s << "  " << (flash ? fs_wait : ram_wait) << "\n";
  }
  s << "}\n\n";
  if (target_.dma_blocking) {
    s << "static void " << P << "_ext_read(uint32_t offset, uint8_t *dst, uint32_t size) {\n  " << P << "_ext_req r;\n  " << P
      << "_ext_start(offset, dst, size, &r);\n  " << P << "_ext_wait(&r);\n}\n\n";
  }
  return s.str();
}

// conv2d and maxpool2d: output rows x cols x channels tiles with input halos.
void Emitter::emit_window_layer(const Layer& y) {
  const passes::LayerShape& l = y.l;
  const passes::Tiling& t = y.t;
  const ir::Node& n = *y.node;
  const bool conv = l.kind == TiledKind::Conv;
  const std::string id = ident_.at(n.name), L1 = P + "_L1";
  const int64_t nty = ceil_div(l.out_h, t.rows), ntx = ceil_div(l.out_w, t.cols), ntc = ceil_div(l.out_c, t.channels);
  const std::string in = l2(n.inputs[0]), out = l2(n.name);
  const std::string in_size = str(l.in_h * l.in_w * l.in_c), out_size = str(l.out_h * l.out_w * l.out_c);
  const int32_t in_zp = ir::value_quant(g_, n.inputs[0])->zero_point;
  const ir::QuantInfo& q = *n.quant;
  const std::string ind = "    ";

  fn_ << lowered_comment(*y.lowered);
  fn_ << "/* " << n.name << ": " << ir::op_name(n.op) << " u8" << ir::shape_str(n.shape) << ", tiles " << t.rows << "x"
      << t.cols << "x" << t.channels << " (" << nty << "x" << ntx << "x" << ntc << "), "
      << (t.order == LoopOrder::WeightsOuter ? "weights outer" : "inputs outer") << ", cores split "
      << (t.split == passes::CoreSplit::Rows       ? "pixels"
          : t.split == passes::CoreSplit::Channels ? "channels"
                                                   : std::to_string(passes::channel_groups(t.split, target_.cores)) +
                                                         " channel groups sharing the pixels")
      << (y.l3_offset >= 0 ? ", weights from L3" : "")
      << " */\nstatic void " << P << "_layer_" << id << "(void) {\n"
      << "  " << P << "_window_job job;\n"
      << "  int32_t ty, tx, ct, tile = 0, loaded_in = -1" << (conv ? ", loaded_w = -1" : "") << ";\n";
  const std::string loop_c = "for (ct = 0; ct < " + str(ntc) + "; ++ct)";
  const std::string loop_s = "for (ty = 0; ty < " + str(nty) + "; ++ty)\n  for (tx = 0; tx < " + str(ntx) + "; ++tx)";
  fn_ << "  " << (t.order == LoopOrder::WeightsOuter ? loop_c + "\n  " + loop_s : loop_s + "\n  " + loop_c) << " {\n";
  fn_ << ind << "const int32_t c0 = ct * " << t.channels << ", nc = " << l.out_c << " - c0 < " << t.channels << " ? "
      << l.out_c << " - c0 : " << t.channels << ";\n"
      << ind << "const int32_t oy0 = ty * " << t.rows << ", nr = " << l.out_h << " - oy0 < " << t.rows << " ? " << l.out_h
      << " - oy0 : " << t.rows << ";\n"
      << ind << "const int32_t ox0 = tx * " << t.cols << ", ncol = " << l.out_w << " - ox0 < " << t.cols << " ? "
      << l.out_w << " - ox0 : " << t.cols << ";\n"
      << ind << "const int32_t ylo = oy0 * " << l.sh << " - " << l.pt << ", yhi = (oy0 + nr - 1) * " << l.sh << " - "
      << l.pt << " + " << l.kh << ";\n"
      << ind << "const int32_t xlo = ox0 * " << l.sw << " - " << l.pl << ", xhi = (ox0 + ncol - 1) * " << l.sw << " - "
      << l.pl << " + " << l.kw << ";\n"
      << ind << "const int32_t iy0 = ylo < 0 ? 0 : ylo, iy1 = yhi > " << l.in_h << " ? " << l.in_h << " : yhi;\n"
      << ind << "const int32_t ix0 = xlo < 0 ? 0 : xlo, ix1 = xhi > " << l.in_w << " ? " << l.in_w << " : xhi;\n"
      << ind << "const int32_t spatial = ty * " << ntx << " + tx;\n"
      << ind << "GLIDER_TILE(\"" << n.name << "\", tile);\n";
  if (conv) {
    const int64_t kw_bytes = l.weights_per_channel();
    const std::string w = weight_ref(n.inputs[1]);
    fn_ << ind << "if (ct != loaded_w) {\n";
    if (y.l3_offset >= 0) {
      fn_ << ext_read(y, "(uint32_t)c0 * " + str(kw_bytes), "(uint32_t)nc * " + str(kw_bytes), ind + "  ")
          << dma(n.name + " weights", "PI_CL_DMA_DIR_EXT2LOC", P + "_STAGE", P + "_STAGE", str(stage_bytes_),
                 "(" + L1 + " + " + str(y.w_off) + ")", L1 + " + " + str(y.w_off), y.w_bytes, "nc * " + str(kw_bytes), "",
                 "nc * " + str(kw_bytes), ind + "  ");
    } else {
      fn_ << dma(n.name + " weights", "PI_CL_DMA_DIR_EXT2LOC", "(" + w + " + c0 * " + str(kw_bytes) + ")", w,
                 str(l.out_c * kw_bytes), "(" + L1 + " + " + str(y.w_off) + ")", L1 + " + " + str(y.w_off), y.w_bytes,
                 "nc * " + str(kw_bytes), "", "nc * " + str(kw_bytes), ind + "  ");
    }
    for (auto [what, cname, off] : {std::tuple<const char*, std::string, int64_t>{"bias", n.inputs[2], y.bias_off},
                                    {"multiplier", n.name + ".multiplier", y.mult_off},
                                    {"shift", n.name + ".shift", y.shift_off}}) {
      const std::string arr = weight_ref(cname);
      fn_ << dma(n.name + " " + what, "PI_CL_DMA_DIR_EXT2LOC", "(" + arr + " + c0)", arr, str(l.out_c * 4),
                 "(" + L1 + " + " + str(off) + ")", L1 + " + " + str(off), y.ch_bytes, "nc * 4", "", "nc * 4", ind + "  ");
    }
    fn_ << ind << "  loaded_w = ct;\n" << ind << "}\n";
  }
  fn_ << ind << "if (spatial != loaded_in) {\n"
      << dma(n.name + " input", "PI_CL_DMA_DIR_EXT2LOC",
             "(" + in + " + (iy0 * " + str(l.in_w) + " + ix0) * " + str(l.in_c) + ")", in, in_size,
             "(" + L1 + " + " + str(y.in_off) + ")", L1 + " + " + str(y.in_off), y.in_bytes,
             "(iy1 - iy0) * (ix1 - ix0) * " + str(l.in_c), str(l.in_w * l.in_c), "(ix1 - ix0) * " + str(l.in_c), ind + "  ")
      << ind << "  loaded_in = spatial;\n" << ind << "}\n";
  // Tile-local geometry: the window starts at (iy0, ix0); what lies before it is padding.
  fn_ << ind << "job.p.in_h = iy1 - iy0; job.p.in_w = ix1 - ix0; job.p.in_c = " << l.in_c << ";\n"
      << ind << "job.p.out_h = nr; job.p.out_w = ncol; job.p.out_c = nc;\n"
      << ind << "job.p.k_h = " << l.kh << "; job.p.k_w = " << l.kw << "; job.p.stride_h = " << l.sh << "; job.p.stride_w = "
      << l.sw << ";\n"
      << ind << "job.p.pad_top = iy0 - ylo; job.p.pad_left = ix0 - xlo;\n"
      << ind << "job.in = " << L1 << " + " << y.in_off << "; job.out = " << L1 << " + " << y.out_off << ";\n"
      << ind << "job.channel_groups = " << passes::channel_groups(t.split, target_.cores) << ";\n";
  if (conv) {
    fn_ << ind << "job.col = " << L1 << " + " << y.col_off << "; job.col_bytes = " << y.col_bytes / target_.cores << ";\n";
    fn_ << ind << "job.w = (const int8_t *)(" << L1 << " + " << y.w_off << ");\n"
        << ind << "job.bias = (const int32_t *)(" << L1 << " + " << y.bias_off << ");\n"
        << ind << "job.q.in_zp = " << in_zp << "; job.q.out_zp = " << q.zero_point << "; job.q.act_min = "
        << (ir::has_relu(n) ? q.zero_point : 0) << "; job.q.act_max = 255;\n"
        << ind << "job.q.multiplier = (const int32_t *)(" << L1 << " + " << y.mult_off << ");\n"
        << ind << "job.q.shift = (const int32_t *)(" << L1 << " + " << y.shift_off << ");\n"
        << ind << "pi_cl_team_fork(" << P << "_CORES, " << P << "_" << worker(y) << ", &job);\n";
  } else {
    fn_ << ind << "pi_cl_team_fork(" << P << "_CORES, " << P << "_" << worker(y) << ", &job);\n";
  }
  // Store: whole rows of all channels in one 2-D transfer, else one per output row.
  fn_ << ind << "if (nc == " << l.out_c << ") {\n"
      << dma(n.name + " output", "PI_CL_DMA_DIR_LOC2EXT", "(" + out + " + (oy0 * " + str(l.out_w) + " + ox0) * " +
                 str(l.out_c) + ")", out, out_size, "(" + L1 + " + " + str(y.out_off) + ")", L1 + " + " + str(y.out_off),
             y.out_bytes, "nr * ncol * " + str(l.out_c), str(l.out_w * l.out_c), "ncol * " + str(l.out_c), ind + "  ")
      << ind << "} else {\n" << ind << "  int32_t r;\n" << ind << "  for (r = 0; r < nr; ++r) {\n"
      << dma(n.name + " output", "PI_CL_DMA_DIR_LOC2EXT",
             "(" + out + " + ((oy0 + r) * " + str(l.out_w) + " + ox0) * " + str(l.out_c) + " + c0)", out, out_size,
             "(" + L1 + " + " + str(y.out_off) + " + r * ncol * nc)", L1 + " + " + str(y.out_off), y.out_bytes, "ncol * nc",
             str(l.out_c), "nc", ind + "    ")
      << ind << "  }\n" << ind << "}\n" << ind << "++tile;\n  }\n}\n\n";
}

// The GAP8 kernels multiply raw u8 activations (runtime/gap8/glider_gap8_q8.h): each
// conv and (unpruned) dense layer's bias becomes bias - in_zp * sum(weights) of its
// channel, every row of a bias table alike. Pruned layers keep the per-term zero point.
void Emitter::correct_biases() {
  std::map<std::string, int> uses;
  for (const ir::Node& n : g_.nodes)
    for (const std::string& in : n.inputs) ++uses[in];
  for (const Layer& y : layers_) {
    if (y.l.kind == TiledKind::Pool || y.sparse || y.portable) continue;
    const ir::Node& n = *y.node;
    const std::string& name = n.inputs[2];
    GLIDER_INTERNAL_CHECK(uses[name] == 1 && consts_.count(name), "gap8 backend: bias " + name + " of " + n.name +
                                                                       " is shared or not a constant");
    const ir::Tensor& w = *g_.find_constant(n.inputs[1]);
    const int32_t in_zp = ir::value_quant(g_, n.inputs[0])->zero_point;
    const int64_t channels = y.l.out_c, k = static_cast<int64_t>(w.i8.size()) / channels;
    ir::Tensor& bias = consts_.at(name);
    GLIDER_INTERNAL_CHECK(bias.dtype == ir::DType::I32 && static_cast<int64_t>(bias.i32.size()) % channels == 0,
                          "gap8 backend: bias " + name + " is not int32 per output channel");
    for (size_t i = 0; i < bias.i32.size(); ++i) {
      const int64_t c = static_cast<int64_t>(i) % channels;
      bias.i32[i] = glider_gap8_correct_bias(bias.i32[i], w.i8.data() + c * k, static_cast<int32_t>(k), in_zp);
    }
  }
}

void Emitter::build_sparse_blob(Layer& y) const {
  const ir::Tensor& w = *g_.find_constant(y.node->inputs[1]);
  const int64_t K = y.l.in_c, N = y.l.out_c;
  y.sparse = true;
  for (int64_t n0 = 0; n0 < N; n0 += y.t.channels) {
    const int64_t nn = std::min(y.t.channels, N - n0);
    for (int64_t k0 = 0; k0 < K; k0 += y.t.cols) {
      const int64_t nk = std::min(y.t.cols, K - k0);
      ir::Tensor block = ir::Tensor::zeros(ir::DType::I8, {nn, nk});
      for (int64_t r = 0; r < nn; ++r)
        std::copy_n(w.i8.begin() + (n0 + r) * K + k0, nk, block.i8.begin() + r * nk);
      const passes::CsrI8 csr = passes::compress_rows_i8(block, y.node->name);
      const int64_t csr_bytes = 2 * (nn + 1) + 3 * csr.nnz();
      const bool compressed = csr_bytes < nn * nk && csr.nnz() < 65536;
      std::string bytes;
      if (compressed) {
        for (int32_t v : csr.row_ptr) bytes.append(reinterpret_cast<const char*>(&v), 2);  // little-endian u16
        for (uint16_t c : csr.col) bytes.append(reinterpret_cast<const char*>(&c), 2);
        bytes.append(reinterpret_cast<const char*>(csr.val.data()), csr.val.size());
      } else {
        bytes.assign(reinterpret_cast<const char*>(block.i8.data()), block.i8.size());
      }
      y.tiles.push_back(static_cast<uint32_t>(y.blob.size()));
      y.tiles.push_back(static_cast<uint32_t>(bytes.size()));
      y.tiles.push_back(compressed ? 1u : 0u);
      y.blob += bytes;
      y.blob.resize(static_cast<size_t>(align4(static_cast<int64_t>(y.blob.size()))), '\0');
    }
  }
}

// dense and dense_bias_table: output-neuron tiles x input chunks, int32 partial sums in L1
// when the input is chunked.
void Emitter::emit_dense_layer(const Layer& y) {
  const passes::LayerShape& l = y.l;
  const passes::Tiling& t = y.t;
  const ir::Node& n = *y.node;
  const std::string id = ident_.at(n.name), L1 = P + "_L1";
  const int64_t K = l.in_c, N = l.out_c;
  const int64_t ntn = ceil_div(N, t.channels), ntk = ceil_div(K, t.cols);
  const bool i32 = l.out_elem == 4;
  const std::string in = l2(n.inputs[0]), out = l2(n.name);
  const int32_t in_zp = ir::value_quant(g_, n.inputs[0])->zero_point;
  const ir::QuantInfo& q = *n.quant;
  const bool table = n.op == ir::OpKind::DenseBiasTable;
  const std::string bias = weight_ref(n.inputs[2]);
  const std::string bias_row = table ? "(" + bias + " + " + P + "_current_instruction * " + str(N) + ")" : bias;
  const std::string ind = "    ";

  fn_ << lowered_comment(*y.lowered);
  fn_ << "/* " << n.name << ": " << ir::op_name(n.op) << " " << (i32 ? "i32" : "u8") << "[" << N << "], tiles of " << t.channels
      << " outputs x " << t.cols << " inputs (" << ntn << "x" << ntk << "), "
      << (t.order == LoopOrder::WeightsOuter ? "outputs outer" : "input chunks outer")
      << (y.l3_offset >= 0 ? ", weights from L3 (tile-major)" : "") << " */\nstatic void " << P << "_layer_" << id
      << "(void) {\n  " << P << "_dense_job job;\n"
      << "  int32_t nt, kt, tile = 0, loaded_in = -1;\n";
  const std::string loop_n = "for (nt = 0; nt < " + str(ntn) + "; ++nt)";
  const std::string loop_k = "for (kt = 0; kt < " + str(ntk) + "; ++kt)";
  fn_ << "  " << (t.order == LoopOrder::WeightsOuter ? loop_n + "\n  " + loop_k : loop_k + "\n  " + loop_n) << " {\n"
      << ind << "const int32_t n0 = nt * " << t.channels << ", nn = " << N << " - n0 < " << t.channels << " ? " << N
      << " - n0 : " << t.channels << ";\n"
      << ind << "const int32_t k0 = kt * " << t.cols << ", nk = " << K << " - k0 < " << t.cols << " ? " << K
      << " - k0 : " << t.cols << ";\n"
      << ind << "GLIDER_TILE(\"" << n.name << "\", tile);\n"
      << ind << "if (kt != loaded_in) {\n"
      << dma(n.name + " input", "PI_CL_DMA_DIR_EXT2LOC", "(" + in + " + k0)", in, str(K), "(" + L1 + " + " + str(y.in_off) + ")",
             L1 + " + " + str(y.in_off), y.in_bytes, "nk", "", "nk", ind + "  ")
      << ind << "  loaded_in = kt;\n" << ind << "}\n";
  if (y.sparse) {
    const std::string tinfo = P + "_tiles_" + id;
    fn_ << ind << "const uint32_t *ti = " << tinfo << " + 3 * (nt * " << ntk << " + kt); /* offset, bytes, compressed */\n";
    if (y.l3_offset >= 0) {
      fn_ << ext_read(y, "ti[0]", "ti[1]", ind)
          << dma(n.name + " weights", "PI_CL_DMA_DIR_EXT2LOC", P + "_STAGE", P + "_STAGE", str(stage_bytes_),
                 "(" + L1 + " + " + str(y.w_off) + ")", L1 + " + " + str(y.w_off), y.w_bytes, "ti[1]", "", "ti[1]", ind);
    } else {
      const std::string blob = P + "_sparse_" + id;
      fn_ << dma(n.name + " weights", "PI_CL_DMA_DIR_EXT2LOC", "(" + blob + " + ti[0])", blob,
                 str(static_cast<int64_t>(y.blob.size())), "(" + L1 + " + " + str(y.w_off) + ")", L1 + " + " + str(y.w_off),
                 y.w_bytes, "ti[1]", "", "ti[1]", ind);
    }
    fn_ << ind << "job.csr = (int32_t)ti[2];\n";
  } else if (y.l3_offset >= 0) {
    fn_ << ext_read(y, "(uint32_t)n0 * " + str(K) + " + (uint32_t)nn * k0", "(uint32_t)(nn * nk)", ind)
        << dma(n.name + " weights", "PI_CL_DMA_DIR_EXT2LOC", P + "_STAGE", P + "_STAGE", str(stage_bytes_),
               "(" + L1 + " + " + str(y.w_off) + ")", L1 + " + " + str(y.w_off), y.w_bytes, "nn * nk", "", "nn * nk", ind);
  } else {
    const std::string w = weight_ref(n.inputs[1]);
    fn_ << dma(n.name + " weights", "PI_CL_DMA_DIR_EXT2LOC", "(" + w + " + n0 * " + str(K) + " + k0)", w, str(N * K),
               "(" + L1 + " + " + str(y.w_off) + ")", L1 + " + " + str(y.w_off), y.w_bytes, "nn * nk", str(K), "nk", ind);
  }
  fn_ << ind << "if (kt == 0) {\n"
      << dma(n.name + " bias", "PI_CL_DMA_DIR_EXT2LOC", "(" + bias_row + " + n0)", bias,
             str(table ? static_cast<int64_t>(g_.instructions.size()) * N * 4 : N * 4), "(" + L1 + " + " + str(y.bias_off) + ")",
             L1 + " + " + str(y.bias_off), y.ch_bytes, "nn * 4", "", "nn * 4", ind + "  ")
      << ind << "}\n" << ind << "if (kt == " << ntk - 1 << ") {\n";
  for (auto [what, cname, off] : {std::tuple<const char*, std::string, int64_t>{"multiplier", n.name + ".multiplier", y.mult_off},
                                  {"shift", n.name + ".shift", y.shift_off}}) {
    const std::string arr = weight_ref(cname);
    fn_ << dma(n.name + " " + what, "PI_CL_DMA_DIR_EXT2LOC", "(" + arr + " + n0)", arr, str(N * 4),
               "(" + L1 + " + " + str(off) + ")", L1 + " + " + str(off), y.ch_bytes, "nn * 4", "", "nn * 4", ind + "  ");
  }
  fn_ << ind << "}\n"
      << ind << "job.in = " << L1 << " + " << y.in_off << "; job.w = (const int8_t *)(" << L1 << " + " << y.w_off << ");\n"
      << ind << "job.bias = (const int32_t *)(" << L1 << " + " << y.bias_off << "); job.out = " << L1 << " + " << y.out_off << ";\n"
      << ind << "job.k = nk; job.n = nn; job.first = kt == 0; job.last = kt == " << ntk - 1 << "; job.i32 = " << (i32 ? 1 : 0) << ";\n";
  if (!y.sparse) fn_ << ind << "job.csr = 0;\n";
  if (y.acc_bytes) {
    fn_ << ind << "job.acc = (int32_t *)(" << L1 << " + " << y.acc_off << ")"
        << (t.order == LoopOrder::InputsOuter ? " + n0" : "") << ";\n";
  } else {
    fn_ << ind << "job.acc = NULL;\n";
  }
  fn_ << ind << "job.q.in_zp = " << in_zp << "; job.q.out_zp = " << q.zero_point << ";\n"
      << ind << "job.q.act_min = " << (i32 ? "INT32_MIN" : str(ir::has_relu(n) ? q.zero_point : 0)) << "; job.q.act_max = "
      << (i32 ? "INT32_MAX" : "255") << ";\n"
      << ind << "job.q.multiplier = (const int32_t *)(" << L1 << " + " << y.mult_off << ");\n"
      << ind << "job.q.shift = (const int32_t *)(" << L1 << " + " << y.shift_off << ");\n"
      << ind << "pi_cl_team_fork(" << P << "_CORES, " << P << "_" << worker(y) << ", &job);\n"
      << ind << "if (kt == " << ntk - 1 << ") {\n"
      << dma(n.name + " output", "PI_CL_DMA_DIR_LOC2EXT", "(" + out + " + n0 * " + str(l.out_elem) + ")", out,
             str(N * l.out_elem), "(" + L1 + " + " + str(y.out_off) + ")", L1 + " + " + str(y.out_off), y.out_bytes,
             "nn * " + str(l.out_elem), "", "nn * " + str(l.out_elem), ind + "  ")
      << ind << "}\n" << ind << "++tile;\n  }\n}\n\n";
}

// Overlapped DMA (targets with dma.overlap "double_buffered"): the same tiles as the
// blocking loops above, software-pipelined. Each layer gets a tile decoder, a loader that
// issues the next tile's L2 -> L1 copies into the other copy of each double-buffered
// buffer (and, for weights outside L2, already reads the tile after it from HyperRAM or
// HyperFlash into the other staging slot), a runner that forks the kernel on the current
// copies and a store that writes the output back while the next tile computes:
//
//   load(0)
//   for each tile i: wait for tile i's loads; load(i + 1); wait for the store that last
//                    used this output copy; run(i); store(i)
//   wait for the last stores
//
// GLIDER_USE tells glider's host PMSIS which L1 bytes the kernel touches: touching bytes
// a transfer still in flight reads or writes stops the program naming the layer and tile.
std::string Emitter::async_dma(const std::string& what, const std::string& queue, const std::string& dir,
                               const std::string& ext, const std::string& ext_base, const std::string& ext_bytes,
                               const std::string& loc, const std::string& loc_base, int64_t loc_bytes,
                               const std::string& size, const std::string& stride, const std::string& length,
                               const std::string& indent) {
  std::ostringstream s;
  s << indent << "GLIDER_DMA_CHECK(\"" << what << "\", " << ext << ", " << ext_base << ", " << ext_bytes << ", " << loc
    << ", " << loc_base << ", " << loc_bytes << ", " << size << ", " << (stride.empty() ? length : stride) << ", " << length
    << ");\n";
  if (stride.empty() || stride == length) {
    s << indent << P << "_dma_1d_async(" << queue << ", GLIDER_ADDR(" << ext << "), GLIDER_ADDR(" << loc << "), " << size
      << ", " << dir << ");\n";
  } else {
    s << indent << P << "_dma_2d_async(" << queue << ", GLIDER_ADDR(" << ext << "), GLIDER_ADDR(" << loc << "), " << size
      << ", " << stride << ", " << length << ", " << dir << ");\n";
  }
  return s.str();
}

void Emitter::emit_window_layer_overlapped(const Layer& y) {
  const passes::LayerShape& l = y.l;
  const passes::Tiling& t = y.t;
  const ir::Node& n = *y.node;
  const bool conv = l.kind == TiledKind::Conv, ext = y.l3_offset >= 0;
  const std::string id = ident_.at(n.name), L1 = P + "_L1", F = P + "_" + id;
  const int64_t nty = ceil_div(l.out_h, t.rows), ntx = ceil_div(l.out_w, t.cols), ntc = ceil_div(l.out_c, t.channels);
  const int64_t tiles = nty * ntx * ntc, kw_bytes = l.weights_per_channel();
  const std::string in = l2(n.inputs[0]), out = l2(n.name);
  const std::string in_size = str(l.in_h * l.in_w * l.in_c), out_size = str(l.out_h * l.out_w * l.out_c);
  const int32_t in_zp = ir::value_quant(g_, n.inputs[0])->zero_point;
  const ir::QuantInfo& q = *n.quant;
  const bool wouter = t.order == LoopOrder::WeightsOuter;
  const std::string ind = "    ";
  // Reads from outside L2: PREFIX_ext_start / PREFIX_ext_wait (ext_helpers) choose HyperRAM or the file.
  const std::string ext_req = P + "_ext_req", ext_start = P + "_ext_start", ext_wait = P + "_ext_wait";
  const std::string slot = str(align4(stage_bytes_ / 2));

  fn_ << lowered_comment(*y.lowered);
  fn_ << "/* " << n.name << ": " << ir::op_name(n.op) << " u8" << ir::shape_str(n.shape) << ", tiles " << t.rows << "x"
      << t.cols << "x" << t.channels << " (" << nty << "x" << ntx << "x" << ntc << "), "
      << (wouter ? "weights outer" : "inputs outer") << ", double-buffered" << (ext ? ", weights from L3" : "") << " */\n";
  // Tile decoder.
  fn_ << "static void " << F << "_tile(int32_t i, " << P << "_wtile *t) {\n";
  if (wouter) {
    fn_ << "  const int32_t ct = i / " << nty * ntx << ", ty = i / " << ntx << " % " << nty << ", tx = i % " << ntx << ";\n";
  } else {
    fn_ << "  const int32_t ty = i / " << ntx * ntc << ", tx = i / " << ntc << " % " << ntx << ", ct = i % " << ntc << ";\n";
  }
  fn_ << "  t->ct = ct;\n  t->c0 = ct * " << t.channels << ";\n  t->nc = " << l.out_c << " - t->c0 < " << t.channels << " ? "
      << l.out_c << " - t->c0 : " << t.channels << ";\n"
      << "  t->oy0 = ty * " << t.rows << ";\n  t->nr = " << l.out_h << " - t->oy0 < " << t.rows << " ? " << l.out_h
      << " - t->oy0 : " << t.rows << ";\n"
      << "  t->ox0 = tx * " << t.cols << ";\n  t->ncol = " << l.out_w << " - t->ox0 < " << t.cols << " ? " << l.out_w
      << " - t->ox0 : " << t.cols << ";\n"
      << "  t->ylo = t->oy0 * " << l.sh << " - " << l.pt << ";\n  t->xlo = t->ox0 * " << l.sw << " - " << l.pl << ";\n"
      << "  t->iy0 = t->ylo < 0 ? 0 : t->ylo;\n  t->ix0 = t->xlo < 0 ? 0 : t->xlo;\n"
      << "  t->iy1 = (t->oy0 + t->nr - 1) * " << l.sh << " - " << l.pt << " + " << l.kh << ";\n  if (t->iy1 > " << l.in_h
      << ") t->iy1 = " << l.in_h << ";\n"
      << "  t->ix1 = (t->ox0 + t->ncol - 1) * " << l.sw << " - " << l.pl << " + " << l.kw << ";\n  if (t->ix1 > " << l.in_w
      << ") t->ix1 = " << l.in_w << ";\n"
      << "  t->spatial = ty * " << ntx << " + tx;\n}\n\n";
  // Pipeline state.
  fn_ << "typedef struct {\n  " << P << "_dmaq ld;\n  int32_t key_w, key_in, slot_w, slot_in;\n";
  if (ext) fn_ << "  int32_t ext_tile, ext_slot;\n  " << ext_req << " ext_req;\n";
  fn_ << "} " << F << "_pipe;\n\n";
  // Loader.
  fn_ << "static void " << F << "_load(int32_t i, " << F << "_pipe *p) {\n  " << P << "_wtile t;\n  " << F << "_tile(i, &t);\n";
  if (conv) {
    const std::string wslot = y.at(L1, "weights", y.w_off, y.w_bytes, "p->slot_w");
    fn_ << "  if (t.ct != p->key_w) {\n    p->key_w = t.ct;\n    p->slot_w ^= 1;\n";
    if (ext) {
      const std::string stage = "(" + P + "_STAGE + p->ext_slot * " + slot + ")";
      const std::string next = wouter ? "(t.ct + 1) * " + str(nty * ntx) : "i + 1";
      fn_ << "    if (p->ext_tile != i) " << ext_start << "(" << y.l3_offset << " + (uint32_t)t.c0 * " << kw_bytes << ", " << stage
          << ", (uint32_t)t.nc * " << kw_bytes << ", &p->ext_req);\n"
          << "    " << ext_wait << "(&p->ext_req);\n"
          << async_dma(n.name + " weights", "&p->ld", "PI_CL_DMA_DIR_EXT2LOC", stage, P + "_STAGE", str(stage_bytes_), wslot,
                       L1 + " + " + str(y.w_off), y.w_bytes * 2, "t.nc * " + str(kw_bytes), "", "t.nc * " + str(kw_bytes), ind)
          << "    {\n      const int32_t next = " << next << ";\n      p->ext_tile = -1;\n      if (next < " << tiles
          << ") {\n        " << P << "_wtile u;\n        " << F << "_tile(next, &u);\n        p->ext_slot ^= 1;\n        "
          << ext_start << "(" << y.l3_offset << " + (uint32_t)u.c0 * " << kw_bytes << ", " << stage << ", (uint32_t)u.nc * "
          << kw_bytes << ", &p->ext_req);\n        p->ext_tile = next;\n      }\n    }\n";
    } else {
      const std::string w = weight_ref(n.inputs[1]);
      fn_ << async_dma(n.name + " weights", "&p->ld", "PI_CL_DMA_DIR_EXT2LOC", "(" + w + " + t.c0 * " + str(kw_bytes) + ")", w,
                       str(l.out_c * kw_bytes), wslot, L1 + " + " + str(y.w_off), y.w_bytes * 2,
                       "t.nc * " + str(kw_bytes), "", "t.nc * " + str(kw_bytes), ind);
    }
    for (auto [what, cname, off] : {std::tuple<const char*, std::string, int64_t>{"bias", n.inputs[2], y.bias_off},
                                    {"multiplier", n.name + ".multiplier", y.mult_off},
                                    {"shift", n.name + ".shift", y.shift_off}}) {
      const std::string arr = weight_ref(cname);
      fn_ << async_dma(n.name + " " + what, "&p->ld", "PI_CL_DMA_DIR_EXT2LOC", "(" + arr + " + t.c0)", arr, str(l.out_c * 4),
                       y.at(L1, what, off, y.ch_bytes, "p->slot_w"), L1 + " + " + str(off), y.ch_bytes * 2, "t.nc * 4", "",
                       "t.nc * 4", ind);
    }
    fn_ << "  }\n";
  }
  fn_ << "  if (t.spatial != p->key_in) {\n    p->key_in = t.spatial;\n    p->slot_in ^= 1;\n"
      << async_dma(n.name + " input", "&p->ld", "PI_CL_DMA_DIR_EXT2LOC",
                   "(" + in + " + (t.iy0 * " + str(l.in_w) + " + t.ix0) * " + str(l.in_c) + ")", in, in_size,
                   y.at(L1, "input", y.in_off, y.in_bytes, "p->slot_in"), L1 + " + " + str(y.in_off), y.in_bytes * 2,
                   "(t.iy1 - t.iy0) * (t.ix1 - t.ix0) * " + str(l.in_c), str(l.in_w * l.in_c),
                   "(t.ix1 - t.ix0) * " + str(l.in_c), ind)
      << "  }\n}\n\n";
  // Runner.
  const std::string jin = y.at(L1, "input", y.in_off, y.in_bytes, "si"), jout = y.at(L1, "output", y.out_off, y.out_bytes, "so");
  fn_ << "static void " << F << "_run(int32_t i, int32_t sw, int32_t si, int32_t so) {\n  " << P << "_wtile t;\n  " << P
      << "_window_job job;\n  " << F << "_tile(i, &t);\n  (void)sw;\n  (void)si;\n  (void)so;\n"
      << "  job.p.in_h = t.iy1 - t.iy0; job.p.in_w = t.ix1 - t.ix0; job.p.in_c = " << l.in_c << ";\n"
      << "  job.p.out_h = t.nr; job.p.out_w = t.ncol; job.p.out_c = t.nc;\n"
      << "  job.p.k_h = " << l.kh << "; job.p.k_w = " << l.kw << "; job.p.stride_h = " << l.sh << "; job.p.stride_w = " << l.sw
      << ";\n  job.p.pad_top = t.iy0 - t.ylo; job.p.pad_left = t.ix0 - t.xlo;\n"
      << "  job.in = " << jin << "; job.out = " << jout << ";\n"
      << "  job.channel_groups = " << passes::channel_groups(t.split, target_.cores) << ";\n"
      << "  GLIDER_USE(\"" << n.name << " input\", job.in, (uint32_t)(job.p.in_h * job.p.in_w * " << l.in_c << "));\n"
      << "  GLIDER_USE(\"" << n.name << " output\", job.out, (uint32_t)(t.nr * t.ncol * t.nc));\n";
  if (conv) {
    fn_ << "  job.col = " << L1 << " + " << y.col_off << "; job.col_bytes = " << y.col_bytes / target_.cores << ";\n"
        << "  job.w = (const int8_t *)" << y.at(L1, "weights", y.w_off, y.w_bytes, "sw") << ";\n"
        << "  job.bias = (const int32_t *)" << y.at(L1, "bias", y.bias_off, y.ch_bytes, "sw") << ";\n"
        << "  job.q.in_zp = " << in_zp << "; job.q.out_zp = " << q.zero_point << "; job.q.act_min = "
        << (ir::has_relu(n) ? q.zero_point : 0) << "; job.q.act_max = 255;\n"
        << "  job.q.multiplier = (const int32_t *)" << y.at(L1, "multiplier", y.mult_off, y.ch_bytes, "sw") << ";\n"
        << "  job.q.shift = (const int32_t *)" << y.at(L1, "shift", y.shift_off, y.ch_bytes, "sw") << ";\n"
        << "  GLIDER_USE(\"" << n.name << " weights\", job.w, (uint32_t)(t.nc * " << kw_bytes << "));\n"
        << "  GLIDER_USE(\"" << n.name << " bias\", job.bias, (uint32_t)(t.nc * 4));\n"
        << "  GLIDER_USE(\"" << n.name << " multiplier\", job.q.multiplier, (uint32_t)(t.nc * 4));\n"
        << "  GLIDER_USE(\"" << n.name << " shift\", job.q.shift, (uint32_t)(t.nc * 4));\n"
        << "  pi_cl_team_fork(" << P << "_CORES, " << P << "_" << worker(y) << ", &job);\n";
  } else {
    fn_ << "  pi_cl_team_fork(" << P << "_CORES, " << P << "_" << worker(y) << ", &job);\n";
  }
  fn_ << "}\n\n";
  // Store.
  fn_ << "static void " << F << "_store(int32_t i, int32_t so, " << P << "_dmaq *q) {\n  " << P << "_wtile t;\n  " << F
      << "_tile(i, &t);\n  (void)so;\n  if (t.nc == " << l.out_c << ") {\n"
      << async_dma(n.name + " output", "q", "PI_CL_DMA_DIR_LOC2EXT",
                   "(" + out + " + (t.oy0 * " + str(l.out_w) + " + t.ox0) * " + str(l.out_c) + ")", out, out_size, jout,
                   L1 + " + " + str(y.out_off), y.out_bytes * 2, "t.nr * t.ncol * " + str(l.out_c), str(l.out_w * l.out_c),
                   "t.ncol * " + str(l.out_c), ind)
      << "  } else {\n    int32_t r;\n    for (r = 0; r < t.nr; ++r) {\n"
      << async_dma(n.name + " output", "q", "PI_CL_DMA_DIR_LOC2EXT",
                   "(" + out + " + ((t.oy0 + r) * " + str(l.out_w) + " + t.ox0) * " + str(l.out_c) + " + t.c0)", out, out_size,
                   "(" + jout + " + r * t.ncol * t.nc)", L1 + " + " + str(y.out_off), y.out_bytes * 2, "t.ncol * t.nc",
                   str(l.out_c), "t.nc", ind + "  ")
      << "    }\n  }\n}\n\n";
  // The pipeline.
  // The queues hold 3 x 32 DMA commands (about 3 KB with the SDK's): static, not on the
  // master core's 2 KB stack.
  fn_ << "static void " << P << "_layer_" << id << "(void) {\n  static " << F << "_pipe p;\n  static " << P
      << "_dmaq st[2];\n  int32_t i;\n"
      << "  p.ld.n = st[0].n = st[1].n = 0;\n  p.key_w = p.key_in = -1;\n  p.slot_w = p.slot_in = 1;\n";
  if (ext) fn_ << "  p.ext_tile = -1;\n  p.ext_slot = 0;\n";
  fn_ << "  GLIDER_TILE(\"" << n.name << "\", 0);\n  " << F << "_load(0, &p);\n"
      << "  for (i = 0; i < " << tiles << "; ++i) {\n    const int32_t sw = p.slot_w, si = p.slot_in, so = i & 1;\n"
      << "    if (i > 0) GLIDER_TILE(\"" << n.name << "\", i);\n    " << P << "_dmaq_wait(&p.ld);\n"
      << "    if (i + 1 < " << tiles << ") " << F << "_load(i + 1, &p);\n    " << P << "_dmaq_wait(&st[so]);\n    " << F
      << "_run(i, sw, si, so);\n    " << F << "_store(i, so, &st[so]);\n  }\n  " << P << "_dmaq_wait(&st[0]);\n  " << P
      << "_dmaq_wait(&st[1]);\n}\n\n";
}

void Emitter::emit_dense_layer_overlapped(const Layer& y) {
  const passes::LayerShape& l = y.l;
  const passes::Tiling& t = y.t;
  const ir::Node& n = *y.node;
  const std::string id = ident_.at(n.name), L1 = P + "_L1", F = P + "_" + id;
  const int64_t K = l.in_c, N = l.out_c;
  const int64_t ntn = ceil_div(N, t.channels), ntk = ceil_div(K, t.cols), tiles = ntn * ntk;
  const bool i32 = l.out_elem == 4, ext = y.l3_offset >= 0, wouter = t.order == LoopOrder::WeightsOuter;
  const std::string in = l2(n.inputs[0]), out = l2(n.name);
  const bool table = n.op == ir::OpKind::DenseBiasTable;
  const std::string bias = weight_ref(n.inputs[2]);
  const std::string bias_row = table ? "(" + bias + " + " + P + "_current_instruction * " + str(N) + ")" : bias;
  const std::string ind = "    ";
  // Reads from outside L2: PREFIX_ext_start / PREFIX_ext_wait (ext_helpers) choose HyperRAM or the file.
  const std::string ext_req = P + "_ext_req", ext_start = P + "_ext_start", ext_wait = P + "_ext_wait";
  const std::string slot = str(align4(stage_bytes_ / 2)), tinfo = P + "_tiles_" + id;

  fn_ << lowered_comment(*y.lowered);
  fn_ << "/* " << n.name << ": " << ir::op_name(n.op) << " " << (i32 ? "i32" : "u8") << "[" << N << "], tiles of " << t.channels
      << " outputs x " << t.cols << " inputs (" << ntn << "x" << ntk << "), " << (wouter ? "outputs outer" : "input chunks outer")
      << ", double-buffered" << (ext ? ", weights from L3 (tile-major)" : "") << " */\n";
  fn_ << "static void " << F << "_tile(int32_t i, " << P << "_dtile *t) {\n";
  if (wouter) {
    fn_ << "  t->nt = i / " << ntk << ";\n  t->kt = i % " << ntk << ";\n";
  } else {
    fn_ << "  t->kt = i / " << ntn << ";\n  t->nt = i % " << ntn << ";\n";
  }
  fn_ << "  t->n0 = t->nt * " << t.channels << ";\n  t->nn = " << N << " - t->n0 < " << t.channels << " ? " << N << " - t->n0 : "
      << t.channels << ";\n  t->k0 = t->kt * " << t.cols << ";\n  t->nk = " << K << " - t->k0 < " << t.cols << " ? " << K
      << " - t->k0 : " << t.cols << ";\n}\n\n";
  // The weights of tile `u`: where they come from and their size.
  auto w_offset = [&](const std::string& u) { return dense_w_offset(y, tinfo, ntk, u); };
  auto w_size = [&](const std::string& u) { return dense_w_size(y, tinfo, ntk, u); };
  fn_ << "typedef struct {\n  " << P << "_dmaq ld;\n  int32_t key_in, slot_w, slot_in, slot_b, slot_m;\n";
  if (ext) fn_ << "  int32_t ext_tile, ext_slot;\n  " << ext_req << " ext_req;\n";
  fn_ << "} " << F << "_pipe;\n\n";
  fn_ << "static void " << F << "_load(int32_t i, " << F << "_pipe *p) {\n  " << P << "_dtile t;\n  " << F << "_tile(i, &t);\n"
      << "  if (t.kt != p->key_in) {\n    p->key_in = t.kt;\n    p->slot_in ^= 1;\n"
      << async_dma(n.name + " input", "&p->ld", "PI_CL_DMA_DIR_EXT2LOC", "(" + in + " + t.k0)", in, str(K),
                   y.at(L1, "input", y.in_off, y.in_bytes, "p->slot_in"), L1 + " + " + str(y.in_off), y.in_bytes * 2, "t.nk", "",
                   "t.nk", ind)
      << "  }\n  p->slot_w ^= 1;\n";
  const std::string wslot = y.at(L1, "weights", y.w_off, y.w_bytes, "p->slot_w");
  if (ext) {
    const std::string stage = "(" + P + "_STAGE + p->ext_slot * " + slot + ")";
    // Tiles [0, pf) were read into the prefetch buffer at the start of the inference.
    const bool pf = lowered_.prefetch_layer == n.name && lowered_.prefetch_tiles > 0;
    const std::string K = str(pf ? lowered_.prefetch_tiles : 0), pslot = str(lowered_.prefetch_slot);
    if (pf) {
      const std::string src = "(" + P + "_PREFETCH + i * " + pslot + ")";
      fn_ << "  if (i < " << K << ") {\n";
      fn_ << "    " << P << "_ext_wait(&" << P << "_pf_req[i]);\n";
      fn_ << async_dma(n.name + " weights (prefetched)", "&p->ld", "PI_CL_DMA_DIR_EXT2LOC", src, P + "_PREFETCH",
                       str(lowered_.prefetch_tiles * lowered_.prefetch_slot), wslot, L1 + " + " + str(y.w_off), y.w_bytes * 2,
                       w_size("t"), "", w_size("t"), "    ")
          << "  } else {\n";
    }
    const std::string in2 = pf ? "    " : "  ";
    fn_ << in2 << "if (p->ext_tile != i) " << ext_start << "(" << y.l3_offset << " + " << w_offset("t") << ", " << stage << ", "
        << w_size("t") << ", &p->ext_req);\n" << in2 << ext_wait << "(&p->ext_req);\n"
        << async_dma(n.name + " weights", "&p->ld", "PI_CL_DMA_DIR_EXT2LOC", stage, P + "_STAGE", str(stage_bytes_), wslot,
                     L1 + " + " + str(y.w_off), y.w_bytes * 2, w_size("t"), "", w_size("t"), in2);
    if (pf) fn_ << "  }\n";
    // The next tile's weights into the other staging slot (a prefetched one is there already).
    fn_ << "  p->ext_tile = -1;\n  if (i + 1 < " << tiles << (pf ? " && i + 1 >= " + K : "") << ") {\n    " << P
        << "_dtile u;\n    " << F << "_tile(i + 1, &u);\n    " << (pf ? "if (i >= " + K + ") " : "") << "p->ext_slot ^= 1;\n    "
        << ext_start << "(" << y.l3_offset << " + " << w_offset("u") << ", " << stage << ", " << w_size("u")
        << ", &p->ext_req);\n    p->ext_tile = i + 1;\n  }\n";
    if (pf) {
      // The prefetch itself, started by the cluster task before its first layer.
      prefetch_fn_ << "/* " << n.name << "'s first " << K << " weight tiles, read into the L2 the plan leaves free while the\n"
                   << " * layers before it compute (overlapped DMA). */\nstatic void " << P << "_prefetch_start(void) {\n  int32_t j;\n"
                   << "  GLIDER_ACCOUNT(\"" << n.name << "\");\n  for (j = 0; j < " << K << "; ++j) {\n    " << P << "_dtile u;\n    " << F
                   << "_tile(j, &u);\n    "
                   << P << "_ext_start(" << y.l3_offset << " + " << w_offset("u") << ", " << P << "_PREFETCH + j * " << pslot
                   << ", " << w_size("u") << ", &" << P << "_pf_req[j]);\n  }\n  GLIDER_ACCOUNT(NULL);\n}\n\n";
      prefetch_decl_ << "/* Overlapped DMA: " << n.name << "'s first " << K << " weight tiles, read early (the plan's prefetch). */\n"
                     << "PI_L2 static int32_t " << P << "_prefetch_words[" << lowered_.prefetch_tiles * lowered_.prefetch_slot / 4
                     << "];\n#define " << P << "_PREFETCH ((uint8_t *)" << P << "_prefetch_words)\nstatic "
                     << P << "_ext_req " << P << "_pf_req[" << K << "];\n";
    }
  } else if (y.sparse) {
    const std::string blob = P + "_sparse_" + id;
    fn_ << async_dma(n.name + " weights", "&p->ld", "PI_CL_DMA_DIR_EXT2LOC", "(" + blob + " + " + w_offset("t") + ")", blob,
                     str(static_cast<int64_t>(y.blob.size())), wslot, L1 + " + " + str(y.w_off), y.w_bytes * 2, w_size("t"), "",
                     w_size("t"), "  ");
  } else {
    const std::string w = weight_ref(n.inputs[1]);
    fn_ << async_dma(n.name + " weights", "&p->ld", "PI_CL_DMA_DIR_EXT2LOC", "(" + w + " + t.n0 * " + str(K) + " + t.k0)", w,
                     str(N * K), wslot, L1 + " + " + str(y.w_off), y.w_bytes * 2, "t.nn * t.nk", str(K), "t.nk", "  ");
  }
  fn_ << "  if (t.kt == 0) {\n    p->slot_b ^= 1;\n"
      << async_dma(n.name + " bias", "&p->ld", "PI_CL_DMA_DIR_EXT2LOC", "(" + bias_row + " + t.n0)", bias,
                   str(table ? static_cast<int64_t>(g_.instructions.size()) * N * 4 : N * 4),
                   y.at(L1, "bias", y.bias_off, y.ch_bytes, "p->slot_b"), L1 + " + " + str(y.bias_off), y.ch_bytes * 2, "t.nn * 4",
                   "", "t.nn * 4", ind)
      << "  }\n  if (t.kt == " << ntk - 1 << ") {\n    p->slot_m ^= 1;\n";
  for (auto [what, cname, off] : {std::tuple<const char*, std::string, int64_t>{"multiplier", n.name + ".multiplier", y.mult_off},
                                  {"shift", n.name + ".shift", y.shift_off}}) {
    const std::string arr = weight_ref(cname);
    fn_ << async_dma(n.name + " " + what, "&p->ld", "PI_CL_DMA_DIR_EXT2LOC", "(" + arr + " + t.n0)", arr, str(N * 4),
                     y.at(L1, what, off, y.ch_bytes, "p->slot_m"), L1 + " + " + str(off), y.ch_bytes * 2, "t.nn * 4", "",
                     "t.nn * 4", ind);
  }
  fn_ << "  }\n}\n\n";
  emit_dense_overlapped_run(y);
}

// The overlapped dense layer's kernel call on tile i's buffers, its store and the layer's
// pipeline (load, wait, run, store; see above).
void Emitter::emit_dense_overlapped_run(const Layer& y) {
  const passes::LayerShape& l = y.l;
  const passes::Tiling& t = y.t;
  const ir::Node& n = *y.node;
  const std::string id = ident_.at(n.name), L1 = P + "_L1", F = P + "_" + id;
  const int64_t N = l.out_c;
  const int64_t ntn = ceil_div(N, t.channels), ntk = ceil_div(l.in_c, t.cols), tiles = ntn * ntk;
  const bool i32 = l.out_elem == 4, ext = y.l3_offset >= 0, wouter = t.order == LoopOrder::WeightsOuter;
  const std::string out = l2(n.name);
  const int32_t in_zp = ir::value_quant(g_, n.inputs[0])->zero_point;
  const ir::QuantInfo& q = *n.quant;
  const std::string tinfo = P + "_tiles_" + id;
  auto w_size = [&](const std::string& u) { return dense_w_size(y, tinfo, ntk, u); };
  const std::string jout = y.at(L1, "output", y.out_off, y.out_bytes, "so");
  fn_ << "static void " << F << "_run(int32_t i, int32_t sw, int32_t si, int32_t sb, int32_t sm, int32_t so) {\n  " << P << "_dtile t;\n  " << P
      << "_dense_job job;\n  " << F << "_tile(i, &t);\n  (void)sw;\n  (void)si;\n  (void)sb;\n  (void)sm;\n  (void)so;\n"
      << "  job.in = " << y.at(L1, "input", y.in_off, y.in_bytes, "si") << ";\n"
      << "  job.w = (const int8_t *)" << y.at(L1, "weights", y.w_off, y.w_bytes, "sw") << ";\n"
      << "  job.bias = (const int32_t *)" << y.at(L1, "bias", y.bias_off, y.ch_bytes, "sb") << ";\n"
      << "  job.out = " << jout << ";\n"
      << "  job.k = t.nk; job.n = t.nn; job.first = t.kt == 0; job.last = t.kt == " << ntk - 1 << "; job.i32 = " << (i32 ? 1 : 0)
      << ";\n";
  if (y.sparse) {
    fn_ << "  job.csr = (int32_t)" << tinfo << "[3 * (t.nt * " << ntk << " + t.kt) + 2];\n";
  } else {
    fn_ << "  job.csr = 0;\n";
  }
  if (y.acc_bytes) {
    fn_ << "  job.acc = (int32_t *)(" << L1 << " + " << y.acc_off << ")" << (t.order == LoopOrder::InputsOuter ? " + t.n0" : "")
        << ";\n";
  } else {
    fn_ << "  job.acc = NULL;\n";
  }
  fn_ << "  job.q.in_zp = " << in_zp << "; job.q.out_zp = " << q.zero_point << ";\n"
      << "  job.q.act_min = " << (i32 ? "INT32_MIN" : str(ir::has_relu(n) ? q.zero_point : 0)) << "; job.q.act_max = "
      << (i32 ? "INT32_MAX" : "255") << ";\n"
      << "  job.q.multiplier = (const int32_t *)" << y.at(L1, "multiplier", y.mult_off, y.ch_bytes, "sm") << ";\n"
      << "  job.q.shift = (const int32_t *)" << y.at(L1, "shift", y.shift_off, y.ch_bytes, "sm") << ";\n"
      << "  GLIDER_USE(\"" << n.name << " input\", job.in, (uint32_t)t.nk);\n"
      << "  GLIDER_USE(\"" << n.name << " weights\", job.w, " << w_size("t") << ");\n"
      << "  if (job.first) GLIDER_USE(\"" << n.name << " bias\", job.bias, (uint32_t)(t.nn * 4));\n"
      << "  if (job.last) {\n    GLIDER_USE(\"" << n.name << " multiplier\", job.q.multiplier, (uint32_t)(t.nn * 4));\n"
      << "    GLIDER_USE(\"" << n.name << " shift\", job.q.shift, (uint32_t)(t.nn * 4));\n"
      << "    GLIDER_USE(\"" << n.name << " output\", job.out, (uint32_t)(t.nn * " << l.out_elem << "));\n  }\n"
      << "  pi_cl_team_fork(" << P << "_CORES, " << P << "_" << worker(y) << ", &job);\n}\n\n";
  fn_ << "static void " << F << "_store(int32_t i, int32_t so, " << P << "_dmaq *q) {\n  " << P << "_dtile t;\n  " << F
      << "_tile(i, &t);\n  (void)so;\n"
      << async_dma(n.name + " output", "q", "PI_CL_DMA_DIR_LOC2EXT", "(" + out + " + t.n0 * " + str(l.out_elem) + ")", out,
                   str(N * l.out_elem), jout, L1 + " + " + str(y.out_off), y.out_bytes * 2, "t.nn * " + str(l.out_elem), "",
                   "t.nn * " + str(l.out_elem), "  ")
      << "}\n\n";
  fn_ << "static void " << P << "_layer_" << id << "(void) {\n  static " << F << "_pipe p;\n  static " << P << "_dmaq st[2];\n"
      << "  int32_t i, so = 0;\n  p.ld.n = st[0].n = st[1].n = 0;\n  p.key_in = -1;\n"
      << "  p.slot_w = p.slot_in = p.slot_b = p.slot_m = 1;\n";
  if (ext) fn_ << "  p.ext_tile = -1;\n  p.ext_slot = 0;\n";
  fn_ << "  GLIDER_TILE(\"" << n.name << "\", 0);\n  " << F << "_load(0, &p);\n"
      << "  for (i = 0; i < " << tiles << "; ++i) {\n"
      << "    const int32_t sw = p.slot_w, si = p.slot_in, sb = p.slot_b, sm = p.slot_m, last = "
      << (wouter ? "i % " + str(ntk) : "i / " + str(ntn)) << " == " << ntk - 1 << ";\n"
      << "    if (i > 0) GLIDER_TILE(\"" << n.name << "\", i);\n    " << P << "_dmaq_wait(&p.ld);\n"
      << "    if (i + 1 < " << tiles << ") " << F << "_load(i + 1, &p);\n    if (last) " << P << "_dmaq_wait(&st[so]);\n    " << F
      << "_run(i, sw, si, sb, sm, so);\n    if (last) {\n      " << F << "_store(i, so, &st[so]);\n      so ^= 1;\n    }\n  }\n  " << P
      << "_dmaq_wait(&st[0]);\n  " << P << "_dmaq_wait(&st[1]);\n}\n\n";
}

// The workers the layers fork onto the cores: each takes its share of the tile's output
// rows or channels (dense: outputs) and calls the runtime kernel on the L1 buffers.
const char* kDma = R"(/* Cluster DMA within the hardware's limits: a 1-D copy above PREFIX_DMA_MAX_1D bytes in
 * pieces; a 2-D copy in groups of whole rows of at most that many bytes, or row by row
 * when its stride or row length does not fit the 2-D command. Each command is waited for. */
static void PREFIX_dma_1d(uint32_t ext, uint32_t loc, uint32_t size, pi_cl_dma_dir_e dir) {
  pi_cl_dma_cmd_t cmd;
  while (size > 0) {
    const uint32_t n = size < PREFIX_DMA_MAX_1D ? size : PREFIX_DMA_MAX_1D;
    pi_cl_dma_cmd(ext, loc, n, dir, &cmd);
    pi_cl_dma_cmd_wait(&cmd);
    ext += n;
    loc += n;
    size -= n;
  }
}

static void PREFIX_dma_2d(uint32_t ext, uint32_t loc, uint32_t size, uint32_t stride, uint32_t length, pi_cl_dma_dir_e dir) {
  pi_cl_dma_cmd_t cmd;
  uint32_t rows = size / length, group, n;
  if (stride > PREFIX_DMA_MAX_2D_FIELD || length > PREFIX_DMA_MAX_2D_FIELD) {
    for (; rows > 0; --rows, ext += stride, loc += length) PREFIX_dma_1d(ext, loc, length, dir);
    return;
  }
  group = PREFIX_DMA_MAX_1D / length; /* >= 1: length <= PREFIX_DMA_MAX_2D_FIELD < PREFIX_DMA_MAX_1D */
  while (rows > 0) {
    n = rows < group ? rows : group;
    if (n == 1) {
      pi_cl_dma_cmd(ext, loc, length, dir, &cmd);
    } else {
      pi_cl_dma_cmd_2d(ext, loc, n * length, stride, length, dir, &cmd);
    }
    pi_cl_dma_cmd_wait(&cmd);
    rows -= n;
    ext += n * stride;
    loc += n * length;
  }
}

)";
const char* kDmaAsync = R"(/* Overlapped DMA: commands collected in a queue and waited for together (a full queue
 * is waited for before the next command). */
#define PREFIX_DMAQ 32
typedef struct {
  pi_cl_dma_cmd_t cmd[PREFIX_DMAQ];
  int32_t n;
} PREFIX_dmaq;

static void PREFIX_dmaq_wait(PREFIX_dmaq *q) {
  int32_t k;
  for (k = 0; k < q->n; ++k) pi_cl_dma_cmd_wait(&q->cmd[k]);
  q->n = 0;
}

static pi_cl_dma_cmd_t *PREFIX_dmaq_next(PREFIX_dmaq *q) {
  if (q->n == PREFIX_DMAQ) PREFIX_dmaq_wait(q);
  return &q->cmd[q->n++];
}

/* PREFIX_dma_1d / PREFIX_dma_2d's pieces, each a command of the queue. */
static void PREFIX_dma_1d_async(PREFIX_dmaq *q, uint32_t ext, uint32_t loc, uint32_t size, pi_cl_dma_dir_e dir) {
  while (size > 0) {
    const uint32_t n = size < PREFIX_DMA_MAX_1D ? size : PREFIX_DMA_MAX_1D;
    pi_cl_dma_cmd(ext, loc, n, dir, PREFIX_dmaq_next(q));
    ext += n;
    loc += n;
    size -= n;
  }
}

static void PREFIX_dma_2d_async(PREFIX_dmaq *q, uint32_t ext, uint32_t loc, uint32_t size, uint32_t stride, uint32_t length,
                                pi_cl_dma_dir_e dir) {
  uint32_t rows = size / length, group, n;
  if (stride > PREFIX_DMA_MAX_2D_FIELD || length > PREFIX_DMA_MAX_2D_FIELD) {
    for (; rows > 0; --rows, ext += stride, loc += length) PREFIX_dma_1d_async(q, ext, loc, length, dir);
    return;
  }
  group = PREFIX_DMA_MAX_1D / length;
  while (rows > 0) {
    n = rows < group ? rows : group;
    if (n == 1) {
      pi_cl_dma_cmd(ext, loc, length, dir, PREFIX_dmaq_next(q));
    } else {
      pi_cl_dma_cmd_2d(ext, loc, n * length, stride, length, dir, PREFIX_dmaq_next(q));
    }
    rows -= n;
    ext += n * stride;
    loc += n * length;
  }
}

)";
const char* kWindowTile = R"(/* A window layer's tile: output rows, columns and channels, and its input window. */
typedef struct {
  int32_t ct, c0, nc, oy0, nr, ox0, ncol, ylo, xlo, iy0, iy1, ix0, ix1, spatial;
} PREFIX_wtile;

)";
const char* kDenseTile = R"(/* A dense layer's tile: output neurons [n0, n0 + nn), input chunk [k0, k0 + nk). */
typedef struct {
  int32_t nt, kt, n0, nn, k0, nk;
} PREFIX_dtile;

)";
const char* kShare = R"(/* This core's share [lo, hi) of `total` items dealt out in multiples of `granule`
 * (glider_gap8_model.h: the cost model assumes the same split). */
static void PREFIX_share(int32_t total, int32_t granule, int32_t *lo, int32_t *hi) {
  glider_gap8_share(total, granule, PREFIX_CORES, (int32_t)pi_core_id(), lo, hi);
}

)";
/* The cores as channel groups x pixel groups (glider_gap8_model.h; the cost model
 * assumes the same split): this core's pixels [p0, p1) and channels [c0, c1). */
const char* kWindowShare = R"(static void PREFIX_window_share(const PREFIX_window_job *j, int32_t *p0, int32_t *p1, int32_t *c0,
                                int32_t *c1) {
  const int32_t cg = j->channel_groups, id = (int32_t)pi_core_id();
  glider_gap8_share(j->p.out_h * j->p.out_w, GLIDER_GAP8_PIXEL_GRANULE, PREFIX_CORES / cg, id / cg, p0, p1);
  glider_gap8_share(j->p.out_c, GLIDER_GAP8_CHANNEL_GRANULE, cg, id % cg, c0, c1);
}

)";
std::string replace_prefix(std::string text, const std::string& prefix) {
  size_t pos;
  while ((pos = text.find("PREFIX")) != std::string::npos) text.replace(pos, 6, prefix);
  return text;
}

// The layers, their L1 layouts, and the weights each streams from L3, sorted by where the
// plan puts them.
Emitter::WeightImages Emitter::build_layers() {
  // Layers, their L1 layouts, and the weights file (dense layers tile-major): first the
  // weights the plan puts in HyperRAM, then the one layer whose weights the plan splits
  // (its first tiles fill what HyperRAM has left), then those read from HyperFlash. The
  // file's first ram_bytes_ are copied to HyperRAM at init; a tile below that offset is
  // read from there, the rest from the file.
  WeightImages im_all;
  std::vector<Image>&in_ram = im_all.in_ram, &split = im_all.split, &in_flash = im_all.in_flash;
  for (const ir::Node& n : g_.nodes) {
    const auto shape = passes::placed_layer(g_, n, plan_);
    if (!shape) continue;
    const passes::LoweredLayer* lowered = lowered_.find(n.name);
    GLIDER_INTERNAL_CHECK(lowered != nullptr, "gap8 backend: layer " + n.name + " was not lowered");
    Layer y = layout(n, *shape, *passes::tiling_of(n), *lowered);
    if (shape->kind == TiledKind::Dense && ir::attr_or(n, "sparse", {0})[0] == 1) build_sparse_blob(y);
    if (shape->weights_in_l3) {
      Image im{layers_.size(), {}, {0}, 0};
      std::string& image = im.bytes;
      if (y.sparse) {
        image = y.blob;
        for (size_t i = 3; i < y.tiles.size(); i += 3) im.cuts.push_back(y.tiles[i]);
        im.cuts.push_back(static_cast<int64_t>(image.size()));
      } else if (shape->kind == TiledKind::Dense) {
        const ir::Tensor& w = *g_.find_constant(n.inputs[1]);
        const int64_t K = shape->in_c, N = shape->out_c;
        for (int64_t n0 = 0; n0 < N; n0 += y.t.channels) {
          const int64_t nn = std::min(y.t.channels, N - n0);
          for (int64_t k0 = 0; k0 < K; k0 += y.t.cols) {
            const int64_t nk = std::min(y.t.cols, K - k0);
            for (int64_t r = 0; r < nn; ++r) {
              image.append(reinterpret_cast<const char*>(w.i8.data() + (n0 + r) * K + k0), static_cast<size_t>(nk));
            }
            im.cuts.push_back(static_cast<int64_t>(image.size()));
          }
        }
      } else {
        const ir::Tensor& w = *g_.find_constant(n.inputs[1]);
        image.append(reinterpret_cast<const char*>(w.i8.data()), w.i8.size());
        const int64_t channel = shape->weights_per_channel();
        for (int64_t c0 = y.t.channels; c0 < shape->out_c; c0 += y.t.channels) im.cuts.push_back(c0 * channel);
        im.cuts.push_back(static_cast<int64_t>(image.size()));
      }
      image.resize(static_cast<size_t>(align4(static_cast<int64_t>(image.size()))), '\0');
      GLIDER_INTERNAL_CHECK(lowered_.stage_bytes >= y.w_bytes, "gap8 backend: the lowered staging buffer is too small");
      const passes::Placement& placed = plan_.tensors.at(passes::weights_key(n.name));
      if (!shape->weights_in_flash) {
        in_ram.push_back(std::move(im));
      } else if (placed.ram_bytes > 0) {
        im.ram_cap = placed.ram_bytes;
        split.push_back(std::move(im));
      } else {
        in_flash.push_back(std::move(im));
      }
    }
    l1_needed_ = std::max(l1_needed_, y.end);
    layers_.push_back(y);
  }
  return im_all;
}

// The weights file (dense layers tile-major): first the weights the plan puts in HyperRAM,
// then the one layer whose weights the plan splits (its first tiles fill what HyperRAM has
// left), then those read from HyperFlash. The file's first ram_bytes_ are copied to
// HyperRAM at init; a tile below that offset is read from there, the rest from the file.
void Emitter::place_weights_file(WeightImages im) {
  std::vector<Image>&in_ram = im.in_ram, &split = im.split, &in_flash = im.in_flash;
  GLIDER_INTERNAL_CHECK(split.size() <= 1, "gap8 backend: more than one layer split between HyperRAM and HyperFlash");
  for (Image& image : in_ram) {
    layers_[image.layer].l3_offset = static_cast<int64_t>(l3_image_.size());
    l3_image_ += image.bytes;
  }
  ram_bytes_ = static_cast<int64_t>(l3_image_.size());
  for (Image& image : split) {
    // The largest run of whole tiles within what HyperRAM has left.
    const int64_t room = std::min(image.ram_cap, target_.l3_bytes - ram_bytes_);
    int64_t cut = 0;
    for (int64_t c : image.cuts) {
      if (c <= room) cut = std::max(cut, c);
    }
    Layer& y = layers_[image.layer];
    y.l3_offset = static_cast<int64_t>(l3_image_.size());
    l3_image_ += image.bytes;
    ram_bytes_ += cut;
  }
  for (Image& image : in_flash) {
    layers_[image.layer].l3_offset = static_cast<int64_t>(l3_image_.size());
    l3_image_ += image.bytes;
  }
  if (ram_bytes_ > target_.l3_bytes) {
    user_error("gap8 backend: " + std::to_string(ram_bytes_) + " bytes of weights planned for HyperRAM exceed target " +
               quote(target_.name) + "'s " + std::to_string(target_.l3_bytes) + " (memory.l3.bytes)");
  }
  if (static_cast<int64_t>(l3_image_.size()) > target_.l3_flash_bytes) {
    user_error("gap8 backend: the weights file (" + std::to_string(l3_image_.size()) + " bytes) exceeds target " +
               quote(target_.name) + "'s HyperFlash of " + std::to_string(target_.l3_flash_bytes) + " (memory.l3.flash_bytes)");
  }
}

// PREFIX.h: the API, with the L3 macros of this build.
EmittedFile Emitter::header_file() const {
  const bool l3 = !l3_image_.empty(), ram = ram_bytes_ > 0;
  const std::string target_label = "gap8 (" + target_.name + "), int8, tiled", weights_file = P + "_l3.bin";
  std::string macros = "#define " + PU + "_GAP8 1\n#define " + PU + "_L3_BYTES " + str(static_cast<int64_t>(l3_image_.size())) +
                       " /* the weights file " + weights_file + " in HyperFlash's read-only file system */\n#define " + PU +
                       "_HYPERRAM_BYTES " + str(ram_bytes_) + " /* of it, copied to HyperRAM by " + P + "_init */\n";
  if (l3) macros += "#define " + PU + "_WEIGHTS_FILE \"" + weights_file + "\"\n";
  return {P + ".h", api_header(g_, opt_, target_label, "int32_t", macros,
                                        "/* The L2 buffer " + P + "_run reads the image from (" + PU +
                                            "_IMAGE_BYTES, HWC): a camera's DMA (or a test) can\n * write the frame "
                                            "there and pass this pointer to " + P + "_run, which then copies nothing.\n"
                                            " * The buffer is reused by later layers: write the frame before every run. */\n"
                                            "uint8_t *" + P + "_image_buffer(void);\n\n"
                                            "/* Opens the cluster and allocates its L1 tiles" +
                                            std::string(l3 ? ", mounts the read-only file system in HyperFlash and opens "
                                                             "the weights file " + weights_file +
                                                             (ram ? ", and copies the first " + str(ram_bytes_) +
                                                                        " bytes of it to HyperRAM" : "")
                                                       : "") +
                                            ".\n * Returns 0; -1 if the cluster does not open; -4 if L1 has no room for the "
                                            "tiles;\n * -5 if the flash, its file system or the weights file does not open "
                                            "(or the file has\n * the wrong size); -6 if the HyperRAM does not open or has "
                                            "no room. Calling it again\n * after a success does nothing. */\n",
                                        ", -2 before " + P + "_init, -3 if the cluster task could not be sent (its stacks did not fit L1, "
                                            "say), -7 if a read of the weights file failed: the logits are then not written")};
}

// PREFIX.c: the buffers, the DMA helpers, the workers and layer functions, the cluster
// entry and the API.
EmittedFile Emitter::source_file() const {
  std::ostringstream s;
  source_declarations(s);
  source_helpers(s);
  cluster_entry(s);
  init_function(s);
  run_function(s);
  return {P + ".c", s.str()};
}

// The includes, the target's constants, the L1/L2/L3 buffers and the weights' declarations.
void Emitter::source_declarations(std::ostringstream& s) const {
  const bool l3 = !l3_image_.empty(), ram = ram_bytes_ > 0;
  const std::string target_label = "gap8 (" + target_.name + "), int8, tiled";
  s << file_header(g_, opt_, P + ".c", target_label) << "#include \"" << P << ".h\"\n\n#include <stddef.h>\n#include <string.h>\n";
  s << "#ifdef GLIDER_DEBUG_CHECKSUMS\n#include <stdio.h>\n#endif\n\n#include \"glider_gap8.h\"\n#include \"glider_gap8_q8.h\"\n#include \"glider_q8.h\"\n#include \"pmsis.h\"\n";
  if (l3) {
    s << "#ifndef GLIDER_PMSIS_HOST /* the GAP SDK's board support: HyperFlash, its file system"
      << (ram ? ", HyperRAM" : "") << " */\n#include \"bsp/flash/hyperflash.h\"\n#include \"bsp/fs.h\"\n#include \"bsp/fs/readfs.h\"\n";
    if (ram) s << "#include \"bsp/ram.h\"\n#include \"bsp/ram/hyperram.h\"\n";
    s << "#endif\n";
  }
  s << "\n#define " << P << "_CORES " << target_.cores << "\n"
    << "/* The cluster's stacks, allocated in L1 when the task is sent (targets: memory.l1.*_stack_bytes). */\n"
    << "#define " << P << "_MASTER_STACK " << target_.l1_master_stack_bytes << "\n#define " << P << "_WORKER_STACK "
    << target_.l1_worker_stack_bytes << "\n"
    << "/* The cluster DMA's limits (targets: dma.l2_l1.max_*): larger copies go in pieces. */\n"
    << "#define " << P << "_DMA_MAX_1D " << target_.dma_max_1d_bytes << "u\n#define " << P << "_DMA_MAX_2D_FIELD "
    << target_.dma_max_2d_field << "u\n\n"
    << "/* L1: one layer's tiles at a time (" << l1_needed_ << " of " << target_.l1_budget() << " budgeted bytes), allocated by "
    << P << "_init\n * (pi_cl_l1_malloc: nothing loaded from L2). */\n"
    << "#define " << P << "_L1_BYTES " << std::max<int64_t>(4, align4(l1_needed_)) << "u\nstatic uint8_t *" << P << "_l1;\n#define "
    << P << "_L1 " << P << "_l1\n"
    << "/* L2: activations at the memory plan's offsets (liveness: " << plan_.l2_activation_peak << " bytes). */\n"
    << "PI_L2 static int32_t " << P << "_l2_words[" << std::max<int64_t>(1, plan_.l2_activation_peak / 4) << "];\n#define "
    << P << "_L2 ((uint8_t *)" << P << "_l2_words)\n";
  if (l3) {
    s << "/* L2 staging for weights read from HyperRAM or HyperFlash. */\nPI_L2 static int32_t " << P << "_stage_words["
      << std::max<int64_t>(1, align4(stage_bytes_) / 4) << "];\n#define " << P << "_STAGE ((uint8_t *)" << P
      << "_stage_words)\n#define " << P << "_STAGE_BYTES " << align4(stage_bytes_) << "u\n"
      << "static struct pi_device " << P << "_flash, " << P << "_fs;\nstatic pi_fs_file_t *" << P << "_file;\n";
    if (ram) s << "static struct pi_device " << P << "_ram;\nstatic uint32_t " << P << "_ram_base;\n";
  }
  s << "static int32_t " << P << "_fault; /* a failed read in the cluster task: returned by " << P << "_run */\n";
  s << "static struct pi_device " << P << "_cluster;\nstatic int " << P << "_ready;\nstatic int32_t " << P
    << "_current_instruction, " << P << "_current_previous_action;\n\n/* Weights in L2 (" << P << "_weights.c) */\n";
  for (const auto& [name, t] : consts_) {
    if (name == "" ) continue;
    bool in_l3 = false;
    for (const Layer& y : layers_) in_l3 = in_l3 || ((y.l3_offset >= 0 || y.sparse) && y.node->inputs[1] == name);
    if (!in_l3) s << "extern PI_L2 const " << c_type(t.dtype) << " " << weight_ref(name) << "[" << t.size() << "];\n";
  }
  for (const Layer& y : layers_) {
    if (!y.sparse) continue;
    const std::string id = ident_.at(y.node->name);
    s << "/* " << y.node->name << ": pruned, " << y.tiles.size() / 3 << " tiles in " << y.blob.size() << " bytes */\n"
      << "static const uint32_t " << P << "_tiles_" << id << "[" << y.tiles.size() << "] = {";
    for (size_t i = 0; i < y.tiles.size(); ++i) s << (i % 12 == 0 ? "\n  " : " ") << y.tiles[i] << "u,";
    s << "\n};\n";
    if (y.l3_offset < 0) s << "extern PI_L2 const uint8_t " << P << "_sparse_" << id << "[" << y.blob.size() << "];\n";
  }
  s << "\ntypedef struct {\n  glider_window_params p;\n  glider_q8_requant q;\n  const uint8_t *in;\n  const int8_t *w;\n"
       "  const int32_t *bias;\n  uint8_t *out;\n  uint8_t *col;\n  int32_t col_bytes, channel_groups;\n} " << P << "_window_job;\n\n"
    << "typedef struct {\n  glider_q8_requant q;\n  const uint8_t *in;\n  const int8_t *w;\n  const int32_t *bias;\n"
       "  int32_t *acc;\n  uint8_t *out;\n  int32_t k, n, first, last, i32, csr;\n} " << P << "_dense_job;\n\n"
    << replace_prefix(kShare, P) << (target_.dma_blocking ? replace_prefix(kDma, P) : "");
  if (!target_.dma_blocking) s << replace_prefix(kDmaAsync, P) << replace_prefix(kWindowTile, P) << replace_prefix(kDenseTile, P);
  if (l3) s << ext_helpers(ram, ram_bytes_ < static_cast<int64_t>(l3_image_.size()));
  s << prefetch_decl_.str();
}

// The job types, the DMA and L3 helpers, the workers of the kernels used and the layers.
void Emitter::source_helpers(std::ostringstream& s) const {
  bool has[4] = {false, false, false, false};  // by TiledKind
  for (const Layer& y : layers_) has[static_cast<int>(y.l.kind)] = true;
  if (has[static_cast<int>(TiledKind::Conv)] || has[static_cast<int>(TiledKind::Pool)]) s << replace_prefix(kWindowShare, P);
  // The workers of the kernels the layers call, in the kernel table's order, each once.
  bool used[passes::kNumKernels] = {};
  for (const Layer& y : layers_) used[static_cast<int>(worker_kernel(y))] = true;
  const char* emitted = nullptr;
  for (int k = 0; k < passes::kNumKernels; ++k) {
    const passes::KernelInfo& info = passes::kernel_info(static_cast<passes::Kernel>(k));
    if (!used[k] || info.worker_c == emitted) continue;
    s << replace_prefix(info.worker_c, P);
    emitted = info.worker_c;
  }
  s << fn_.str() << prefetch_fn_.str();

}

// The cluster's task: the layers in order, the copies between them.
void Emitter::cluster_entry(std::ostringstream& s) const {
  // Debug checksums: FNV-1a 32 of each layer's output, for bring-up on a board.
  s << "#ifdef GLIDER_DEBUG_CHECKSUMS\nstatic void " << P << "_checksum(const char *layer, const uint8_t *p, uint32_t n) {\n"
    << "  uint32_t h = 2166136261u, i;\n  for (i = 0; i < n; ++i) h = (h ^ p[i]) * 16777619u;\n"
    << "  printf(\"glider checksum %s %08lx\\n\", layer, (unsigned long)h);\n}\n#endif\n\n";
  // Layer cycles: -DGLIDER_LAYER_CYCLES reads the cluster's cycle counter around each
  // layer and prints "glider layer cycles LAYER N" (bench/gap8/ tabulates them).
  s << "#ifdef GLIDER_LAYER_CYCLES\n#include <stdio.h>\n#define " << PU
    << "_TIMED(name, call) do { const unsigned int t0_ = pi_perf_read(PI_PERF_CYCLES); call; "
       "printf(\"glider layer cycles %s %u\\n\", name, pi_perf_read(PI_PERF_CYCLES) - t0_); } while (0)\n#else\n#define "
    << PU << "_TIMED(name, call) call\n#endif\n\n";
  s << "static void " << P << "_cluster_entry(void *arg) {\n  (void)arg;\n"
    << "#ifdef GLIDER_LAYER_CYCLES\n  pi_perf_conf(1 << PI_PERF_CYCLES);\n  pi_perf_reset();\n  pi_perf_start();\n#endif\n";
  if (!prefetch_fn_.str().empty()) s << "  " << P << "_prefetch_start();\n";
  for (const ir::Node& n : g_.nodes) {
    const int64_t bytes = ir::num_elements(n.shape) * static_cast<int64_t>(ir::dtype_size(n.dtype));
    if (ir::op_traits(n.op).role == ir::OpRole::View) continue;
    if (n.op == ir::OpKind::VectorMap) {
      const int64_t h = g_.find_constant(n.inputs[1])->shape[1];
      s << "  memcpy(" << l2(n.name) << ", " << weight_ref(n.inputs[1]) << " + "
        << table_index(g_, n, P + "_current_instruction", P + "_current_previous_action") << " * " << h << ", " << h
        << "); /* " << n.name << ": vector map row */\n";
    } else if (n.op == ir::OpKind::Concat) {
      int64_t offset = 0;
      for (const std::string& in : n.inputs) {
        const int64_t part = ir::num_elements(ir::value_type(g_, in)->shape);
        s << "  memcpy(" << l2(n.name) << " + " << offset << ", " << l2(in) << ", " << part << "); /* " << n.name
          << " <- " << in << " */\n";
        offset += part;
      }
    } else {
      s << "  " << PU << "_TIMED(\"" << n.name << "\", " << P << "_layer_" << ident_.at(n.name) << "());\n";
    }
    s << "#ifdef GLIDER_DEBUG_CHECKSUMS\n  " << P << "_checksum(\"" << n.name << "\", " << l2(n.name) << ", " << bytes
      << ");\n#endif\n";
  }
  s << "}\n\n";
}

// PREFIX_init: the cluster, L1, and the weights file's devices.
void Emitter::init_function(std::ostringstream& s) const {
  const ir::Input* image = g_.find_input_of_kind(ir::InputKind::Image);
  const bool l3 = !l3_image_.empty(), ram = ram_bytes_ > 0;
  s << api_tables(g_, P);
  s << "uint8_t *" << P << "_image_buffer(void) { return " << l2(image->name) << "; }\n\n";
  s << "int " << P << "_init(void) {\n  struct pi_cluster_conf conf;\n";
  if (l3) s << "  struct pi_hyperflash_conf flash_conf;\n  struct pi_readfs_conf fs_conf;\n";
  if (ram) s << "  struct pi_hyperram_conf ram_conf;\n  uint32_t off;\n";
  s << "  if (" << P << "_ready) return 0;\n"
    << "  pi_cluster_conf_init(&conf);\n  pi_open_from_conf(&" << P << "_cluster, &conf);\n  if (pi_cluster_open(&" << P
    << "_cluster) != 0) return -1;\n"
    << "  " << P << "_l1 = (uint8_t *)pi_cl_l1_malloc(&" << P << "_cluster, " << P << "_L1_BYTES);\n"
    << "  if (" << P << "_l1 == NULL) return -4;\n";
  if (l3) {
    s << "  pi_hyperflash_conf_init(&flash_conf);\n  pi_open_from_conf(&" << P << "_flash, &flash_conf);\n"
      << "  if (pi_flash_open(&" << P << "_flash) != 0) return -5;\n"
      << "  pi_readfs_conf_init(&fs_conf);\n  fs_conf.fs.flash = &" << P << "_flash;\n"
      << "  pi_open_from_conf(&" << P << "_fs, &fs_conf);\n  if (pi_fs_mount(&" << P << "_fs) != 0) return -5;\n"
      << "  " << P << "_file = pi_fs_open(&" << P << "_fs, " << PU << "_WEIGHTS_FILE, 0);\n"
      << "  if (" << P << "_file == NULL || " << P << "_file->size != " << PU << "_L3_BYTES) return -5;\n";
  }
  if (ram) {
    s << "  pi_hyperram_conf_init(&ram_conf);\n  pi_open_from_conf(&" << P << "_ram, &ram_conf);\n"
      << "  if (pi_ram_open(&" << P << "_ram) != 0) return -6;\n"
      << "  if (pi_ram_alloc(&" << P << "_ram, &" << P << "_ram_base, " << PU << "_HYPERRAM_BYTES) != 0) return -6;\n"
      << "  /* The file's HyperRAM part, through the staging buffer. */\n"
      << "  for (off = 0; off < " << PU << "_HYPERRAM_BYTES; off += " << P << "_STAGE_BYTES) {\n"
      << "    const uint32_t n = " << PU << "_HYPERRAM_BYTES - off < " << P << "_STAGE_BYTES ? " << PU
      << "_HYPERRAM_BYTES - off : " << P << "_STAGE_BYTES;\n"
      << "    if (pi_fs_copy(" << P << "_file, off, " << P << "_STAGE, n, 1) != 0) return -5;\n"
      << "    pi_ram_write(&" << P << "_ram, " << P << "_ram_base + off, " << P << "_STAGE, n);\n  }\n";
  }
  s << "  " << P << "_ready = 1;\n  return 0;\n}\n\n";
}

// PREFIX_run: one inference on the cluster, the argmax on the fabric controller.
void Emitter::run_function(std::ostringstream& s) const {
  const ir::Input* image = g_.find_input_of_kind(ir::InputKind::Image);
  const std::string logits = g_.outputs[0].name;
  const int64_t actions = ir::num_elements(g_.find_node(logits)->shape);
  s << "int " << P << "_run(const uint8_t *image, int instruction_id, int32_t *logits) {\n"
    << "  struct pi_cluster_task task;\n  const int32_t *out = (const int32_t *)(void *)" << l2(logits) << ";\n"
    << "  int32_t a, best = 0;\n"
    << "  if (image == NULL || instruction_id < 0 || instruction_id >= " << PU << "_NUM_INSTRUCTIONS) return -1;\n"
    << "  if (!" << P << "_ready) return -2;\n"
    << "  if (image != " << l2(image->name) << ") memcpy(" << l2(image->name) << ", image, " << PU
    << "_IMAGE_BYTES); /* or the camera's DMA into " << P << "_image_buffer() */\n"
    << "  " << P << "_current_instruction = instruction_id;\n  " << P << "_current_previous_action = " << P
    << "_previous_action;\n  " << P << "_fault = 0;\n"
    << "  pi_cluster_task(&task, " << P << "_cluster_entry, NULL);\n"
    << "  task.stack_size = " << P << "_MASTER_STACK;\n  task.slave_stack_size = " << P << "_WORKER_STACK;\n"
    << "  if (pi_cluster_send_task_to_cl(&" << P << "_cluster, &task) != 0) return -3;\n"
    << "  if (" << P << "_fault != 0) return (int)" << P << "_fault;\n"
    << "  for (a = 1; a < " << actions << "; ++a) {\n    if (out[a] > out[best]) best = a;\n  }\n"
    << "  if (logits != NULL) memcpy(logits, out, " << actions << " * sizeof(int32_t));\n  " << P
    << "_previous_action = (int)best;\n  return (int)best;\n}\n";

}

// PREFIX_weights.c: the weights that stay in L2.
EmittedFile Emitter::weights_source() const {
  const std::string target_label = "gap8 (" + target_.name + "), int8, tiled";
  std::ostringstream w;
  w << file_header(g_, opt_, P + "_weights.c", target_label) << "#include <stdint.h>\n\n#include \"pmsis.h\"\n";
  for (const auto& [name, t] : consts_) {
    bool in_l3 = false;
    for (const Layer& y : layers_) in_l3 = in_l3 || ((y.l3_offset >= 0 || y.sparse) && y.node->inputs[1] == name);
    if (in_l3) continue;
    w << "\n/* " << name << ": " << ir::dtype_name(t.dtype) << ir::shape_str(t.shape) << " (L2) */\n"
      << const_array("PI_L2 ", weight_ref(name), t);
  }
  for (const Layer& y : layers_) {
    if (!y.sparse || y.l3_offset >= 0) continue;
    ir::Tensor blob = ir::Tensor::zeros(ir::DType::U8, {static_cast<int64_t>(y.blob.size())});
    std::copy(y.blob.begin(), y.blob.end(), blob.u8.begin());
    w << "\n/* " << y.node->name << ": pruned weights, tile by tile (L2) */\n"
      << const_array("PI_L2 ", P + "_sparse_" + ident_.at(y.node->name), blob);
  }
  return {P + "_weights.c", w.str()};
}

EmitResult Emitter::run() {
  if (!ir::is_valid_name(P) || P.find_first_of(".-") != std::string::npos) user_error("--prefix must be a C identifier");
  lowered_ = opt_.lowered ? *opt_.lowered : passes::lower(g_, target_);
  plan_ = lowered_.plan;
  stage_bytes_ = lowered_.stage_bytes;
  check();
  consts_ = code_constants(g_);
  ident_ = make_idents(g_, consts_);
  for (const ir::Input& in : g_.inputs) buffer_[in.name] = in.name;
  for (const ir::Node& n : g_.nodes) buffer_[n.name] = ir::op_traits(n.op).role == ir::OpRole::View ? buffer_.at(n.inputs[0]) : n.name;

  place_weights_file(build_layers());
  correct_biases();
  for (const Layer& y : layers_) {
    if (y.l.kind == TiledKind::Dense) {
      target_.dma_blocking ? emit_dense_layer(y) : emit_dense_layer_overlapped(y);
    } else {
      target_.dma_blocking ? emit_window_layer(y) : emit_window_layer_overlapped(y);
    }
  }

  const bool l3 = !l3_image_.empty();
  std::vector<EmittedFile> files = {header_file(), source_file(), weights_source()};
  if (l3) files.push_back({P + "_l3.bin", l3_image_});  // for the flash image (docs/gap8.md)
  for (const char* name : runtime_files(true)) {
    const std::string_view text = runtime::embedded_file(name);
    GLIDER_INTERNAL_CHECK(!text.empty(), std::string("runtime file not embedded: ") + name);
    files.push_back({name, std::string(text)});
  }
  EmitResult result;
  result.files = std::move(files);
  result.l3_bytes = static_cast<int64_t>(l3_image_.size());
  result.entry_points = {P + "_init", P + "_run", P + "_instruction", P + "_image_buffer"};
  if (const ir::QuantInfo* q = ir::value_quant(g_, g_.outputs[0].name)) result.logit_scale = q->scale;
  return result;
}

}  // namespace

std::vector<const char*> runtime_files(bool) {
  return {"glider_types.h", "glider_q8.h",         "glider_q8.c",       "glider_gap8.h",
          "glider_xpulp.h", "glider_gap8_model.h", "glider_gap8_q8.h", "glider_gap8_q8.c"};
}

namespace {

// How the emitter emits each op: a tiled layer function, a byte copy the master core makes
// between layers (Emitter::run's cluster entry), a view (no code: it aliases its input's
// buffer), or not at all, with the reason unsupported() gives.
enum class Emitted : uint8_t { Layer, Copy, View, No };
struct OpEmission {
  ir::OpKind op;
  Emitted how;
  const char* why_not;  // Emitted::No
};
constexpr const char* kTextEncoder = "it encodes free text at run time (run gru_to_vector_map)";
constexpr OpEmission kOpEmission[] = {
    {ir::OpKind::Embedding, Emitted::No, kTextEncoder},
    {ir::OpKind::Gru, Emitted::No, kTextEncoder},
    {ir::OpKind::Conv2d, Emitted::Layer, nullptr},
    {ir::OpKind::Relu, Emitted::No,
     "no GAP8 kernel for relu: the GAP8 kernels apply a ReLU fused into the conv or dense layer before it (passes/fuse.h), "
     "and this one has none to fuse into"},
    {ir::OpKind::MaxPool2d, Emitted::Layer, nullptr},
    {ir::OpKind::Flatten, Emitted::View, nullptr},
    {ir::OpKind::Concat, Emitted::Copy, nullptr},
    {ir::OpKind::Dense, Emitted::Layer, nullptr},
    {ir::OpKind::VectorMap, Emitted::Copy, nullptr},
    {ir::OpKind::DenseBiasTable, Emitted::Layer, nullptr},
};
static_assert(sizeof(kOpEmission) / sizeof(kOpEmission[0]) == ir::kNumOps, "one row per OpKind");

}  // namespace

std::string unsupported(const ir::Graph& g, const ir::Node& n) {
  const OpEmission& e = kOpEmission[static_cast<int>(n.op)];
  GLIDER_INTERNAL_CHECK(e.op == n.op, "the GAP8 op table is out of order");
  switch (e.how) {
    case Emitted::No: return e.why_not;
    case Emitted::View:
    case Emitted::Copy: return "";
    case Emitted::Layer: break;
  }
  if (!passes::layer_shape(g, n)) return std::string("no GAP8 kernel for ") + ir::op_name(n.op) + " of this shape";
  return "";
}

EmitResult emit(const ir::Graph& g, const EmitOptions& opt) {
  if (!opt.target) user_error("gap8 backend: needs a target description (--target-desc targets/gap8.json)");
  return Emitter(g, opt, *opt.target).run();
}

}  // namespace glider::backends::gap8
