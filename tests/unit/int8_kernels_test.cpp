// Property tests: every integer runtime kernel (runtime/int8) against the integer
// reference semantics of the op registry (ir/ops.cpp), bit for bit, over randomised
// shapes and parameters; and the requantisation step against exact rational arithmetic.
#include <gtest/gtest.h>

#include <random>

#include "glider_q8.h"
#include "ir/ops.h"
#include "passes/quantize.h"
#include "tests/unit/test_util.h"

namespace glider {
namespace {

using ir::DType;
using ir::Node;
using ir::OpKind;
using ir::QuantInfo;
using ir::Tensor;

class Rng {
 public:
  explicit Rng(uint64_t seed) : g_(seed) {}
  int64_t in(int64_t lo, int64_t hi) { return std::uniform_int_distribution<int64_t>(lo, hi)(g_); }
  template <typename T>
  T pick(std::initializer_list<T> v) { return *(v.begin() + in(0, static_cast<int64_t>(v.size()) - 1)); }

 private:
  std::mt19937_64 g_;
};

Tensor random_u8(Rng& r, const ir::Shape& shape) {
  Tensor t = Tensor::zeros(DType::U8, shape);
  for (uint8_t& v : t.u8) v = static_cast<uint8_t>(r.in(0, 255));
  return t;
}

Tensor random_i8(Rng& r, const ir::Shape& shape) {
  Tensor t = Tensor::zeros(DType::I8, shape);
  for (int8_t& v : t.i8) v = static_cast<int8_t>(r.in(-127, 127));
  return t;
}

Tensor random_i32(Rng& r, const ir::Shape& shape, int64_t bound) {
  Tensor t = Tensor::zeros(DType::I32, shape);
  for (int32_t& v : t.i32) v = static_cast<int32_t>(r.in(-bound, bound));
  return t;
}

// Per-channel requantisation with multipliers across their range, edge values included.
QuantInfo random_requant(Rng& r, int64_t channels, DType dtype) {
  QuantInfo q;
  q.dtype = dtype;
  q.scale = 0.01f;
  q.zero_point = dtype == DType::U8 ? static_cast<int32_t>(r.in(0, 255)) : 0;
  for (int64_t c = 0; c < channels; ++c) {
    const int64_t m = r.pick<int64_t>({int64_t{1} << 30, (int64_t{1} << 31) - 1, r.in(int64_t{1} << 30, (int64_t{1} << 31) - 1),
                                       r.in(0, int64_t{1} << 30)});
    q.multiplier.push_back(static_cast<int32_t>(m));
    q.shift.push_back(static_cast<int32_t>(r.pick<int64_t>({0, 1, 31, r.in(20, 45), r.in(0, 62)})));
  }
  return q;
}

glider_q8_requant c_requant(const Node& n, int32_t in_zp) {
  const QuantInfo& q = *n.quant;
  const bool u8 = q.dtype == DType::U8;
  return {in_zp,
          q.zero_point,
          u8 ? (ir::has_relu(n) ? q.zero_point : 0) : INT32_MIN,
          u8 ? 255 : INT32_MAX,
          q.multiplier.data(),
          q.shift.data()};
}

TEST(Int8Kernels, Conv2dMatchesReferenceOverRandomShapes) {
  Rng r(2024);
  for (int trial = 0; trial < 300; ++trial) {
    const int64_t cin = r.pick<int64_t>({1, 3, 5, 13, r.in(1, 16)}), cout = r.pick<int64_t>({1, 3, 5, 13, r.in(1, 20)});
    const int64_t kh = r.in(1, 8), kw = r.in(1, 8), sh = r.in(1, 4), sw = r.in(1, 4);
    const int64_t pt = r.in(0, kh - 1), pb = r.in(0, kh - 1), pl = r.in(0, kw - 1), pr = r.in(0, kw - 1);
    // Image sizes down to "the window just fits".
    const int64_t h = std::max<int64_t>(1, kh - pt - pb) + r.in(0, 9), w = std::max<int64_t>(1, kw - pl - pr) + r.in(0, 9);
    SCOPED_TRACE(::testing::Message() << "trial " << trial << ": " << h << "x" << w << "x" << cin << " -> " << cout << " k "
                                    << kh << "x" << kw << " s " << sh << "," << sw << " pad " << pt << "," << pl << "," << pb
                                    << "," << pr);
    Node n = ir::make_node("c", OpKind::Conv2d, {"x", "w", "b"}, {{"stride", {sh, sw}}, {"pad", {pt, pl, pb, pr}}});
    if (r.in(0, 1)) n.attrs["relu"] = {1};
    n.quant = random_requant(r, cout, DType::U8);
    const Tensor x = random_u8(r, {h, w, cin}), wt = random_i8(r, {cout, kh, kw, cin}), b = random_i32(r, {cout}, 100000);
    QuantInfo qin;
    qin.zero_point = static_cast<int32_t>(r.in(0, 255));
    Tensor want;
    ir::op_info(OpKind::Conv2d).eval_q(n, {&x, &wt, &b}, {&qin, nullptr, nullptr}, want);

    const int64_t ho = want.shape[0], wo = want.shape[1];
    const glider_window_params p = {int32_t(h), int32_t(w), int32_t(cin), int32_t(ho), int32_t(wo), int32_t(cout),
                                    int32_t(kh), int32_t(kw), int32_t(sh), int32_t(sw), int32_t(pt), int32_t(pl)};
    const glider_q8_requant q = c_requant(n, qin.zero_point);
    std::vector<uint8_t> got(want.u8.size());
    glider_q8_conv2d_hwc_ref(x.u8.data(), wt.i8.data(), b.i32.data(), got.data(), &p, &q);
    ASSERT_EQ(got, want.u8);
  }
}

TEST(Int8Kernels, DenseMatchesReferenceForWidthsUpTo2048) {
  Rng r(7);
  for (int trial = 0; trial < 200; ++trial) {
    const int64_t k = r.pick<int64_t>({1, 2, 3, 5, 13, 2048, r.in(1, 2048)}), n = r.pick<int64_t>({1, 3, 5, r.in(1, 64)});
    const bool logits = r.in(0, 2) == 0;
    const bool table = r.in(0, 1) == 1;
    SCOPED_TRACE(::testing::Message() << "trial " << trial << ": K " << k << " N " << n << (logits ? " i32" : " u8"));
    Node node = ir::make_node("d", table ? OpKind::DenseBiasTable : OpKind::Dense, {"x", "w", "b"});
    if (!logits && r.in(0, 1)) node.attrs["relu"] = {1};
    node.quant = random_requant(r, n, logits ? DType::I32 : DType::U8);
    const Tensor x = random_u8(r, {k}), w = random_i8(r, {n, k});
    const int64_t rows = table ? r.in(1, 4) : 1;
    const Tensor b = random_i32(r, table ? ir::Shape{rows, n} : ir::Shape{n}, 1 << 20);
    const int32_t id = static_cast<int32_t>(r.in(0, rows - 1));
    const Tensor id_t = Tensor::from_i32({1}, {id});
    QuantInfo qin;
    qin.zero_point = static_cast<int32_t>(r.in(0, 255));
    Tensor want;
    if (table) {
      node.inputs.push_back("id");
      ir::op_info(OpKind::DenseBiasTable).eval_q(node, {&x, &w, &b, &id_t}, {&qin, nullptr, nullptr, nullptr}, want);
    } else {
      ir::op_info(OpKind::Dense).eval_q(node, {&x, &w, &b}, {&qin, nullptr, nullptr}, want);
    }
    const glider_q8_requant q = c_requant(node, qin.zero_point);
    const int32_t* bias = b.i32.data() + id * n;
    if (logits) {
      std::vector<int32_t> got(static_cast<size_t>(n));
      glider_q8_dense_i32_ref(x.u8.data(), w.i8.data(), bias, got.data(), int32_t(k), int32_t(n), &q);
      ASSERT_EQ(got, want.i32);
    } else {
      std::vector<uint8_t> got(static_cast<size_t>(n));
      glider_q8_dense_ref(x.u8.data(), w.i8.data(), bias, got.data(), int32_t(k), int32_t(n), &q);
      ASSERT_EQ(got, want.u8);
    }
  }
}

TEST(Int8Kernels, MaxPoolAndReluMatchReference) {
  Rng r(99);
  for (int trial = 0; trial < 200; ++trial) {
    const int64_t c = r.pick<int64_t>({1, 3, 5, 13}), kh = r.in(1, 8), kw = r.in(1, 8), sh = r.in(1, 4), sw = r.in(1, 4);
    const int64_t pt = r.in(0, kh - 1), pb = r.in(0, kh - 1), pl = r.in(0, kw - 1), pr = r.in(0, kw - 1);
    const int64_t h = std::max<int64_t>(1, kh - pt - pb) + r.in(0, 6), w = std::max<int64_t>(1, kw - pl - pr) + r.in(0, 6);
    Node n = ir::make_node("p", OpKind::MaxPool2d, {"x"}, {{"kernel", {kh, kw}}, {"stride", {sh, sw}}, {"pad", {pt, pl, pb, pr}}});
    n.quant = QuantInfo{};
    const Tensor x = random_u8(r, {h, w, c});
    Tensor want;
    ir::op_info(OpKind::MaxPool2d).eval_q(n, {&x}, {nullptr}, want);
    const glider_window_params p = {int32_t(h), int32_t(w), int32_t(c), int32_t(want.shape[0]), int32_t(want.shape[1]),
                                    int32_t(c), int32_t(kh), int32_t(kw), int32_t(sh), int32_t(sw), int32_t(pt), int32_t(pl)};
    std::vector<uint8_t> got(want.u8.size());
    glider_q8_maxpool2d_hwc_ref(x.u8.data(), got.data(), &p);
    ASSERT_EQ(got, want.u8) << "trial " << trial;

    QuantInfo qz;
    qz.zero_point = static_cast<int32_t>(r.in(0, 255));
    Node relu = ir::make_node("r", OpKind::Relu, {"x"});
    relu.quant = qz;
    ir::op_info(OpKind::Relu).eval_q(relu, {&x}, {&qz}, want);
    std::vector<uint8_t> in_place = x.u8;
    glider_q8_relu_ref(in_place.data(), in_place.data(), int32_t(in_place.size()), qz.zero_point);
    ASSERT_EQ(in_place, want.u8);
  }
}

// r must be the integer nearest to acc * m / 2^s, ties toward +infinity:
// 2 acc m in [(2r - 1) 2^s, (2r + 1) 2^s).
void expect_correctly_rounded(int64_t acc, int32_t m, int32_t s, int64_t r) {
  const __int128 twice = static_cast<__int128>(acc) * m * 2;
  const __int128 unit = static_cast<__int128>(1) << s;
  EXPECT_TRUE(twice >= (2 * static_cast<__int128>(r) - 1) * unit && twice < (2 * static_cast<__int128>(r) + 1) * unit)
      << "acc " << acc << " m " << m << " s " << s << " gave " << r;
}

TEST(Int8Requant, SingleRoundingStepIsExactAcrossShiftsAndSigns) {
  Rng r(31337);
  const std::vector<int64_t> accs = {INT32_MIN, INT32_MIN + 1, -65536, -3, -2, -1, 0, 1, 2, 3, 65535, INT32_MAX};
  const std::vector<int64_t> mults = {0, 1, 3, int64_t{1} << 30, (int64_t{1} << 30) + 1, (int64_t{1} << 31) - 2,
                                      (int64_t{1} << 31) - 1};
  for (int32_t s = 0; s <= 62; ++s) {
    for (int64_t acc : accs) {
      for (int64_t m : mults) expect_correctly_rounded(acc, int32_t(m), s, ir::requantize(acc, int32_t(m), s));
    }
    for (int i = 0; i < 200; ++i) {
      const int64_t acc = r.in(INT32_MIN, INT32_MAX), m = r.in(0, (int64_t{1} << 31) - 1);
      expect_correctly_rounded(acc, int32_t(m), s, ir::requantize(acc, int32_t(m), s));
    }
  }
}

TEST(Int8Requant, TiesGoTowardPlusInfinity) {
  // acc * m = (2t + 1) * 2^(s-1) is exactly halfway between t and t + 1.
  for (int32_t s = 1; s <= 30; ++s) {
    const int32_t m = 1 << (s - 1);  // acc * m / 2^s = acc / 2
    EXPECT_EQ(ir::requantize(3, m, s), 2);    // 1.5 -> 2
    EXPECT_EQ(ir::requantize(-3, m, s), -1);  // -1.5 -> -1
    EXPECT_EQ(ir::requantize(-1, m, s), 0);   // -0.5 -> 0
  }
}

TEST(Int8Requant, RuntimeMatchesReferenceAndSaturatesBothEnds) {
  Rng r(5);
  for (int trial = 0; trial < 20000; ++trial) {
    const bool u8 = r.in(0, 1);
    const bool relu = u8 && r.in(0, 1);
    const int32_t m = static_cast<int32_t>(r.pick<int64_t>({(int64_t{1} << 31) - 1, int64_t{1} << 30, r.in(0, (int64_t{1} << 31) - 1)}));
    const int32_t s = static_cast<int32_t>(r.in(0, 62));
    const int32_t acc = static_cast<int32_t>(r.pick<int64_t>({INT32_MIN, INT32_MAX, -1, 0, r.in(INT32_MIN, INT32_MAX), r.in(-4096, 4096)}));
    Node n = ir::make_node("d", OpKind::Dense, {"x", "w", "b"});
    if (relu) n.attrs["relu"] = {1};
    QuantInfo q;
    q.dtype = u8 ? DType::U8 : DType::I32;
    q.zero_point = u8 ? static_cast<int32_t>(r.in(0, 255)) : 0;
    q.multiplier = {m};
    q.shift = {s};
    n.quant = q;
    // The reference: a 1x1 dense whose accumulator is `acc` (bias acc, weight 0).
    const Tensor x = Tensor::zeros(DType::U8, {1});
    Tensor w = Tensor::zeros(DType::I8, {1, 1});
    const Tensor b = Tensor::from_i32({1}, {acc});
    QuantInfo qin;
    Tensor want;
    ir::op_info(OpKind::Dense).eval_q(n, {&x, &w, &b}, {&qin, nullptr, nullptr}, want);
    const glider_q8_requant cq = c_requant(n, 0);
    const int32_t got = glider_q8_requantize(acc, 0, &cq);
    const int32_t ref = u8 ? want.u8[0] : want.i32[0];
    ASSERT_EQ(got, ref) << "acc " << acc << " m " << m << " s " << s;
    const int64_t exact = q.zero_point + ir::requantize(acc, m, s);
    const int64_t lo = u8 ? (relu ? q.zero_point : 0) : INT32_MIN, hi = u8 ? 255 : INT32_MAX;
    ASSERT_EQ(ref, std::clamp(exact, lo, hi));
  }
  // Saturation at both ends, spelled out.
  Node n = ir::make_node("d", OpKind::Dense, {"x", "w", "b"});
  n.quant = QuantInfo{DType::U8, 1, 10, {1 << 30}, {30}};  // M = 1
  const glider_q8_requant cq = c_requant(n, 0);
  EXPECT_EQ(glider_q8_requantize(-1000, 0, &cq), 0);
  EXPECT_EQ(glider_q8_requantize(1000, 0, &cq), 255);
  EXPECT_EQ(glider_q8_requantize(-10, 0, &cq), 0);
  EXPECT_EQ(glider_q8_requantize(245, 0, &cq), 255);
  EXPECT_EQ(glider_q8_requantize(244, 0, &cq), 254);
}

TEST(Int8Requant, MultiplierEncodingIsAccurate) {
  for (double m : {1.0, 0.5, 0.75, 0.999999999, 1e-3, 3.0e-10, std::ldexp(1.0, -31), 17.25, 123456.0}) {
    int32_t q = 0, s = 0;
    passes::quantize_multiplier(m, &q, &s);
    EXPECT_GE(q, 1 << 30) << m;
    EXPECT_GE(s, 0);
    EXPECT_LE(s, 62);
    EXPECT_NEAR(std::ldexp(static_cast<double>(q), -s) / m, 1.0, std::ldexp(1.0, -30)) << m;
  }
  int32_t q = 0, s = 0;
  passes::quantize_multiplier(1e-25, &q, &s);  // below 2^-63: nothing survives
  EXPECT_EQ(q, 0);
  passes::quantize_multiplier(std::ldexp(1.0, -40), &q, &s);  // small: fewer bits at shift 62
  EXPECT_EQ(s, 62);
  EXPECT_EQ(q, 1 << 22);
  testing::expect_user_error([&] { passes::quantize_multiplier(std::ldexp(1.0, 31), &q, &s); }, {"2^31"});
}

}  // namespace
}  // namespace glider
