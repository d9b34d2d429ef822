/* bench/gap8/kernel_bench.c: cycles of glider's GAP8 kernels (runtime/gap8/glider_gap8_q8.h)
 * on one cluster core, over the shapes the cost model's formulas must cover; cycles of a
 * fork on all cores, and of cluster DMA transfers. Prints one line per case:
 *
 *   bench conv KH KW CIN PIXELS CHANNELS CYCLES
 *   bench conv_portable KH KW CIN PIXELS CHANNELS CYCLES   (the fallback, glider_q8_conv2d_hwc_part)
 *   bench dense ROWS K FIRST LAST CYCLES
 *   bench csr ROWS NONZEROS_PER_ROW CYCLES   (a pruned dense tile, glider_q8_dense_csr_tile)
 *   bench pool KH KW PIXELS CHANNELS CYCLES
 *   bench fork CORES CYCLES
 *   bench dma BYTES LINES CYCLES          (L2 -> L1, LINES rows of BYTES / LINES bytes)
 *
 * bench/gap8/fit.py fits the constants of runtime/gap8/glider_gap8_model.h to these lines.
 * Builds against PMSIS (the GAP SDK, or a PMSIS layer over another PULP runtime for GVSoC)
 * with the kernels' sources; each case runs twice and the second (warm) run is printed.
 * Every kernel's output is compared with the portable reference kernel once, so a wrong
 * SIMD path cannot go unnoticed. */
#include <stdio.h>
#include <string.h>

#include "glider_gap8_q8.h"
#include "glider_q8.h"
#include "pmsis.h"

#define CORES 8

PI_L1 static uint8_t in_l1[12288];
PI_L1 static int8_t w_l1[16384];
PI_L1 static int32_t bias_l1[64], mult_l1[64], shift_l1[64], acc_l1[64];
PI_L1 static uint8_t out_l1[2048];
PI_L1 static uint8_t col_l1[2 * 1024];
static uint8_t ref_out[2048];
PI_L2 static uint8_t l2_buf[16384]; /* 2-D cases span twice their bytes */

static int failures;
static unsigned int seed = 12345u;
static unsigned int rnd(void) {
  seed = seed * 1103515245u + 12345u;
  return seed >> 8;
}

static unsigned int now(void) { return pi_perf_read(PI_PERF_CYCLES); }

static void fill(void) {
  int i;
  for (i = 0; i < (int)sizeof in_l1; ++i) in_l1[i] = (uint8_t)rnd();
  for (i = 0; i < (int)sizeof w_l1; ++i) w_l1[i] = (int8_t)rnd();
  for (i = 0; i < 64; ++i) {
    bias_l1[i] = (int32_t)(rnd() % 20000) - 10000;
    mult_l1[i] = (int32_t)(0x40000000u + rnd() % 0x3fffffffu);
    shift_l1[i] = 40;
  }
}

static glider_q8_requant requant(void) {
  glider_q8_requant q;
  q.in_zp = 3;
  q.out_zp = 7;
  q.act_min = 7;
  q.act_max = 255;
  q.multiplier = mult_l1;
  q.shift = shift_l1;
  return q;
}

/* One output row of `pixels` non-overlapping windows: stride = window. */
static glider_window_params window(int kh, int kw, int cin, int pixels, int channels) {
  glider_window_params p;
  p.in_h = kh;
  p.in_w = kw * pixels;
  p.in_c = cin;
  p.out_h = 1;
  p.out_w = pixels;
  p.out_c = channels;
  p.k_h = kh;
  p.k_w = kw;
  p.stride_h = kh;
  p.stride_w = kw;
  p.pad_top = 0;
  p.pad_left = 0;
  return p;
}

static void conv_case(int kh, int kw, int cin, int pixels, int channels) {
  const glider_window_params p = window(kh, kw, cin, pixels, channels);
  const glider_q8_requant q = requant();
  unsigned int t = 0;
  int run;
  for (run = 0; run < 2; ++run) {
    const unsigned int t0 = now();
    glider_gap8_conv_hwc(in_l1, w_l1, bias_l1, out_l1, &p, &q, 0, pixels, 0, channels, col_l1);
    t = now() - t0;
  }
  /* The reference with the uncorrected bias: correct a copy for the kernel above. */
  {
    int32_t corrected[64];
    int c;
    const int k = kh * kw * cin;
    for (c = 0; c < channels; ++c) corrected[c] = glider_gap8_correct_bias(bias_l1[c], w_l1 + c * k, k, q.in_zp);
    glider_q8_conv2d_hwc_ref(in_l1, w_l1, bias_l1, ref_out, &p, &q);
    glider_gap8_conv_hwc(in_l1, w_l1, corrected, out_l1, &p, &q, 0, pixels, 0, channels, col_l1);
    if (memcmp(ref_out, out_l1, (size_t)(pixels * channels)) != 0) {
      printf("FAIL conv %d %d %d %d %d: differs from the reference\n", kh, kw, cin, pixels, channels);
      ++failures;
    }
  }
  printf("bench conv %d %d %d %d %d %u\n", kh, kw, cin, pixels, channels, t);
}

static void conv_portable_case(int kh, int kw, int cin, int pixels, int channels) {
  const glider_window_params p = window(kh, kw, cin, pixels, channels);
  const glider_q8_requant q = requant();
  unsigned int t = 0;
  int run;
  for (run = 0; run < 2; ++run) {
    const unsigned int t0 = now();
    glider_q8_conv2d_hwc_part(in_l1, w_l1, bias_l1, out_l1, &p, &q, 0, 1, 0, channels);
    t = now() - t0;
  }
  printf("bench conv_portable %d %d %d %d %d %u\n", kh, kw, cin, pixels, channels, t);
}

static void dense_case(int rows, int k, int first, int last) {
  const glider_q8_requant q = requant();
  unsigned int t = 0;
  int run;
  for (run = 0; run < 2; ++run) {
    const int chunked = !(first && last);
    unsigned int t0;
    t0 = now();
    glider_gap8_dense(in_l1, w_l1, first ? bias_l1 : NULL, chunked ? acc_l1 : NULL, last ? out_l1 : NULL, NULL, k, 0,
                      rows, &q);
    t = now() - t0;
  }
  if (first && last) {
    int32_t corrected[64];
    int c;
    for (c = 0; c < rows; ++c) corrected[c] = glider_gap8_correct_bias(bias_l1[c], w_l1 + c * k, k, q.in_zp);
    glider_q8_dense_ref(in_l1, w_l1, bias_l1, ref_out, k, rows, &q);
    glider_gap8_dense(in_l1, w_l1, corrected, NULL, out_l1, NULL, k, 0, rows, &q);
    if (memcmp(ref_out, out_l1, (size_t)rows) != 0) {
      printf("FAIL dense %d %d: differs from the reference\n", rows, k);
      ++failures;
    }
  }
  printf("bench dense %d %d %d %d %u\n", rows, k, first, last, t);
}

PI_L1 static uint16_t csr_ptr[65], csr_col[4096];

static void csr_case(int rows, int per_row) {
  const glider_q8_requant q = requant();
  unsigned int t = 0;
  int run, r, j;
  for (r = 0; r <= rows; ++r) csr_ptr[r] = (uint16_t)(r * per_row);
  for (j = 0; j < rows * per_row; ++j) csr_col[j] = (uint16_t)((j * 37) % 1024); /* scattered columns */
  for (run = 0; run < 2; ++run) {
    const unsigned int t0 = now();
    glider_q8_dense_csr_tile(in_l1, csr_ptr, csr_col, w_l1, bias_l1, out_l1, NULL, 0, rows, &q);
    t = now() - t0;
  }
  printf("bench csr %d %d %u\n", rows, per_row, t);
}

static void pool_case(int kh, int kw, int pixels, int channels) {
  const glider_window_params p = window(kh, kw, channels, pixels, channels);
  unsigned int t = 0;
  int run;
  for (run = 0; run < 2; ++run) {
    const unsigned int t0 = now();
    glider_gap8_maxpool_hwc(in_l1, out_l1, &p, 0, pixels, 0, channels);
    t = now() - t0;
  }
  glider_q8_maxpool2d_hwc_ref(in_l1, ref_out, &p);
  if (memcmp(ref_out, out_l1, (size_t)(pixels * channels)) != 0) {
    printf("FAIL pool %d %d %d %d: differs from the reference\n", kh, kw, pixels, channels);
    ++failures;
  }
  printf("bench pool %d %d %d %d %u\n", kh, kw, pixels, channels, t);
}

static void empty_worker(void *arg) {
  (void)arg;
  pi_cl_team_barrier();
}

static void fork_case(int cores) {
  unsigned int t = 0;
  int run;
  for (run = 0; run < 3; ++run) {
    const unsigned int t0 = now();
    pi_cl_team_fork(cores, empty_worker, NULL);
    t = now() - t0;
  }
  printf("bench fork %d %u\n", cores, t);
}

static void dma_case(int bytes, int lines) {
  pi_cl_dma_cmd_t cmd;
  unsigned int t = 0;
  int run;
  for (run = 0; run < 2; ++run) {
    const unsigned int t0 = now();
    if (lines == 1) {
      pi_cl_dma_cmd((uint32_t)l2_buf, (uint32_t)in_l1, (uint32_t)bytes, PI_CL_DMA_DIR_EXT2LOC, &cmd);
    } else {
      /* rows of bytes / lines, 2 x that apart in L2 */
      pi_cl_dma_cmd_2d((uint32_t)l2_buf, (uint32_t)in_l1, (uint32_t)bytes, (uint32_t)(2 * bytes / lines),
                       (uint32_t)(bytes / lines), PI_CL_DMA_DIR_EXT2LOC, &cmd);
    }
    pi_cl_dma_cmd_wait(&cmd);
    t = now() - t0;
  }
  printf("bench dma %d %d %u\n", bytes, lines, t);
}

static void cluster_entry(void *arg) {
  static const int conv_shapes[][3] = {{1, 1, 16}, {1, 1, 64}, {2, 2, 3}, {3, 3, 3}, {8, 8, 3}, {4, 4, 32},
                                       {3, 3, 64}, {3, 3, 16}, {5, 5, 2}, {2, 2, 16}};
  static const int pixel_counts[] = {1, 2, 3, 6};
  static const int channel_counts[] = {1, 3, 4, 8, 13};
  static const int dense_rows[] = {1, 3, 4, 8, 13, 16};
  static const int dense_k[] = {4, 16, 63, 256, 1000};
  unsigned s, i, j;
  (void)arg;
  pi_perf_conf(1 << PI_PERF_CYCLES);
  pi_perf_reset();
  pi_perf_start();
  fill();
#ifdef GLIDER_BENCH_ONE /* one conv case, e.g. -DGLIDER_BENCH_ONE=1,1,16,1,4, for an instruction trace */
  conv_case(GLIDER_BENCH_ONE);
  if (arg == NULL) return;
#endif
  for (s = 0; s < sizeof conv_shapes / sizeof conv_shapes[0]; ++s) {
    const int kh = conv_shapes[s][0], kw = conv_shapes[s][1], cin = conv_shapes[s][2];
    for (i = 0; i < sizeof pixel_counts / sizeof pixel_counts[0]; ++i) {
      for (j = 0; j < sizeof channel_counts / sizeof channel_counts[0]; ++j) {
        const int pixels = pixel_counts[i], channels = channel_counts[j];
        if (kh * kw * pixels * cin > (int)sizeof in_l1 || channels * kh * kw * cin > (int)sizeof w_l1 ||
            2 * ((kh * kw * cin + 3) & ~3) > (int)sizeof col_l1)
          continue;
        conv_case(kh, kw, cin, pixels, channels);
      }
    }
  }
  {
    static const int shapes[][3] = {{1, 1, 16}, {3, 3, 8}, {4, 4, 32}, {2, 2, 64}};
    static const int pixels[] = {1, 3};
    static const int channels[] = {1, 4, 9};
    for (s = 0; s < sizeof shapes / sizeof shapes[0]; ++s)
      for (i = 0; i < 2; ++i)
        for (j = 0; j < 3; ++j) conv_portable_case(shapes[s][0], shapes[s][1], shapes[s][2], pixels[i], channels[j]);
  }
  for (i = 0; i < sizeof dense_rows / sizeof dense_rows[0]; ++i) {
    for (j = 0; j < sizeof dense_k / sizeof dense_k[0]; ++j) {
      if (dense_rows[i] * dense_k[j] > (int)sizeof w_l1) continue;
      dense_case(dense_rows[i], dense_k[j], 1, 1);
      dense_case(dense_rows[i], dense_k[j], 1, 0);
      dense_case(dense_rows[i], dense_k[j], 0, 0);
      dense_case(dense_rows[i], dense_k[j], 0, 1);
    }
  }
  for (i = 0; i < sizeof pixel_counts / sizeof pixel_counts[0]; ++i) {
    static const int pool_channels[] = {1, 3, 4, 16, 32};
    for (j = 0; j < sizeof pool_channels / sizeof pool_channels[0]; ++j) {
      pool_case(2, 2, pixel_counts[i], pool_channels[j]);
      pool_case(3, 3, pixel_counts[i], pool_channels[j]);
    }
  }
  {
    static const int csr_rows[] = {1, 4, 16}, csr_per_row[] = {1, 8, 64, 200};
    for (i = 0; i < 3; ++i)
      for (j = 0; j < 4; ++j) csr_case(csr_rows[i], csr_per_row[j]);
  }
  fork_case(CORES);
  fork_case(1);
  {
    static const int sizes[] = {4, 64, 256, 1024, 4096, 8192};
    static const int lines[] = {4, 16, 64};
    for (i = 0; i < sizeof sizes / sizeof sizes[0]; ++i) dma_case(sizes[i], 1);
    for (i = 0; i < sizeof lines / sizeof lines[0]; ++i) {
      dma_case(1024, lines[i]);
      dma_case(4096, lines[i]);
    }
  }
  printf("bench done, %d failures\n", failures);
}

int main(void) {
  struct pi_device cluster;
  struct pi_cluster_conf conf;
  struct pi_cluster_task task;
  pi_cluster_conf_init(&conf);
  pi_open_from_conf(&cluster, &conf);
  if (pi_cluster_open(&cluster) != 0) return 1;
  pi_cluster_task(&task, cluster_entry, NULL);
  pi_cluster_send_task_to_cl(&cluster, &task);
  return failures != 0;
}
