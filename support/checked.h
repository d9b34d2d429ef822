// Checked integer arithmetic for numbers that come from an input: a model's shapes and
// constants, a tiles file, a target description, lowered-IR text. Signed overflow is
// undefined behaviour in C++, so every sum or product of such numbers goes through these
// helpers, and the caller turns a failure into an error that names the field and the
// operation. Header-only; depends on nothing.
//
// The functions return false (leaving *out unspecified) when the exact result does not fit
// an int64_t; div and rem also refuse a zero divisor and INT64_MIN / -1, whose quotient
// does not fit (and traps on x86).
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

namespace glider::checked {

inline bool add(int64_t a, int64_t b, int64_t* out) { return !__builtin_add_overflow(a, b, out); }
inline bool sub(int64_t a, int64_t b, int64_t* out) { return !__builtin_sub_overflow(a, b, out); }
inline bool mul(int64_t a, int64_t b, int64_t* out) { return !__builtin_mul_overflow(a, b, out); }
inline bool neg(int64_t a, int64_t* out) { return !__builtin_sub_overflow(int64_t{0}, a, out); }

// Truncating division and remainder, as C and ONNX define them for integers.
inline bool div(int64_t a, int64_t b, int64_t* out) {
  if (b == 0 || (a == std::numeric_limits<int64_t>::min() && b == -1)) return false;
  *out = a / b;
  return true;
}
inline bool rem(int64_t a, int64_t b, int64_t* out) {
  if (b == 0 || (a == std::numeric_limits<int64_t>::min() && b == -1)) return false;
  *out = a % b;
  return true;
}

// The product of `dims`; false on overflow. Negative entries are multiplied as they are.
inline bool product(const std::vector<int64_t>& dims, int64_t* out) {
  int64_t n = 1;
  for (int64_t d : dims) {
    if (!mul(n, d, &n)) return false;
  }
  *out = n;
  return true;
}

// A floating-point value converted to int64_t by truncation toward zero, as static_cast
// does; false for NaN, an infinity, or a value outside int64_t (where the cast is
// undefined behaviour).
inline bool to_int64(double x, int64_t* out) {
  // -2^63 is exact in a double; 2^63 is the first value above INT64_MAX.
  if (!std::isfinite(x) || x < -9223372036854775808.0 || x >= 9223372036854775808.0) return false;
  *out = static_cast<int64_t>(x);
  return true;
}

// An int64_t that remembers whether any operation that produced it overflowed. For
// formulas that the compiler evaluates both on trusted values (fast, plain int64_t) and on
// parsed text (this type): one template, two number types, the same arithmetic.
class Int {
 public:
  constexpr Int(int64_t v = 0) : v_(v) {}  // NOLINT: implicit, so formulas read as with int64_t
  int64_t value() const { return v_; }
  bool overflowed() const { return bad_; }

  friend Int operator+(Int a, Int b) { return combine(a, b, add(a.v_, b.v_, &a.v_)); }
  friend Int operator-(Int a, Int b) { return combine(a, b, sub(a.v_, b.v_, &a.v_)); }
  friend Int operator*(Int a, Int b) { return combine(a, b, mul(a.v_, b.v_, &a.v_)); }
  friend Int operator/(Int a, Int b) { return combine(a, b, div(a.v_, b.v_, &a.v_)); }
  Int& operator+=(Int b) { return *this = *this + b; }
  Int& operator*=(Int b) { return *this = *this * b; }
  friend bool operator<(Int a, Int b) { return a.v_ < b.v_; }
  friend bool operator>(Int a, Int b) { return a.v_ > b.v_; }
  friend bool operator<=(Int a, Int b) { return a.v_ <= b.v_; }
  friend bool operator==(Int a, Int b) { return a.v_ == b.v_; }
  // `v`, overflowed if `from` was: for a value computed outside Int from another one.
  static Int carry(int64_t v, Int from) {
    Int r(v);
    r.bad_ = from.bad_;
    return r;
  }

 private:
  static Int combine(Int result, Int b, bool ok) {
    result.bad_ = result.bad_ || b.bad_ || !ok;
    return result;
  }
  int64_t v_;
  bool bad_ = false;
};

// The value of `x` whichever number type it is.
inline int64_t value_of(int64_t x) { return x; }
inline int64_t value_of(Int x) { return x.value(); }
inline bool overflowed(int64_t) { return false; }
inline bool overflowed(Int x) { return x.overflowed(); }
inline int64_t carry(int64_t v, int64_t) { return v; }
inline Int carry(int64_t v, Int from) { return Int::carry(v, from); }

}  // namespace glider::checked
