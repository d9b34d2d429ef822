#include "frontend/onnx/const_fold.h"

#include <onnx/onnx_pb.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <optional>
#include <stdexcept>
#include <set>

#include "support/checked.h"

namespace glider::frontend::onnx_fold {

const char* int_type_name(IntType t) {
  switch (t) {
    case IntType::I64: return "int64";
    case IntType::I32: return "int32";
    case IntType::I16: return "int16";
    case IntType::I8: return "int8";
    case IntType::U64: return "uint64";
    case IntType::U32: return "uint32";
    case IntType::U16: return "uint16";
    case IntType::U8: return "uint8";
    case IntType::Bool: return "bool";
  }
  return "?";
}

bool int_fits(IntType t, int64_t v) {
  switch (t) {
    case IntType::I64: return true;
    case IntType::I32: return v >= INT32_MIN && v <= INT32_MAX;
    case IntType::I16: return v >= INT16_MIN && v <= INT16_MAX;
    case IntType::I8: return v >= INT8_MIN && v <= INT8_MAX;
    case IntType::U64: return v >= 0;  // held in an int64: values above INT64_MAX are refused
    case IntType::U32: return v >= 0 && v <= UINT32_MAX;
    case IntType::U16: return v >= 0 && v <= UINT16_MAX;
    case IntType::U8: return v >= 0 && v <= UINT8_MAX;
    case IntType::Bool: return v == 0 || v == 1;
  }
  return false;
}

namespace {

// The element count of a shape whose size has been checked (make(), or the importer's
// reading of initializers): every product of its dimensions fits.
int64_t numel(const std::vector<int64_t>& shape) {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  return n;
}

std::string shape_text(const std::vector<int64_t>& shape) {
  std::string s = "[";
  for (size_t k = 0; k < shape.size(); ++k) s += (k ? ", " : "") + std::to_string(shape[k]);
  return s + "]";
}

// The node being folded, its inputs, and the error reporter.
struct Ctx {
  const onnx::NodeProto& node;
  const std::vector<const Const*>& in;
  const Fail& fail;

  [[noreturn]] void error(const std::string& what) const {
    fail(what);
    throw std::logic_error(what);  // Fail throws; this keeps the compiler sure of it
  }
  const Const& input(size_t k, const char* role) const {
    if (k >= in.size() || !in[k]) error(std::string(role) + " (input " + std::to_string(k) + ") is missing");
    return *in[k];
  }
  bool has(size_t k) const { return k < in.size() && in[k]; }
  const onnx::AttributeProto* attr(const char* name) const {
    for (const auto& a : node.attribute())
      if (a.name() == name) return &a;
    return nullptr;
  }
  int64_t attr_int(const char* name, int64_t def) const {
    const auto* a = attr(name);
    return a ? a->i() : def;
  }
  std::vector<int64_t> attr_ints(const char* name) const {
    const auto* a = attr(name);
    return a ? std::vector<int64_t>(a->ints().begin(), a->ints().end()) : std::vector<int64_t>{};
  }
  std::vector<int64_t> ints(size_t k, const char* role) const {
    const Const& c = input(k, role);
    if (!c.is_int) {
      std::vector<int64_t> out;
      for (float x : c.f) out.push_back(to_int(x, role));
      return out;
    }
    return c.i;
  }
  // A float taken as an integer (truncated, as a cast does); NaN, infinities and values
  // outside int64 are errors.
  int64_t to_int(double x, const char* role) const {
    int64_t v = 0;
    if (!checked::to_int64(x, &v)) error(std::string(role) + " holds " + float_text(x) + ", which is not an int64 value");
    return v;
  }
  static std::string float_text(double x) {
    char buf[40];
    std::snprintf(buf, sizeof buf, "%.9g", x);
    return buf;
  }
  // An integer result checked against the type it is stored as; `what` (a callable giving
  // the operation's text) runs only for the error, not once per element of a large result.
  template <class What>
  int64_t fits(IntType t, int64_t v, const What& what) const {
    if (!int_fits(t, v)) error(what() + " = " + std::to_string(v) + " overflows " + int_type_name(t));
    return v;
  }
  int64_t axis(int64_t a, size_t rank) const {
    const int64_t r = static_cast<int64_t>(rank);
    if (a < -r || a >= r) error("axis " + std::to_string(a) + " is out of range for rank " + std::to_string(r));
    return a < 0 ? a + r : a;
  }
  // A result shape, checked against the size limit before anything is allocated. The limit
  // holds for the product of the nonzero dimensions too, so that the strides of an empty
  // result ([0, 2^40, 2^40]) cannot overflow either.
  Const make(std::vector<int64_t> shape, bool is_int, IntType int_type = IntType::I64) const {
    if (shape.size() > kMaxFoldedRank)
      error("the result would have rank " + std::to_string(shape.size()) + ", above the limit of " + std::to_string(kMaxFoldedRank));
    int64_t n = 1, span = 1;
    for (int64_t d : shape) {
      if (d < 0) error("the result would have a dynamic or negative dimension " + shape_text(shape));
      if (d > kMaxFoldedElements || (d > 0 && span > kMaxFoldedElements / d))
        error("the result " + shape_text(shape) + " is too large to fold (limit 2^24 elements)");
      if (d > 0) span *= d;
      n *= d;
    }
    Const c;
    c.int_type = int_type;
    c.shape = std::move(shape);
    c.is_int = is_int;
    if (is_int) c.i.resize(static_cast<size_t>(n));
    else c.f.resize(static_cast<size_t>(n));
    return c;
  }
  void need_static(const Const& c, const char* role) const {
    for (int64_t d : c.shape)
      if (d < 0) error(std::string(role) + " has a dynamic shape " + shape_text(c.shape));
  }
};

double get(const Const& c, size_t k) { return c.is_int ? static_cast<double>(c.i[k]) : static_cast<double>(c.f[k]); }

void copy_element(const Const& from, size_t a, Const& to, size_t b) {
  if (to.is_int) to.i[b] = from.is_int ? from.i[a] : static_cast<int64_t>(from.f[a]);
  else to.f[b] = from.is_int ? static_cast<float>(from.i[a]) : from.f[a];
}

std::vector<int64_t> strides_of(const std::vector<int64_t>& shape) {
  std::vector<int64_t> s(shape.size(), 1);
  for (size_t k = shape.size(); k-- > 1;) s[k - 1] = s[k] * shape[k];
  return s;
}

// Numpy broadcasting of several shapes.
std::vector<int64_t> broadcast_shape(const Ctx& c, const std::vector<const std::vector<int64_t>*>& shapes) {
  size_t rank = 0;
  for (const auto* s : shapes) rank = std::max(rank, s->size());
  std::vector<int64_t> out(rank, 1);
  for (const auto* s : shapes) {
    for (size_t k = 0; k < s->size(); ++k) {
      const int64_t d = (*s)[k];
      int64_t& o = out[rank - s->size() + k];
      if (d == o || d == 1) continue;
      if (o == 1) o = d;
      else c.error("shapes " + shape_text(*shapes[0]) + " and " + shape_text(*s) + " do not broadcast");
    }
  }
  return out;
}

// Index into `src` (broadcast to `out_shape`) of the output element at multi-index `idx`.
size_t broadcast_index(const std::vector<int64_t>& src, const std::vector<int64_t>& idx) {
  const size_t off = idx.size() - src.size();
  size_t at = 0;
  for (size_t k = 0; k < src.size(); ++k) at = at * static_cast<size_t>(src[k]) + static_cast<size_t>(src[k] == 1 ? 0 : idx[off + k]);
  return at;
}

// Calls f(out_index, multi_index) for every element of `shape`.
template <class F>
void for_each_index(const std::vector<int64_t>& shape, F f) {
  const int64_t n = numel(shape);
  std::vector<int64_t> idx(shape.size(), 0);
  for (int64_t e = 0; e < n; ++e) {
    f(static_cast<size_t>(e), idx);
    for (size_t k = shape.size(); k-- > 0;) {
      if (++idx[k] < shape[k]) break;
      idx[k] = 0;
    }
  }
}

// A single result, moved (a braced list would copy it: up to 2^24 elements).
std::vector<Const> one(Const&& c) {
  std::vector<Const> out;
  out.push_back(std::move(c));
  return out;
}

// ---- the table's entries ----

std::vector<Const> identity(const Ctx& c) { return one(Const(c.input(0, "the input"))); }

// The integer type of an ONNX data type, or nullopt for a floating-point one.
std::optional<IntType> int_type_of(const Ctx& c, int64_t onnx_type, const char* what) {
  using T = onnx::TensorProto;
  switch (onnx_type) {
    case T::FLOAT: case T::DOUBLE: case T::FLOAT16: return std::nullopt;
    case T::INT64: return IntType::I64;
    case T::INT32: return IntType::I32;
    case T::INT16: return IntType::I16;
    case T::INT8: return IntType::I8;
    case T::UINT64: return IntType::U64;
    case T::UINT32: return IntType::U32;
    case T::UINT16: return IntType::U16;
    case T::UINT8: return IntType::U8;
    case T::BOOL: return IntType::Bool;
    default: c.error(std::string(what) + " data type " + std::to_string(onnx_type) + " is not supported on constants");
  }
}

// Casts convert exactly or fail: a float that is NaN, infinite or outside the target type,
// or an integer outside it, is an error (numpy would wrap it, C leaves it undefined).
std::vector<Const> cast(const Ctx& c) {
  const Const& x = c.input(0, "the input");
  c.need_static(x, "the input");
  const std::optional<IntType> to = int_type_of(c, c.attr_int("to", 0), "Cast to");
  Const out = c.make(x.shape, to.has_value(), to.value_or(IntType::I64));
  if (!to) {
    for (size_t k = 0; k < out.f.size(); ++k) out.f[k] = static_cast<float>(get(x, k));
    return one(std::move(out));
  }
  for (size_t k = 0; k < out.i.size(); ++k) {
    if (*to == IntType::Bool) {
      out.i[k] = get(x, k) != 0.0 ? 1 : 0;
      continue;
    }
    const int64_t v = x.is_int ? x.i[k] : c.to_int(x.f[k], "the input");
    out.i[k] = c.fits(*to, v, [&] { return "Cast of element " + std::to_string(k); });
  }
  return one(std::move(out));
}

std::vector<Const> constant_of_shape(const Ctx& c) {
  const std::vector<int64_t> shape = c.ints(0, "the shape");
  bool is_int = false;
  double fill = 0;
  int64_t ifill = 0;  // integers are kept exact: INT64_MAX has no double
  if (const auto* a = c.attr("value"); a && a->has_t()) {
    const onnx::TensorProto& t = a->t();
    is_int = t.data_type() != onnx::TensorProto::FLOAT && t.data_type() != onnx::TensorProto::DOUBLE;
    if (t.data_type() == onnx::TensorProto::FLOAT) {
      if (t.float_data_size() > 0) fill = t.float_data(0);
      else if (t.raw_data().size() >= 4) { float v; std::memcpy(&v, t.raw_data().data(), 4); fill = v; }
    } else if (t.data_type() == onnx::TensorProto::INT64) {
      if (t.int64_data_size() > 0) ifill = t.int64_data(0);
      else if (t.raw_data().size() >= 8) std::memcpy(&ifill, t.raw_data().data(), 8);
    } else if (t.data_type() == onnx::TensorProto::INT32 || t.data_type() == onnx::TensorProto::BOOL) {
      if (t.int32_data_size() > 0) ifill = t.int32_data(0);
      else if (t.data_type() == onnx::TensorProto::INT32 && t.raw_data().size() >= 4) { int32_t v; std::memcpy(&v, t.raw_data().data(), 4); ifill = v; }
      else if (!t.raw_data().empty()) ifill = t.raw_data()[0] != 0;
      if (t.data_type() == onnx::TensorProto::BOOL) ifill = ifill != 0;
    } else {
      c.error("ConstantOfShape with a value of data type " + std::to_string(t.data_type()) + " is not supported");
    }
  }
  IntType type = IntType::I64;
  if (const auto* a = c.attr("value"); a && a->has_t() && is_int) type = *int_type_of(c, a->t().data_type(), "ConstantOfShape value");
  Const out = c.make(shape, is_int, type);
  if (is_int) std::fill(out.i.begin(), out.i.end(), ifill);
  else std::fill(out.f.begin(), out.f.end(), static_cast<float>(fill));
  return one(std::move(out));
}

std::vector<Const> expand(const Ctx& c) {
  const Const& x = c.input(0, "the data");
  c.need_static(x, "the data");
  const std::vector<int64_t> target = c.ints(1, "the shape");
  const std::vector<int64_t> shape = broadcast_shape(c, {&x.shape, &target});
  Const out = c.make(shape, x.is_int, x.int_type);
  for_each_index(shape, [&](size_t e, const std::vector<int64_t>& idx) { copy_element(x, broadcast_index(x.shape, idx), out, e); });
  return one(std::move(out));
}

std::vector<Const> tile(const Ctx& c) {
  const Const& x = c.input(0, "the input");
  c.need_static(x, "the input");
  const std::vector<int64_t> reps = c.ints(1, "the repeats");
  if (reps.size() != x.shape.size()) c.error("repeats has " + std::to_string(reps.size()) + " entries for a rank-" + std::to_string(x.shape.size()) + " input");
  std::vector<int64_t> shape = x.shape;
  for (size_t k = 0; k < shape.size(); ++k) {
    if (reps[k] < 0) c.error("negative repeats");
    if (reps[k] > 0 && shape[k] > kMaxFoldedElements / reps[k]) c.error("the result is too large to fold");
    shape[k] *= reps[k];
  }
  Const out = c.make(shape, x.is_int, x.int_type);
  const std::vector<int64_t> st = strides_of(x.shape);
  for_each_index(shape, [&](size_t e, const std::vector<int64_t>& idx) {
    size_t at = 0;
    for (size_t k = 0; k < idx.size(); ++k) at += static_cast<size_t>((idx[k] % x.shape[k]) * st[k]);
    copy_element(x, at, out, e);
  });
  return one(std::move(out));
}

std::vector<Const> gather(const Ctx& c) {
  const Const& data = c.input(0, "the data");
  const Const& idx = c.input(1, "the indices");
  c.need_static(data, "the data");
  if (!idx.is_int) c.error("Gather indices must be integers");
  if (data.shape.empty()) c.error("Gather on a scalar");
  const int64_t axis = c.axis(c.attr_int("axis", 0), data.shape.size());
  const std::vector<int64_t>& s = data.shape;
  int64_t outer = 1, inner = 1;
  for (int64_t k = 0; k < axis; ++k) outer *= s[static_cast<size_t>(k)];
  for (size_t k = static_cast<size_t>(axis) + 1; k < s.size(); ++k) inner *= s[k];
  std::vector<int64_t> shape(s.begin(), s.begin() + axis);
  shape.insert(shape.end(), idx.shape.begin(), idx.shape.end());
  shape.insert(shape.end(), s.begin() + axis + 1, s.end());
  Const out = c.make(shape, data.is_int, data.int_type);
  size_t e = 0;
  for (int64_t o = 0; o < outer; ++o)
    for (int64_t j : idx.i) {
      const int64_t jj = j < 0 ? j + s[static_cast<size_t>(axis)] : j;
      if (jj < 0 || jj >= s[static_cast<size_t>(axis)]) c.error("Gather index " + std::to_string(j) + " is out of range");
      for (int64_t q = 0; q < inner; ++q) copy_element(data, static_cast<size_t>((o * s[static_cast<size_t>(axis)] + jj) * inner + q), out, e++);
    }
  return one(std::move(out));
}

std::vector<Const> slice(const Ctx& c) {
  const Const& x = c.input(0, "the data");
  c.need_static(x, "the data");
  const std::vector<int64_t> starts = c.ints(1, "starts"), ends = c.ints(2, "ends");
  std::vector<int64_t> axes = c.has(3) ? c.ints(3, "axes") : std::vector<int64_t>{};
  std::vector<int64_t> steps = c.has(4) ? c.ints(4, "steps") : std::vector<int64_t>{};
  if (axes.empty())
    for (size_t k = 0; k < starts.size(); ++k) axes.push_back(static_cast<int64_t>(k));
  if (steps.empty()) steps.assign(starts.size(), 1);
  if (ends.size() != starts.size() || axes.size() != starts.size() || steps.size() != starts.size())
    c.error("starts, ends, axes and steps must have the same length");
  const size_t rank = x.shape.size();
  std::vector<int64_t> first(rank, 0), step(rank, 1), shape = x.shape;
  std::set<int64_t> seen;
  for (size_t q = 0; q < starts.size(); ++q) {
    const int64_t a = c.axis(axes[q], rank);
    if (!seen.insert(a).second) c.error("axis " + std::to_string(a) + " is sliced twice");
    const int64_t n = x.shape[static_cast<size_t>(a)], st = steps[q];
    if (st == 0) c.error("a slice step of 0");
    // A negative index counts from the end (a negative plus a non-negative cannot overflow);
    // clamped into [-1, n], the differences below cannot either. The count is
    // ceil(span / |step|) written without the sum that overflows for a step near INT64_MAX,
    // and |step| is taken unsigned: -INT64_MIN does not fit an int64.
    int64_t s = starts[q] < 0 ? starts[q] + n : starts[q];
    int64_t e = ends[q] < 0 ? ends[q] + n : ends[q];
    int64_t count;
    if (st > 0) {
      s = std::clamp<int64_t>(s, 0, n);
      e = std::clamp<int64_t>(e, 0, n);
      count = e > s ? (e - s - 1) / st + 1 : 0;
    } else {
      s = std::clamp<int64_t>(s, -1, n - 1);
      e = std::clamp<int64_t>(e, -1, n - 1);
      const uint64_t magnitude = static_cast<uint64_t>(-(st + 1)) + 1;
      count = s > e ? static_cast<int64_t>(static_cast<uint64_t>(s - e - 1) / magnitude) + 1 : 0;
    }
    first[static_cast<size_t>(a)] = s;
    step[static_cast<size_t>(a)] = st;
    shape[static_cast<size_t>(a)] = count;
  }
  Const out = c.make(shape, x.is_int, x.int_type);
  const std::vector<int64_t> str = strides_of(x.shape);
  for_each_index(shape, [&](size_t e, const std::vector<int64_t>& idx) {
    size_t at = 0;
    for (size_t k = 0; k < rank; ++k) at += static_cast<size_t>((first[k] + idx[k] * step[k]) * str[k]);
    copy_element(x, at, out, e);
  });
  return one(std::move(out));
}

std::vector<int64_t> axes_input_or_attr(const Ctx& c) {
  if (c.has(1)) return c.ints(1, "axes");
  return c.attr_ints("axes");
}

std::vector<Const> squeeze(const Ctx& c) {
  Const x = c.input(0, "the input");
  std::vector<int64_t> axes = axes_input_or_attr(c);
  const size_t rank = x.shape.size();
  if (axes.empty())
    for (size_t k = 0; k < rank; ++k)
      if (x.shape[k] == 1) axes.push_back(static_cast<int64_t>(k));
  std::set<int64_t> drop;
  for (int64_t a : axes) {
    const int64_t aa = c.axis(a, rank);
    if (x.shape[static_cast<size_t>(aa)] != 1) c.error("Squeeze of axis " + std::to_string(a) + " whose size is not 1");
    drop.insert(aa);
  }
  std::vector<int64_t> shape;
  for (size_t k = 0; k < rank; ++k)
    if (!drop.count(static_cast<int64_t>(k))) shape.push_back(x.shape[k]);
  x.shape = shape;
  return one(std::move(x));
}

std::vector<Const> unsqueeze(const Ctx& c) {
  Const x = c.input(0, "the input");
  const std::vector<int64_t> axes = axes_input_or_attr(c);
  const size_t rank = x.shape.size() + axes.size();
  if (rank > kMaxFoldedRank) c.error("the result would have rank " + std::to_string(rank) + ", above the limit of " + std::to_string(kMaxFoldedRank));
  std::vector<int64_t> sorted;
  for (int64_t a : axes) sorted.push_back(c.axis(a, rank));
  std::sort(sorted.begin(), sorted.end());
  if (std::adjacent_find(sorted.begin(), sorted.end()) != sorted.end()) c.error("an axis appears twice");
  for (int64_t a : sorted) x.shape.insert(x.shape.begin() + a, 1);
  return one(std::move(x));
}

std::vector<Const> reshape(const Ctx& c) {
  Const x = c.input(0, "the data");
  c.need_static(x, "the data");
  std::vector<int64_t> target = c.ints(1, "the shape");
  const bool allowzero = c.attr_int("allowzero", 0) != 0;
  const int64_t total = numel(x.shape);
  int64_t known = 1, unknown = -1;
  for (size_t k = 0; k < target.size(); ++k) {
    if (target[k] == 0 && !allowzero) {
      if (k >= x.shape.size()) c.error("a 0 in the target shape beyond the input's rank");
      target[k] = x.shape[k];
    }
    if (target[k] == -1) {
      if (unknown >= 0) c.error("two -1 entries in the target shape");
      unknown = static_cast<int64_t>(k);
    } else if (target[k] < 0) {
      c.error("a negative entry " + std::to_string(target[k]) + " in the target shape");
    } else if (!checked::mul(known, target[k], &known)) {
      c.error("the product of the target shape " + shape_text(target) + " overflows int64");
    }
  }
  if (unknown >= 0) {
    if (known == 0 || total % known != 0) c.error("cannot infer the -1 of the target shape " + shape_text(target));
    target[static_cast<size_t>(unknown)] = total / known;
  }
  int64_t count = 0;
  if (!checked::product(target, &count) || count != total)
    c.error("reshape of " + shape_text(x.shape) + " to " + shape_text(target) + " changes the element count");
  x.shape = target;
  return one(std::move(x));
}

std::vector<Const> concat(const Ctx& c) {
  std::vector<const Const*> parts;
  for (size_t k = 0; k < c.in.size(); ++k) parts.push_back(&c.input(k, "a part"));
  if (parts.empty()) c.error("Concat of nothing");
  const size_t rank = parts[0]->shape.size();
  if (rank == 0) c.error("Concat of scalars");
  const int64_t axis = c.axis(c.attr_int("axis", 0), rank);
  bool is_int = true;
  IntType type = parts[0]->int_type;
  std::vector<int64_t> shape = parts[0]->shape;
  shape[static_cast<size_t>(axis)] = 0;
  for (const Const* p : parts) {
    c.need_static(*p, "a part");
    is_int = is_int && p->is_int;
    if (p->int_type != type) type = IntType::I64;
    if (p->shape.size() != rank) c.error("parts of different ranks");
    for (size_t k = 0; k < rank; ++k)
      if (static_cast<int64_t>(k) != axis && p->shape[k] != parts[0]->shape[k])
        c.error("parts " + shape_text(parts[0]->shape) + " and " + shape_text(p->shape) + " differ off the axis");
    if (!checked::add(shape[static_cast<size_t>(axis)], p->shape[static_cast<size_t>(axis)], &shape[static_cast<size_t>(axis)]))
      c.error("the parts' sizes along the axis overflow int64");
  }
  Const out = c.make(shape, is_int, type);
  int64_t outer = 1;
  for (int64_t k = 0; k < axis; ++k) outer *= shape[static_cast<size_t>(k)];
  size_t e = 0;
  for (int64_t o = 0; o < outer; ++o)
    for (const Const* p : parts) {
      const int64_t block = numel(p->shape) / std::max<int64_t>(outer, 1);
      for (int64_t q = 0; q < block; ++q) copy_element(*p, static_cast<size_t>(o * block + q), out, e++);
    }
  return one(std::move(out));
}

std::vector<Const> transpose(const Ctx& c) {
  const Const& x = c.input(0, "the input");
  c.need_static(x, "the input");
  const size_t rank = x.shape.size();
  std::vector<int64_t> perm = c.attr_ints("perm");
  if (perm.empty())
    for (size_t k = rank; k-- > 0;) perm.push_back(static_cast<int64_t>(k));
  std::vector<int64_t> sorted = perm;
  std::sort(sorted.begin(), sorted.end());
  for (size_t k = 0; k < sorted.size(); ++k)
    if (sorted.size() != rank || sorted[k] != static_cast<int64_t>(k)) c.error("perm is not a permutation of the input's axes");
  std::vector<int64_t> shape;
  for (int64_t p : perm) shape.push_back(x.shape[static_cast<size_t>(p)]);
  Const out = c.make(shape, x.is_int, x.int_type);
  const std::vector<int64_t> st = strides_of(x.shape);
  for_each_index(shape, [&](size_t e, const std::vector<int64_t>& idx) {
    size_t at = 0;
    for (size_t k = 0; k < rank; ++k) at += static_cast<size_t>(idx[k] * st[static_cast<size_t>(perm[k])]);
    copy_element(x, at, out, e);
  });
  return one(std::move(out));
}

std::vector<Const> range(const Ctx& c) {
  const Const& s = c.input(0, "start");
  const Const& l = c.input(1, "limit");
  const Const& d = c.input(2, "delta");
  if (numel(s.shape) != 1 || numel(l.shape) != 1 || numel(d.shape) != 1) c.error("start, limit and delta must be scalars");
  const bool is_int = s.is_int && l.is_int && d.is_int;
  if (is_int) {
    // Exact in 128 bits: (limit - start) spans up to 2^64, and a double would round the
    // count (INT64_MIN..INT64_MAX by INT64_MAX holds 3 values, not 2).
    const __int128 start = s.i[0], limit = l.i[0], delta = d.i[0];
    if (delta == 0) c.error("a delta of 0");
    const __int128 span = limit - start;
    __int128 count = 0;
    if ((span > 0 && delta > 0) || (span < 0 && delta < 0)) count = (span - (delta > 0 ? 1 : -1)) / delta + 1;
    if (count > kMaxFoldedElements) c.error("the range is too large to fold (limit 2^24 elements)");
    Const out = c.make({static_cast<int64_t>(count)}, true, s.int_type);
    // Every value lies between start and limit, so it fits an int64.
    for (int64_t k = 0; k < static_cast<int64_t>(count); ++k)
      out.i[static_cast<size_t>(k)] =
          c.fits(s.int_type, static_cast<int64_t>(start + k * delta), [&] { return "Range element " + std::to_string(k); });
    return one(std::move(out));
  }
  const double start = get(s, 0), limit = get(l, 0), delta = get(d, 0);
  if (!std::isfinite(start) || !std::isfinite(limit) || !std::isfinite(delta))
    c.error("start, limit and delta must be finite");
  if (delta == 0) c.error("a delta of 0");
  const double count = std::max(0.0, std::ceil((limit - start) / delta));
  if (!(count <= static_cast<double>(kMaxFoldedElements))) c.error("the range is too large to fold (limit 2^24 elements)");
  Const out = c.make({static_cast<int64_t>(count)}, false);
  for (int64_t k = 0; k < static_cast<int64_t>(count); ++k)
    out.f[static_cast<size_t>(k)] = static_cast<float>(start + static_cast<double>(k) * delta);
  return one(std::move(out));
}

enum class Bin { Add, Sub, Mul, Div, Equal, Less, Greater };

std::vector<Const> binary(const Ctx& c, Bin op) {
  const Const& a = c.input(0, "A");
  const Const& b = c.input(1, "B");
  c.need_static(a, "A");
  c.need_static(b, "B");
  if (a.is_int != b.is_int) c.error("A and B have different data types");
  const bool compare = op == Bin::Equal || op == Bin::Less || op == Bin::Greater;
  const std::vector<int64_t> shape = broadcast_shape(c, {&a.shape, &b.shape});
  const IntType type = a.int_type == b.int_type ? a.int_type : IntType::I64;
  Const out = c.make(shape, compare || a.is_int, compare ? IntType::Bool : type);
  static const char* const kSymbol[] = {"+", "-", "*", "/"};
  const bool a_same = a.shape == shape, b_same = b.shape == shape;
  const bool a_one = numel(a.shape) == 1, b_one = numel(b.shape) == 1;
  for_each_index(shape, [&](size_t e, const std::vector<int64_t>& idx) {
    // An operand of the result's shape or a single element needs no index arithmetic: the
    // common cases, and the large ones.
    const size_t ia = a_same ? e : a_one ? 0 : broadcast_index(a.shape, idx);
    const size_t ib = b_same ? e : b_one ? 0 : broadcast_index(b.shape, idx);
    if (compare && a.is_int) {  // exactly: a double cannot tell 2^63 - 1 from 2^63 - 2
      const int64_t x = a.i[ia], y = b.i[ib];
      out.i[e] = op == Bin::Equal ? x == y : op == Bin::Less ? x < y : x > y;
    } else if (compare) {
      const float x = a.f[ia], y = b.f[ib];
      out.i[e] = op == Bin::Equal ? x == y : op == Bin::Less ? x < y : x > y;
    } else if (a.is_int) {
      const int64_t x = a.i[ia], y = b.i[ib];
      if (op == Bin::Div && y == 0) c.error("integer division by zero");
      int64_t r = 0;
      const bool ok = op == Bin::Add   ? checked::add(x, y, &r)
                      : op == Bin::Sub ? checked::sub(x, y, &r)
                      : op == Bin::Mul ? checked::mul(x, y, &r)
                                       : checked::div(x, y, &r);  // ONNX integer Div truncates, as C does
      auto what = [&] { return std::to_string(x) + " " + kSymbol[static_cast<int>(op)] + " " + std::to_string(y); };
      if (!ok) c.error(what() + " overflows int64");
      out.i[e] = c.fits(type, r, what);
    } else {
      const float x = a.f[ia], y = b.f[ib];
      out.f[e] = op == Bin::Add ? x + y : op == Bin::Sub ? x - y : op == Bin::Mul ? x * y : x / y;
      if (!std::isfinite(out.f[e])) c.error("the result holds a NaN or infinite value");
    }
  });
  return one(std::move(out));
}

std::vector<Const> where(const Ctx& c) {
  const Const& cond = c.input(0, "the condition");
  const Const& x = c.input(1, "X");
  const Const& y = c.input(2, "Y");
  c.need_static(cond, "the condition");
  c.need_static(x, "X");
  c.need_static(y, "Y");
  if (x.is_int != y.is_int) c.error("X and Y have different data types");
  const std::vector<int64_t> shape = broadcast_shape(c, {&cond.shape, &x.shape, &y.shape});
  Const out = c.make(shape, x.is_int, x.int_type);
  for_each_index(shape, [&](size_t e, const std::vector<int64_t>& idx) {
    const bool pick = get(cond, broadcast_index(cond.shape, idx)) != 0.0;
    if (pick) copy_element(x, broadcast_index(x.shape, idx), out, e);
    else copy_element(y, broadcast_index(y.shape, idx), out, e);
  });
  return one(std::move(out));
}

std::vector<Const> logical_not(const Ctx& c) {
  const Const& x = c.input(0, "the input");
  Const out = c.make(x.shape, true, IntType::Bool);
  for (size_t k = 0; k < out.i.size(); ++k) out.i[k] = get(x, k) == 0.0;
  return one(std::move(out));
}

std::vector<Const> neg(const Ctx& c) {
  Const x = c.input(0, "the input");
  for (auto& v : x.i) {
    const int64_t before = v;
    auto what = [&] { return "-(" + std::to_string(before) + ")"; };
    if (!checked::neg(before, &v)) c.error(what() + " overflows int64");
    c.fits(x.int_type, v, what);
  }
  for (auto& v : x.f) v = -v;
  return one(std::move(x));
}

using Entry = std::vector<Const> (*)(const Ctx&);

const std::map<std::string, Entry>& table() {
  static const std::map<std::string, Entry> t = {
      {"Add", [](const Ctx& c) { return binary(c, Bin::Add); }},
      {"Cast", cast},
      {"Concat", concat},
      {"ConstantOfShape", constant_of_shape},
      {"Div", [](const Ctx& c) { return binary(c, Bin::Div); }},
      {"Equal", [](const Ctx& c) { return binary(c, Bin::Equal); }},
      {"Expand", expand},
      {"Gather", gather},
      {"Greater", [](const Ctx& c) { return binary(c, Bin::Greater); }},
      {"Identity", identity},
      {"Less", [](const Ctx& c) { return binary(c, Bin::Less); }},
      {"Mul", [](const Ctx& c) { return binary(c, Bin::Mul); }},
      {"Neg", neg},
      {"Not", logical_not},
      {"Range", range},
      {"Reshape", reshape},
      {"Slice", slice},
      {"Squeeze", squeeze},
      {"Sub", [](const Ctx& c) { return binary(c, Bin::Sub); }},
      {"Tile", tile},
      {"Transpose", transpose},
      {"Unsqueeze", unsqueeze},
      {"Where", where},
  };
  return t;
}

}  // namespace

bool foldable(const std::string& op_type) { return table().count(op_type) > 0; }

const char* foldable_ops() {
  static const std::string list = [] {
    std::string s;
    for (const auto& [name, entry] : table()) s += (s.empty() ? "" : ", ") + name;
    return s;
  }();
  return list.c_str();
}

std::vector<Const> fold(const onnx::NodeProto& node, const std::vector<const Const*>& inputs, const Fail& fail) {
  const auto it = table().find(node.op_type());
  if (it == table().end()) {
    fail("operator " + node.op_type() + " cannot be evaluated at import time");
    throw std::logic_error("unreachable");
  }
  const Ctx c{node, inputs, fail};
  return it->second(c);
}

}  // namespace glider::frontend::onnx_fold
