// The lowered (tiled) IR: per layer, the loop nest over its tiles, the L1 buffers of a
// tile, every DMA transfer the tiles issue, and the kernel each tile calls; per graph,
// those layers and the memory plan. passes/lower.h builds it; the cost model evaluates
// it, the GAP8 backend emits it (and so the simulator, which runs that code, executes it).
// Nothing downstream of `lower` derives tile geometry or buffer offsets on its own.
//
// A tile loop's tiles come in runs of equal size. A transfer's size is a product of tile
// extents (the output extent of a tile along an axis, or its input window's, halos
// included and padding clipped), so its total over a layer is a product of per-axis sums
// and the cost model needs no enumeration of tiles.
//
// Text form (printed by --print-after lower, read back by parse_lowered):
//   lowered conv2 kind=conv order=weights_outer split=rows l1=5184
//     loop c runs=2x16                       (count x size; for y/x count x size<in_size)
//     buffer weights offset=1200 bytes=2304 copies=1
//     dma weights l2->l1 buffer=weights deps=c issue=changed unit=288 line=c
//     kernel glider_q8_conv2d_hwc_part in=input w=weights out=output
#pragma once

#include <cstdint>
#include <initializer_list>
#include <string>
#include <string_view>
#include <vector>

#include "passes/kernels.h"
#include "passes/layer_shape.h"
#include "passes/plan_memory.h"

namespace glider::passes {

enum class Level : int { L1 = 0, L2 = 1, L3 = 2 };

// Tile loop axes. conv2d / maxpool2d: C output channels, Y rows, X columns; dense: C the
// output neurons ("n"), X the input chunks ("k"); Y is unused.
enum class Axis : int { C = 0, Y = 1, X = 2 };
constexpr int kAxes = 3;

struct TileRun {
  int64_t count = 0;    // consecutive tiles of this size
  int64_t size = 0;     // outputs (dense X: inputs) per tile along the axis
  int64_t in_size = 0;  // the input window's extent (conv/pool Y and X; else == size)
};

struct TileLoop {
  Axis axis = Axis::C;
  std::vector<TileRun> runs;
  int64_t trips() const;
};

// The names in the lowered IR (buffers, tensors, kernels and their arguments) are one of a
// fixed vocabulary, held as pointers to static strings (intern() maps text onto them), so
// that lowering a layer for the tuners does no string work.
// intern(): the static copy of `text` if it is in the vocabulary, else nullptr.
const char* intern(std::string_view text);

struct Buffer {  // in L1, for the whole layer
  const char* name = "";  // input, weights, bias, multiplier, shift, output, acc
  int64_t offset = 0;  // 4-byte aligned
  int64_t bytes = 0;   // one copy
  int copies = 1;      // 2: ping-pong (targets that overlap DMA with compute)
  int64_t end() const { return offset + bytes * copies; }
};

// One tile extent: along `axis`, the tile's outputs or (input) its input window.
struct Extent {
  Axis axis = Axis::C;
  bool input = false;
  bool operator==(const Extent& o) const { return axis == o.axis && input == o.input; }
};

// A short list of extents (at most 4: a transfer's size is a product of few), held inline
// so that lowering a layer for the tuners allocates nothing.
class Extents {
 public:
  Extents() = default;
  Extents(std::initializer_list<Extent> list) {
    for (const Extent& e : list) push_back(e);
  }
  void push_back(const Extent& e);  // internal error beyond 4
  const Extent* begin() const { return e_; }
  const Extent* end() const { return e_ + n_; }
  bool empty() const { return n_ == 0; }
  int size() const { return n_; }
  void clear() { n_ = 0; }

 private:
  Extent e_[4] = {};
  int n_ = 0;
};

enum class Issue : int {
  Changed = 0,  // issued when the tile along one of `deps` changed (the data stays otherwise)
  Every = 1,    // issued on every tile (of those `at` selects)
};

struct Transfer {
  const char* tensor = "";  // what moves: input, weights, bias, multiplier, shift, output
  const char* buffer = "";  // the L1 buffer it fills or drains; "stage" for L3 <-> L2 staging
  Level from = Level::L2, to = Level::L1;
  unsigned deps = 0;   // bitmask of (1 << Axis): the axes its address and size depend on
  Issue issue = Issue::Changed;
  int at = -1;         // >= 0: only on tiles whose index along axis `at` is the first ...
  bool at_last = false;  // ... or, if set, the last
  // Per issue: pieces x lines x line bytes, line bytes = unit x the product of `line`.
  int64_t unit = 1;
  Extents pieces, lines, line;
  int64_t stride = 0;  // 2-D (lines non-empty): bytes between lines on the L2 side
  // Activations streamed from L3: moved in chunks of the target's chunk size (not one
  // request per issue).
  bool chunked = false;
  // Pruned weights: the compressed size over the dense one (the cost model's estimate).
  double scale = 1.0;
};

struct KernelCall {
  Kernel kernel = Kernel::Gap8Conv;  // what each core runs on its share of a tile (passes/kernels.h)
  std::vector<std::pair<const char*, const char*>> args;  // argument -> buffer or value
};

struct LoweredLayer {
  std::string name;  // the node
  ir::TiledKind kind = ir::TiledKind::Conv;
  LoopOrder order = LoopOrder::WeightsOuter;
  CoreSplit split = CoreSplit::Rows;  // how the cores share a tile
  std::vector<TileLoop> loops;        // outer to inner
  std::vector<Buffer> buffers;
  std::vector<Transfer> transfers;  // in issue order within a tile
  KernelCall kernel;
  int64_t l1_bytes = 0;  // the footprint: end of the last buffer

  const Buffer* find_buffer(std::string_view name) const;
  const TileLoop& loop(Axis axis) const;  // internal error if absent
  int64_t tiles() const;
};

struct LoweredGraph {
  std::string target;
  std::vector<LoweredLayer> layers;  // in execution order
  MemoryPlan plan;
  // The L2 staging buffer weights streamed from L3 pass through: the largest single L3
  // weight request of any layer (0 when nothing streams), twice that (two word-aligned
  // slots) when DMA overlaps compute. The emitted code allocates this.
  int64_t stage_bytes = 0;
  // Overlapped DMA: the first tiles of a later dense layer whose weights stream from L3 are
  // read into the L2 the plan leaves free while the layers before it compute (the plan's
  // l2_prefetch = tiles x slot bytes). Not in the text form: a parsed graph prefetches nothing.
  std::string prefetch_layer;
  int64_t prefetch_tiles = 0, prefetch_slot = 0;
  const LoweredLayer* find(std::string_view name) const;
};

// What a transfer moves over a whole layer.
struct TransferTotals {
  int64_t issues = 0;  // times the transfer is issued
  int64_t pieces = 0;  // DMA commands programmed (L3: requests; chunked: chunks)
  int64_t lines = 0;   // 2-D lines (1 per 1-D command)
  int64_t bytes = 0;
  int64_t max_bytes = 0;  // the largest single issue
};
TransferTotals transfer_totals(const LoweredLayer& layer, const Transfer& transfer, int64_t l3_chunk_bytes);

// The cluster DMA commands an L2 <-> L1 transfer takes over a whole layer when every copy
// is kept within the hardware's limits as the GAP8 backend emits it: a 1-D copy in pieces
// of at most max_1d bytes; a 2-D copy in groups of whole rows of at most max_1d bytes, or
// row by row (each row as 1-D copies) when its stride or row length exceeds max_2d_field.
int64_t dma_commands(const LoweredLayer& layer, const Transfer& transfer, int64_t max_1d, int64_t max_2d_field);
// The commands of one copy of `rows` rows of `length` bytes, `stride` apart (2-D) or
// contiguous (1-D: rows * length bytes).
int64_t dma_piece_commands(int64_t rows, int64_t length, int64_t stride, bool two_d, int64_t max_1d, int64_t max_2d_field);

// Empty when every total the compiler derives from `layer` (its tile count, each
// transfer's totals and DMA commands) fits an int64_t, else what overflows. The
// parser refuses a layer for which it is not empty: lowered-IR text holds counts up to
// 2^40, and their products are what the cost model and the backend multiply.
std::string check_layer_arithmetic(const LoweredLayer& layer);

// The text form (one layer, or a graph with its plan) and its parser. The parser throws
// UserError naming the line and the field for malformed text.
std::string print_lowered(const LoweredLayer& layer);
std::string print_lowered(const LoweredGraph& graph);
LoweredGraph parse_lowered(std::string_view text, const std::string& source = "<lowered>");

const char* level_name(Level level);
const char* kind_name(ir::TiledKind kind);
// The axis letter in the text form: c y x for conv/pool, n - k for dense.
char axis_letter(ir::TiledKind kind, Axis axis);

}  // namespace glider::passes
