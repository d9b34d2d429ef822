/* This CPU's limits for batch-1 int8 inference, one thread (bench/x86/run.sh):
 *
 *   roofline peak                 int8 multiply-accumulates per second: 16 independent
 *                                 accumulator chains of vpdpbusd (AVX-512 VNNI, 64 MACs each),
 *                                 12 of the 256-bit vpdpbusd (AVX-VNNI, 32), or vpmaddwd
 *                                 (AVX2, 16), or scalar C, as compiled;
 *   roofline bandwidth BYTES      read bandwidth over a BYTES working set, read again and
 *                                 again as repeated inferences read their weights, in the
 *                                 fastest of five orders: the best pass and the median one.
 *
 * Prints one JSON line. Build with -O3 and the same -m flags as the code it bounds. */
#define _DEFAULT_SOURCE /* madvise */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#if defined(__linux__)
#include <sys/mman.h>
#endif

#if defined(__AVX512F__) || defined(__AVX2__)
#include <immintrin.h>
#endif

static double now_s(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec + t.tv_nsec * 1e-9;
}

/* The best of 7 timings of `iters` rounds; returns MACs per second. */
static double peak(void) {
  const int64_t iters = 20000000;
  double best = 0;
  int rep;
  for (rep = 0; rep < 7; ++rep) {
    int64_t i;
    int32_t sink;
    double t0, t;
#if defined(__AVX512VNNI__) && defined(__AVX512F__)
    __m512i a[16];
    const __m512i x = _mm512_set1_epi8(3), w = _mm512_set1_epi8(-2);
    int j;
    for (j = 0; j < 16; ++j) a[j] = _mm512_set1_epi32(j);
    t0 = now_s();
    for (i = 0; i < iters; ++i) {
      for (j = 0; j < 16; ++j) a[j] = _mm512_dpbusd_epi32(a[j], x, w);
      __asm__ volatile("" : "+v"(a[0]), "+v"(a[1]), "+v"(a[2]), "+v"(a[3]), "+v"(a[4]), "+v"(a[5]), "+v"(a[6]), "+v"(a[7]));
    }
    t = now_s() - t0;
    for (j = 1; j < 16; ++j) a[0] = _mm512_add_epi32(a[0], a[j]);
    sink = _mm512_reduce_add_epi32(a[0]);
    if (best < 16.0 * 64 * iters / t) best = 16.0 * 64 * iters / t;
#elif defined(__AVXVNNI__) && defined(__AVX2__)
    __m256i a[12];
    const __m256i x = _mm256_set1_epi8(3), w = _mm256_set1_epi8(-2);
    int j;
    for (j = 0; j < 12; ++j) a[j] = _mm256_set1_epi32(j);
    t0 = now_s();
    for (i = 0; i < iters; ++i) {
      for (j = 0; j < 12; ++j) a[j] = _mm256_dpbusd_avx_epi32(a[j], x, w);
      __asm__ volatile("" : "+x"(a[0]), "+x"(a[1]), "+x"(a[2]), "+x"(a[3]), "+x"(a[4]), "+x"(a[5]));
    }
    t = now_s() - t0;
    for (j = 1; j < 12; ++j) a[0] = _mm256_add_epi32(a[0], a[j]);
    sink = _mm256_extract_epi32(a[0], 0);
    if (best < 12.0 * 32 * iters / t) best = 12.0 * 32 * iters / t;
#elif defined(__AVX2__)
    __m256i a[12];
    const __m256i x = _mm256_set1_epi16(3), w = _mm256_set1_epi16(-2);
    int j;
    for (j = 0; j < 12; ++j) a[j] = _mm256_set1_epi32(j);
    t0 = now_s();
    for (i = 0; i < iters; ++i) {
      for (j = 0; j < 12; ++j) a[j] = _mm256_add_epi32(a[j], _mm256_madd_epi16(x, w));
      __asm__ volatile("" : "+x"(a[0]), "+x"(a[1]), "+x"(a[2]), "+x"(a[3]), "+x"(a[4]), "+x"(a[5]));
    }
    t = now_s() - t0;
    for (j = 1; j < 12; ++j) a[0] = _mm256_add_epi32(a[0], a[j]);
    sink = _mm256_extract_epi32(a[0], 0);
    if (best < 12.0 * 16 * iters / t) best = 12.0 * 16 * iters / t;
#else
    volatile int32_t s[8] = {0};
    int32_t acc[8] = {0};
    int j;
    t0 = now_s();
    for (i = 0; i < iters; ++i)
      for (j = 0; j < 8; ++j) acc[j] += (int32_t)(uint8_t)(i + j) * (int8_t)(j - 3);
    t = now_s() - t0;
    for (j = 0; j < 8; ++j) s[j] = acc[j];
    sink = s[0];
    if (best < 8.0 * iters / t) best = 8.0 * iters / t;
#endif
    if (sink == 42) fprintf(stderr, " ");
  }
  return best;
}

static int by_time(const void *a, const void *b) {
  const double x = *(const double *)a, y = *(const double *)b;
  return x < y ? -1 : x > y;
}

/* One read of buf[0, bytes) in one of kPatterns orders, into sums the compiler must keep.
 * No one order is this machine's fastest: in one minute 8 interleaved streams read 10%
 * faster than one, in another 2 did, and the dense kernel's own order (16 runs of 512 bytes
 * in each 8 KB block, a line of each in turn) beat a plain sequential read by 3-8%
 * (docs/results.md). The bound takes the best of them. */
enum { kPatterns = 5 };
static const char *const kPatternNames[kPatterns] = {"sequential", "2 streams", "4 streams", "8 streams",
                                                    "8 KB blocks, 16 runs"};
static int pattern_fits(int pattern, size_t bytes) {
#if defined(__AVX512F__)
  return pattern == 0 || bytes >= (64u << 10);
#else
  (void)bytes;
  return pattern == 0; /* the scalar read has one order */
#endif
}
static void read_pattern(const uint8_t *buf, size_t bytes, int pattern) {
#if defined(__AVX512F__)
  __m512i s0 = _mm512_setzero_si512(), s1 = s0, s2 = s0, s3 = s0;
#define GLIDER_READ4(b, step)                                                  \
  s0 = _mm512_add_epi64(s0, _mm512_load_si512((const void *)(b)));             \
  s1 = _mm512_add_epi64(s1, _mm512_load_si512((const void *)((b) + (step))));  \
  s2 = _mm512_add_epi64(s2, _mm512_load_si512((const void *)((b) + 2 * (step)))); \
  s3 = _mm512_add_epi64(s3, _mm512_load_si512((const void *)((b) + 3 * (step))));
  size_t i, c;
  if (pattern == 0) {
    for (i = 0; i + 256 <= bytes; i += 256) { GLIDER_READ4(buf + i, 64) }
  } else if (pattern <= 3) { /* 2, 4 or 8 parts read side by side, 256 bytes of each in turn */
    const size_t streams = (size_t)1 << pattern, part = bytes / streams / 256 * 256;
    size_t k;
    for (i = 0; i < part; i += 256)
      for (k = 0; k < streams; ++k) { GLIDER_READ4(buf + k * part + i, 64) }
    for (i = streams * part; i + 256 <= bytes; i += 256) { GLIDER_READ4(buf + i, 64) } /* the rest */
  } else {
    int g, v;
    for (c = 0; c + 8192 <= bytes; c += 8192)
      for (g = 0; g < 8; ++g)
        for (v = 0; v < 16; v += 4) { GLIDER_READ4(buf + c + 64 * g + 512 * v, 512) }
    for (i = c; i + 256 <= bytes; i += 256) { GLIDER_READ4(buf + i, 64) }
  }
#undef GLIDER_READ4
  __asm__ volatile("" : : "v"(s0), "v"(s1), "v"(s2), "v"(s3));
#else
  uint64_t s0 = 0, s1 = 0, w0, w1;
  size_t i;
  (void)pattern;
  for (i = 0; i + 16 <= bytes; i += 16) {
    memcpy(&w0, buf + i, 8);
    memcpy(&w1, buf + i + 8, 8);
    s0 += w0;
    s1 += w1;
  }
  __asm__ volatile("" : : "r"(s0), "r"(s1));
#endif
}

/* Bytes per second reading `bytes` (a multiple of 256) over enough passes of each pattern,
 * the patterns in turn so that each meets the same minutes: per pattern, the best pass in
 * best[] and the median one in median[] (0 for a pattern that does not fit). This
 * machine's bandwidth drifts by 10-20% between minutes (other tenants share its L3 and
 * memory), so the best pass is the machine's own limit and the median the one a median
 * latency meets. Returns 0, or -1 without memory. */
static int bandwidth(size_t bytes, double best[kPatterns], double median[kPatterns]) {
  uint8_t *buf = NULL;
  enum { kMaxPasses = 4096 };
  static double secs[kPatterns][kMaxPasses];
  const double want = 2e9 / (double)bytes + 3;
  const int passes = want < kMaxPasses ? (int)want : kMaxPasses;
  int rep, pattern;
  /* 2 MiB pages where Linux has them, as glider's emitted code asks for its weights:
   * the bound is the best this machine reads at. */
  if (posix_memalign((void **)&buf, 2u << 20, bytes) != 0) return -1;
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  (void)madvise(buf, bytes / (2u << 20) * (2u << 20), MADV_HUGEPAGE);
#endif
  memset(buf, 1, bytes);
  for (rep = 0; rep < passes; ++rep) {
    for (pattern = 0; pattern < kPatterns; ++pattern) {
      double t0;
      if (!pattern_fits(pattern, bytes)) continue;
      t0 = now_s();
      read_pattern(buf, bytes, pattern);
      secs[pattern][rep] = now_s() - t0;
    }
  }
  free(buf);
  for (pattern = 0; pattern < kPatterns; ++pattern) {
    best[pattern] = median[pattern] = 0;
    if (!pattern_fits(pattern, bytes)) continue;
    qsort(secs[pattern], (size_t)passes, sizeof secs[pattern][0], by_time);
    best[pattern] = bytes / secs[pattern][0];
    median[pattern] = bytes / secs[pattern][passes / 2];
  }
  return 0;
}

int main(int argc, char **argv) {
  if (argc == 2 && strcmp(argv[1], "peak") == 0) {
    printf("{\"int8_macs_per_s\": %.6g}\n", peak());
    return 0;
  }
  if (argc == 3 && strcmp(argv[1], "bandwidth") == 0) {
    const long long bytes = atoll(argv[2]);
    if (bytes < 4096 || bytes > (1LL << 34)) {
      fprintf(stderr, "bandwidth: BYTES must be 4096 .. 2^34\n");
      return 2;
    }
    double best[kPatterns], median[kPatterns];
    int b = 0, m = 0, pattern;
    if (bandwidth((size_t)(bytes / 256 * 256), best, median) != 0) {
      fprintf(stderr, "bandwidth: cannot allocate %lld bytes\n", bytes);
      return 1;
    }
    for (pattern = 1; pattern < kPatterns; ++pattern) { /* the bound: the fastest order */
      if (best[pattern] > best[b]) b = pattern;
      if (median[pattern] > median[m]) m = pattern;
    }
    printf("{\"bytes\": %lld, \"bytes_per_s\": %.6g, \"median_bytes_per_s\": %.6g, \"best_pattern\": \"%s\", "
           "\"median_pattern\": \"%s\", \"orders\": [",
           bytes, best[b], median[m], kPatternNames[b], kPatternNames[m]);
    for (pattern = 0; pattern < kPatterns; ++pattern) {
      if (best[pattern] <= 0) continue;
      printf("%s{\"order\": \"%s\", \"bytes_per_s\": %.6g, \"median_bytes_per_s\": %.6g}", pattern ? ", " : "",
             kPatternNames[pattern], best[pattern], median[pattern]);
    }
    printf("]}\n");
    return 0;
  }
  fprintf(stderr, "usage: %s peak | bandwidth BYTES\n", argv[0]);
  return 2;
}
