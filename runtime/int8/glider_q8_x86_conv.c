/* glider runtime: host (x86) int8 convolution, every variant (glider_q8_x86.h). */
#include "glider_q8_x86_internal.h"


/* The window geometry every conv helper needs, derived once per call. */
typedef struct {
  const glider_window_params *p;
  const glider_q8_requant *q;
  int32_t kwp, groups, cop; /* padded window-row bytes, its 4-byte groups, padded channels */
  const int32_t *taps;       /* SIMD kernels: input offset of tap t = ky * groups + gi from the window origin */
  const int32_t *rq_t, *rq_h; /* the SIMD variants, or NULL: per channel, t = shift - 32 and the rounding term with the
                               * output zero point folded in (requant16_folded) */
} conv_geom;

/* Input byte j (0 <= j < kwp) of window row ky for output (oy, ox); padded positions
 * read as the zero point (see the header). Bytes past kw*in_c meet zero weights. */
static int32_t conv_byte(const uint8_t *in, const conv_geom *g, int32_t oy, int32_t ox, int32_t ky, int32_t j) {
  const glider_window_params *p = g->p;
  const int32_t iy = oy * p->stride_h + ky - p->pad_top;
  int32_t ix;
  if (j >= p->k_w * p->in_c) return 0;
  ix = ox * p->stride_w + j / p->in_c - p->pad_left;
  if (iy < 0 || iy >= p->in_h || ix < 0 || ix >= p->in_w) return g->q->in_zp;
  return in[(iy * p->in_w + ix) * p->in_c + j % p->in_c];
}

/* One output pixel, any position: plain C, 16 channels at a time. The border pixels of
 * every variant and all pixels of the portable one. */
static void conv_pixel_generic(const uint8_t *in, const int8_t *pw, const int32_t *bc, uint8_t *out,
                               const conv_geom *g, int32_t oy, int32_t ox) {
  const glider_window_params *p = g->p;
  uint8_t *o = out + (oy * p->out_w + ox) * p->out_c;
  int32_t co0, c, ky, gi, b;
  for (co0 = 0; co0 < p->out_c; co0 += 16) {
    int32_t acc[16];
    const int32_t nc = p->out_c - co0 < 16 ? p->out_c - co0 : 16;
    for (c = 0; c < 16; ++c) acc[c] = c < nc ? bc[co0 + c] : 0;
    for (ky = 0; ky < p->k_h; ++ky) {
      for (gi = 0; gi < g->groups; ++gi) {
        int32_t x[4];
        const int8_t *w = pw + ((int64_t)(ky * g->groups + gi) * g->cop + co0) * 4;
        for (b = 0; b < 4; ++b) x[b] = conv_byte(in, g, oy, ox, ky, gi * 4 + b);
        for (c = 0; c < 16; ++c) acc[c] += x[0] * w[4 * c] + x[1] * w[4 * c + 1] + x[2] * w[4 * c + 2] + x[3] * w[4 * c + 3];
      }
    }
    for (c = 0; c < nc; ++c) o[co0 + c] = (uint8_t)glider_q8_requantize(acc[c], co0 + c, g->q);
  }
}

#if !defined(GLIDER_Q8X86_AVX512VNNI) && !defined(GLIDER_Q8X86_AVX2)
/* One interior pixel (see conv_interior) in plain C: the window rows are read in place. */
static void conv_pixel_interior(const uint8_t *in, const int8_t *pw, const int32_t *bc, uint8_t *out,
                                const conv_geom *g, int32_t oy, int32_t ox) {
  const glider_window_params *p = g->p;
  uint8_t *o = out + (oy * p->out_w + ox) * p->out_c;
  int32_t co0, c, ky, gi;
  for (co0 = 0; co0 < p->out_c; co0 += 16) {
    int32_t acc[16];
    const int32_t nc = p->out_c - co0 < 16 ? p->out_c - co0 : 16;
    for (c = 0; c < 16; ++c) acc[c] = c < nc ? bc[co0 + c] : 0;
    for (ky = 0; ky < p->k_h; ++ky) {
      const uint8_t *x = in + ((int64_t)(oy * p->stride_h + ky - p->pad_top) * p->in_w + ox * p->stride_w - p->pad_left) * p->in_c;
      for (gi = 0; gi < g->groups; ++gi) {
        const int8_t *w = pw + ((int64_t)(ky * g->groups + gi) * g->cop + co0) * 4;
        const int32_t x0 = x[4 * gi], x1 = x[4 * gi + 1], x2 = x[4 * gi + 2], x3 = x[4 * gi + 3];
        for (c = 0; c < 16; ++c) acc[c] += x0 * w[4 * c] + x1 * w[4 * c + 1] + x2 * w[4 * c + 2] + x3 * w[4 * c + 3];
      }
    }
    for (c = 0; c < nc; ++c) o[co0 + c] = (uint8_t)glider_q8_requantize(acc[c], co0 + c, g->q);
  }
}
#endif

/* The output columns [*lo, *hi) of row oy whose whole window is inside the input and
 * whose 4-byte group reads stay inside the buffer: the SIMD fast path. Empty if the row
 * touches the top or bottom padding. */
static void conv_interior(const conv_geom *g, int32_t oy, int32_t *lo, int32_t *hi) {
  const glider_window_params *p = g->p;
  const int32_t iy0 = oy * p->stride_h - p->pad_top, iy1 = iy0 + p->k_h - 1;
  const int64_t total = (int64_t)p->in_h * p->in_w * p->in_c;
  int32_t a, z;
  *lo = *hi = 0;
  if (iy0 < 0 || iy1 >= p->in_h) return;
  a = (p->pad_left + p->stride_w - 1) / p->stride_w; /* first ox with ix0 >= 0 */
  z = p->out_w;
  while (z > a && ((z - 1) * p->stride_w - p->pad_left + p->k_w > p->in_w ||
                   ((int64_t)iy1 * p->in_w + (z - 1) * p->stride_w - p->pad_left) * p->in_c + g->kwp > total)) {
    --z;
  }
  if (z > a) {
    *lo = a;
    *hi = z;
  }
}

#if defined(GLIDER_Q8X86_AVX512VNNI) || defined(GLIDER_Q8X86_AVX2)
/* A batch of interior pixels, in raster order but not necessarily in one row: for each,
 * where its window starts in the input and where its output pixel starts. */
#define GLIDER_BATCH 8
#define GLIDER_MAX_TAPS 4096
typedef struct {
  const uint8_t *x[GLIDER_BATCH];
  uint8_t *o[GLIDER_BATCH];
} pixel_batch;
#endif

#if defined(GLIDER_Q8X86_AVX512VNNI)

/* Requantise 16 accumulators of channels [c0, c0+16) (mask m: the real ones): the
 * reference's 64-bit product, rounding and arithmetic shift, even and odd lanes apart. */
GLIDER_INLINE __m512i requant16(__m512i acc, const glider_q8_requant *q, int32_t c0, __mmask16 m) {
  const __m512i mul = _mm512_maskz_loadu_epi32(m, q->multiplier + c0);
  const __m512i sh = _mm512_maskz_loadu_epi32(m, q->shift + c0);
  const __m512i lo32 = _mm512_set1_epi64(0xffffffffLL), one = _mm512_set1_epi64(1);
  const __m512i zp = _mm512_set1_epi64(q->out_zp), mn = _mm512_set1_epi64(q->act_min), mx = _mm512_set1_epi64(q->act_max);
  const __m512i se = _mm512_and_si512(sh, lo32), so = _mm512_srli_epi64(sh, 32);
  __m512i pe = _mm512_mul_epi32(acc, mul);
  __m512i po = _mm512_mul_epi32(_mm512_srli_epi64(acc, 32), _mm512_srli_epi64(mul, 32));
  pe = _mm512_srav_epi64(_mm512_add_epi64(pe, _mm512_srli_epi64(_mm512_sllv_epi64(one, se), 1)), se);
  po = _mm512_srav_epi64(_mm512_add_epi64(po, _mm512_srli_epi64(_mm512_sllv_epi64(one, so), 1)), so);
  pe = _mm512_min_epi64(_mm512_max_epi64(_mm512_add_epi64(pe, zp), mn), mx);
  po = _mm512_min_epi64(_mm512_max_epi64(_mm512_add_epi64(po, zp), mn), mx);
  return _mm512_or_si512(_mm512_and_si512(pe, lo32), _mm512_slli_epi64(po, 32));
}

/* requant16 for shifts s in [33, 63] (a multiplier whose real value is below 1/4: the
 * usual case), in 32-bit lanes after the product, before the clamp to [act_min, act_max]
 * (the stores clamp). 2^(s-1) is a multiple of 2^32, so with t = s - 32
 * (P + 2^(s-1)) >> s = (hi32(P) + 2^(t-1)) >> t exactly, where hi32(P), the high half of
 * the 64-bit product, lies in (-2^30, 2^30); and adding zp 2^t before the shift adds zp
 * after it, so the zero point needs no operation of its own. The per-channel t and
 * 2^(t-1) + zp 2^t are made once per layer (conv_fold_requant), which also checks that
 * nothing overflows, and a kernel loads them (mul, t, h) once per channel block: six vector
 * operations per 16 outputs. */
GLIDER_INLINE __m512i requant16_folded(__m512i acc, __m512i mul, __m512i t, __m512i h) {
  const __m512i odd = _mm512_setr_epi32(1, 17, 3, 19, 5, 21, 7, 23, 9, 25, 11, 27, 13, 29, 15, 31);
  const __m512i pe = _mm512_mul_epi32(acc, mul);
  const __m512i po = _mm512_mul_epi32(_mm512_srli_epi64(acc, 32), _mm512_srli_epi64(mul, 32));
  /* dwords 1, 3, .. 15 of pe (the high halves of the even lanes' products) to the even
   * lanes, those of po to the odd ones: one vpermt2d */
  return _mm512_srav_epi32(_mm512_add_epi32(_mm512_permutex2var_epi32(pe, odd, po), h), t);
}

/* Clamp to [act_min, act_max] and narrow to bytes: 16 channels. */
GLIDER_INLINE __m128i clamp16_u8(__m512i v, const glider_q8_requant *q) {
  v = _mm512_min_epi32(_mm512_max_epi32(v, _mm512_set1_epi32(q->act_min)), _mm512_set1_epi32(q->act_max));
  return _mm512_cvtepi32_epi8(v);
}

/* The same for 64 channels at once, a, b, c, d in order, when the clamp [mn, mx] lies within
 * [0, 255] (u8 outputs): the saturating packs clamp to [0, 255] first, which changes
 * nothing, and leave 4-byte groups interleaved by 128-bit lane (a0-3 b0-3 c0-3 d0-3
 * a4-7 ..); one vpermd restores channel order. clamp 0: [mn, mx] is [0, 255], the packs'
 * own clamp (a ReLU with zero point 0). */
GLIDER_INLINE __m512i clamp64_u8(__m512i a, __m512i b, __m512i c, __m512i d, __m512i mn, __m512i mx,
                                  const int clamp) {
  const __m512i order = _mm512_setr_epi32(0, 4, 8, 12, 1, 5, 9, 13, 2, 6, 10, 14, 3, 7, 11, 15);
  const __m512i v = _mm512_permutexvar_epi32(
      order, _mm512_packus_epi16(_mm512_packs_epi32(a, b), _mm512_packs_epi32(c, d)));
  return clamp ? _mm512_min_epu8(_mm512_max_epu8(v, mn), mx) : v;
}

/* The np pixels of a batch times channel blocks [cb, cb+nc) of 16: per 4-byte input
 * group, one broadcast per pixel and one vpdpbusd per pixel and block. The accumulators
 * are named variables, not an array: GCC keeps an array of 24 vectors on the stack, named
 * ones in registers. np <= 8, nc <= 4, np * nc <= 16, constants. */
#define GLIDER_FOR_PIXELS(X) X(0) X(1) X(2) X(3) X(4) X(5) X(6) X(7)
#define GLIDER_FOR_BLOCKS(X, i) X(i, 0) X(i, 1) X(i, 2) X(i, 3)
GLIDER_INLINE void conv_block_vnni(const pixel_batch *b, const int8_t *pw, const int32_t *bc, const conv_geom *g,
                                   int32_t cb, const int np, const int nc) {
  const glider_window_params *p = g->p;
  const __m512i zero = _mm512_setzero_si512();
  __mmask16 m[4];
  int c;
#define GLIDER_DECL(i, c) __m512i a##i##c = zero;
#define GLIDER_DECL_PIXEL(i) GLIDER_FOR_BLOCKS(GLIDER_DECL, i)
  GLIDER_FOR_PIXELS(GLIDER_DECL_PIXEL)
  for (c = 0; c < 4; ++c) {
    const int32_t left = p->out_c - (cb + c) * 16;
    m[c] = left >= 16 ? (__mmask16)0xffff : (__mmask16)((1u << (left > 0 ? left : 0)) - 1u);
  }
  /* whole 64-byte or 2 x 32-byte stores: every block full, the clamp within a byte */
  const int wide = p->out_c >= (cb + nc) * 16 && np % 2 == 0 && g->q->act_min >= 0 && g->q->act_max <= 255;
  const int clamp = g->q->act_min > 0 || g->q->act_max < 255;
  const __m512i mn = _mm512_set1_epi8((char)g->q->act_min), mx = _mm512_set1_epi8((char)g->q->act_max);
  /* a block's bias and requantisation constants, loaded once rather than per pixel and
   * accumulator (the compiler had loaded them again for every accumulator, and tested
   * g->rq_t for each: conv1 of the paper model 0.058 -> 0.052-0.053 ms, conv2 and conv3 2-4%
   * less) */
  const int folded = g->rq_t != NULL;
  __m512i bias[4], mul[4], rt[4], rh[4];
  for (c = 0; c < nc; ++c) {
    bias[c] = _mm512_maskz_loadu_epi32(m[c], bc + (cb + c) * 16);
    mul[c] = folded ? _mm512_maskz_loadu_epi32(m[c], g->q->multiplier + (cb + c) * 16) : zero;
    rt[c] = folded ? _mm512_maskz_loadu_epi32(m[c], g->rq_t + (cb + c) * 16) : zero;
    rh[c] = folded ? _mm512_maskz_loadu_epi32(m[c], g->rq_h + (cb + c) * 16) : zero;
  }
#define GLIDER_INIT(i, c) \
  if (np > i && nc > c) a##i##c = bias[c];
#define GLIDER_INIT_PIXEL(i) GLIDER_FOR_BLOCKS(GLIDER_INIT, i)
  GLIDER_FOR_PIXELS(GLIDER_INIT_PIXEL)
  {
    /* One loop over all taps of the window (kernel rows times 4-byte groups), the input
     * offsets from a table: the weights of consecutive taps are consecutive. */
    const int32_t taps = p->k_h * g->groups;
    const int8_t *wt = pw + (int64_t)cb * 16 * 4;
    int32_t t;
    for (t = 0; t < taps; ++t, wt += g->cop * 4) {
      const int32_t o = g->taps[t];
      const __m512i w0 = _mm512_loadu_si512((const void *)wt);
      const __m512i w1 = nc > 1 ? _mm512_loadu_si512((const void *)(wt + 64)) : zero;
      const __m512i w2 = nc > 2 ? _mm512_loadu_si512((const void *)(wt + 128)) : zero;
      const __m512i w3 = nc > 3 ? _mm512_loadu_si512((const void *)(wt + 192)) : zero;
#define GLIDER_DOT(i, c) \
  if (nc > c) a##i##c = glider_dpbusd(a##i##c, xb, w##c);
#define GLIDER_STEP(i)                                                \
  if (np > i) {                                                       \
    const __m512i xb = _mm512_set1_epi32(load_i32(b->x[i] + o));      \
    GLIDER_FOR_BLOCKS(GLIDER_DOT, i)                                  \
  }
      GLIDER_FOR_PIXELS(GLIDER_STEP)
    }
  }
  /* All requantisation before any store: a byte store may alias the multipliers and
   * shifts, so the compiler would load them and rederive their constants again after
   * each one. */
#define GLIDER_REQUANT(i, c)                                                                        \
  if (np > i && nc > c)                                                                             \
    a##i##c = folded ? requant16_folded(a##i##c, mul[c], rt[c], rh[c]) : requant16(a##i##c, g->q, (cb + c) * 16, m[c]);
#define GLIDER_REQUANT_PIXEL(i) GLIDER_FOR_BLOCKS(GLIDER_REQUANT, i)
  GLIDER_FOR_PIXELS(GLIDER_REQUANT_PIXEL)
  if (wide && nc == 4) { /* 64 channels of a pixel in one store */
#define GLIDER_STORE64(i) \
  if (np > i) _mm512_storeu_si512((void *)(b->o[i] + cb * 16), clamp64_u8(a##i##0, a##i##1, a##i##2, a##i##3, mn, mx, clamp));
    GLIDER_FOR_PIXELS(GLIDER_STORE64)
  } else if (wide && nc == 2) { /* 32 channels of two pixels */
#define GLIDER_STORE2X32(i, j)                                                           \
  if (np > j) {                                                                          \
    const __m512i v = clamp64_u8(a##i##0, a##i##1, a##j##0, a##j##1, mn, mx, clamp);     \
    _mm256_storeu_si256((__m256i *)(b->o[i] + cb * 16), _mm512_castsi512_si256(v));      \
    _mm256_storeu_si256((__m256i *)(b->o[j] + cb * 16), _mm512_extracti64x4_epi64(v, 1)); \
  }
    GLIDER_STORE2X32(0, 1) GLIDER_STORE2X32(2, 3) GLIDER_STORE2X32(4, 5) GLIDER_STORE2X32(6, 7)
  } else {
#define GLIDER_STORE(i, c) \
  if (np > i && nc > c) _mm_mask_storeu_epi8(b->o[i] + (cb + c) * 16, m[c], clamp16_u8(a##i##c, g->q));
#define GLIDER_STORE_PIXEL(i) GLIDER_FOR_BLOCKS(GLIDER_STORE, i)
    GLIDER_FOR_PIXELS(GLIDER_STORE_PIXEL)
  }
#undef GLIDER_DECL
#undef GLIDER_DECL_PIXEL
#undef GLIDER_INIT
#undef GLIDER_INIT_PIXEL
#undef GLIDER_DOT
#undef GLIDER_STEP
#undef GLIDER_REQUANT
#undef GLIDER_REQUANT_PIXEL
#undef GLIDER_STORE
#undef GLIDER_STORE_PIXEL
#undef GLIDER_STORE64
#undef GLIDER_STORE2X32
}

/* Channel blocks [cb, cb+nc) of a batch of n pixels. A short batch (the last of a band of
 * rows) is filled up by repeating its last pixel, which writes the same bytes twice,
 * rather than run by a narrow kernel that waits on a few accumulator chains. The
 * constants at the call sites give each nc its own kernel: 8 pixels for up to 2 blocks,
 * 4 for 3-4 (measured best on Zen 5; 6 x 4 spills). */
#define GLIDER_BLOCKS_PER_BATCH 4
static int batch_size(int32_t nc) { return nc <= 2 ? 8 : 4; }
static void conv_batch(pixel_batch *b, int n, const int8_t *pw, const int32_t *bc, const conv_geom *g,
                            int32_t cb, int32_t nc) {
  for (; n < batch_size(nc); ++n) b->x[n] = b->x[n - 1], b->o[n] = b->o[n - 1];
  switch (nc) {
    case 1: conv_block_vnni(b, pw, bc, g, cb, 8, 1); break;
    case 2: conv_block_vnni(b, pw, bc, g, cb, 8, 2); break;
    case 3: conv_block_vnni(b, pw, bc, g, cb, 4, 3); break;
    default: conv_block_vnni(b, pw, bc, g, cb, 4, 4); break;
  }
}

#elif defined(GLIDER_Q8X86_AVX2)

/* requant16_folded on 8 lanes (the AVX2 and AVX-VNNI variants): AVX2 has no two-source
 * dword permute, so the even lanes' high halves are shifted down and blended with the odd
 * lanes' products, whose high halves are already in place. */
GLIDER_INLINE __m256i requant8_folded(__m256i acc, __m256i mul, __m256i t, __m256i h) {
  const __m256i pe = _mm256_mul_epi32(acc, mul);
  const __m256i po = _mm256_mul_epi32(_mm256_srli_epi64(acc, 32), _mm256_srli_epi64(mul, 32));
  return _mm256_srav_epi32(_mm256_add_epi32(_mm256_blend_epi32(_mm256_srli_epi64(pe, 32), po, 0xAA), h), t);
}

/* What a block's stores need, read once before any store (a byte store may alias the
 * requantisation parameters, and the compiler would read them again after each one): vec,
 * whether the folded form applies and the clamp lies within a byte (the packs clamp to
 * [0, 255] first); the clamp's bounds as bytes; and per 8 channels (half8_of) the folded
 * form's multipliers, t and rounding terms, loaded once per batch rather than per pixel. */
typedef struct {
  int vec;
  __m128i mn, mx;
} store_consts;
GLIDER_INLINE store_consts store_consts_of(const conv_geom *g) {
  store_consts k;
  k.vec = g->rq_t && g->q->act_min >= 0 && g->q->act_max <= 255;
  k.mn = _mm_set1_epi8((char)g->q->act_min);
  k.mx = _mm_set1_epi8((char)g->q->act_max);
  return k;
}
typedef struct {
  __m256i mul, t, h;
} half8;
GLIDER_INLINE half8 half8_of(const conv_geom *g, const store_consts *k, int32_t c0, __m256i m) {
  half8 r;
  r.mul = r.t = r.h = _mm256_setzero_si256();
  if (k->vec) {
    r.mul = _mm256_maskload_epi32(g->q->multiplier + c0, m);
    r.t = _mm256_maskload_epi32(g->rq_t + c0, m);
    r.h = _mm256_maskload_epi32(g->rq_h + c0, m);
  }
  return r;
}

/* The channels [c0, c0 + 8) of one pixel (s: their sums with the bias; left: the real ones
 * from c0 on) requantised and stored at o: 8 lanes at a time in the folded form when
 * k->vec, otherwise per output by the reference's function. */
GLIDER_INLINE void store8_avx2(uint8_t *o, __m256i s, const conv_geom *g, int32_t c0, int32_t left,
                               const store_consts *k, const half8 *r) {
  int32_t c;
  if (k->vec) {
    const __m256i q = requant8_folded(s, r->mul, r->t, r->h);
    const __m128i w16 = _mm_packs_epi32(_mm256_castsi256_si128(q), _mm256_extracti128_si256(q, 1));
    const __m128i v = _mm_min_epu8(_mm_max_epu8(_mm_packus_epi16(w16, w16), k->mn), k->mx);
    if (left >= 8) {
      _mm_storel_epi64((__m128i *)o, v);
    } else {
      uint8_t bytes[16];
      _mm_storeu_si128((__m128i *)bytes, v);
      memcpy(o, bytes, (size_t)left);
    }
  } else {
    int32_t acc[8];
    _mm256_storeu_si256((__m256i *)acc, s);
    for (c = 0; c < 8 && c < left; ++c) o[c] = (uint8_t)glider_q8_requantize(acc[c], c0 + c, g->q);
  }
}

/* The real channels of [c0, c0 + 8) as a lane mask, and how many there are from c0 on. */
GLIDER_INLINE __m256i channel_mask8(const conv_geom *g, int32_t c0) {
  return _mm256_cmpgt_epi32(_mm256_set1_epi32(g->p->out_c - c0), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
}

/* Pixels per batch: AVX-VNNI 5 (the paper model's conv2 and conv3 5% faster than with 4;
 * 6 spill), AVX2 4. */
#if defined(GLIDER_Q8X86_AVXVNNI)
#define GLIDER_SIMD_BATCH 5
#else
#define GLIDER_SIMD_BATCH 4
#endif

/* The tap loop of both AVX2 variants' conv kernels, for a batch of GLIDER_SIMD_BATCH pixels
 * and the weights w of its channels (pw + 4 c0): per tap (a 4-byte group of the window) the
 * block's two weight vectors, then per pixel its 4 input bytes into two accumulators.
 * AVX-VNNI: one vpdpbusd per vector, a0 and a1 the sums of channels [c0, c0 + 8) and
 * [c0 + 8, c0 + 16). AVX2: the bytes widened to int16 and repeated, one vpmaddwd per vector
 * (4 channels x 4 weights), a0 and a1 the pair sums of [c0, c0 + 4) and [c0 + 4, c0 + 8). */
GLIDER_INLINE void conv_taps_avx2(const pixel_batch *b, const int8_t *w, const conv_geom *g, __m256i *a0,
                                  __m256i *a1) {
  const int32_t taps = g->p->k_h * g->groups;
  int32_t t;
  int i;
#pragma GCC unroll 8
  for (i = 0; i < GLIDER_SIMD_BATCH; ++i) a0[i] = a1[i] = _mm256_setzero_si256();
  for (t = 0; t < taps; ++t, w += g->cop * 4) {
    const int32_t o = g->taps[t];
#if defined(GLIDER_Q8X86_AVXVNNI)
    const __m256i w0 = _mm256_loadu_si256((const __m256i *)w), w1 = _mm256_loadu_si256((const __m256i *)(w + 32));
#else
    const __m256i w0 = _mm256_cvtepi8_epi16(_mm_loadu_si128((const __m128i *)w));
    const __m256i w1 = _mm256_cvtepi8_epi16(_mm_loadu_si128((const __m128i *)(w + 16)));
#endif
#pragma GCC unroll 8
    for (i = 0; i < GLIDER_SIMD_BATCH; ++i) {
#if defined(GLIDER_Q8X86_AVXVNNI)
      const __m256i xb = _mm256_set1_epi32(load_i32(b->x[i] + o));
      a0[i] = glider_dpbusd256(a0[i], xb, w0);
      a1[i] = glider_dpbusd256(a1[i], xb, w1);
#else
      const __m256i xv = _mm256_cvtepu8_epi16(_mm_set1_epi32(load_i32(b->x[i] + o)));
      a0[i] = _mm256_add_epi32(a0[i], _mm256_madd_epi16(xv, w0));
      a1[i] = _mm256_add_epi32(a1[i], _mm256_madd_epi16(xv, w1));
#endif
    }
  }
}

#if defined(GLIDER_Q8X86_AVXVNNI)
/* A batch of 5 interior pixels (pixel_batch), 16 channels from c0 in two vectors of 8:
 * 10 accumulators of the 16 registers. */
GLIDER_INLINE void conv_block_avx2(const pixel_batch *b, const int8_t *pw, const int32_t *bc, const conv_geom *g,
                                   int32_t c0) {
  const int32_t left = g->p->out_c - c0;
  const __m256i m0 = channel_mask8(g, c0), m1 = channel_mask8(g, c0 + 8);
  __m256i a0[GLIDER_SIMD_BATCH], a1[GLIDER_SIMD_BATCH];
  int i;
  conv_taps_avx2(b, pw + (int64_t)c0 * 4, g, a0, a1);
  {
    const __m256i b0 = _mm256_maskload_epi32(bc + c0, m0), b1 = _mm256_maskload_epi32(bc + c0 + 8, m1);
    const store_consts k = store_consts_of(g);
    const half8 r0 = half8_of(g, &k, c0, m0), r1 = half8_of(g, &k, c0 + 8, m1);
#pragma GCC unroll 8
    for (i = 0; i < GLIDER_SIMD_BATCH; ++i) {
      const __m256i s0 = _mm256_add_epi32(a0[i], b0), s1 = _mm256_add_epi32(a1[i], b1);
      if (k.vec && left >= 16) {
        /* both halves in one pack: packs gives [r0 0-3, r1 0-3 | r0 4-7, r1 4-7] as int16,
         * the qword permute puts them in order, packus narrows them to 16 bytes (conv1 of
         * the paper model, 32 channels: 0.106 ms, against 0.117 with two store8_avx2) */
        const __m256i w16 = _mm256_permute4x64_epi64(
            _mm256_packs_epi32(requant8_folded(s0, r0.mul, r0.t, r0.h), requant8_folded(s1, r1.mul, r1.t, r1.h)), 0xD8);
        const __m128i v = _mm_packus_epi16(_mm256_castsi256_si128(w16), _mm256_extracti128_si256(w16, 1));
        _mm_storeu_si128((__m128i *)(b->o[i] + c0), _mm_min_epu8(_mm_max_epu8(v, k.mn), k.mx));
      } else {
        store8_avx2(b->o[i] + c0, s0, g, c0, left, &k, &r0);
        if (left > 8) store8_avx2(b->o[i] + c0 + 8, s1, g, c0 + 8, left - 8, &k, &r1);
      }
    }
  }
}
#else
/* A batch of 4 interior pixels, 16 channels from c0 in two halves of 8, 8 accumulators per
 * half; the pair sums are folded into channel sums at the end (hadd, then undo its lane
 * interleave). */
GLIDER_INLINE void conv_half_avx2(const pixel_batch *b, const int8_t *pw, const int32_t *bc, const conv_geom *g,
                                  int32_t c0) {
  const int32_t left = g->p->out_c - c0;
  const __m256i m = channel_mask8(g, c0);
  __m256i lo[GLIDER_SIMD_BATCH], hi[GLIDER_SIMD_BATCH];
  int i;
  conv_taps_avx2(b, pw + (int64_t)c0 * 4, g, lo, hi);
  {
    const __m256i bv = _mm256_maskload_epi32(bc + c0, m);
    const store_consts k = store_consts_of(g);
    const half8 r = half8_of(g, &k, c0, m);
#pragma GCC unroll 4
    for (i = 0; i < GLIDER_SIMD_BATCH; ++i) {
      const __m256i s = _mm256_permute4x64_epi64(_mm256_hadd_epi32(lo[i], hi[i]), 0xD8);
      store8_avx2(b->o[i] + c0, _mm256_add_epi32(s, bv), g, c0, left, &k, &r);
    }
  }
}
GLIDER_INLINE void conv_block_avx2(const pixel_batch *b, const int8_t *pw, const int32_t *bc, const conv_geom *g,
                                   int32_t c0) {
  conv_half_avx2(b, pw, bc, g, c0);
  if (g->p->out_c > c0 + 8) conv_half_avx2(b, pw, bc, g, c0 + 8);
}
#endif

/* One block of 16 channels per call; a short batch repeats its last pixel, as the AVX-512
 * kernel's do. */
#define GLIDER_BLOCKS_PER_BATCH 1
static int batch_size(int32_t nc) { return (void)nc, GLIDER_SIMD_BATCH; }
static void conv_batch(pixel_batch *b, int n, const int8_t *pw, const int32_t *bc, const conv_geom *g, int32_t cb,
                       int32_t nc) {
  (void)nc;
  for (; n < GLIDER_SIMD_BATCH; ++n) b->x[n] = b->x[n - 1], b->o[n] = b->o[n - 1];
  conv_block_avx2(b, pw, bc, g, cb * 16);
}
#endif

#if defined(GLIDER_Q8X86_AVX512VNNI) || defined(GLIDER_Q8X86_AVX2)
/* The constants of requant16_folded (requant8_folded in the AVX2 variants) for every
 * channel, if all of them may take it: each shift in [33, 63] and hi + 2^(t-1) + |zp| 2^t
 * within int32 for any hi < 2^30. At most GLIDER_MAX_FOLDED channels (a wider layer, or any
 * other shift, runs the exact 64-bit requantisation). */
#define GLIDER_MAX_FOLDED 1024
static int conv_fold_requant(const glider_q8_requant *q, int32_t n, int32_t *rq_t, int32_t *rq_h) {
  const int64_t zp = q->out_zp < 0 ? -(int64_t)q->out_zp : q->out_zp;
  int32_t c;
  if (n > GLIDER_MAX_FOLDED) return 0;
  for (c = 0; c < n; ++c) {
    const int32_t t = q->shift[c] - 32;
    if (t < 1 || t > 31 || zp * ((int64_t)1 << t) + ((int64_t)1 << (t - 1)) + ((1LL << 30) - 1) > INT32_MAX) return 0;
    rq_t[c] = t;
    rq_h[c] = (int32_t)(((int64_t)1 << (t - 1)) + (int64_t)q->out_zp * ((int64_t)1 << t));
  }
  return 1;
}
#endif

#if defined(GLIDER_Q8X86_AVX512VNNI) || defined(GLIDER_Q8X86_AVX2)
/* The interior pixels of rows [oy0, oy1), in batches that run on across row ends: a row
 * whose width is not a multiple of the batch costs no narrow kernel. */
static void conv_interior_batches(const uint8_t *in, const int8_t *pw, const int32_t *bc, uint8_t *out,
                                  const conv_geom *g, int32_t oy0, int32_t oy1) {
  const glider_window_params *p = g->p;
  const int32_t blocks = g->cop / 16;
  int32_t cb, oy, ox, lo, hi;
  for (cb = 0; cb < blocks; cb += GLIDER_BLOCKS_PER_BATCH) {
    const int32_t nc = blocks - cb < GLIDER_BLOCKS_PER_BATCH ? blocks - cb : GLIDER_BLOCKS_PER_BATCH;
    pixel_batch b;
    int n = 0;
    for (oy = oy0; oy < oy1; ++oy) {
      conv_interior(g, oy, &lo, &hi);
      for (ox = lo; ox < hi; ++ox) {
        b.x[n] = in + ((int64_t)(oy * p->stride_h - p->pad_top) * p->in_w + ox * p->stride_w - p->pad_left) * p->in_c;
        b.o[n] = out + ((int64_t)oy * p->out_w + ox) * p->out_c;
        if (++n == batch_size(nc)) {
          conv_batch(&b, n, pw, bc, g, cb, nc);
          n = 0;
        }
      }
    }
    if (n > 0) conv_batch(&b, n, pw, bc, g, cb, nc);
  }
}
#endif

/* Output rows [oy0, oy1): the SIMD kernel on the interior, the generic pixel code on
 * the borders. */
static void conv_rows(const uint8_t *in, const int8_t *pw, const int32_t *bc, uint8_t *out, const conv_geom *g,
                      int32_t oy0, int32_t oy1) {
  int32_t lo, hi, ox, oy;
#if defined(GLIDER_Q8X86_AVX512VNNI) || defined(GLIDER_Q8X86_AVX2)
  if (g->taps) conv_interior_batches(in, pw, bc, out, g, oy0, oy1);
#endif
  for (oy = oy0; oy < oy1; ++oy) {
    conv_interior(g, oy, &lo, &hi);
    for (ox = 0; ox < lo; ++ox) conv_pixel_generic(in, pw, bc, out, g, oy, ox);
#if defined(GLIDER_Q8X86_AVX512VNNI) || defined(GLIDER_Q8X86_AVX2)
    if (!g->taps)
      for (ox = lo; ox < hi; ++ox) conv_pixel_generic(in, pw, bc, out, g, oy, ox);
#else
    for (ox = lo; ox < hi; ++ox) conv_pixel_interior(in, pw, bc, out, g, oy, ox);
#endif
    for (ox = hi > lo ? hi : lo; ox < g->p->out_w; ++ox) conv_pixel_generic(in, pw, bc, out, g, oy, ox);
  }
}

void glider_q8_conv2d_hwc_x86(const uint8_t *in, const int8_t *packed_weight, const int32_t *bias_corrected,
                              uint8_t *out, const glider_window_params *p, const glider_q8_requant *q) {
  conv_geom g;
  int32_t i, bands;
#if defined(GLIDER_Q8X86_AVX512VNNI) || defined(GLIDER_Q8X86_AVX2)
  int32_t taps[GLIDER_MAX_TAPS];
  int32_t rq_t[GLIDER_MAX_FOLDED], rq_h[GLIDER_MAX_FOLDED];
#endif
  if (p->out_h <= 0 || p->out_w <= 0) return;
  g.p = p;
  g.q = q;
  g.kwp = glider_q8x86_conv_kwp(p->k_w, p->in_c);
  g.groups = g.kwp / 4;
  g.cop = glider_q8x86_conv_cop(p->out_c);
  g.taps = NULL;
  g.rq_t = g.rq_h = NULL;
#if defined(GLIDER_Q8X86_AVX512VNNI) || defined(GLIDER_Q8X86_AVX2)
  if (conv_fold_requant(q, p->out_c, rq_t, rq_h)) g.rq_t = rq_t, g.rq_h = rq_h;
  /* A window of more taps than the table holds (over 4096: e.g. 7 x 7 x 336 channels) runs
   * on the generic pixel code. */
  if ((int64_t)p->k_h * g.groups <= GLIDER_MAX_TAPS) {
    int32_t ky, gi;
    for (ky = 0; ky < p->k_h; ++ky)
      for (gi = 0; gi < g.groups; ++gi) taps[ky * g.groups + gi] = (ky * p->in_w * p->in_c) + gi * 4;
    g.taps = taps;
  }
#endif
  /* Bands of rows of about 256 output pixels or more (a band's last batch may be padded,
   * a small part of it), a multiple of the thread count, their rows shared out as evenly
   * as they divide: band i is rows [i h / bands, (i + 1) h / bands). (Bands of
   * ceil(h / bands) rows gave the paper model's conv2, 22 rows in 4 bands, 12 rows to one
   * thread and 10 to the other.) */
  bands = (int32_t)(((int64_t)p->out_h * p->out_w + 255) / 256);
#if defined(_OPENMP)
  bands = (bands + omp_get_max_threads() - 1) / omp_get_max_threads() * omp_get_max_threads();
#endif
  if (bands > p->out_h) bands = p->out_h;
  GLIDER_PARALLEL_FOR(i, bands, (int64_t)p->out_h * p->out_w * p->out_c * p->k_h * p->k_w * p->in_c, {
    const int32_t oy0 = (int32_t)((int64_t)i * p->out_h / bands), oy1 = (int32_t)((int64_t)(i + 1) * p->out_h / bands);
    conv_rows(in, packed_weight, bias_corrected, out, &g, oy0, oy1);
  })
}
