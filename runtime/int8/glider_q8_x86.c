/* glider runtime: host (x86) integer kernels. See glider_q8_x86.h for the layouts, the
 * corrected bias and how the variant is chosen. */
#include "glider_q8_x86.h"

#include <string.h>

#if defined(__AVX512F__) && defined(__AVX512BW__) && defined(__AVX512VL__) && defined(__AVX512VNNI__)
#define GLIDER_Q8X86_AVX512VNNI 1
#include <immintrin.h>
#elif defined(__AVX2__)
#define GLIDER_Q8X86_AVX2 1
#if defined(__AVXVNNI__) /* the AVX2 variant with 256-bit VEX vpdpbusd for its products */
#define GLIDER_Q8X86_AVXVNNI 1
#endif
#include <immintrin.h>
#endif

#if defined(__GNUC__)
#define GLIDER_INLINE static inline __attribute__((always_inline))
#else
#define GLIDER_INLINE static inline
#endif

/* for (VAR = 0; VAR < N; ++VAR) BODY, split across threads under -fopenmp when there are
 * several and the layer does at least GLIDER_PARALLEL_MIN_WORK multiply-accumulates (WORK).
 * Otherwise one thread runs the plain loop: entering a parallel region costs libgomp about
 * a microsecond even with one thread (an `if` clause does not avoid it), 7 us a run on
 * the paper model, whose 6-output logits layer takes 0.1 us; and with two threads each
 * region of a small layer cost about 2 us (the 64x48 model: 0.009 ms on one thread, 0.020
 * on two, all its layers parallel). 4M MACs take about 10 us on one core. */
#ifndef GLIDER_PARALLEL_MIN_WORK /* the kernel test sets 0, to split even its small layers */
#define GLIDER_PARALLEL_MIN_WORK (4LL << 20)
#endif
#if defined(_OPENMP)
#include <omp.h>
#define GLIDER_PARALLEL_FOR(VAR, N, WORK, ...)                                                \
  if ((N) > 1 && (WORK) >= GLIDER_PARALLEL_MIN_WORK && omp_get_max_threads() > 1 && !omp_in_parallel()) { \
    _Pragma("omp parallel for schedule(static)") for (VAR = 0; VAR < (N); ++VAR) __VA_ARGS__ \
  } else {                                                                                    \
    for (VAR = 0; VAR < (N); ++VAR) __VA_ARGS__                                               \
  }
#else
#define GLIDER_PARALLEL_FOR(VAR, N, WORK, ...) for (VAR = 0; VAR < (N); ++VAR) __VA_ARGS__
#endif

const char *glider_q8x86_variant(void) {
#if defined(GLIDER_Q8X86_AVX512VNNI)
  return "avx512vnni";
#elif defined(GLIDER_Q8X86_AVXVNNI)
  return "avxvnni";
#elif defined(GLIDER_Q8X86_AVX2)
  return "avx2";
#else
  return "portable";
#endif
}

#if defined(GLIDER_Q8X86_AVX512VNNI)
/* acc += the u8 x s8 dot products of x and w, 4 bytes per lane (vpdpbusd). GCC 12 wraps
 * the intrinsic in register copies and spills (and folds a weight that four pixels share
 * into four memory operands): its conv kernels ran at half of the CPU's peak. The
 * one-instruction asm with register operands lets it keep the accumulators in place
 * (docs/results.md has the figures). Clang's code for the intrinsic is already that good. */
static inline __m512i glider_dpbusd(__m512i acc, __m512i x, __m512i w) {
#if defined(__GNUC__) && !defined(__clang__)
  __asm__("vpdpbusd %2, %1, %0" : "+v"(acc) : "v"(x), "v"(w));
  return acc;
#else
  return _mm512_dpbusd_epi32(acc, x, w);
#endif
}
/* glider_dpbusd with the 64 weight bytes at w as its memory operand: the dense kernel's
 * form, one instruction per weight vector and no register to hold it. */
static inline __m512i glider_dpbusd_mem(__m512i acc, __m512i x, const int8_t *w) {
#if defined(__GNUC__) && !defined(__clang__)
  __asm__("vpdpbusd %2, %1, %0" : "+v"(acc) : "v"(x), "m"(*(const __m512i_u *)w));
  return acc;
#else
  return _mm512_dpbusd_epi32(acc, x, _mm512_loadu_si512((const void *)w));
#endif
}
#endif

#if defined(GLIDER_Q8X86_AVXVNNI)
/* The 256-bit VEX vpdpbusd (AVX-VNNI), through a one-instruction asm under GCC for the same
 * reason as glider_dpbusd: GCC 12 copied the intrinsic's accumulators between registers
 * and to the stack in the conv kernel (conv2 0.129 -> 0.107 ms with the asm). */
static inline __m256i glider_dpbusd256(__m256i acc, __m256i x, __m256i w) {
#if defined(__GNUC__) && !defined(__clang__)
  __asm__("%{vex%} vpdpbusd %2, %1, %0" : "+x"(acc) : "x"(x), "x"(w)); /* %{ %}: literal braces */
  return acc;
#else
  return _mm256_dpbusd_avx_epi32(acc, x, w);
#endif
}
#endif

#if defined(GLIDER_Q8X86_AVX512VNNI) || defined(GLIDER_Q8X86_AVX2)
/* (only the SIMD kernels read 4-byte groups: clang's -Wunused-function stopped a portable
 * build with -Werror) */
static inline int32_t load_i32(const void *p) {
  int32_t v;
  memcpy(&v, p, sizeof v);
  return v;
}
#endif

/* ---- compile-time helpers ---- */

void glider_q8x86_pack_conv(const int8_t *weight, int32_t out_c, int32_t k_h, int32_t k_w, int32_t in_c, int8_t *packed) {
  const int32_t kwp = glider_q8x86_conv_kwp(k_w, in_c), cop = glider_q8x86_conv_cop(out_c), row = k_w * in_c;
  int32_t co, ky, j;
  memset(packed, 0, (size_t)glider_q8x86_conv_packed_size(k_h, k_w, in_c, out_c));
  for (co = 0; co < out_c; ++co) {
    for (ky = 0; ky < k_h; ++ky) {
      for (j = 0; j < row; ++j) {
        packed[(((int64_t)ky * (kwp / 4) + j / 4) * cop + co) * 4 + j % 4] = weight[((int64_t)co * k_h + ky) * row + j];
      }
    }
  }
}

/* One pass of a dense layer (the layout is in glider_q8_x86.h), for the packing and the
 * kernels. */
typedef struct {
  const uint8_t *in;
  const int8_t *w; /* the pass's first weight */
  int32_t rows;    /* in the pass, a multiple of 16 */
  int32_t k;
} dense_pass;

/* Chunk c's number of groups, and where vector v of chunk c starts (from the pass's start,
 * and as a pointer). */
static int32_t chunk_groups(const dense_pass *d, int32_t c) {
  const int32_t left = (d->k + 3) / 4 - c * GLIDER_Q8X86_DENSE_CHUNK;
  return left < GLIDER_Q8X86_DENSE_CHUNK ? left : GLIDER_Q8X86_DENSE_CHUNK;
}
static int64_t chunk_offset(const dense_pass *d, int32_t c, int32_t v) {
  return (int64_t)c * GLIDER_Q8X86_DENSE_CHUNK * d->rows * 4 + (int64_t)v * chunk_groups(d, c) * 64;
}
static const int8_t *chunk_vector(const dense_pass *d, int32_t c, int32_t v) { return d->w + chunk_offset(d, c, v); }

/* Where the weights of input group g (inputs 4g..4g+3) of row r start. */
static int64_t dense_offset(int32_t n, int32_t k, int32_t r, int32_t g) {
  const int32_t r0 = r / GLIDER_Q8X86_DENSE_PASS * GLIDER_Q8X86_DENSE_PASS, left = glider_q8x86_dense_np(n) - r0;
  const dense_pass d = {NULL, NULL, left < GLIDER_Q8X86_DENSE_PASS ? left : GLIDER_Q8X86_DENSE_PASS, k};
  return (int64_t)r0 * glider_q8x86_dense_kp(k) + chunk_offset(&d, g / GLIDER_Q8X86_DENSE_CHUNK, (r - r0) / 16) +
         (g % GLIDER_Q8X86_DENSE_CHUNK) * 64 + (r % 16) * 4;
}

void glider_q8x86_pack_dense(const int8_t *weight, int32_t n, int32_t k, int8_t *packed) {
  int32_t r, j;
  memset(packed, 0, (size_t)glider_q8x86_dense_packed_size(k, n));
  for (r = 0; r < n; ++r) {
    for (j = 0; j < k; ++j) packed[dense_offset(n, k, r, j / 4) + j % 4] = weight[(int64_t)r * k + j];
  }
}

int glider_q8x86_correct_bias(const int8_t *weight, const int32_t *bias, int32_t n, int32_t k, int32_t in_zp,
                              int32_t *bias_corrected) {
  int32_t i, j;
  for (i = 0; i < n; ++i) {
    int64_t sum = 0, pos = 0, neg = 0, bc;
    for (j = 0; j < k; ++j) {
      const int32_t w = weight[(int64_t)i * k + j];
      sum += w;
      if (w > 0) pos += w;
      if (w < 0) neg += w;
    }
    bc = (int64_t)bias[i] - (int64_t)in_zp * sum;
    /* every partial sum lies in [bc + 255 neg, bc + 255 pos] */
    if (bc + 255 * neg < INT32_MIN || bc + 255 * pos > INT32_MAX) return -1;
    bias_corrected[i] = (int32_t)bc;
  }
  return 0;
}

/* ---- convolution ---- */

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

/* ---- dense ---- */

/* Dense layers at batch 1 are bound by the weight stream: every weight byte is read once
 * per run, so the kernels read a pass of the packed layout (glider_q8x86_pack_dense) in
 * address order, its row sums in registers until the pass ends. */
#if defined(GLIDER_Q8X86_AVX512VNNI) || defined(GLIDER_Q8X86_AVX2)
/* Chunks of a pass over k inputs. */
static int32_t dense_chunks(int32_t k) { return ((k + 3) / 4 + GLIDER_Q8X86_DENSE_CHUNK - 1) / GLIDER_Q8X86_DENSE_CHUNK; }

/* Input group g's 4 bytes as one little-endian word, zeros past byte k. */
static int32_t input_group(const uint8_t *in, int32_t k, int32_t g) {
  int32_t v = 0;
  if (4 * g + 4 <= k) return load_i32(in + 4 * g);
  memcpy(&v, in + 4 * g, (size_t)(k - 4 * g));
  return v;
}
#endif

#if defined(GLIDER_Q8X86_AVX512VNNI)
/* Vectors [v0, v0 + nv) of the pass, 16 row sums each (nv <= 16, a constant at each
 * call): a group's 4 input bytes broadcast, then one vpdpbusd with a memory operand per
 * 64 weight bytes, one per vector. */
#define GLIDER_FOR_VECTORS(X) \
  X(0) X(1) X(2) X(3) X(4) X(5) X(6) X(7) X(8) X(9) X(10) X(11) X(12) X(13) X(14) X(15)
GLIDER_INLINE void dense_vectors(const dense_pass *d, int32_t v0, int32_t *sums, const int nv) {
  const int32_t full = d->k / (4 * GLIDER_Q8X86_DENSE_CHUNK), chunks = dense_chunks(d->k);
  const int64_t chunk_bytes = (int64_t)GLIDER_Q8X86_DENSE_CHUNK * d->rows * 4;
  const int8_t *w = d->w + (int64_t)v0 * GLIDER_Q8X86_DENSE_CHUNK * 64;
  const uint8_t *in = d->in;
  int32_t c, g;
#define GLIDER_DECL(i) __m512i a##i = _mm512_setzero_si512();
#define GLIDER_GROUP(i) \
  if (nv > i) a##i = glider_dpbusd_mem(a##i, xg, w + 512 * i + 64 * g);
#define GLIDER_TAIL(i) \
  if (nv > i) a##i = glider_dpbusd_mem(a##i, x, wc + ((int64_t)i * gc + g) * 64);
#define GLIDER_STORE(i) \
  if (nv > i) _mm512_storeu_si512((void *)(sums + 16 * i), a##i);
  GLIDER_FOR_VECTORS(GLIDER_DECL)
  for (c = 0; c < full; ++c, w += chunk_bytes, in += 4 * GLIDER_Q8X86_DENSE_CHUNK) {
    __m512i x[GLIDER_Q8X86_DENSE_CHUNK]; /* the chunk's 8 broadcasts first: FC1 0.187 ms, against
                                          * 0.201 with each just before its group's products */
#pragma GCC unroll 8
    for (g = 0; g < GLIDER_Q8X86_DENSE_CHUNK; ++g) x[g] = _mm512_set1_epi32(load_i32(in + 4 * g));
    /* group by group, the accumulators in turn (each chain waits one vpdpbusd's latency,
     * not eight); the addresses stay within the chunk's 8 KB */
#pragma GCC unroll 8
    for (g = 0; g < GLIDER_Q8X86_DENSE_CHUNK; ++g) {
      const __m512i xg = x[g];
      GLIDER_FOR_VECTORS(GLIDER_GROUP)
    }
  }
  for (; c < chunks; ++c) { /* the last chunk, short or holding the input's end */
    const int32_t gc = chunk_groups(d, c);
    const int8_t *wc = chunk_vector(d, c, v0);
    for (g = 0; g < gc; ++g) {
      const __m512i x = _mm512_set1_epi32(input_group(d->in, d->k, c * GLIDER_Q8X86_DENSE_CHUNK + g));
      GLIDER_FOR_VECTORS(GLIDER_TAIL)
    }
  }
  GLIDER_FOR_VECTORS(GLIDER_STORE)
#undef GLIDER_DECL
#undef GLIDER_GROUP
#undef GLIDER_TAIL
#undef GLIDER_STORE
}
#undef GLIDER_FOR_VECTORS

/* A whole pass (FC1's case) in a function of its own at the start of a 4 KB page, so that
 * its loop lies at the same place in a page in every build. Where the linker happened to
 * put it, the paper model ran up to 10% slower at some offsets (docs/results.md; at those
 * the loop crossed a page boundary). */
#if defined(__GNUC__)
__attribute__((noinline, aligned(4096)))
#endif
static void pass_vectors16(const dense_pass *d, int32_t v0, int32_t *sums) {
  dense_vectors(d, v0, sums, 16);
}
static void pass_vectors(const dense_pass *d, int32_t v0, int32_t nv, int32_t *sums) {
  switch (nv) {
    case 1: dense_vectors(d, v0, sums, 1); break;
    case 2: dense_vectors(d, v0, sums, 2); break;
    case 3: dense_vectors(d, v0, sums, 3); break;
    case 4: dense_vectors(d, v0, sums, 4); break;
    case 5: dense_vectors(d, v0, sums, 5); break;
    case 6: dense_vectors(d, v0, sums, 6); break;
    case 7: dense_vectors(d, v0, sums, 7); break;
    case 8: dense_vectors(d, v0, sums, 8); break;
    case 9: dense_vectors(d, v0, sums, 9); break;
    case 10: dense_vectors(d, v0, sums, 10); break;
    case 11: dense_vectors(d, v0, sums, 11); break;
    case 12: dense_vectors(d, v0, sums, 12); break;
    case 13: dense_vectors(d, v0, sums, 13); break;
    case 14: dense_vectors(d, v0, sums, 14); break;
    case 15: dense_vectors(d, v0, sums, 15); break;
    default: pass_vectors16(d, v0, sums); break;
  }
}
#elif defined(GLIDER_Q8X86_AVXVNNI)
/* Vectors [v, v + nv) of the pass (nv <= 4, a constant at each call), 8 row sums per
 * accumulator: a group's 4 input bytes broadcast, then one vpdpbusd with a memory operand
 * per 32 weight bytes; per chunk the nv vectors are nv x 512 bytes in a row. */
GLIDER_INLINE void dense_rows_avxvnni(const dense_pass *d, int32_t v, int32_t *sums, const int nv) {
  const int32_t chunks = dense_chunks(d->k), full = d->k / (4 * GLIDER_Q8X86_DENSE_CHUNK);
  const int64_t chunk_bytes = (int64_t)GLIDER_Q8X86_DENSE_CHUNK * d->rows * 4;
  const int8_t *w = chunk_vector(d, 0, v);
  __m256i acc[8];
  int32_t c, g, i;
#pragma GCC unroll 8
  for (i = 0; i < 2 * nv; ++i) acc[i] = _mm256_setzero_si256();
  for (c = 0; c < full; ++c, w += chunk_bytes) { /* whole chunks: the 8 broadcasts first */
    __m256i x[GLIDER_Q8X86_DENSE_CHUNK];
#pragma GCC unroll 8
    for (g = 0; g < GLIDER_Q8X86_DENSE_CHUNK; ++g)
      x[g] = _mm256_set1_epi32(load_i32(d->in + 4 * (c * GLIDER_Q8X86_DENSE_CHUNK + g)));
#pragma GCC unroll 8
    for (g = 0; g < GLIDER_Q8X86_DENSE_CHUNK; ++g) {
#pragma GCC unroll 4
      for (i = 0; i < nv; ++i) {
        const int8_t *wi = w + (i * GLIDER_Q8X86_DENSE_CHUNK + g) * 64;
        acc[2 * i] = _mm256_dpbusd_avx_epi32(acc[2 * i], x[g], _mm256_loadu_si256((const __m256i *)wi));
        acc[2 * i + 1] = _mm256_dpbusd_avx_epi32(acc[2 * i + 1], x[g], _mm256_loadu_si256((const __m256i *)(wi + 32)));
      }
    }
  }
  for (; c < chunks; ++c) { /* the last chunk, short or holding the input's end */
    const int32_t gc = chunk_groups(d, c);
    w = chunk_vector(d, c, v);
    for (g = 0; g < gc; ++g) {
      const __m256i x = _mm256_set1_epi32(input_group(d->in, d->k, c * GLIDER_Q8X86_DENSE_CHUNK + g));
#pragma GCC unroll 4
      for (i = 0; i < nv; ++i) {
        const int8_t *wi = w + ((int64_t)i * gc + g) * 64;
        acc[2 * i] = _mm256_dpbusd_avx_epi32(acc[2 * i], x, _mm256_loadu_si256((const __m256i *)wi));
        acc[2 * i + 1] = _mm256_dpbusd_avx_epi32(acc[2 * i + 1], x, _mm256_loadu_si256((const __m256i *)(wi + 32)));
      }
    }
  }
#pragma GCC unroll 8
  for (i = 0; i < 2 * nv; ++i) _mm256_storeu_si256((__m256i *)(sums + 8 * i), acc[i]);
}

/* Four vectors (64 rows) at a time: 8 accumulators, each waiting on one vpdpbusd in 8. */
static void pass_vectors(const dense_pass *d, int32_t v0, int32_t nv, int32_t *sums) {
  int32_t v;
  for (v = 0; v + 4 <= nv; v += 4) dense_rows_avxvnni(d, v0 + v, sums + 16 * v, 4);
  switch (nv - v) {
    case 3: dense_rows_avxvnni(d, v0 + v, sums + 16 * v, 3); break;
    case 2: dense_rows_avxvnni(d, v0 + v, sums + 16 * v, 2); break;
    case 1: dense_rows_avxvnni(d, v0 + v, sums + 16 * v, 1); break;
    default: break;
  }
}
#elif defined(GLIDER_Q8X86_AVX2)
/* Vector v, and v + 1 when nacc is 8 (nacc accumulators of 4 rows: 4 or 8 of the 16
 * registers). A group's 4 input bytes, widened to int16 and repeated, meet 4 rows x 4
 * weights per vpmaddwd; the pair sums are folded into row sums at the end (hadd, then
 * undo its lane interleave), as in conv_block_avx2. */
GLIDER_INLINE void dense_rows_avx2(const dense_pass *d, int32_t v, int32_t *sums, const int nacc) {
  const int32_t chunks = dense_chunks(d->k);
  __m256i acc[8];
  int32_t c, g, i;
#pragma GCC unroll 8
  for (i = 0; i < nacc; ++i) acc[i] = _mm256_setzero_si256();
  for (c = 0; c < chunks; ++c) {
    const int32_t gc = chunk_groups(d, c);
    const int8_t *w = chunk_vector(d, c, v);
    if (c + 8 < chunks) { /* the 1 KB read 8 chunks on (64 KB): a strided stream, which the
                           * hardware prefetchers miss (FC1 0.54-0.58 -> 0.46-0.51 ms) */
      const int8_t *ahead = chunk_vector(d, c + 8, v);
#pragma GCC unroll 16
      for (i = 0; i < nacc * 128; i += 64) _mm_prefetch((const char *)(ahead + i), _MM_HINT_T0);
    }
    for (g = 0; g < gc; ++g) {
      const __m256i x =
          _mm256_cvtepu8_epi16(_mm_set1_epi32(input_group(d->in, d->k, c * GLIDER_Q8X86_DENSE_CHUNK + g)));
#pragma GCC unroll 8
      for (i = 0; i < nacc; ++i) {
        const int8_t *wi = w + ((int64_t)(i / 4) * gc + g) * 64 + (i % 4) * 16;
        acc[i] = _mm256_add_epi32(acc[i], _mm256_madd_epi16(x, _mm256_cvtepi8_epi16(_mm_loadu_si128((const __m128i *)wi))));
      }
    }
  }
#pragma GCC unroll 4
  for (i = 0; i < nacc; i += 2) {
    const __m256i s = _mm256_permute4x64_epi64(_mm256_hadd_epi32(acc[i], acc[i + 1]), 0xD8);
    _mm256_storeu_si256((__m256i *)(sums + 4 * i), s);
  }
}

/* Two vectors (32 rows) at a time: per chunk, 1 KB of weights in a row. */
static void pass_vectors(const dense_pass *d, int32_t v0, int32_t nv, int32_t *sums) {
  int32_t v;
  for (v = 0; v + 2 <= nv; v += 2) dense_rows_avx2(d, v0 + v, sums + 16 * v, 8);
  if (v < nv) dense_rows_avx2(d, v0 + v, sums + 16 * v, 4);
}
#else
/* The SIMD kernels' lanes in plain C: lane q of a vector sums row q / 2's products with
 * inputs 2 (q % 2) and 2 (q % 2) + 1 of each group, and a row's 2 lanes are added at the
 * end. GCC vectorises the 32-lane loop into pmaddwd, the inputs laid out as the lanes
 * need them. */
static void pass_vectors(const dense_pass *d, int32_t v0, int32_t nv, int32_t *sums) {
  const int32_t groups = (d->k + 3) / 4;
  int32_t lanes[32 * GLIDER_Q8X86_DENSE_PASS / 16];
  int32_t c, v, g, q, j;
  memset(lanes, 0, sizeof(int32_t) * 32 * (size_t)nv);
  for (c = 0; c * GLIDER_Q8X86_DENSE_CHUNK < groups; ++c) {
    const int32_t gc = chunk_groups(d, c), i0 = 4 * c * GLIDER_Q8X86_DENSE_CHUNK;
    int16_t x[GLIDER_Q8X86_DENSE_CHUNK][64]; /* each group's 4 inputs, repeated for the 16 rows */
    for (j = 0; j < 4 * gc; ++j) {
      const int16_t xj = (int16_t)(i0 + j < d->k ? d->in[i0 + j] : 0);
      for (q = j % 4; q < 64; q += 4) x[j / 4][q] = xj;
    }
    for (v = 0; v < nv; ++v) {
      const int8_t *w = chunk_vector(d, c, v0 + v);
      int32_t *lane = lanes + 32 * v;
      for (g = 0; g < gc; ++g, w += 64) {
        for (q = 0; q < 32; ++q) lane[q] += x[g][2 * q] * w[2 * q] + x[g][2 * q + 1] * w[2 * q + 1];
      }
    }
  }
  for (q = 0; q < 16 * nv; ++q) sums[q] = lanes[2 * q] + lanes[2 * q + 1];
}
#endif

/* out_u8 or (when NULL) out_i32. A pass per thread; with more threads than passes, each
 * pass's vectors are split between threads. */
static void dense_x86(const uint8_t *in, const int8_t *packed, const int32_t *bc, uint8_t *out_u8, int32_t *out_i32,
                      int32_t k, int32_t n, const glider_q8_requant *q) {
  const int32_t np = glider_q8x86_dense_np(n), kp = glider_q8x86_dense_kp(k);
  const int32_t passes = (np + GLIDER_Q8X86_DENSE_PASS - 1) / GLIDER_Q8X86_DENSE_PASS;
  int32_t splits = 1, u;
#if defined(_OPENMP)
  if (omp_get_max_threads() > passes && !omp_in_parallel() && (int64_t)n * k >= GLIDER_PARALLEL_MIN_WORK)
    splits = (omp_get_max_threads() + passes - 1) / passes;
  if (splits > np / 16) splits = np / 16; /* no thread without a vector: a 6-row layer runs on one */
#endif
  GLIDER_PARALLEL_FOR(u, passes * splits, (int64_t)n * k, {
    const int32_t r0 = u / splits * GLIDER_Q8X86_DENSE_PASS, s = u % splits;
    const int32_t rows = np - r0 < GLIDER_Q8X86_DENSE_PASS ? np - r0 : GLIDER_Q8X86_DENSE_PASS;
    const int32_t v0 = rows / 16 * s / splits, v1 = rows / 16 * (s + 1) / splits;
    const dense_pass d = {in, packed + (int64_t)r0 * kp, rows, k};
    int32_t sums[GLIDER_Q8X86_DENSE_PASS], r;
    if (v1 > v0) pass_vectors(&d, v0, v1 - v0, sums);
    for (r = r0 + 16 * v0; r < r0 + 16 * v1 && r < n; ++r) {
      const int32_t v = glider_q8_requantize(sums[r - r0 - 16 * v0] + bc[r], r, q);
      if (out_u8) {
        out_u8[r] = (uint8_t)v;
      } else {
        out_i32[r] = v;
      }
    }
  })
}

void glider_q8_dense_x86(const uint8_t *in, const int8_t *packed_weight, const int32_t *bias_corrected, uint8_t *out,
                         int32_t k, int32_t n, const glider_q8_requant *q) {
  dense_x86(in, packed_weight, bias_corrected, out, NULL, k, n, q);
}

void glider_q8_dense_i32_x86(const uint8_t *in, const int8_t *packed_weight, const int32_t *bias_corrected,
                             int32_t *out, int32_t k, int32_t n, const glider_q8_requant *q) {
  dense_x86(in, packed_weight, bias_corrected, NULL, out, k, n, q);
}

/* ---- dense on the column layout: zero inputs skipped ---- */

/* A layer after a ReLU sees about half of its inputs at zero, and a zero input's column
 * adds nothing: the kernels list the nonzero inputs of a chunk of the input (positions and
 * values, in groups of 4), then for each group read its 4 columns and add their products.
 * FC1 of the paper model streams only the columns of its nonzero inputs, 49% of them on
 * the bench's frame (docs/results.md has the figures). The SIMD kernels prefetch the
 * columns GLIDER_COLS_AHEAD groups on: the columns are no sequential stream. */
enum { GLIDER_COLS_PASS = 256, GLIDER_COLS_CHUNK = 2048, GLIDER_COLS_AHEAD = 8, GLIDER_COLS_BATCH = 8 };

static int32_t cols_pass_rows(int32_t np, int32_t p) {
  const int32_t left = np - p * GLIDER_COLS_PASS;
  return left < GLIDER_COLS_PASS ? left : GLIDER_COLS_PASS;
}

void glider_q8x86_pack_dense_cols(const int8_t *weight, int32_t n, int32_t k, int8_t *packed) {
  const int32_t np = glider_q8x86_dense_cols_np(n);
  int32_t r, j;
  memset(packed, 0, (size_t)glider_q8x86_dense_cols_packed_size(k, n));
  for (r = 0; r < n; ++r) {
    const int32_t p = r / GLIDER_COLS_PASS, rows = cols_pass_rows(np, p);
    int8_t *pass = packed + (int64_t)p * GLIDER_COLS_PASS * k;
    for (j = 0; j < k; ++j) pass[(int64_t)j * rows + r % GLIDER_COLS_PASS] = weight[(int64_t)r * k + j];
  }
}

/* A chunk's nonzero inputs: idx[t] and x[t] for t < m (m a multiple of 4; the last group
 * filled with zero inputs at the chunk's first position), then GLIDER_COLS_AHEAD groups
 * more of that position for the prefetches to read. The slack holds the SIMD lists'
 * 16-entry stores. */
typedef struct {
  int32_t idx[GLIDER_COLS_CHUNK + 16 + 4 * GLIDER_COLS_AHEAD];
  uint8_t x[GLIDER_COLS_CHUNK + 16];
  int32_t m;
} cols_list;

static void cols_list_inputs(const uint8_t *in, int32_t j0, int32_t j1, cols_list *l) {
  int32_t m = 0, j = j0, i;
#if defined(GLIDER_Q8X86_AVX512VNNI)
  const __m512i iota = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  for (; j < j1; j += 16) { /* 16 inputs at a time, compressed into the lists */
    const __mmask16 live = j1 - j >= 16 ? (__mmask16)0xFFFF : (__mmask16)((1u << (j1 - j)) - 1u);
    const __m128i v = _mm_maskz_loadu_epi8(live, in + j);
    const __mmask16 nz = _mm_test_epi8_mask(v, v);
    _mm512_storeu_si512((void *)(l->idx + m), _mm512_maskz_compress_epi32(nz, _mm512_add_epi32(iota, _mm512_set1_epi32(j))));
    _mm_storeu_si128((__m128i *)(l->x + m), _mm512_cvtepi32_epi8(_mm512_maskz_compress_epi32(nz, _mm512_cvtepu8_epi32(v))));
    m += __builtin_popcount((unsigned)nz);
  }
#elif defined(GLIDER_Q8X86_AVX2)
  for (; j + 32 <= j1; j += 32) { /* 32 inputs at a time, the nonzero ones by their mask bits */
    const __m256i v = _mm256_loadu_si256((const __m256i *)(in + j));
    uint32_t nz = ~(uint32_t)_mm256_movemask_epi8(_mm256_cmpeq_epi8(v, _mm256_setzero_si256()));
    while (nz) {
      const int b = __builtin_ctz(nz);
      l->idx[m] = j + b, l->x[m] = in[j + b], ++m;
      nz &= nz - 1;
    }
  }
#endif
  for (; j < j1; ++j) { /* one at a time, without branches */
    l->idx[m] = j, l->x[m] = in[j];
    m += in[j] != 0;
  }
  for (; m % 4 != 0; ++m) l->idx[m] = j0, l->x[m] = 0;
  for (i = 0; i < 4 * GLIDER_COLS_AHEAD; ++i) l->idx[m + i] = j0;
  l->m = m;
}

/* Where row r of a unit (r < 64 blocks) keeps its sum in the kernels' lanes. The VNNI
 * kernels transpose 4 columns' 64-byte runs with two rounds of unpacks within 128-bit
 * lanes: accumulator (quarter q, k) lane L, element i then holds row 64 q + 16 L + 4 k + i,
 * stored at 64 q + 16 k + 4 L + i. The AVX2 kernel interleaves 2 columns' widened rows:
 * in its block's 16-row run s, run half h, lane l, element i holds row 16 s + 8 l + 4 h + i,
 * stored at 16 s + 8 h + 4 l + i. */
static int32_t cols_lane(int32_t r) {
#if defined(GLIDER_Q8X86_AVX512VNNI) || defined(GLIDER_Q8X86_AVXVNNI)
  return r / 64 * 64 + (r / 4 % 4) * 16 + (r / 16 % 4) * 4 + r % 4;
#elif defined(GLIDER_Q8X86_AVX2)
  return r / 16 * 16 + (r / 4 % 2) * 8 + (r / 8 % 2) * 4 + r % 4;
#else
  return r;
#endif
}

#if defined(GLIDER_Q8X86_AVX512VNNI)
/* The list's products for nb (1-4, a constant at each call) blocks of 64 rows of a pass,
 * the columns `stride` bytes apart, into lanes (64 nb sums, cols_lane order): per group of
 * 4 inputs and block, 4 loads, 8 unpacks and 4 vpdpbusd. */
#define GLIDER_COLS_QUARTER(qq, s0, s1, s2, s3)                                                     \
  if (nb > qq) {                                                                                   \
    const __m512i A = _mm512_loadu_si512((const void *)(c0 + 64 * qq));                            \
    const __m512i B = _mm512_loadu_si512((const void *)(c1 + 64 * qq));                            \
    const __m512i C = _mm512_loadu_si512((const void *)(c2 + 64 * qq));                            \
    const __m512i D = _mm512_loadu_si512((const void *)(c3 + 64 * qq));                            \
    const __m512i ab0 = _mm512_unpacklo_epi8(A, B), ab1 = _mm512_unpackhi_epi8(A, B);              \
    const __m512i cd0 = _mm512_unpacklo_epi8(C, D), cd1 = _mm512_unpackhi_epi8(C, D);              \
    s0 = glider_dpbusd(s0, xb, _mm512_unpacklo_epi16(ab0, cd0));                                    \
    s1 = glider_dpbusd(s1, xb, _mm512_unpackhi_epi16(ab0, cd0));                                    \
    s2 = glider_dpbusd(s2, xb, _mm512_unpacklo_epi16(ab1, cd1));                                    \
    s3 = glider_dpbusd(s3, xb, _mm512_unpackhi_epi16(ab1, cd1));                                    \
  }
#define GLIDER_FOR_SUMS(X) \
  X(0) X(1) X(2) X(3) X(4) X(5) X(6) X(7) X(8) X(9) X(10) X(11) X(12) X(13) X(14) X(15)
GLIDER_INLINE void cols_unit_chunk(const int8_t *w, int32_t stride, const cols_list *l, int32_t *lanes, const int nb) {
  int32_t t;
#define GLIDER_LOAD(i) __m512i a##i = nb > (i) / 4 ? _mm512_loadu_si512((const void *)(lanes + 16 * (i))) : _mm512_setzero_si512();
#define GLIDER_STORE(i) \
  if (nb > (i) / 4) _mm512_storeu_si512((void *)(lanes + 16 * (i)), a##i);
  GLIDER_FOR_SUMS(GLIDER_LOAD)
  for (t = 0; t < l->m; t += 4) {
    const __m512i xb = _mm512_set1_epi32(load_i32(l->x + t));
    const int8_t *c0 = w + (int64_t)l->idx[t] * stride, *c1 = w + (int64_t)l->idx[t + 1] * stride;
    const int8_t *c2 = w + (int64_t)l->idx[t + 2] * stride, *c3 = w + (int64_t)l->idx[t + 3] * stride;
    int u, qq;
    for (u = 0; u < 4; ++u) {
      const char *f = (const char *)(w + (int64_t)l->idx[t + 4 * GLIDER_COLS_AHEAD + u] * stride);
      for (qq = 0; qq < nb; ++qq) _mm_prefetch(f + 64 * qq, _MM_HINT_T0);
    }
    GLIDER_COLS_QUARTER(0, a0, a1, a2, a3)
    GLIDER_COLS_QUARTER(1, a4, a5, a6, a7)
    GLIDER_COLS_QUARTER(2, a8, a9, a10, a11)
    GLIDER_COLS_QUARTER(3, a12, a13, a14, a15)
  }
  GLIDER_FOR_SUMS(GLIDER_STORE)
#undef GLIDER_LOAD
#undef GLIDER_STORE
}
#undef GLIDER_FOR_SUMS
#undef GLIDER_COLS_QUARTER

static void cols_unit(const int8_t *w, int32_t stride, int32_t nb, const cols_list *l, int32_t *lanes) {
  switch (nb) {
    case 1: cols_unit_chunk(w, stride, l, lanes, 1); break;
    case 2: cols_unit_chunk(w, stride, l, lanes, 2); break;
    case 3: cols_unit_chunk(w, stride, l, lanes, 3); break;
    default: cols_unit_chunk(w, stride, l, lanes, 4); break;
  }
}
#elif defined(GLIDER_Q8X86_AVXVNNI)
/* One block of 64 rows at a time (8 accumulators of the 16 registers): per group of 4
 * inputs, two halves of 32 rows, each 4 loads, 8 unpacks and 4 vpdpbusd. */
static void cols_block(const int8_t *w, int32_t stride, const cols_list *l, int32_t *lanes) {
  __m256i a[8];
  int32_t t, h, kk;
  for (h = 0; h < 2; ++h)
    for (kk = 0; kk < 4; ++kk) a[4 * h + kk] = _mm256_loadu_si256((const __m256i *)(lanes + 16 * kk + 8 * h));
  for (t = 0; t < l->m; t += 4) {
    const __m256i xb = _mm256_set1_epi32(load_i32(l->x + t));
    const int8_t *c0 = w + (int64_t)l->idx[t] * stride, *c1 = w + (int64_t)l->idx[t + 1] * stride;
    const int8_t *c2 = w + (int64_t)l->idx[t + 2] * stride, *c3 = w + (int64_t)l->idx[t + 3] * stride;
    int u;
    for (u = 0; u < 4; ++u) _mm_prefetch((const char *)(w + (int64_t)l->idx[t + 4 * GLIDER_COLS_AHEAD + u] * stride), _MM_HINT_T0);
#pragma GCC unroll 2
    for (h = 0; h < 2; ++h) {
      const __m256i A = _mm256_loadu_si256((const __m256i *)(c0 + 32 * h));
      const __m256i B = _mm256_loadu_si256((const __m256i *)(c1 + 32 * h));
      const __m256i C = _mm256_loadu_si256((const __m256i *)(c2 + 32 * h));
      const __m256i D = _mm256_loadu_si256((const __m256i *)(c3 + 32 * h));
      const __m256i ab0 = _mm256_unpacklo_epi8(A, B), ab1 = _mm256_unpackhi_epi8(A, B);
      const __m256i cd0 = _mm256_unpacklo_epi8(C, D), cd1 = _mm256_unpackhi_epi8(C, D);
      a[4 * h] = glider_dpbusd256(a[4 * h], xb, _mm256_unpacklo_epi16(ab0, cd0));
      a[4 * h + 1] = glider_dpbusd256(a[4 * h + 1], xb, _mm256_unpackhi_epi16(ab0, cd0));
      a[4 * h + 2] = glider_dpbusd256(a[4 * h + 2], xb, _mm256_unpacklo_epi16(ab1, cd1));
      a[4 * h + 3] = glider_dpbusd256(a[4 * h + 3], xb, _mm256_unpackhi_epi16(ab1, cd1));
    }
  }
  for (h = 0; h < 2; ++h)
    for (kk = 0; kk < 4; ++kk) _mm256_storeu_si256((__m256i *)(lanes + 16 * kk + 8 * h), a[4 * h + kk]);
}
#elif defined(GLIDER_Q8X86_AVX2)
/* One block of 64 rows at a time: per pair of inputs and 16-row run, both columns' bytes
 * widened to int16 and interleaved, then vpmaddwd against the pair's two inputs. */
static void cols_block(const int8_t *w, int32_t stride, const cols_list *l, int32_t *lanes) {
  __m256i a[8];
  int32_t t, s;
  for (s = 0; s < 8; ++s) a[s] = _mm256_loadu_si256((const __m256i *)(lanes + 8 * s));
  for (t = 0; t < l->m; t += 2) {
    const __m256i xp = _mm256_set1_epi32(l->x[t] | l->x[t + 1] << 16);
    const int8_t *ca = w + (int64_t)l->idx[t] * stride, *cb = w + (int64_t)l->idx[t + 1] * stride;
    _mm_prefetch((const char *)(w + (int64_t)l->idx[t + 4 * GLIDER_COLS_AHEAD] * stride), _MM_HINT_T0);
    _mm_prefetch((const char *)(w + (int64_t)l->idx[t + 4 * GLIDER_COLS_AHEAD + 1] * stride), _MM_HINT_T0);
#pragma GCC unroll 4
    for (s = 0; s < 4; ++s) {
      const __m256i wa = _mm256_cvtepi8_epi16(_mm_loadu_si128((const __m128i *)(ca + 16 * s)));
      const __m256i wb = _mm256_cvtepi8_epi16(_mm_loadu_si128((const __m128i *)(cb + 16 * s)));
      a[2 * s] = _mm256_add_epi32(a[2 * s], _mm256_madd_epi16(_mm256_unpacklo_epi16(wa, wb), xp));
      a[2 * s + 1] = _mm256_add_epi32(a[2 * s + 1], _mm256_madd_epi16(_mm256_unpackhi_epi16(wa, wb), xp));
    }
  }
  for (s = 0; s < 8; ++s) _mm256_storeu_si256((__m256i *)(lanes + 8 * s), a[s]);
}
#else
/* One block of 64 rows at a time, a group's 4 columns per step. */
static void cols_block(const int8_t *w, int32_t stride, const cols_list *l, int32_t *lanes) {
  int32_t t, r;
  for (t = 0; t < l->m; t += 4) {
    const int8_t *c0 = w + (int64_t)l->idx[t] * stride, *c1 = w + (int64_t)l->idx[t + 1] * stride;
    const int8_t *c2 = w + (int64_t)l->idx[t + 2] * stride, *c3 = w + (int64_t)l->idx[t + 3] * stride;
    const int32_t x0 = l->x[t], x1 = l->x[t + 1], x2 = l->x[t + 2], x3 = l->x[t + 3];
    for (r = 0; r < 64; ++r) lanes[r] += x0 * c0[r] + x1 * c1[r] + x2 * c2[r] + x3 * c3[r];
  }
}
#endif

#if !defined(GLIDER_Q8X86_AVX512VNNI)
static void cols_unit(const int8_t *w, int32_t stride, int32_t nb, const cols_list *l, int32_t *lanes) {
  int32_t b;
  for (b = 0; b < nb; ++b) cols_block(w + 64 * b, stride, l, lanes + 64 * b);
}
#endif

/* Unit u of a layer whose passes are split into `pieces` units each: pass u / pieces (its
 * rows, the columns' stride) and a share [b0, b1) of its 64-row blocks. */
typedef struct {
  int32_t pass, stride, b0, b1;
} cols_span;
static cols_span cols_span_of(int32_t np, int32_t pieces, int32_t u) {
  cols_span s;
  s.pass = u / pieces;
  s.stride = cols_pass_rows(np, s.pass);
  s.b0 = s.stride / 64 * (u % pieces) / pieces;
  s.b1 = s.stride / 64 * (u % pieces + 1) / pieces;
  return s;
}

/* Units [u0, u1), GLIDER_COLS_BATCH units per sweep over the input. */
static void cols_units(const uint8_t *in, const int8_t *packed, const int32_t *bc, uint8_t *out_u8, int32_t *out_i32,
                       int32_t k, int32_t n, const glider_q8_requant *q, int32_t pieces, int32_t u0, int32_t u1) {
  const int32_t np = glider_q8x86_dense_cols_np(n);
  cols_list list;
  int32_t lanes[GLIDER_COLS_BATCH][GLIDER_COLS_PASS];
  int32_t first, u, j, r;
  for (first = u0; first < u1; first += GLIDER_COLS_BATCH) {
    const int32_t last = u1 - first < GLIDER_COLS_BATCH ? u1 : first + GLIDER_COLS_BATCH;
    memset(lanes, 0, sizeof lanes);
    for (j = 0; j < k; j += GLIDER_COLS_CHUNK) {
      cols_list_inputs(in, j, k - j < GLIDER_COLS_CHUNK ? k : j + GLIDER_COLS_CHUNK, &list);
      for (u = first; u < last; ++u) {
        const cols_span sp = cols_span_of(np, pieces, u);
        if (sp.b1 > sp.b0)
          cols_unit(packed + (int64_t)sp.pass * GLIDER_COLS_PASS * k + 64 * sp.b0, sp.stride, sp.b1 - sp.b0, &list,
                    lanes[u - first]);
      }
    }
    for (u = first; u < last; ++u) {
      const cols_span sp = cols_span_of(np, pieces, u);
      const int32_t row0 = sp.pass * GLIDER_COLS_PASS + 64 * sp.b0;
      for (r = 0; r < 64 * (sp.b1 - sp.b0) && row0 + r < n; ++r) {
        const int32_t v = glider_q8_requantize(lanes[u - first][cols_lane(r)] + bc[row0 + r], row0 + r, q);
        if (out_u8) {
          out_u8[row0 + r] = (uint8_t)v;
        } else {
          out_i32[row0 + r] = v;
        }
      }
    }
  }
}

/* One thread: every unit in one sweep (the input listed once per batch of units). With
 * OpenMP and several threads, a unit per iteration; passes are split into units of whole
 * blocks when there are more threads than passes. */
static void dense_cols_x86(const uint8_t *in, const int8_t *packed, const int32_t *bc, uint8_t *out_u8, int32_t *out_i32,
                           int32_t k, int32_t n, const glider_q8_requant *q) {
  const int32_t np = glider_q8x86_dense_cols_np(n), passes = (np + GLIDER_COLS_PASS - 1) / GLIDER_COLS_PASS;
  int32_t pieces = 1, u;
  int split = 0;
#if defined(_OPENMP)
  split = omp_get_max_threads() > 1 && !omp_in_parallel() && (int64_t)n * k >= GLIDER_PARALLEL_MIN_WORK;
  if (split && omp_get_max_threads() > passes) {
    pieces = (omp_get_max_threads() + passes - 1) / passes;
    if (pieces > GLIDER_COLS_PASS / 64) pieces = GLIDER_COLS_PASS / 64;
  }
#endif
  if (!split) {
    cols_units(in, packed, bc, out_u8, out_i32, k, n, q, 1, 0, passes);
    return;
  }
  GLIDER_PARALLEL_FOR(u, passes * pieces, (int64_t)n * k,
                      { cols_units(in, packed, bc, out_u8, out_i32, k, n, q, pieces, u, u + 1); })
}

void glider_q8_dense_cols_x86(const uint8_t *in, const int8_t *packed_weight, const int32_t *bias_corrected,
                              uint8_t *out, int32_t k, int32_t n, const glider_q8_requant *q) {
  dense_cols_x86(in, packed_weight, bias_corrected, out, NULL, k, n, q);
}

void glider_q8_dense_cols_i32_x86(const uint8_t *in, const int8_t *packed_weight, const int32_t *bias_corrected,
                                  int32_t *out, int32_t k, int32_t n, const glider_q8_requant *q) {
  dense_cols_x86(in, packed_weight, bias_corrected, NULL, out, k, n, q);
}

/* ---- compressed rows ---- */

/* Byte gathers do not pay on x86 (a 32-bit gather per byte, and its reads would run past
 * the input's end): plain C with four independent partial sums, rows across threads. */
static void dense_csr_x86(const uint8_t *in, const int32_t *row_ptr, const uint16_t *col, const int8_t *val,
                          const int32_t *bias, uint8_t *out_u8, int32_t *out_i32, int32_t n, const glider_q8_requant *q) {
  int32_t i;
  GLIDER_PARALLEL_FOR(i, n, (int64_t)row_ptr[n], {
    const int32_t zp = q->in_zp;
    int32_t s0 = bias[i], s1 = 0, s2 = 0, s3 = 0, j = row_ptr[i], v;
    const int32_t end = row_ptr[i + 1];
    for (; j + 4 <= end; j += 4) {
      s0 += ((int32_t)in[col[j]] - zp) * val[j];
      s1 += ((int32_t)in[col[j + 1]] - zp) * val[j + 1];
      s2 += ((int32_t)in[col[j + 2]] - zp) * val[j + 2];
      s3 += ((int32_t)in[col[j + 3]] - zp) * val[j + 3];
    }
    for (; j < end; ++j) s0 += ((int32_t)in[col[j]] - zp) * val[j];
    v = glider_q8_requantize(s0 + s1 + s2 + s3, i, q);
    if (out_u8) {
      out_u8[i] = (uint8_t)v;
    } else {
      out_i32[i] = v;
    }
  })
}

void glider_q8_dense_csr_x86(const uint8_t *in, const int32_t *row_ptr, const uint16_t *col, const int8_t *val,
                             const int32_t *bias, uint8_t *out, int32_t n, const glider_q8_requant *q) {
  dense_csr_x86(in, row_ptr, col, val, bias, out, NULL, n, q);
}

void glider_q8_dense_csr_i32_x86(const uint8_t *in, const int32_t *row_ptr, const uint16_t *col, const int8_t *val,
                                 const int32_t *bias, int32_t *out, int32_t n, const glider_q8_requant *q) {
  dense_csr_x86(in, row_ptr, col, val, bias, NULL, out, n, q);
}

/* ---- max-pool ---- */

void glider_q8_maxpool2d_hwc_x86(const uint8_t *in, uint8_t *out, const glider_window_params *p) {
  int32_t oy;
  GLIDER_PARALLEL_FOR(oy, p->out_h, (int64_t)p->out_h * p->out_w * p->out_c * p->k_h * p->k_w, {
    int32_t ox, ky, kx, c;
    for (ox = 0; ox < p->out_w; ++ox) {
      uint8_t *o = out + ((int64_t)oy * p->out_w + ox) * p->out_c;
      memset(o, 0, (size_t)p->out_c);
      for (ky = 0; ky < p->k_h; ++ky) {
        const int32_t iy = oy * p->stride_h + ky - p->pad_top;
        if (iy < 0 || iy >= p->in_h) continue;
        for (kx = 0; kx < p->k_w; ++kx) {
          const int32_t ix = ox * p->stride_w + kx - p->pad_left;
          const uint8_t *x;
          if (ix < 0 || ix >= p->in_w) continue;
          x = in + ((int64_t)iy * p->in_w + ix) * p->in_c;
          for (c = 0; c < p->out_c; ++c) o[c] = x[c] > o[c] ? x[c] : o[c];
        }
      }
    }
  })
}
