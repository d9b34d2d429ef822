/* glider runtime: host (x86) int8 dense layers on the row layout, every variant
 * (glider_q8_x86.h). */
#include "glider_q8_x86_internal.h"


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
