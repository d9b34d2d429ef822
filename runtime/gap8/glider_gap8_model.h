/* glider runtime: what the compiler needs to know of the GAP8 kernels (glider_gap8_q8.h),
 * in one place that the kernels, the emitted workers, the cost model (passes/cost_model)
 * and the simulator (runtime/sim) all include, so that they cannot disagree:
 *
 *   - the im2col scratch a convolution needs per core;
 *   - how a tile's work is shared among the cores;
 *   - the cycles one core spends in a kernel call, as a formula over the counts the
 *     kernel's loops run, with constants measured on GVSoC (targets/gap8.json,
 *     "kernels"; docs/gap8.md says how they were measured).
 *
 * C99, depends on <stdint.h> only. */
#ifndef GLIDER_GAP8_MODEL_H
#define GLIDER_GAP8_MODEL_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Bytes of one core's im2col scratch for a k_h x k_w x in_c window: the windows of two
 * output pixels, each rounded up to a word. 0 for 1x1 windows, read in place. */
static inline int32_t glider_gap8_im2col_bytes(int32_t k_h, int32_t k_w, int32_t in_c) {
  if (k_h == 1 && k_w == 1) return 0;
  return 2 * ((k_h * k_w * in_c + 3) & ~3);
}

/* A convolution whose 8 cores' im2col scratch would take more than a quarter of this L1
 * budget runs the portable reference kernel instead (glider_q8_conv2d_hwc_part: no
 * scratch, rows or channels per core, the zero point per term). */
static inline int32_t glider_gap8_conv_uses_im2col(int32_t k_h, int32_t k_w, int32_t in_c, int32_t cores,
                                                   int64_t l1_budget) {
  return (int64_t)cores * glider_gap8_im2col_bytes(k_h, k_w, in_c) * 4 <= l1_budget;
}

/* Work granules: conv and pool tiles are shared by output pixels, preferably in pairs (the
 * 4x2 block's two pixels), or by output channels, preferably in fours (its four
 * channels); dense tiles by rows, preferably in fours. */
#define GLIDER_GAP8_PIXEL_GRANULE 2
#define GLIDER_GAP8_CHANNEL_GRANULE 4

/* Items per core: the equal share ceil(total / cores), rounded up to a multiple of
 * `granule` unless that leaves a core idle that the equal share would have used (24
 * pixels on 8 cores: 3 each, not 4 on 6 cores). */
static inline int32_t glider_gap8_per_core(int32_t total, int32_t granule, int32_t cores) {
  const int32_t per = (total + cores - 1) / cores;
  const int32_t rounded = (per + granule - 1) / granule * granule;
  if (per <= 0) return 0;
  return (total + rounded - 1) / rounded == (total + per - 1) / per ? rounded : per;
}

/* The items [lo, hi) of `total` that core `core` of `cores` takes: glider_gap8_per_core()
 * each, the last cores taking what is left (possibly nothing). */
static inline void glider_gap8_share(int32_t total, int32_t granule, int32_t cores, int32_t core, int32_t *lo,
                                     int32_t *hi) {
  const int32_t per = glider_gap8_per_core(total, granule, cores);
  *lo = core * per;
  if (*lo > total) *lo = total;
  *hi = *lo + per < total ? *lo + per : total;
}

/* The largest share any core gets: the one the barrier waits for. */
static inline int32_t glider_gap8_max_share(int32_t total, int32_t granule, int32_t cores) {
  const int32_t per = glider_gap8_per_core(total, granule, cores);
  return per < total ? per : total;
}

/* Cycle constants of the kernels, per core (targets/gap8.json "kernels"). */
typedef struct {
  double call;       /* per kernel call: argument set-up, loop entry */
  double pixel;      /* per output pixel: window set-up */
  double im2col_row; /* per window row copied into the im2col scratch */
  double im2col_byte; /* per byte copied into the im2col scratch */
  double block_4x2;  /* per 4-channel x 2-pixel block: 8 accumulators, 8 requantisations, stores */
  double word_4x2;   /* per input word (4 bytes of K) in a 4x2 block: 6 loads, 8 SIMD dot products */
  double block_4x1;  /* per 4-channel block of the odd pixel */
  double word_4x1;   /* per input word in a 4x1 block */
  double dot_1;      /* per single channel of one pixel (channels beyond a multiple of 4) */
  double word_1;     /* per input word of a single dot product */
  double tail_term;  /* per scalar term: K % 4 bytes per output */
} glider_gap8_conv_cost;

typedef struct {
  double call;      /* per kernel call */
  double block_4;   /* per 4 rows: the accumulators' loads and stores */
  double word_4;    /* per input word over 4 rows: 5 loads, 4 SIMD dot products */
  double row_1;     /* per row beyond a multiple of 4 */
  double word_1;    /* per input word of such a row */
  double tail_term; /* per scalar term: K % 4 bytes per row */
  double init;      /* per row, on the first input chunk: the accumulator set to the bias */
  double requant;   /* per row, on the last input chunk: requantisation and store */
} glider_gap8_dense_cost;

typedef struct {
  double call;     /* per kernel call */
  double pixel;    /* per output pixel: the clipped window's bounds */
  double group_4;  /* per 4 channels of a pixel: init and store */
  double tap_4;    /* per window position of a 4-channel group: one load, one pv.maxu.b */
  double channel_1; /* per channel beyond a multiple of 4 */
  double tap_1;    /* per window position of such a channel */
} glider_gap8_pool_cost;

/* The portable convolution (runtime/int8/glider_q8.c), the fallback above: scalar. */
typedef struct {
  double call;   /* per kernel call */
  double pixel;  /* per output pixel */
  double output; /* per output: bias, requantisation, store */
  double mac;    /* per multiply-accumulate */
} glider_gap8_conv_ref_cost;

static inline double glider_gap8_conv_ref_cycles(const glider_gap8_conv_ref_cost *c, int32_t pixels, int32_t channels,
                                                 int32_t k) {
  if (pixels <= 0 || channels <= 0) return 0;
  return c->call + c->pixel * pixels + (double)pixels * channels * (c->output + c->mac * k);
}

/* The pruned dense layers' compressed-row kernel (runtime/int8/glider_q8.c), scalar. */
typedef struct {
  double call;    /* per kernel call */
  double row;     /* per row: bias, requantisation or partial sum */
  double nonzero; /* per stored weight: column index, input byte, weight, multiply-add */
} glider_gap8_csr_cost;

static inline double glider_gap8_csr_cycles(const glider_gap8_csr_cost *c, int32_t rows, double nonzeros) {
  if (rows <= 0) return 0;
  return c->call + c->row * rows + c->nonzero * nonzeros;
}

/* One core's cycles for `pixels` output pixels x `channels` output channels of a
 * convolution with K = k_h * k_w * in_c; rows: the window rows (k_h) copied per pixel, 0
 * when the windows are read in place (1x1). */
static inline double glider_gap8_conv_cycles(const glider_gap8_conv_cost *c, int32_t pixels, int32_t channels, int32_t k,
                                             int32_t rows) {
  const double words = (double)(k / 4), tail = (double)(k % 4);
  const double pairs = (double)(pixels / 2), odd = (double)(pixels % 2);
  const double blocks = (double)(channels / 4), single = (double)(channels % 4);
  if (pixels <= 0 || channels <= 0) return 0;
  return c->call + pixels * (c->pixel + (rows ? c->im2col_row * rows + c->im2col_byte * k : 0.0)) +
         pairs * blocks * (c->block_4x2 + c->word_4x2 * words) + odd * blocks * (c->block_4x1 + c->word_4x1 * words) +
         (double)pixels * single * (c->dot_1 + c->word_1 * words) + c->tail_term * tail * pixels * channels;
}

/* One core's cycles for `rows` rows of a dense tile with K = k; first / last: the first or
 * the last input chunk (both for an unchunked layer). */
static inline double glider_gap8_dense_cycles(const glider_gap8_dense_cost *c, int32_t rows, int32_t k, int32_t first,
                                              int32_t last) {
  const double words = (double)(k / 4), tail = (double)(k % 4);
  const double blocks = (double)(rows / 4), single = (double)(rows % 4);
  if (rows <= 0) return 0;
  return c->call + blocks * (c->block_4 + c->word_4 * words) + single * (c->row_1 + c->word_1 * words) +
         c->tail_term * tail * rows + (first ? c->init * rows : 0.0) + (last ? c->requant * rows : 0.0);
}

/* One core's cycles for `pixels` x `channels` of a max-pool with `taps` window positions
 * (the unclipped window; clipping at the borders only shortens it). */
static inline double glider_gap8_pool_cycles(const glider_gap8_pool_cost *c, int32_t pixels, int32_t channels,
                                             int32_t taps) {
  const double groups = (double)(channels / 4), single = (double)(channels % 4);
  if (pixels <= 0 || channels <= 0) return 0;
  return c->call + pixels * (c->pixel + groups * (c->group_4 + c->tap_4 * taps) + single * (c->channel_1 + c->tap_1 * taps));
}

#ifdef __cplusplus
}
#endif

#endif /* GLIDER_GAP8_MODEL_H */
