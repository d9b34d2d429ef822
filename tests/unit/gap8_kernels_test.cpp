// The GAP8 cluster kernels (runtime/gap8/glider_gap8_q8.h) and the Xpulpv2 primitives they
// are written in (runtime/gap8/glider_xpulp.h), portable path: each primitive against its
// definition in wide arithmetic, edge lanes and wrap-around included; each kernel against
// the portable reference kernel (runtime/int8/glider_q8.h) bit for bit, over random shapes,
// paddings and per-core shares, with the bias corrected as the GAP8 backend emits it. The
// asm path runs on GVSoC only (bench/gap8/, docs/gap8.md).
#include <gtest/gtest.h>

#include <cstring>
#include <random>
#include <vector>

#include "glider_gap8_model.h"
#include "glider_gap8_q8.h"
#include "glider_q8.h"
#include "glider_xpulp.h"

namespace {

struct Rng {
  std::mt19937_64 g{12345};
  int64_t in(int64_t lo, int64_t hi) { return std::uniform_int_distribution<int64_t>(lo, hi)(g); }
  uint32_t word() { return static_cast<uint32_t>(g()); }
};

// Words whose lanes sit at the edges: 0x00, 0x7f, 0x80 (-128 as s8), 0xff (-1 / 255).
uint32_t edge_word(Rng& r) {
  static const uint32_t lanes[] = {0x00, 0x01, 0x7f, 0x80, 0x81, 0xfe, 0xff};
  uint32_t w = 0;
  for (int i = 0; i < 4; ++i) w |= lanes[r.in(0, 6)] << (8 * i);
  return w;
}

int32_t wrap(int64_t v) { return static_cast<int32_t>(static_cast<uint32_t>(static_cast<uint64_t>(v))); }

TEST(Xpulp, ImplementationIsPortableOnTheHost) { EXPECT_STREQ(GLIDER_XPULP_IMPL, "portable"); }

TEST(Xpulp, DotProductsMatchTheirDefinition) {
  Rng r;
  const int32_t accs[] = {0, 1, -1, INT32_MAX, INT32_MIN, INT32_MAX - 100, INT32_MIN + 100};
  for (int i = 0; i < 20000; ++i) {
    const uint32_t a = i % 2 ? edge_word(r) : r.word(), b = i % 3 ? edge_word(r) : r.word();
    const int32_t acc = i % 4 ? accs[i % 7] : static_cast<int32_t>(r.word());
    int64_t us = acc, ss = acc;
    for (int l = 0; l < 4; ++l) {
      const int64_t au = (a >> (8 * l)) & 0xff, bu = (b >> (8 * l)) & 0xff;
      const int64_t as = au >= 128 ? au - 256 : au, bs = bu >= 128 ? bu - 256 : bu;
      us += au * bs;
      ss += as * bs;
    }
    ASSERT_EQ(glider_xp_sdotusp4(acc, a, b), wrap(us)) << std::hex << a << " " << b << " " << acc;
    ASSERT_EQ(glider_xp_sdotsp4(acc, a, b), wrap(ss)) << std::hex << a << " " << b << " " << acc;
  }
  // The largest magnitudes: 255 * -128 * 4 and -128 * -128 * 4.
  EXPECT_EQ(glider_xp_sdotusp4(0, 0xffffffffu, 0x80808080u), -130560);
  EXPECT_EQ(glider_xp_sdotsp4(0, 0x80808080u, 0x80808080u), 65536);
  EXPECT_EQ(glider_xp_sdotusp4(INT32_MAX, 0x01u, 0x01u), INT32_MIN);  // wraps as the hardware does
}

TEST(Xpulp, MaxPackAndClipMatchTheirDefinition) {
  Rng r;
  for (int i = 0; i < 20000; ++i) {
    const uint32_t a = i % 2 ? edge_word(r) : r.word(), b = i % 3 ? edge_word(r) : r.word();
    uint32_t want = 0;
    for (int l = 0; l < 4; ++l) {
      const uint32_t x = (a >> (8 * l)) & 0xff, y = (b >> (8 * l)) & 0xff;
      want |= std::max(x, y) << (8 * l);
    }
    ASSERT_EQ(glider_xp_maxu4(a, b), want);
    const uint32_t c = r.word(), d = r.word();
    // Only the low byte of each argument counts.
    ASSERT_EQ(glider_xp_pack4(a, b, c, d), (a & 0xff) | (b & 0xff) << 8 | (c & 0xff) << 16 | (d & 0xff) << 24);
    const int32_t x = static_cast<int32_t>(r.word()), lo = static_cast<int32_t>(r.in(-300, 100));
    const int32_t hi = static_cast<int32_t>(lo + r.in(0, 400));
    ASSERT_EQ(glider_xp_clip(x % 1000, lo, hi), std::min(std::max(x % 1000, lo), hi));
  }
  for (int i = 0; i < 20000; ++i) {
    const int32_t a = static_cast<int32_t>(i % 5 ? r.word() : edge_word(r)), b = static_cast<int32_t>(r.word());
    ASSERT_EQ(glider_xp_mulh(a, b), static_cast<int32_t>((static_cast<int64_t>(a) * b) >> 32)) << a << " " << b;
  }
  EXPECT_EQ(glider_xp_mulh(INT32_MIN, INT32_MIN), 1 << 30);
  EXPECT_EQ(glider_xp_mulh(-1, 1), -1);
  for (int32_t x : {INT32_MIN, -256, -1, 0, 1, 127, 128, 255, 256, INT32_MAX}) {
    EXPECT_EQ(glider_xp_clipu8(x), x < 0 ? 0 : x > 255 ? 255 : x) << x;
    EXPECT_EQ(glider_xp_clip(x, 7, 7), 7);
  }
  EXPECT_EQ(glider_xp_maxu4(0x00ff7f80u, 0x80017fffu), 0x80ff7fffu);
  const uint8_t bytes[5] = {1, 2, 3, 4, 5};
  EXPECT_EQ(glider_v4_load(bytes + 1), 0x05040302u);  // unaligned, little-endian lanes
}

TEST(Gap8Model, SharesCoverEveryItemOnce) {
  for (int32_t total = 0; total < 70; ++total) {
    for (int32_t granule : {1, 2, 4}) {
      std::vector<int> seen(static_cast<size_t>(total), 0);
      int32_t biggest = 0;
      for (int32_t core = 0; core < 8; ++core) {
        int32_t lo, hi;
        glider_gap8_share(total, granule, 8, core, &lo, &hi);
        ASSERT_LE(lo, hi);
        if (hi > lo && hi < total) {
          EXPECT_EQ(hi - lo, glider_gap8_per_core(total, granule, 8)) << total << " " << granule;
        }
        for (int32_t i = lo; i < hi; ++i) ++seen[static_cast<size_t>(i)];
        biggest = std::max(biggest, hi - lo);
      }
      for (int v : seen) ASSERT_EQ(v, 1) << total << " " << granule;
      // As many cores busy as with equal shares: rounding to the granule never idles one.
      const int32_t per = (total + 7) / 8;
      if (total > 0) {
        EXPECT_EQ((total + glider_gap8_per_core(total, granule, 8) - 1) / glider_gap8_per_core(total, granule, 8),
                  (total + per - 1) / per);
      }
      EXPECT_EQ(biggest, glider_gap8_max_share(total, granule, 8));
    }
  }
}

struct Requant {
  std::vector<int32_t> mult, shift;
  glider_q8_requant q{};
};

Requant random_requant(Rng& r, int32_t channels, bool relu, bool i32) {
  Requant rq;
  for (int32_t c = 0; c < channels; ++c) {
    rq.mult.push_back(static_cast<int32_t>(r.in(int64_t{1} << 30, (int64_t{1} << 31) - 1)));
    // Around 32, where the kernels' requantisation changes path, and beyond.
    const int64_t shift = r.in(0, 3) == 0 ? r.in(30, 34) : r.in(i32 ? 20 : 38, i32 ? 30 : 44);
    rq.shift.push_back(static_cast<int32_t>(shift));
  }
  rq.q.in_zp = static_cast<int32_t>(r.in(0, 255));
  rq.q.out_zp = i32 ? 0 : static_cast<int32_t>(r.in(0, 255));
  rq.q.act_min = i32 ? INT32_MIN : relu ? rq.q.out_zp : 0;
  rq.q.act_max = i32 ? INT32_MAX : 255;
  rq.q.multiplier = rq.mult.data();
  rq.q.shift = rq.shift.data();
  return rq;
}

std::vector<int32_t> corrected(const std::vector<int32_t>& bias, const std::vector<int8_t>& w, int32_t k, int32_t zp) {
  std::vector<int32_t> out(bias.size());
  for (size_t c = 0; c < bias.size(); ++c) out[c] = glider_gap8_correct_bias(bias[c], w.data() + c * k, k, zp);
  return out;
}

TEST(Gap8Kernels, ConvMatchesTheReferenceOnEveryShare) {
  Rng r;
  for (int iter = 0; iter < 400; ++iter) {
    glider_window_params p{};
    p.k_h = static_cast<int32_t>(r.in(1, 4));
    p.k_w = static_cast<int32_t>(r.in(1, 4));
    p.in_c = static_cast<int32_t>(r.in(1, 10));
    p.stride_h = static_cast<int32_t>(r.in(1, 3));
    p.stride_w = static_cast<int32_t>(r.in(1, 3));
    const bool pointwise = p.k_h == 1 && p.k_w == 1;
    p.pad_top = pointwise ? 0 : static_cast<int32_t>(r.in(0, p.k_h - 1));
    p.pad_left = pointwise ? 0 : static_cast<int32_t>(r.in(0, p.k_w - 1));
    p.in_h = static_cast<int32_t>(r.in(p.k_h, 9));
    p.in_w = static_cast<int32_t>(r.in(p.k_w, 9));
    p.out_h = (p.in_h + p.pad_top - p.k_h) / p.stride_h + 1;  // bottom/right padding implied
    p.out_w = (p.in_w + p.pad_left - p.k_w) / p.stride_w + 1;
    if (!pointwise && r.in(0, 1)) ++p.out_w;  // a padded right edge
    p.out_c = static_cast<int32_t>(r.in(1, 13));
    const int32_t k = p.k_h * p.k_w * p.in_c;
    std::vector<uint8_t> in(static_cast<size_t>(p.in_h * p.in_w * p.in_c));
    std::vector<int8_t> w(static_cast<size_t>(p.out_c * k));
    std::vector<int32_t> bias(static_cast<size_t>(p.out_c));
    for (uint8_t& v : in) v = static_cast<uint8_t>(r.in(0, 255));
    for (int8_t& v : w) v = static_cast<int8_t>(r.in(-128, 127));
    for (int32_t& v : bias) v = static_cast<int32_t>(r.in(-100000, 100000));
    Requant rq = random_requant(r, p.out_c, r.in(0, 1) != 0, false);
    const std::vector<int32_t> bc = corrected(bias, w, k, rq.q.in_zp);
    const size_t out_n = static_cast<size_t>(p.out_h * p.out_w * p.out_c);
    std::vector<uint8_t> want(out_n), got(out_n, 0xaa);
    glider_q8_conv2d_hwc_ref(in.data(), w.data(), bias.data(), want.data(), &p, &rq.q);
    // Eight cores, by pixels or by channels, each with its own scratch.
    const int32_t col = glider_gap8_im2col_bytes(p.k_h, p.k_w, p.in_c);
    std::vector<uint32_t> scratch(static_cast<size_t>(8 * col / 4 + 1));
    const bool by_channels = iter % 2 == 1;
    for (int32_t core = 0; core < 8; ++core) {
      int32_t lo, hi;
      uint8_t* c = reinterpret_cast<uint8_t*>(scratch.data()) + core * col;
      if (by_channels) {
        glider_gap8_share(p.out_c, GLIDER_GAP8_CHANNEL_GRANULE, 8, core, &lo, &hi);
        glider_gap8_conv_hwc(in.data(), w.data(), bc.data(), got.data(), &p, &rq.q, 0, p.out_h * p.out_w, lo, hi, c);
      } else {
        glider_gap8_share(p.out_h * p.out_w, GLIDER_GAP8_PIXEL_GRANULE, 8, core, &lo, &hi);
        glider_gap8_conv_hwc(in.data(), w.data(), bc.data(), got.data(), &p, &rq.q, lo, hi, 0, p.out_c, c);
      }
    }
    ASSERT_EQ(got, want) << "iter " << iter << ": " << p.k_h << "x" << p.k_w << "x" << p.in_c << " stride " << p.stride_h
                         << "," << p.stride_w << " pad " << p.pad_top << "," << p.pad_left << " out " << p.out_h << "x"
                         << p.out_w << "x" << p.out_c;
  }
}

TEST(Gap8Kernels, DenseMatchesTheReferenceWholeAndChunked) {
  Rng r;
  for (int iter = 0; iter < 300; ++iter) {
    const int32_t k = static_cast<int32_t>(r.in(1, 80)), n = static_cast<int32_t>(r.in(1, 37));
    const bool i32 = iter % 3 == 0;
    std::vector<uint8_t> in(static_cast<size_t>(k));
    std::vector<int8_t> w(static_cast<size_t>(n * k));
    std::vector<int32_t> bias(static_cast<size_t>(n));
    for (uint8_t& v : in) v = static_cast<uint8_t>(r.in(0, 255));
    for (int8_t& v : w) v = static_cast<int8_t>(r.in(-128, 127));
    for (int32_t& v : bias) v = static_cast<int32_t>(r.in(-100000, 100000));
    Requant rq = random_requant(r, n, r.in(0, 1) != 0, i32);
    const std::vector<int32_t> bc = corrected(bias, w, k, rq.q.in_zp);
    std::vector<uint8_t> want8(static_cast<size_t>(n)), got8(static_cast<size_t>(n), 0xaa);
    std::vector<int32_t> want32(static_cast<size_t>(n)), got32(static_cast<size_t>(n), 7);
    if (i32) {
      glider_q8_dense_i32_ref(in.data(), w.data(), bias.data(), want32.data(), k, n, &rq.q);
    } else {
      glider_q8_dense_ref(in.data(), w.data(), bias.data(), want8.data(), k, n, &rq.q);
    }
    // Whole K, shared by rows in fours.
    for (int32_t core = 0; core < 8; ++core) {
      int32_t lo, hi;
      glider_gap8_share(n, GLIDER_GAP8_CHANNEL_GRANULE, 8, core, &lo, &hi);
      glider_gap8_dense(in.data(), w.data(), bc.data(), nullptr, i32 ? nullptr : got8.data(), i32 ? got32.data() : nullptr,
                        k, lo, hi, &rq.q);
    }
    if (i32) {
      ASSERT_EQ(got32, want32) << "iter " << iter;
    } else {
      ASSERT_EQ(got8, want8) << "iter " << iter;
    }
    // K in chunks: each chunk's weights a tile [n][chunk], partial sums across chunks.
    const int32_t chunk = static_cast<int32_t>(r.in(1, k));
    std::vector<int32_t> acc(static_cast<size_t>(n), 12345);
    std::fill(got8.begin(), got8.end(), 0xaa);
    std::fill(got32.begin(), got32.end(), 7);
    for (int32_t k0 = 0; k0 < k; k0 += chunk) {
      const int32_t nk = std::min(chunk, k - k0);
      std::vector<int8_t> tile(static_cast<size_t>(n * nk));
      for (int32_t i = 0; i < n; ++i) std::memcpy(&tile[static_cast<size_t>(i * nk)], &w[static_cast<size_t>(i * k + k0)], static_cast<size_t>(nk));
      const bool first = k0 == 0, last = k0 + nk == k;
      glider_gap8_dense(in.data() + k0, tile.data(), first ? bc.data() : nullptr, acc.data(),
                        last && !i32 ? got8.data() : nullptr, last && i32 ? got32.data() : nullptr, nk, 0, n, &rq.q);
    }
    if (i32) {
      ASSERT_EQ(got32, want32) << "iter " << iter << " chunk " << chunk;
    } else {
      ASSERT_EQ(got8, want8) << "iter " << iter << " chunk " << chunk;
    }
  }
}

TEST(Gap8Kernels, MaxPoolMatchesTheReference) {
  Rng r;
  for (int iter = 0; iter < 300; ++iter) {
    glider_window_params p{};
    p.k_h = static_cast<int32_t>(r.in(1, 3));
    p.k_w = static_cast<int32_t>(r.in(1, 3));
    p.in_c = p.out_c = static_cast<int32_t>(r.in(1, 13));
    p.stride_h = static_cast<int32_t>(r.in(1, 3));
    p.stride_w = static_cast<int32_t>(r.in(1, 3));
    p.pad_top = static_cast<int32_t>(r.in(0, p.k_h - 1));
    p.pad_left = static_cast<int32_t>(r.in(0, p.k_w - 1));
    p.in_h = static_cast<int32_t>(r.in(p.k_h, 9));
    p.in_w = static_cast<int32_t>(r.in(p.k_w, 9));
    p.out_h = (p.in_h + p.pad_top - p.k_h) / p.stride_h + 1;
    p.out_w = (p.in_w + p.pad_left - p.k_w) / p.stride_w + 1;
    std::vector<uint8_t> in(static_cast<size_t>(p.in_h * p.in_w * p.in_c));
    for (uint8_t& v : in) v = static_cast<uint8_t>(r.in(0, 255));
    const size_t out_n = static_cast<size_t>(p.out_h * p.out_w * p.out_c);
    std::vector<uint8_t> want(out_n), got(out_n, 0xaa);
    glider_q8_maxpool2d_hwc_ref(in.data(), want.data(), &p);
    for (int32_t core = 0; core < 8; ++core) {
      int32_t lo, hi;
      if (iter % 2) {
        glider_gap8_share(p.out_c, GLIDER_GAP8_CHANNEL_GRANULE, 8, core, &lo, &hi);
        glider_gap8_maxpool_hwc(in.data(), got.data(), &p, 0, p.out_h * p.out_w, lo, hi);
      } else {
        glider_gap8_share(p.out_h * p.out_w, GLIDER_GAP8_PIXEL_GRANULE, 8, core, &lo, &hi);
        glider_gap8_maxpool_hwc(in.data(), got.data(), &p, lo, hi, 0, p.out_c);
      }
    }
    ASSERT_EQ(got, want) << "iter " << iter;
  }
}

TEST(Gap8Model, SharesPreferTheGranuleWhenNoCoreIdles) {
  EXPECT_EQ(glider_gap8_per_core(24, 2, 8), 3);   // 4 would leave 2 cores idle
  EXPECT_EQ(glider_gap8_per_core(165, 2, 8), 22);  // 21 rounded to pairs, still 8 cores
  EXPECT_EQ(glider_gap8_per_core(64, 4, 8), 8);
  EXPECT_EQ(glider_gap8_per_core(16, 4, 8), 2);
}

TEST(Gap8Model, CyclesGrowWithWorkAndVanishWithout) {
  glider_gap8_conv_cost c{10, 5, 0, 1, 20, 8, 12, 5, 6, 2, 3};
  EXPECT_EQ(glider_gap8_conv_cycles(&c, 0, 8, 16, 2), 0);
  EXPECT_EQ(glider_gap8_conv_cycles(&c, 4, 0, 16, 2), 0);
  // 4 pixels x 8 channels, K = 16 (4 words): 2 pairs x 2 blocks of (20 + 8 x 4), windows
  // 4 x (5 + 16), the call 10.
  EXPECT_DOUBLE_EQ(glider_gap8_conv_cycles(&c, 4, 8, 16, 2), 10 + 4 * (5 + 16) + 4 * (20 + 32));
  EXPECT_DOUBLE_EQ(glider_gap8_conv_cycles(&c, 4, 8, 16, 0), 10 + 4 * 5 + 4 * (20 + 32));
  glider_gap8_dense_cost d{10, 20, 9, 7, 3, 2, 1, 4};
  EXPECT_DOUBLE_EQ(glider_gap8_dense_cycles(&d, 5, 10, 1, 1), 10 + (20 + 9 * 2) + (7 + 3 * 2) + 2 * 2 * 5 + 5 + 4 * 5);
}

}  // namespace
