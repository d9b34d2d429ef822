/* glider runtime: what the host (x86) integer kernels share, internal to them (not a
 * public header): the variant chosen by the compiler's flags, the vpdpbusd helpers, the
 * parallel-for macro, and the dense layouts' pass and chunk arithmetic that the packing
 * and the kernels both use. glider_q8_x86.h is the public interface. */
#ifndef GLIDER_Q8_X86_INTERNAL_H
#define GLIDER_Q8_X86_INTERNAL_H

#include <string.h>

#include "glider_q8_x86.h"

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
static inline int32_t chunk_groups(const dense_pass *d, int32_t c) {
  const int32_t left = (d->k + 3) / 4 - c * GLIDER_Q8X86_DENSE_CHUNK;
  return left < GLIDER_Q8X86_DENSE_CHUNK ? left : GLIDER_Q8X86_DENSE_CHUNK;
}
static inline int64_t chunk_offset(const dense_pass *d, int32_t c, int32_t v) {
  return (int64_t)c * GLIDER_Q8X86_DENSE_CHUNK * d->rows * 4 + (int64_t)v * chunk_groups(d, c) * 64;
}
static inline const int8_t *chunk_vector(const dense_pass *d, int32_t c, int32_t v) { return d->w + chunk_offset(d, c, v); }

/* ---- dense on the column layout: zero inputs skipped ---- */

/* A layer after a ReLU sees about half of its inputs at zero, and a zero input's column
 * adds nothing: the kernels list the nonzero inputs of a chunk of the input (positions and
 * values, in groups of 4), then for each group read its 4 columns and add their products.
 * FC1 of the paper model streams only the columns of its nonzero inputs, 49% of them on
 * the bench's frame (docs/results.md has the figures). The SIMD kernels prefetch the
 * columns GLIDER_COLS_AHEAD groups on: the columns are no sequential stream. */
enum { GLIDER_COLS_PASS = 256, GLIDER_COLS_CHUNK = 2048, GLIDER_COLS_AHEAD = 8, GLIDER_COLS_BATCH = 8 };

static inline int32_t cols_pass_rows(int32_t np, int32_t p) {
  const int32_t left = np - p * GLIDER_COLS_PASS;
  return left < GLIDER_COLS_PASS ? left : GLIDER_COLS_PASS;
}

#endif /* GLIDER_Q8_X86_INTERNAL_H */
