/* Can one core hide a dense layer's weight stream behind a conv layer's products?
 * (docs/results.md, "Overlapping FC1 with the convolutions, one core")
 *
 *   overlap [MB]
 *
 * A stream of MB megabytes of int8 weights (default 18: the paper model's FC1) is read
 * through vpdpbusd in pieces; before each piece runs a block of register-only vpdpbusd
 * products, 12 independent chains, whose second operand comes from a small weight set read
 * in turn, as a conv kernel reads its filter from L1 (set 0: from a register). The products
 * per byte of stream are fixed, so that alone the two take about as long. For each piece
 * size and weight set it prints the best of 15 passes over the stream of:
 *
 *   products    the products alone;
 *   stream      the stream alone;
 *   mixed       the two interleaved, piece by piece;
 *   mixed+pf    the same with the next piece prefetched (prefetcht1), spread over the
 *               products' rounds;
 *
 * and mixed / max(products, stream): 1.00 is a perfect overlap, about 2 is none.
 * AVX-512 VNNI only; build: cc -std=c99 -O2 -march=native overlap.c -o overlap (or the
 * project's build: build/bin/glider_bench_overlap). */
#define _POSIX_C_SOURCE 200112L /* posix_memalign */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#if defined(__AVX512F__) && defined(__AVX512VNNI__)
#include <immintrin.h>

static double now_ms(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec * 1e3 + t.tv_nsec * 1e-6;
}

enum { ROUNDS_PER_KB = 12, MAX_SET = 48 * 1024 };
static int8_t filter[MAX_SET] __attribute__((aligned(64)));

/* `rounds` rounds of 12 products; each round's weights are the next 64 bytes of the filter
 * set (set_bytes > 0) or a constant. Each round prefetches the next `per_round` lines of
 * [pf, pf_end) (pf NULL: none). */
__attribute__((noinline)) static __m512i products(int rounds, int set_bytes, const int8_t *pf, const int8_t *pf_end,
                                                  int per_round) {
  static int at;
  const __m512i x = _mm512_set1_epi32(0x01010101), w0 = _mm512_set1_epi32(0x01020304);
  __m512i a0 = x, a1 = x, a2 = x, a3 = x, a4 = x, a5 = x, a6 = x, a7 = x, a8 = x, a9 = x, a10 = x, a11 = x;
  int i;
  for (i = 0; i < rounds; ++i) {
    __m512i w = w0;
    if (set_bytes > 0) {
      w = _mm512_load_si512((const void *)(filter + at));
      at = at + 64 < set_bytes ? at + 64 : 0;
    }
    if (pf) {
      int k;
      for (k = 0; k < per_round && pf < pf_end; ++k, pf += 64) _mm_prefetch((const char *)pf, _MM_HINT_T1);
    }
    a0 = _mm512_dpbusd_epi32(a0, x, w), a1 = _mm512_dpbusd_epi32(a1, x, w), a2 = _mm512_dpbusd_epi32(a2, x, w);
    a3 = _mm512_dpbusd_epi32(a3, x, w), a4 = _mm512_dpbusd_epi32(a4, x, w), a5 = _mm512_dpbusd_epi32(a5, x, w);
    a6 = _mm512_dpbusd_epi32(a6, x, w), a7 = _mm512_dpbusd_epi32(a7, x, w), a8 = _mm512_dpbusd_epi32(a8, x, w);
    a9 = _mm512_dpbusd_epi32(a9, x, w), a10 = _mm512_dpbusd_epi32(a10, x, w), a11 = _mm512_dpbusd_epi32(a11, x, w);
  }
  a0 = _mm512_add_epi32(_mm512_add_epi32(_mm512_add_epi32(a0, a1), _mm512_add_epi32(a2, a3)),
                        _mm512_add_epi32(_mm512_add_epi32(a4, a5), _mm512_add_epi32(a6, a7)));
  return _mm512_add_epi32(a0, _mm512_add_epi32(_mm512_add_epi32(a8, a9), _mm512_add_epi32(a10, a11)));
}

/* One piece of the stream through vpdpbusd, four chains. */
__attribute__((noinline)) static __m512i stream(const int8_t *w, size_t bytes) {
  const __m512i x = _mm512_set1_epi32(0x01010101);
  __m512i a0 = x, a1 = x, a2 = x, a3 = x;
  size_t i;
  for (i = 0; i < bytes; i += 256) {
    a0 = _mm512_dpbusd_epi32(a0, x, _mm512_load_si512((const void *)(w + i)));
    a1 = _mm512_dpbusd_epi32(a1, x, _mm512_load_si512((const void *)(w + i + 64)));
    a2 = _mm512_dpbusd_epi32(a2, x, _mm512_load_si512((const void *)(w + i + 128)));
    a3 = _mm512_dpbusd_epi32(a3, x, _mm512_load_si512((const void *)(w + i + 192)));
  }
  return _mm512_add_epi32(_mm512_add_epi32(a0, a1), _mm512_add_epi32(a2, a3));
}

enum { PRODUCTS = 1, STREAM = 2, PREFETCH = 4 };

/* The best of 15 passes over the stream, pieces of `piece` bytes, in milliseconds. */
static double pass_ms(const int8_t *weights, size_t bytes, size_t piece, int set_bytes, int what, int32_t *sink) {
  const int rounds = (int)(piece / 1024 * ROUNDS_PER_KB), lines = (int)(piece / 64);
  const int per_round = (lines + rounds - 1) / rounds;
  double best = 1e30;
  int rep;
  for (rep = 0; rep < 15; ++rep) {
    __m512i acc = _mm512_setzero_si512();
    const double t0 = now_ms();
    size_t at;
    int32_t lanes[16];
    for (at = 0; at + piece <= bytes; at += piece) { /* products first, then their piece */
      const int8_t *next = weights + (at + piece < bytes ? at + piece : 0);
      if (what & PRODUCTS)
        acc = _mm512_add_epi32(acc, products(rounds, set_bytes, what & PREFETCH ? next : NULL, next + piece, per_round));
      if (what & STREAM) acc = _mm512_add_epi32(acc, stream(weights + at, piece));
    }
    const double t = now_ms() - t0;
    if (t < best) best = t;
    _mm512_storeu_si512((void *)lanes, acc);
    *sink += lanes[0];
  }
  return best;
}

static volatile int32_t kept; /* the sums, so that the compiler keeps the work */

int main(int argc, char **argv) {
  const double mb = argc > 1 ? atof(argv[1]) : 18.0;
  static const size_t pieces[] = {1024, 4096, 16384};
  static const int sets[] = {0, 16384, 32768, 40960};
  int8_t *weights = NULL;
  int32_t sink = 0;
  size_t bytes, i, j;
#if defined(__GNUC__)
  if (!__builtin_cpu_supports("avx512vnni")) {
    fprintf(stderr, "overlap: this CPU has no AVX-512 VNNI\n");
    return 77;
  }
#endif
  if (!(mb >= 0.0625 && mb <= 4096)) {
    fprintf(stderr, "overlap: the stream's size in MB must lie in [0.0625, 4096], not '%s'\n", argv[1]);
    return 2;
  }
  bytes = (size_t)(mb * 1048576.0) / 65536 * 65536; /* whole pieces of every size */
  if (posix_memalign((void **)&weights, 4096, bytes) != 0) {
    fprintf(stderr, "overlap: cannot allocate %.1f MB\n", bytes / 1048576.0);
    return 2;
  }
  memset(weights, 1, bytes);
  memset(filter, 2, sizeof filter);
  printf("stream %.1f MB; best of 15 passes, ms\n", bytes / 1048576.0);
  printf("%8s %10s %9s %8s %8s %9s %16s\n", "piece B", "filter B", "products", "stream", "mixed", "mixed+pf",
         "mixed / max");
  for (i = 0; i < sizeof pieces / sizeof pieces[0]; ++i) {
    for (j = 0; j < sizeof sets / sizeof sets[0]; ++j) {
      const double p = pass_ms(weights, bytes, pieces[i], sets[j], PRODUCTS, &sink);
      const double s = pass_ms(weights, bytes, pieces[i], sets[j], STREAM, &sink);
      const double m = pass_ms(weights, bytes, pieces[i], sets[j], PRODUCTS | STREAM, &sink);
      const double f = pass_ms(weights, bytes, pieces[i], sets[j], PRODUCTS | STREAM | PREFETCH, &sink);
      printf("%8zu %10d %9.3f %8.3f %8.3f %9.3f %16.2f\n", pieces[i], sets[j], p, s, m, f, m / (p > s ? p : s));
    }
  }
  free(weights);
  kept = sink;
  return 0;
}
#else
int main(void) {
  fprintf(stderr, "overlap: needs AVX-512 VNNI (build with -march=native on a CPU that has it)\n");
  return 77;
}
#endif
