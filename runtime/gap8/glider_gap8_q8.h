/* glider runtime: int8 kernels written for the GAP8 cluster (docs/gap8.md, "Kernels").
 *
 * Same arithmetic as the portable reference kernels (runtime/int8/glider_q8.h) and
 * bit-identical with them, but shaped for an RI5CY core with Xpulpv2 SIMD
 * (glider_xpulp.h): 4-way int8 dot products, register blocks of 4 output channels x 2
 * output pixels, words loaded once and used four or eight times.
 *
 * Zero points: activations are u8 with zero point in_zp, weights symmetric s8. The
 * kernels compute sum_k x[k] * w[k] on the raw bytes (pv.sdotusp.b) and expect the bias
 * already corrected: bias'[c] = bias[c] - in_zp * sum_k w[c][k] (the GAP8 backend emits
 * it so, see glider_gap8_correct_bias). A padded input position is filled with in_zp,
 * whose term the correction cancels: it adds nothing, as in the reference.
 *
 * Each function is what one core computes of a tile in L1: the caller (the emitted
 * worker) hands every core its share. */
#ifndef GLIDER_GAP8_Q8_H
#define GLIDER_GAP8_Q8_H

#include <stdint.h>

#include "glider_gap8_model.h"
#include "glider_q8.h"
#include "glider_types.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Output pixels [pix0, pix1) (row-major in the tile's out_h x out_w) and output channels
 * [ch0, ch1) of a convolution tile. `out` is the tile's HWC output (out_c channels per
 * pixel); `col` this core's scratch of glider_gap8_im2col_bytes() bytes (unused when that
 * is 0). Weights [out_c][k_h][k_w][in_c], bias corrected (above). */
void glider_gap8_conv_hwc(const uint8_t *in, const int8_t *weight, const int32_t *bias, uint8_t *out,
                          const glider_window_params *p, const glider_q8_requant *q, int32_t pix0, int32_t pix1,
                          int32_t ch0, int32_t ch1, uint8_t *col);

/* Rows [n0, n1) of a dense tile, weights [n][k] (row stride k), one input chunk of k:
 *   - acc == NULL (K not chunked): out[i] = requant(bias[i] + sum_j in[j] * w[i][j]);
 *   - else the partial sums acc[i] += sum_j in[j] * w[i][j], set to bias[i] first when
 *     bias is not NULL (the first chunk) and requantised into out when an output is given
 *     (the last chunk).
 * out_u8, or when it is NULL out_i32 (the logits); bias, multiplier and shift are indexed
 * by tile row, the bias corrected (above). */
void glider_gap8_dense(const uint8_t *in, const int8_t *weight, const int32_t *bias, int32_t *acc, uint8_t *out_u8,
                       int32_t *out_i32, int32_t k, int32_t n0, int32_t n1, const glider_q8_requant *q);

/* Output pixels [pix0, pix1) and channels [ch0, ch1) of a max-pool tile, four channels
 * per pv.maxu.b. */
void glider_gap8_maxpool_hwc(const uint8_t *in, uint8_t *out, const glider_window_params *p, int32_t pix0, int32_t pix1,
                             int32_t ch0, int32_t ch1);

/* The bias correction for one output channel: bias - in_zp * sum(weights), computed as the
 * hardware's int32 arithmetic wraps. */
static inline int32_t glider_gap8_correct_bias(int32_t bias, const int8_t *w, int32_t k, int32_t in_zp) {
  uint32_t s = 0;
  int32_t j;
  for (j = 0; j < k; ++j) s += (uint32_t)(int32_t)w[j];
  return (int32_t)((uint32_t)bias - (uint32_t)in_zp * s);
}

#ifdef __cplusplus
}
#endif

#endif /* GLIDER_GAP8_Q8_H */
