#include "passes/lowered.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <map>
#include <sstream>

#include "ir/support.h"
#include "support/checked.h"

namespace glider::passes {

void Extents::push_back(const Extent& e) {
  GLIDER_INTERNAL_CHECK(n_ < 4, "a transfer's size has at most 4 extents");
  e_[n_++] = e;
}

int64_t TileLoop::trips() const {
  int64_t n = 0;
  for (const TileRun& r : runs) n += r.count;  // bounded: check_layer_arithmetic
  return n;
}

const char* intern(std::string_view text) {
  static const char* const kWords[] = {
      // buffers and tensors
      "input", "weights", "bias", "multiplier", "shift", "output", "acc", "im2col", "stage",
      // kernel arguments and values
      "in", "w", "out", "split", "pixels", "channels", "grid2", "grid4", "outputs"};
  for (const char* w : kWords) {
    if (text == w) return w;
  }
  return nullptr;
}

const Buffer* LoweredLayer::find_buffer(std::string_view n) const {
  for (const Buffer& b : buffers) {
    if (n == b.name) return &b;
  }
  return nullptr;
}

const TileLoop& LoweredLayer::loop(Axis axis) const {
  for (const TileLoop& l : loops) {
    if (l.axis == axis) return l;
  }
  internal_error(__FILE__, __LINE__, "lowered layer " + quote(name) + " has no loop along axis " +
                                         std::to_string(static_cast<int>(axis)));
}

int64_t LoweredLayer::tiles() const {
  int64_t n = 1;
  for (const TileLoop& l : loops) n *= l.trips();
  return n;
}

const LoweredLayer* LoweredGraph::find(std::string_view n) const {
  for (const LoweredLayer& l : layers) {
    if (l.name == n) return &l;
  }
  return nullptr;
}

const char* level_name(Level level) {
  switch (level) {
    case Level::L1: return "l1";
    case Level::L2: return "l2";
    case Level::L3: return "l3";
  }
  return "?";
}

const char* kind_name(ir::TiledKind kind) {
  switch (kind) {
    case ir::TiledKind::Conv: return "conv";
    case ir::TiledKind::Pool: return "pool";
    case ir::TiledKind::Dense: return "dense";
    case ir::TiledKind::None: break;
  }
  return "?";
}

char axis_letter(ir::TiledKind kind, Axis axis) {
  if (kind == ir::TiledKind::Dense) return axis == Axis::C ? 'n' : axis == Axis::X ? 'k' : '-';
  return axis == Axis::C ? 'c' : axis == Axis::Y ? 'y' : 'x';
}

namespace {

// The transfer arithmetic below is written once over an integer type I: int64_t for the
// compiler's own lowered layers (fast; their sizes are bounded by the model's checked
// shapes), checked::Int for lowered-IR text, whose counts go up to 2^40 each and whose
// products can overflow (the parser refuses such a layer; check_layer_arithmetic).
using checked::value_of;

template <class I>
I ceil_div(I a, I b) {  // a >= 0, b >= 1; no a + b - 1 to overflow
  const I q = a / b;
  return q * b == a ? q : q + 1;
}

unsigned bit(Axis a) { return 1u << static_cast<int>(a); }

template <class I>
I trips_of(const TileLoop& l) {
  I n = 0;
  for (const TileRun& r : l.runs) n += r.count;
  return n;
}

// The product of the extents in `list` along `axis` for one tile run.
template <class I>
I extent_product(const Extents& list, Axis axis, const TileRun& r) {
  I p = 1;
  for (const Extent& e : list) {
    if (e.axis == axis) p *= e.input ? r.in_size : r.size;
  }
  return p;
}

bool mentions(const Extents& list, Axis axis) {
  for (const Extent& e : list) {
    if (e.axis == axis) return true;
  }
  return false;
}

// How often each combination of the dependent axes' tiles is issued.
template <class I>
I issue_multiplicity(const LoweredLayer& y, const Transfer& t) {
  I multiplicity = 1;
  if (t.issue == Issue::Changed) {
    GLIDER_INTERNAL_CHECK(t.at < 0, "a transfer issued on change has no 'at' condition");
    int innermost = -1;
    for (size_t i = 0; i < y.loops.size(); ++i) {
      if ((t.deps & bit(y.loops[i].axis)) && value_of(trips_of<I>(y.loops[i])) > 1) innermost = static_cast<int>(i);
    }
    for (int i = 0; i <= innermost; ++i) {
      if (!(t.deps & bit(y.loops[static_cast<size_t>(i)].axis))) multiplicity *= trips_of<I>(y.loops[static_cast<size_t>(i)]);
    }
  } else {
    for (const TileLoop& l : y.loops) {
      if (!(t.deps & bit(l.axis)) && static_cast<int>(l.axis) != t.at) multiplicity *= trips_of<I>(l);
    }
  }
  return multiplicity;
}

template <class I>
struct Totals {
  I issues = 0, pieces = 0, lines = 0, bytes = 0, max_bytes = 0;
};

template <class I>
Totals<I> totals(const LoweredLayer& y, const Transfer& t, int64_t l3_chunk_bytes) {
  Totals<I> r;
  const I multiplicity = issue_multiplicity<I>(y, t);
  // Per axis, sums over its tiles (all, or the first / last one) of the products of the
  // extents along it; the totals are the products of these sums (the tiles of different
  // axes combine freely).
  I combos = 1, pieces = 1, lines = 1, bytes = 1, max_bytes = 1;
  for (const TileLoop& l : y.loops) {
    if (!(t.deps & bit(l.axis))) {
      GLIDER_INTERNAL_CHECK(!mentions(t.pieces, l.axis) && !mentions(t.lines, l.axis) && !mentions(t.line, l.axis),
                            std::string("transfer ") + t.tensor + " of " + y.name +
                                " has a size along an axis it does not depend on");
      continue;
    }
    const bool fixed = static_cast<int>(l.axis) == t.at;
    const TileRun* first = fixed ? (t.at_last ? &l.runs.back() : &l.runs.front()) : l.runs.data();
    const TileRun* end = fixed ? first + 1 : l.runs.data() + l.runs.size();
    I sp = 0, sl = 0, sb = 0, mb = 0, trips = 0;
    for (const TileRun* r = first; r != end; ++r) {
      const I count = fixed ? 1 : r->count;
      const I p = extent_product<I>(t.pieces, l.axis, *r), pl = p * extent_product<I>(t.lines, l.axis, *r);
      const I pb = pl * extent_product<I>(t.line, l.axis, *r);
      sp += count * p;
      sl += count * pl;
      sb += count * pb;
      if (mb < pb) mb = pb;
      trips += count;
    }
    combos *= trips;
    pieces *= sp;
    lines *= sl;
    bytes *= sb;
    max_bytes *= mb;
  }
  r.issues = multiplicity * combos;
  r.pieces = multiplicity * pieces;
  r.lines = t.lines.empty() ? r.pieces : multiplicity * lines;
  r.bytes = multiplicity * I(t.unit) * bytes;
  r.max_bytes = I(t.unit) * max_bytes;
  if (t.scale != 1.0) {  // scale is in (0, 1]: the products shrink
    r.bytes = checked::carry(std::llround(static_cast<double>(value_of(r.bytes)) * t.scale), r.bytes);
    r.max_bytes = checked::carry(std::llround(static_cast<double>(value_of(r.max_bytes)) * t.scale), r.max_bytes);
  }
  if (t.chunked) r.pieces = r.lines = value_of(r.bytes) > 0 ? ceil_div<I>(r.bytes, l3_chunk_bytes) : checked::carry(0, r.bytes);
  return r;
}

template <class I>
I piece_commands(I rows, I length, int64_t stride, bool two_d, int64_t max_1d, int64_t max_2d_field) {
  if (value_of(rows) <= 0 || value_of(length) <= 0) return 0;
  if (!two_d) return ceil_div<I>(rows * length, max_1d);
  if (stride > max_2d_field || value_of(length) > max_2d_field) return rows * ceil_div<I>(length, max_1d);
  return ceil_div<I>(rows, std::max<int64_t>(1, max_1d / value_of(length)));
}

template <class I>
I commands(const LoweredLayer& y, const Transfer& t, int64_t max_1d, int64_t max_2d_field) {
  // Every combination of one tile run per dependent axis, with how many tiles it covers
  // (no allocation: the tuners cost thousands of tilings).
  const TileLoop* axes[8];
  size_t n = 0;
  for (const TileLoop& l : y.loops) {
    if ((t.deps & bit(l.axis)) && n < 8) axes[n++] = &l;
  }
  size_t idx[8] = {};
  I total = 0;
  const bool two_d = !t.lines.empty();
  for (;;) {
    I count = 1, pieces = 1, rows = 1, line = 1;
    for (size_t i = 0; i < n; ++i) {
      const TileLoop& l = *axes[i];
      const bool fixed = static_cast<int>(l.axis) == t.at;
      const TileRun& r = fixed ? (t.at_last ? l.runs.back() : l.runs.front()) : l.runs[idx[i]];
      if (!fixed) count *= r.count;
      pieces *= extent_product<I>(t.pieces, l.axis, r);
      rows *= extent_product<I>(t.lines, l.axis, r);
      line *= extent_product<I>(t.line, l.axis, r);
    }
    total += count * pieces * piece_commands<I>(two_d ? rows : I(1), I(t.unit) * line, t.stride, two_d, max_1d, max_2d_field);
    size_t i = 0;
    for (; i < n; ++i) {
      const bool fixed = static_cast<int>(axes[i]->axis) == t.at;
      if (!fixed && ++idx[i] < axes[i]->runs.size()) break;
      idx[i] = 0;
    }
    if (i == n) break;
  }
  return issue_multiplicity<I>(y, t) * total;
}

}  // namespace

TransferTotals transfer_totals(const LoweredLayer& y, const Transfer& t, int64_t l3_chunk_bytes) {
  const Totals<int64_t> r = totals<int64_t>(y, t, l3_chunk_bytes);
  return {r.issues, r.pieces, r.lines, r.bytes, r.max_bytes};
}

int64_t dma_piece_commands(int64_t rows, int64_t length, int64_t stride, bool two_d, int64_t max_1d, int64_t max_2d_field) {
  return piece_commands<int64_t>(rows, length, stride, two_d, max_1d, max_2d_field);
}

int64_t dma_commands(const LoweredLayer& y, const Transfer& t, int64_t max_1d, int64_t max_2d_field) {
  GLIDER_INTERNAL_CHECK(!t.chunked && (t.from == Level::L1 || t.to == Level::L1),
                        std::string("dma_commands of a transfer that is not L2 <-> L1: ") + t.tensor);
  return commands<int64_t>(y, t, max_1d, max_2d_field);
}

std::string check_layer_arithmetic(const LoweredLayer& y) {
  checked::Int tiles = 1;
  for (const TileLoop& l : y.loops) tiles *= trips_of<checked::Int>(l);
  if (tiles.overflowed()) return "its tile count (the product of its loops' trips) overflows int64";
  for (const Transfer& t : y.transfers) {
    // A chunk of 1 byte and DMA limits of 1 byte give the largest counts any target could.
    const Totals<checked::Int> r = totals<checked::Int>(y, t, 1);
    bool bad = r.issues.overflowed() || r.pieces.overflowed() || r.lines.overflowed() || r.bytes.overflowed() ||
               r.max_bytes.overflowed();
    if (!t.chunked && (t.from == Level::L1 || t.to == Level::L1)) bad = bad || commands<checked::Int>(y, t, 1, 1).overflowed();
    if (bad) return std::string("transfer ") + t.tensor + ": its totals over the layer overflow int64";
  }
  return "";
}

// ---- printer ----

namespace {

const char* order_name(LoopOrder o) { return o == LoopOrder::WeightsOuter ? "weights_outer" : "inputs_outer"; }
const char* split_name(CoreSplit s) {
  switch (s) {
    case CoreSplit::Channels: return "channels";
    case CoreSplit::Grid2: return "grid2";
    case CoreSplit::Grid4: return "grid4";
    default: return "rows";
  }
}

std::string extents(ir::TiledKind kind, const Extents& list) {
  std::string s;
  for (const Extent& e : list) {
    if (!s.empty()) s += ',';
    s += axis_letter(kind, e.axis);
    if (e.input) s += ".in";
  }
  return s;
}

std::string fmt_double(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

}  // namespace

std::string print_lowered(const LoweredLayer& y) {
  std::ostringstream s;
  s << "lowered " << y.name << " kind=" << kind_name(y.kind) << " order=" << order_name(y.order)
    << " split=" << split_name(y.split) << " l1=" << y.l1_bytes << "\n";
  for (const TileLoop& l : y.loops) {
    s << "  loop " << axis_letter(y.kind, l.axis) << " runs=";
    for (size_t i = 0; i < l.runs.size(); ++i) {
      const TileRun& r = l.runs[i];
      s << (i ? "," : "") << r.count << "x" << r.size;
      if (r.in_size != r.size) s << "<" << r.in_size;
    }
    s << "\n";
  }
  for (const Buffer& b : y.buffers) {
    s << "  buffer " << b.name << " offset=" << b.offset << " bytes=" << b.bytes << " copies=" << b.copies << "\n";
  }
  for (const Transfer& t : y.transfers) {
    s << "  dma " << t.tensor << " " << level_name(t.from) << "->" << level_name(t.to) << " buffer=" << t.buffer << " deps=";
    std::string deps;
    for (const TileLoop& l : y.loops) {
      if (t.deps & bit(l.axis)) deps += std::string(deps.empty() ? "" : ",") + axis_letter(y.kind, l.axis);
    }
    s << (deps.empty() ? "-" : deps) << " issue=" << (t.issue == Issue::Changed ? "changed" : "every");
    if (t.at >= 0) s << " at=" << axis_letter(y.kind, static_cast<Axis>(t.at)) << (t.at_last ? ":last" : ":first");
    s << " unit=" << t.unit;
    if (!t.pieces.empty()) s << " pieces=" << extents(y.kind, t.pieces);
    if (!t.lines.empty()) s << " lines=" << extents(y.kind, t.lines);
    if (!t.line.empty()) s << " line=" << extents(y.kind, t.line);
    if (t.stride) s << " stride=" << t.stride;
    if (t.chunked) s << " chunked=1";
    if (t.scale != 1.0) s << " scale=" << fmt_double(t.scale);
    s << "\n";
  }
  s << "  kernel " << kernel_info(y.kernel.kernel).name;
  for (const auto& [k, v] : y.kernel.args) s << " " << k << "=" << v;
  s << "\n";
  return s.str();
}

std::string print_lowered(const LoweredGraph& g) {
  std::ostringstream s;
  const MemoryPlan& p = g.plan;
  s << "lowered_graph target=" << g.target << " stage=" << g.stage_bytes << "\n"
    << "plan l2_budget=" << p.l2_budget << " activation_peak=" << p.l2_activation_peak << " live_peak=" << p.l2_live_peak
    << " weights=" << p.l2_weights << " staging=" << p.l2_staging << " total=" << p.l2_total << " l3=" << p.l3_bytes
    << " flash=" << p.flash_bytes << "\n";
  for (const auto& [name, t] : p.tensors) {
    s << "tensor " << name << " level=" << t.level << " offset=" << t.offset << " bytes=" << t.bytes;
    if (t.ram_bytes > 0) s << " ram=" << t.ram_bytes;  // a flash tensor's part in HyperRAM
    s << "\n";
  }
  for (const LoweredLayer& y : g.layers) s << print_lowered(y);
  return s.str();
}

// ---- parser ----

namespace {

struct Line {
  int number = 0;
  std::vector<std::string> words;           // positional words
  std::map<std::string, std::string> keys;  // key=value
  std::vector<std::pair<std::string, std::string>> ordered;  // the same, in line order
};

class Parser {
 public:
  Parser(std::string_view text, std::string source) : source_(std::move(source)) {
    int number = 0;
    size_t pos = 0;
    while (pos <= text.size()) {
      size_t end = text.find('\n', pos);
      if (end == std::string_view::npos) end = text.size();
      ++number;
      Line l;
      l.number = number;
      std::string_view rest = text.substr(pos, end - pos);
      size_t i = 0;
      while (i < rest.size()) {
        while (i < rest.size() && (rest[i] == ' ' || rest[i] == '\t' || rest[i] == '\r')) ++i;
        size_t j = i;
        while (j < rest.size() && rest[j] != ' ' && rest[j] != '\t' && rest[j] != '\r') ++j;
        if (j > i) {
          const std::string word(rest.substr(i, j - i));
          const size_t eq = word.find('=');
          if (eq != std::string::npos && !l.words.empty()) {
            if (eq == 0 || !l.keys.emplace(word.substr(0, eq), word.substr(eq + 1)).second) {
              fail(l, "field " + quote(word) + " is empty or repeated");
            }
            l.ordered.emplace_back(word.substr(0, eq), word.substr(eq + 1));
          } else {
            if (!l.keys.empty()) fail(l, "positional word " + quote(word) + " after key=value fields");
            l.words.push_back(word);
          }
        }
        i = j;
      }
      if (!l.words.empty()) lines_.push_back(std::move(l));
      if (end == text.size()) break;
      pos = end + 1;
    }
  }

  LoweredGraph run() {
    LoweredGraph g;
    size_t i = 0;
    if (i < lines_.size() && lines_[i].words[0] == "lowered_graph") {
      g.target = key(lines_[i], "target");
      g.stage_bytes = integer(lines_[i], "stage");
      ++i;
      if (i < lines_.size() && lines_[i].words[0] == "plan") {
        const Line& l = lines_[i];
        MemoryPlan& p = g.plan;
        p.l2_budget = integer(l, "l2_budget");
        p.l2_activation_peak = integer(l, "activation_peak");
        p.l2_live_peak = integer(l, "live_peak");
        p.l2_weights = integer(l, "weights");
        p.l2_staging = integer(l, "staging");
        p.l2_total = integer(l, "total");
        p.l3_bytes = integer(l, "l3");
        p.flash_bytes = integer(l, "flash");
        ++i;
      }
      for (; i < lines_.size() && lines_[i].words[0] == "tensor"; ++i) {
        const Line& l = lines_[i];
        if (l.words.size() != 2) fail(l, "expected: tensor NAME level=.. offset=.. bytes=..");
        Placement p;
        p.level = key(l, "level");
        if (p.level != "l2" && p.level != "l3" && p.level != "flash") fail(l, "level must be l2, l3 or flash");
        p.offset = integer(l, "offset");
        p.bytes = integer(l, "bytes");
        if (l.keys.count("ram")) {
          p.ram_bytes = integer(l, "ram");
          if (p.level != "flash" || p.ram_bytes > p.bytes) fail(l, "ram= is a flash tensor's part in HyperRAM, at most its bytes");
        }
        g.plan.tensors[l.words[1]] = p;
      }
    }
    while (i < lines_.size()) {
      const Line& head = lines_[i];
      if (head.words[0] != "lowered" || head.words.size() != 2) fail(head, "expected: lowered NAME kind=.. order=.. split=.. l1=..");
      LoweredLayer y;
      y.name = head.words[1];
      const std::string kind = key(head, "kind");
      if (kind == "conv") y.kind = ir::TiledKind::Conv;
      else if (kind == "pool") y.kind = ir::TiledKind::Pool;
      else if (kind == "dense") y.kind = ir::TiledKind::Dense;
      else fail(head, "kind must be conv, pool or dense, not " + quote(kind));
      const std::string order = key(head, "order");
      if (order == "weights_outer") y.order = LoopOrder::WeightsOuter;
      else if (order == "inputs_outer") y.order = LoopOrder::InputsOuter;
      else fail(head, "order must be weights_outer or inputs_outer");
      const std::string split = key(head, "split");
      if (split == "rows") y.split = CoreSplit::Rows;
      else if (split == "channels") y.split = CoreSplit::Channels;
      else if (split == "grid2") y.split = CoreSplit::Grid2;
      else if (split == "grid4") y.split = CoreSplit::Grid4;
      else fail(head, "split must be rows, channels, grid2 or grid4");
      y.l1_bytes = integer(head, "l1");
      for (++i; i < lines_.size() && lines_[i].words[0] != "lowered"; ++i) {
        const Line& l = lines_[i];
        const std::string& what = l.words[0];
        if (what == "loop") {
          if (l.words.size() != 2) fail(l, "expected: loop AXIS runs=COUNTxSIZE[<IN],...");
          TileLoop loop;
          loop.axis = axis(l, y.kind, l.words[1]);
          for (const std::string& run : split_list(key(l, "runs"))) {
            TileRun r;
            const size_t x = run.find('x'), lt = run.find('<');
            if (x == std::string::npos) fail(l, "run " + quote(run) + " is not COUNTxSIZE");
            r.count = number(l, run.substr(0, x));
            r.size = number(l, run.substr(x + 1, lt == std::string::npos ? std::string::npos : lt - x - 1));
            r.in_size = lt == std::string::npos ? r.size : number(l, run.substr(lt + 1));
            if (r.count < 1 || r.size < 1 || r.in_size < 1) fail(l, "run " + quote(run) + " needs positive counts and sizes");
            loop.runs.push_back(r);
          }
          if (loop.runs.empty()) fail(l, "a loop needs at least one run");
          y.loops.push_back(loop);
        } else if (what == "buffer") {
          if (l.words.size() != 2) fail(l, "expected: buffer NAME offset=.. bytes=.. copies=..");
          Buffer b;
          b.name = word(l, l.words[1]);
          b.offset = integer(l, "offset");
          b.bytes = integer(l, "bytes");
          b.copies = static_cast<int>(integer(l, "copies"));
          if (b.copies != 1 && b.copies != 2) fail(l, "copies must be 1 or 2");
          y.buffers.push_back(b);
        } else if (what == "dma") {
          if (l.words.size() != 3) fail(l, "expected: dma TENSOR FROM->TO key=value...");
          Transfer t;
          t.tensor = word(l, l.words[1]);
          const std::string& dir = l.words[2];
          const size_t arrow = dir.find("->");
          if (arrow == std::string::npos) fail(l, "direction " + quote(dir) + " is not FROM->TO");
          t.from = level(l, dir.substr(0, arrow));
          t.to = level(l, dir.substr(arrow + 2));
          t.buffer = word(l, key(l, "buffer"));
          const std::string deps = key(l, "deps");
          if (deps != "-") {
            for (const std::string& a : split_list(deps)) t.deps |= bit(axis(l, y.kind, a));
          }
          const std::string issue = key(l, "issue");
          if (issue == "changed") t.issue = Issue::Changed;
          else if (issue == "every") t.issue = Issue::Every;
          else fail(l, "issue must be changed or every");
          if (l.keys.count("at")) {
            const std::string at = l.keys.at("at");
            const size_t colon = at.find(':');
            if (colon == std::string::npos) fail(l, "at must be AXIS:first or AXIS:last");
            t.at = static_cast<int>(axis(l, y.kind, at.substr(0, colon)));
            const std::string which = at.substr(colon + 1);
            if (which != "first" && which != "last") fail(l, "at must be AXIS:first or AXIS:last");
            t.at_last = which == "last";
          }
          t.unit = integer(l, "unit");
          t.pieces = extent_list(l, y.kind, "pieces");
          t.lines = extent_list(l, y.kind, "lines");
          t.line = extent_list(l, y.kind, "line");
          t.stride = l.keys.count("stride") ? integer(l, "stride") : 0;
          t.chunked = l.keys.count("chunked") && integer(l, "chunked") == 1;
          if (l.keys.count("scale")) {
            const std::string v = l.keys.at("scale");
            char* end = nullptr;
            t.scale = std::strtod(v.c_str(), &end);
            if (end != v.c_str() + v.size() || !(t.scale > 0) || t.scale > 1) fail(l, "scale must be a number in (0, 1]");
          }
          for (const Extents* list : {&t.pieces, &t.lines, &t.line})
            for (const Extent& e : *list)
              if (!(t.deps & bit(e.axis))) fail(l, "a size along axis " + std::string(1, axis_letter(y.kind, e.axis)) + ", which is not in deps=");
          if (t.issue == Issue::Changed && t.at >= 0) fail(l, "at= is for transfers issued every tile (issue=every)");
          y.transfers.push_back(t);
        } else if (what == "kernel") {
          if (l.words.size() != 2) fail(l, "expected: kernel NAME arg=value...");
          const std::optional<Kernel> k = parse_kernel(l.words[1]);
          if (!k) fail(l, quote(l.words[1]) + " is not a kernel of the GAP8 runtime (passes/kernels.h)");
          y.kernel.kernel = *k;
          for (const auto& [k, v] : l.ordered) y.kernel.args.push_back({word(l, k), word(l, v)});
        } else {
          fail(l, "unknown line " + quote(what) + " (expected loop, buffer, dma or kernel)");
        }
      }
      const std::string overflow = check_layer_arithmetic(y);
      if (!overflow.empty()) fail(head, "layer " + quote(y.name) + ": " + overflow);
      g.layers.push_back(std::move(y));
    }
    return g;
  }

 private:
  [[noreturn]] void fail(const Line& l, const std::string& what) const {
    user_error(source_ + ":" + std::to_string(l.number) + ": " + what);
  }
  std::string key(const Line& l, const std::string& k) const {
    auto it = l.keys.find(k);
    if (it == l.keys.end()) fail(l, "missing field " + k + "=");
    return it->second;
  }
  int64_t number(const Line& l, const std::string& text) const {
    int64_t v = 0;
    const auto res = std::from_chars(text.data(), text.data() + text.size(), v);
    if (res.ec != std::errc() || res.ptr != text.data() + text.size() || v < 0 || v > (int64_t{1} << 40)) {
      fail(l, quote(text) + " is not a count in 0..2^40");
    }
    return v;
  }
  int64_t integer(const Line& l, const std::string& k) const { return number(l, key(l, k)); }
  const char* word(const Line& l, const std::string& text) const {
    const char* w = intern(text);
    if (!w) fail(l, quote(text) + " is not a buffer, tensor, kernel or argument the lowered IR knows");
    return w;
  }
  static std::vector<std::string> split_list(const std::string& s) {
    std::vector<std::string> out;
    size_t pos = 0;
    while (pos <= s.size()) {
      size_t c = s.find(',', pos);
      if (c == std::string::npos) c = s.size();
      if (c > pos) out.push_back(s.substr(pos, c - pos));
      pos = c + 1;
    }
    return out;
  }
  Axis axis(const Line& l, ir::TiledKind kind, const std::string& letter) const {
    for (int a = 0; a < kAxes; ++a) {
      const char c = axis_letter(kind, static_cast<Axis>(a));
      if (c != '-' && letter.size() == 1 && letter[0] == c) return static_cast<Axis>(a);
    }
    fail(l, "axis " + quote(letter) + " is not one of a " + kind_name(kind) + " layer's (" +
                (kind == ir::TiledKind::Dense ? "n, k" : "c, y, x") + ")");
  }
  Level level(const Line& l, const std::string& name) const {
    if (name == "l1") return Level::L1;
    if (name == "l2") return Level::L2;
    if (name == "l3") return Level::L3;
    fail(l, "level " + quote(name) + " is not l1, l2 or l3");
  }
  Extents extent_list(const Line& l, ir::TiledKind kind, const std::string& k) const {
    Extents out;
    auto it = l.keys.find(k);
    if (it == l.keys.end()) return out;
    for (std::string e : split_list(it->second)) {
      Extent x;
      if (e.size() > 3 && e.compare(e.size() - 3, 3, ".in") == 0) {
        x.input = true;
        e.resize(e.size() - 3);
      }
      x.axis = axis(l, kind, e);
      if (out.size() == 4) fail(l, k + " has more than 4 extents");
      out.push_back(x);
    }
    return out;
  }

  std::string source_;
  std::vector<Line> lines_;
};

}  // namespace

LoweredGraph parse_lowered(std::string_view text, const std::string& source) { return Parser(text, source).run(); }

}  // namespace glider::passes
