/* glider runtime: host (x86) int8 dense layers on the column layout, zero inputs skipped,
 * every variant (glider_q8_x86.h). */
#include "glider_q8_x86_internal.h"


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
