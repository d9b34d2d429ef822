/* The host kernels (glider_q8_x86_*.c) against the reference kernels (glider_q8.c) on random
 * shapes: strides, padding, channel counts that are not multiples of 4, 8 or 16, inputs
 * whose window rows end at the buffer's end, dense tails. Built once per variant
 * (tests/CMakeLists.txt: portable, avx2, avxvnni, avx512vnni, and with OpenMP); every
 * output must be bit-identical. Exit 77 (skipped) when this CPU cannot run the variant. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "glider_q8.h"
#include "glider_q8_x86.h"

#if defined(__AVXVNNI__) && defined(__GNUC__)
#include <cpuid.h>
#endif

static uint64_t rng_state = 0x9E3779B97F4A7C15ULL;

static uint32_t next_u32(void) { /* xorshift64*: a fixed sequence, no libc rand() */
  rng_state ^= rng_state >> 12;
  rng_state ^= rng_state << 25;
  rng_state ^= rng_state >> 27;
  return (uint32_t)((rng_state * 0x2545F4914F6CDD1DULL) >> 32);
}
static int32_t uniform(int32_t lo, int32_t hi) { return lo + (int32_t)(next_u32() % (uint32_t)(hi - lo + 1)); }

static int cpu_can_run(void) {
#if defined(__AVX512VNNI__) && defined(__GNUC__)
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
         __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx512vnni");
#elif defined(__AVXVNNI__) && defined(__GNUC__)
  /* AVX-VNNI is CPUID leaf 7, subleaf 1, EAX bit 4 (clang 14 has no "avxvnni" for
   * __builtin_cpu_supports); the registers it uses are AVX2's */
  unsigned a = 0, b = 0, c = 0, d = 0;
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx2") && __get_cpuid_count(7, 1, &a, &b, &c, &d) && (a >> 4 & 1u);
#elif defined(__AVX2__) && defined(__GNUC__)
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx2");
#else
  return 1;
#endif
}

typedef struct {
  int32_t *mult, *shift;
  glider_q8_requant q;
} requant;

static void make_requant(requant *r, int32_t n, int u8) {
  int32_t i;
  r->mult = malloc(sizeof(int32_t) * (size_t)n);
  r->shift = malloc(sizeof(int32_t) * (size_t)n);
  /* Every other layer has all shifts in [33, 63], multipliers of either sign and any size:
   * the kernels' 32-bit requantisation path (requant16_folded) with its extremes. The others
   * mix shift 0 (no rounding step) and shifts around 32, for the 64-bit path. */
  const int high = uniform(0, 1);
  for (i = 0; i < n; ++i) {
    if (high) {
      r->mult[i] = i % 5 == 0 ? INT32_MAX : i % 5 == 1 ? -INT32_MAX : (int32_t)next_u32();
      r->shift[i] = i % 4 == 0 ? 33 : i % 4 == 1 ? 63 : uniform(33, 63);
    } else {
      r->mult[i] = uniform(1 << 29, (1 << 30) + (1 << 29));
      r->shift[i] = i % 7 == 3 ? 0 : uniform(30, 46); /* shift 0: no rounding step */
    }
  }
  r->q.in_zp = uniform(0, 255);
  r->q.out_zp = u8 ? uniform(0, high ? 255 : 40) : 0;
  r->q.act_min = u8 ? (uniform(0, 1) ? r->q.out_zp : 0) : INT32_MIN;
  r->q.act_max = u8 ? (uniform(0, 3) ? 255 : uniform(r->q.act_min, 255)) : INT32_MAX; /* and a clamp below 255 */
  r->q.multiplier = r->mult;
  r->q.shift = r->shift;
}

static int failures = 0;

static void expect_same(const char *what, int trial, const void *a, const void *b, size_t bytes) {
  if (memcmp(a, b, bytes) != 0) {
    fprintf(stderr, "FAIL %s trial %d (variant %s): outputs differ from the reference kernel\n", what, trial,
            glider_q8x86_variant());
    ++failures;
  }
}

/* wide: rows of 28-140 output pixels, up to 8 x 8 windows and strides of 4, few input
 * channels and at most 32 output channels: conv1-like shapes (the paper's model: RGB, 8 x 8,
 * stride 4, 32 channels, 63 pixels a row), where every row runs many batches across row ends. */
static void test_conv(int trial, int wide) {
  glider_window_params p;
  requant r;
  int32_t kn, i;
  uint8_t *in, *ref, *got;
  int8_t *w, *packed;
  int32_t *bias, *bc;
  /* wide: mostly pixel steps of whole 4-byte words (in_c x stride_w = 4, 8, 12 or 16), where
   * a window row's groups are whole words of the input row */
  static const int32_t steps[][2] = {{3, 4}, {4, 1}, {4, 2}, {4, 3}, {2, 2}, {1, 4}, {8, 1}, {8, 2}, {2, 4}, {3, 1}};
  const int step = uniform(0, 9);
  p.in_c = wide ? steps[step][0] : uniform(1, 9) * (uniform(0, 3) == 0 ? 8 : 1);
  p.out_c = wide ? uniform(1, 32) : uniform(1, 70);
  p.k_h = wide ? uniform(1, 8) : uniform(1, 5);
  p.k_w = wide ? uniform(1, 8) : uniform(1, 5);
  p.stride_h = uniform(1, 3);
  p.stride_w = wide ? steps[step][1] : uniform(1, 3);
  p.pad_top = uniform(0, 1) ? uniform(0, p.k_h - 1) : 0;
  p.pad_left = uniform(0, 1) ? uniform(0, p.k_w - 1) : 0;
  p.in_h = uniform(p.k_h, wide ? 24 : 14);
  /* wide rows: mostly just under a multiple of 32 pixels, a batch short at each row's end */
  p.in_w = wide ? p.k_w + p.stride_w * (uniform(0, 3) ? 32 * uniform(1, 4) - uniform(1, 4) : uniform(27, 139)) +
                      uniform(0, p.stride_w - 1)
                : uniform(p.k_w, 21);
  p.out_h = (p.in_h + p.pad_top + uniform(0, p.pad_top) - p.k_h) / p.stride_h + 1;
  p.out_w = (p.in_w + p.pad_left + uniform(0, p.pad_left) - p.k_w) / p.stride_w + 1;
  kn = p.k_h * p.k_w * p.in_c;
  in = malloc((size_t)p.in_h * p.in_w * p.in_c); /* exactly sized: an over-read shows under ASan */
  w = malloc((size_t)p.out_c * kn);
  packed = malloc((size_t)glider_q8x86_conv_packed_size(p.k_h, p.k_w, p.in_c, p.out_c));
  bias = malloc(sizeof(int32_t) * (size_t)p.out_c);
  bc = malloc(sizeof(int32_t) * (size_t)p.out_c);
  ref = malloc((size_t)p.out_h * p.out_w * p.out_c);
  got = malloc((size_t)p.out_h * p.out_w * p.out_c);
  for (i = 0; i < p.in_h * p.in_w * p.in_c; ++i) in[i] = (uint8_t)uniform(0, 255);
  for (i = 0; i < p.out_c * kn; ++i) w[i] = (int8_t)uniform(-128, 127);
  for (i = 0; i < p.out_c; ++i) bias[i] = uniform(-100000, 100000);
  make_requant(&r, p.out_c, 1);
  if (wide && uniform(0, 3) != 0) /* shifts of the 32-bit requantisation path */
    for (i = 0; i < p.out_c; ++i) r.shift[i] = i % 4 == 1 ? 63 : uniform(33, 63);
  if (wide && uniform(0, 1)) r.q.out_zp = r.q.act_min = 0;
  glider_q8x86_pack_conv(w, p.out_c, p.k_h, p.k_w, p.in_c, packed);
  if (glider_q8x86_correct_bias(w, bias, p.out_c, kn, r.q.in_zp, bc) != 0) {
    fprintf(stderr, "FAIL conv trial %d: correct_bias refused a small layer\n", trial);
    ++failures;
  }
  glider_q8_conv2d_hwc_ref(in, w, bias, ref, &p, &r.q);
  memset(got, 0xAB, (size_t)p.out_h * p.out_w * p.out_c);
  glider_q8_conv2d_hwc_x86(in, packed, bc, got, &p, &r.q);
  expect_same("conv2d", trial, ref, got, (size_t)p.out_h * p.out_w * p.out_c);
  { /* the same window as a max-pool */
    glider_window_params pp = p;
    const size_t bytes = (size_t)p.out_h * p.out_w * p.in_c;
    uint8_t *pref = malloc(bytes), *pgot = malloc(bytes);
    pp.out_c = pp.in_c;
    glider_q8_maxpool2d_hwc_ref(in, pref, &pp);
    glider_q8_maxpool2d_hwc_x86(in, pgot, &pp);
    expect_same("maxpool2d", trial, pref, pgot, bytes);
    free(pref), free(pgot);
  }
  free(in), free(w), free(packed), free(bias), free(bc), free(ref), free(got), free(r.mult), free(r.shift);
}

static void test_dense(int trial) {
  /* n past one pass of 256 rows now and then: 16 vectors, then a shorter pass */
  const int32_t k = uniform(0, 3) == 0 ? uniform(1000, 5000) : uniform(1, 200);
  const int32_t n = uniform(0, 4) == 0 ? uniform(240, 600) : uniform(1, 37);
  requant r, ri;
  int32_t i, *bias = malloc(sizeof(int32_t) * (size_t)n), *bc = malloc(sizeof(int32_t) * (size_t)n);
  int32_t *ref32 = malloc(sizeof(int32_t) * (size_t)n), *got32 = malloc(sizeof(int32_t) * (size_t)n);
  int32_t *row_ptr = malloc(sizeof(int32_t) * (size_t)(n + 1));
  uint16_t *col = malloc(sizeof(uint16_t) * (size_t)n * k);
  uint8_t *in = malloc((size_t)k), *ref = malloc((size_t)n), *got = malloc((size_t)n);
  int8_t *w = malloc((size_t)n * k), *val = malloc((size_t)n * k);
  int8_t *packed = malloc((size_t)glider_q8x86_dense_packed_size(k, n));
  /* the column layout's kernel skips zero inputs: ReLU-like inputs (half zero), none, all */
  const int zeros = uniform(0, 5);
  for (i = 0; i < k; ++i) in[i] = zeros == 5 ? 0 : zeros >= 3 && uniform(0, 1) ? 0 : (uint8_t)uniform(0, 255);
  for (i = 0; i < n * k; ++i) w[i] = uniform(0, 2) == 0 ? 0 : (int8_t)uniform(-128, 127);
  for (i = 0; i < n; ++i) bias[i] = uniform(-100000, 100000);
  make_requant(&r, n, 1);
  make_requant(&ri, n, 0);
  ri.q.in_zp = r.q.in_zp;
  if (glider_q8x86_correct_bias(w, bias, n, k, r.q.in_zp, bc) != 0) {
    fprintf(stderr, "FAIL dense trial %d: correct_bias refused k=%d\n", trial, k);
    ++failures;
  }
  glider_q8x86_pack_dense(w, n, k, packed);
  glider_q8_dense_ref(in, w, bias, ref, k, n, &r.q);
  glider_q8_dense_x86(in, packed, bc, got, k, n, &r.q);
  expect_same("dense", trial, ref, got, (size_t)n);
  glider_q8_dense_i32_ref(in, w, bias, ref32, k, n, &ri.q);
  glider_q8_dense_i32_x86(in, packed, bc, got32, k, n, &ri.q);
  expect_same("dense_i32", trial, ref32, got32, sizeof(int32_t) * (size_t)n);
  { /* the same weights in the column layout */
    int8_t *cols = malloc((size_t)glider_q8x86_dense_cols_packed_size(k, n));
    glider_q8x86_pack_dense_cols(w, n, k, cols);
    memset(got, 0xAB, (size_t)n);
    glider_q8_dense_cols_x86(in, cols, bc, got, k, n, &r.q);
    expect_same("dense_cols", trial, ref, got, (size_t)n);
    memset(got32, 0xAB, sizeof(int32_t) * (size_t)n);
    glider_q8_dense_cols_i32_x86(in, cols, bc, got32, k, n, &ri.q);
    expect_same("dense_cols_i32", trial, ref32, got32, sizeof(int32_t) * (size_t)n);
    free(cols);
  }
  if (k <= 65535) { /* the same weights as compressed rows */
    int32_t nnz = 0, j;
    for (i = 0; i < n; ++i) {
      row_ptr[i] = nnz;
      for (j = 0; j < k; ++j) {
        if (w[i * k + j] != 0) col[nnz] = (uint16_t)j, val[nnz++] = w[i * k + j];
      }
    }
    row_ptr[n] = nnz;
    glider_q8_dense_csr_x86(in, row_ptr, col, val, bias, got, n, &r.q);
    expect_same("dense_csr", trial, ref, got, (size_t)n);
    glider_q8_dense_csr_i32_x86(in, row_ptr, col, val, bias, got32, n, &ri.q);
    expect_same("dense_csr_i32", trial, ref32, got32, sizeof(int32_t) * (size_t)n);
  }
  free(bias), free(bc), free(ref32), free(got32), free(row_ptr), free(col), free(in), free(ref), free(got), free(w),
      free(val), free(packed), free(r.mult), free(r.shift), free(ri.mult), free(ri.shift);
}

/* A layer whose partial sums could leave int32 must be refused, not wrapped. */
static void test_overflow_guard(void) {
  enum { K = 70000 };
  static int8_t w[K];
  int32_t bias = 0, bc;
  memset(w, 127, sizeof w);
  if (glider_q8x86_correct_bias(w, &bias, 1, K, 0, &bc) != -1) {
    fprintf(stderr, "FAIL overflow guard: 255 * 127 * %d accepted\n", K);
    ++failures;
  }
}

int main(void) {
  int trial;
  if (!cpu_can_run()) {
    printf("skipped: this CPU cannot run the %s variant\n", glider_q8x86_variant());
    return 77;
  }
  for (trial = 0; trial < 400; ++trial) test_conv(trial, 0);
  for (trial = 400; trial < 600; ++trial) test_conv(trial, 1);
  for (trial = 0; trial < 300; ++trial) test_dense(trial);
  test_overflow_guard();
  printf("%s: %s (600 conv + max-pool, 300 dense + column + compressed-row shapes)\n", glider_q8x86_variant(),
         failures ? "FAILED" : "bit-exact with the reference kernels");
  return failures ? 1 : 0;
}
