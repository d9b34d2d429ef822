/* glider runtime: the GAP8 cluster's int8 kernels. See glider_gap8_q8.h. */
#include "glider_gap8_q8.h"

#include "glider_xpulp.h"

#ifdef GLIDER_SIM
#include "glider_sim.h" /* simulator accounting: host builds of --target sim only */
#define GLIDER_SIM_WORK(kind, a, b, c, d) glider_sim_work((kind), (a), (b), (c), (d))
#else
#define GLIDER_SIM_WORK(kind, a, b, c, d) ((void)0)
#endif

/* glider_q8_requantize (runtime/int8/glider_q8.h), bit for bit, without 64-bit shifts for
 * the usual shifts >= 32: with the product hi * 2^32 + lo (|hi| < 2^30 since both factors
 * are below 2^31), adding 2^(s-1) and shifting right by s only needs hi, because lo / 2^32
 * < 1 never reaches the next multiple of 2^(s-32). A 64-bit shift by a variable amount is
 * a libgcc call on rv32; this is a multiply-high, an add and a shift. */
static inline int32_t requant(int32_t acc, int32_t c, const glider_q8_requant *q) {
  const int32_t s = q->shift[c], m = q->multiplier[c];
  int32_t r;
  if (s > 32) {
    const int32_t hi = glider_xp_mulh(acc, m);
    r = (hi + ((int32_t)1 << (s - 33))) >> (s - 32);
  } else if (s == 32) {
    const int32_t hi = glider_xp_mulh(acc, m);
    const uint32_t lo = (uint32_t)acc * (uint32_t)m;
    r = hi + (int32_t)(lo >> 31);
  } else {
    return glider_q8_requantize(acc, c, q);
  }
  return glider_xp_clip(r + q->out_zp, q->act_min, q->act_max);
}

/* n bytes of `value`. */
static void fill_bytes(uint8_t *dst, int32_t n, uint8_t value) {
  int32_t i;
  for (i = 0; i < n; ++i) dst[i] = value;
}

/* n bytes from src to dst; dst is word-aligned. On the cluster a word at a time (RI5CY
 * loads a misaligned word in two accesses, still faster than four byte loads). */
static void copy_bytes(uint8_t *dst, const uint8_t *src, int32_t n) {
  int32_t i = 0;
#if defined(GLIDER_XPULP_ASM) || defined(GLIDER_XPULP_BUILTINS)
  for (; i + 4 <= n; i += 4) glider_v4_store(dst + i, glider_v4_load(src + i));
#endif
  for (; i < n; ++i) dst[i] = src[i];
}

/* The window of output pixel `pix` as k_h * k_w * in_c bytes at dst, padding as in_zp;
 * or, when the window lies in one contiguous run of the input (pointwise), a pointer to
 * it. */
static const uint8_t *window_of(const uint8_t *in, const glider_window_params *p, int32_t oy, int32_t ox, uint8_t zp,
                                uint8_t *dst) {
  const int32_t y0 = oy * p->stride_h - p->pad_top, x0 = ox * p->stride_w - p->pad_left;
  const int32_t row = p->k_w * p->in_c;
  int32_t ky, kx;
  if (dst == 0) return in + (y0 * p->in_w + x0) * p->in_c; /* 1x1: never padded */
  for (ky = 0; ky < p->k_h; ++ky) {
    const int32_t iy = y0 + ky;
    uint8_t *d = dst + ky * row;
    if (iy < 0 || iy >= p->in_h) {
      fill_bytes(d, row, zp);
    } else if (x0 >= 0 && x0 + p->k_w <= p->in_w) {
      copy_bytes(d, in + (iy * p->in_w + x0) * p->in_c, row);
    } else {
      for (kx = 0; kx < p->k_w; ++kx) {
        const int32_t ix = x0 + kx;
        if (ix < 0 || ix >= p->in_w) {
          fill_bytes(d + kx * p->in_c, p->in_c, zp);
        } else {
          copy_bytes(d + kx * p->in_c, in + (iy * p->in_w + ix) * p->in_c, p->in_c);
        }
      }
    }
  }
  return dst;
}

/* Scalar tail of a dot product: the last k % 4 terms. */
static int32_t tail_dot(const uint8_t *x, const int8_t *w, int32_t from, int32_t k, int32_t acc) {
  int32_t j;
  for (j = from; j < k; ++j) acc = (int32_t)((uint32_t)acc + (uint32_t)((int32_t)x[j] * w[j]));
  return acc;
}

/* Four requantised channels of one pixel into o[0..3]: one word store when aligned. */
static void store4(uint8_t *o, int32_t a0, int32_t a1, int32_t a2, int32_t a3, int32_t c, const glider_q8_requant *q) {
  const int32_t r0 = requant(a0, c, q), r1 = requant(a1, c + 1, q);
  const int32_t r2 = requant(a2, c + 2, q), r3 = requant(a3, c + 3, q);
  if (((uintptr_t)o & 3u) == 0) {
    glider_v4_store(o, glider_xp_pack4((uint32_t)r0, (uint32_t)r1, (uint32_t)r2, (uint32_t)r3));
  } else {
    o[0] = (uint8_t)r0;
    o[1] = (uint8_t)r1;
    o[2] = (uint8_t)r2;
    o[3] = (uint8_t)r3;
  }
}

/* The 4x2 block: channels c..c+3 of pixels a and b, K = k (whole words + a tail). */
static void block_4x2(const uint8_t *xa, const uint8_t *xb, const int8_t *w, int32_t k, const int32_t *bias, int32_t c,
                      uint8_t *oa, uint8_t *ob, const glider_q8_requant *q) {
  const int8_t *w0 = w + c * k;
  const int32_t k4 = k & ~3;
  int32_t acc[8], r;
  /* element by element: a loop here becomes a memcpy call */
  acc[0] = acc[4] = bias[c];
  acc[1] = acc[5] = bias[c + 1];
  acc[2] = acc[6] = bias[c + 2];
  acc[3] = acc[7] = bias[c + 3];
  if (k4) glider_xp_dot_4x2(xa, xb, w0, k, k4 / 4, acc);
  if (k4 < k) {
    for (r = 0; r < 4; ++r) {
      acc[r] = tail_dot(xa, w0 + r * k, k4, k, acc[r]);
      acc[r + 4] = tail_dot(xb, w0 + r * k, k4, k, acc[r + 4]);
    }
  }
  store4(oa + c, acc[0], acc[1], acc[2], acc[3], c, q);
  store4(ob + c, acc[4], acc[5], acc[6], acc[7], c, q);
}

/* One channel of one pixel. */
static int32_t dot_1(const uint8_t *x, const int8_t *w, int32_t k, int32_t acc) {
  const int32_t k4 = k & ~3;
  if (k4) acc = glider_xp_dot_1(x, w, k4 / 4, acc);
  return tail_dot(x, w, k4, k, acc);
}

/* acc[0..3] += x . w_r over 4 rows of k. */
static void rows_4(const uint8_t *x, const int8_t *w, int32_t k, int32_t *acc) {
  const int32_t k4 = k & ~3;
  int32_t r;
  if (k4) glider_xp_dot_4x1(x, w, k, k4 / 4, acc);
  if (k4 < k) {
    for (r = 0; r < 4; ++r) acc[r] = tail_dot(x, w + r * k, k4, k, acc[r]);
  }
}

/* Channels c..c+3 of one pixel (the odd pixel of a core's share). */
static void block_4x1(const uint8_t *x, const int8_t *w, int32_t k, const int32_t *bias, int32_t c, uint8_t *o,
                      const glider_q8_requant *q) {
  int32_t acc[4];
  acc[0] = bias[c], acc[1] = bias[c + 1], acc[2] = bias[c + 2], acc[3] = bias[c + 3];
  rows_4(x, w + c * k, k, acc);
  store4(o + c, acc[0], acc[1], acc[2], acc[3], c, q);
}

void glider_gap8_conv_hwc(const uint8_t *in, const int8_t *weight, const int32_t *bias, uint8_t *out,
                          const glider_window_params *p, const glider_q8_requant *q, int32_t pix0, int32_t pix1,
                          int32_t ch0, int32_t ch1, uint8_t *col) {
  const int32_t k = p->k_h * p->k_w * p->in_c, kp = (k + 3) & ~3;
  const int32_t c4 = ch0 + ((ch1 - ch0) & ~3);
  const uint8_t zp = (uint8_t)q->in_zp;
  uint8_t *col_a = glider_gap8_im2col_bytes(p->k_h, p->k_w, p->in_c) ? col : 0;
  uint8_t *col_b = col_a ? col_a + kp : 0;
  int32_t pix, c, oy, ox;
  if (pix1 <= pix0 || ch1 <= ch0) return;
  GLIDER_SIM_WORK(GLIDER_SIM_CONV, pix1 - pix0, ch1 - ch0, k, col_a ? p->k_h : 0);
  oy = pix0 / p->out_w; /* the one division: the pixels' rows and columns are stepped */
  ox = pix0 - oy * p->out_w;
  for (pix = pix0; pix + 1 < pix1; pix += 2) {
    const uint8_t *xa, *xb;
    xa = window_of(in, p, oy, ox, zp, col_a);
    if (++ox == p->out_w) ox = 0, ++oy;
    xb = window_of(in, p, oy, ox, zp, col_b);
    if (++ox == p->out_w) ox = 0, ++oy;
    uint8_t *oa = out + pix * p->out_c, *ob = oa + p->out_c;
    for (c = ch0; c < c4; c += 4) block_4x2(xa, xb, weight, k, bias, c, oa, ob, q);
    for (; c < ch1; ++c) {
      const int8_t *w = weight + c * k;
      oa[c] = (uint8_t)requant(dot_1(xa, w, k, bias[c]), c, q);
      ob[c] = (uint8_t)requant(dot_1(xb, w, k, bias[c]), c, q);
    }
  }
  if (pix < pix1) {
    const uint8_t *x = window_of(in, p, oy, ox, zp, col_a);
    uint8_t *o = out + pix * p->out_c;
    for (c = ch0; c < c4; c += 4) block_4x1(x, weight, k, bias, c, o, q);
    for (; c < ch1; ++c) o[c] = (uint8_t)requant(dot_1(x, weight + c * k, k, bias[c]), c, q);
  }
}

void glider_gap8_dense(const uint8_t *in, const int8_t *weight, const int32_t *bias, int32_t *acc, uint8_t *out_u8,
                       int32_t *out_i32, int32_t k, int32_t n0, int32_t n1, const glider_q8_requant *q) {
  const int32_t store = out_u8 != 0 || out_i32 != 0;
  int32_t i, r;
  if (n1 <= n0) return;
  GLIDER_SIM_WORK(GLIDER_SIM_DENSE, n1 - n0, k, acc == 0 || bias != 0, store);
  for (i = n0; i < n1; i += 4) {
    int32_t local[4], *a = acc ? acc + i : local;
    const int32_t m = n1 - i < 4 ? n1 - i : 4;
    if (acc == 0 || bias != 0) {
      for (r = 0; r < m; ++r) a[r] = bias[i + r];
    }
    if (m == 4) {
      rows_4(in, weight + i * k, k, a);
    } else {
      for (r = 0; r < m; ++r) a[r] = dot_1(in, weight + (i + r) * k, k, a[r]);
    }
    if (!store) continue;
    for (r = 0; r < m; ++r) {
      const int32_t v = requant(a[r], i + r, q);
      if (out_u8) {
        out_u8[i + r] = (uint8_t)v;
      } else {
        out_i32[i + r] = v;
      }
    }
  }
}

void glider_gap8_maxpool_hwc(const uint8_t *in, uint8_t *out, const glider_window_params *p, int32_t pix0, int32_t pix1,
                             int32_t ch0, int32_t ch1) {
  const int32_t c4 = ch0 + ((ch1 - ch0) & ~3);
  const int32_t aligned = (p->in_c & 3) == 0 && (p->out_c & 3) == 0 && (ch0 & 3) == 0;
  int32_t pix, c, ky, kx;
  if (pix1 <= pix0 || ch1 <= ch0) return;
  GLIDER_SIM_WORK(GLIDER_SIM_POOL, pix1 - pix0, ch1 - ch0, p->k_h * p->k_w, 0);
  for (pix = pix0; pix < pix1; ++pix) {
    const int32_t oy = pix / p->out_w, ox = pix - oy * p->out_w;
    const int32_t y0 = oy * p->stride_h - p->pad_top, x0 = ox * p->stride_w - p->pad_left;
    const int32_t ya = y0 < 0 ? 0 : y0, yb = y0 + p->k_h > p->in_h ? p->in_h : y0 + p->k_h;
    const int32_t xa = x0 < 0 ? 0 : x0, xb = x0 + p->k_w > p->in_w ? p->in_w : x0 + p->k_w;
    uint8_t *o = out + pix * p->out_c;
    for (c = ch0; c < c4; c += 4) {
      glider_v4 best = 0;
      for (ky = ya; ky < yb; ++ky) {
        const uint8_t *row = in + (ky * p->in_w) * p->in_c + c;
        for (kx = xa; kx < xb; ++kx) best = glider_xp_maxu4(best, glider_v4_load(row + kx * p->in_c));
      }
      if (aligned) {
        glider_v4_store(o + c, best);
      } else {
        o[c] = (uint8_t)glider_v4_lane_u(best, 0);
        o[c + 1] = (uint8_t)glider_v4_lane_u(best, 1);
        o[c + 2] = (uint8_t)glider_v4_lane_u(best, 2);
        o[c + 3] = (uint8_t)glider_v4_lane_u(best, 3);
      }
    }
    for (; c < ch1; ++c) {
      int32_t best = 0;
      for (ky = ya; ky < yb; ++ky) {
        for (kx = xa; kx < xb; ++kx) {
          const int32_t v = in[(ky * p->in_w + kx) * p->in_c + c];
          if (v > best) best = v;
        }
      }
      o[c] = (uint8_t)best;
    }
  }
}
