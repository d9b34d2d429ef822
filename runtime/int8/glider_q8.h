/* glider runtime: integer-only kernels for quantised policies (docs/quantisation.md).
 *
 * Activations are uint8 with a per-tensor zero point, weights int8 (symmetric, per output
 * channel), biases int32; accumulation is int32. Each output channel c is requantised as
 *
 *   q = clamp(out_zp + ((acc * multiplier[c] + 2^(shift[c]-1)) >> shift[c]), act_min, act_max)
 *
 * with a 64-bit product, one rounding step (ties toward +infinity; shift 0: none) and an
 * arithmetic right shift. A fused ReLU is act_min = out_zp. No floating point anywhere.
 * Layouts: activations HWC, conv weights [Cout][Kh][Kw][Cin], dense weights [N][K].
 */
#ifndef GLIDER_Q8_H
#define GLIDER_Q8_H

#include <stdint.h>

#include "glider_types.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct {
  int32_t in_zp;               /* input zero point, 0..255 */
  int32_t out_zp;              /* output zero point */
  int32_t act_min, act_max;    /* output clamp: [0, 255] for u8 (ReLU: [out_zp, 255]) */
  const int32_t *multiplier;   /* per output channel */
  const int32_t *shift;        /* per output channel, 0..62 */
} glider_q8_requant;

/* The requantisation step for one accumulator of output channel c. */
static inline int32_t glider_q8_requantize(int32_t acc, int32_t c, const glider_q8_requant *q) {
  int64_t v = (int64_t)acc * q->multiplier[c];
  const int32_t s = q->shift[c];
  if (s > 0) v = (v + ((int64_t)1 << (s - 1))) >> s;
  v += q->out_zp;
  if (v < q->act_min) return q->act_min;
  if (v > q->act_max) return q->act_max;
  return (int32_t)v;
}

/* Convolution with zero padding (padded inputs are real 0: they add nothing). */
void glider_q8_conv2d_hwc_ref(const uint8_t *in, const int8_t *weight, const int32_t *bias, uint8_t *out,
                              const glider_window_params *p, const glider_q8_requant *q);

/* out[n] = requant(bias[n] + sum_k (in[k] - in_zp) * weight[n][k]), uint8 outputs. */
void glider_q8_dense_ref(const uint8_t *in, const int8_t *weight, const int32_t *bias, uint8_t *out, int32_t k,
                         int32_t n, const glider_q8_requant *q);

/* As glider_q8_dense_ref with int32 outputs (the action logits). */
void glider_q8_dense_i32_ref(const uint8_t *in, const int8_t *weight, const int32_t *bias, int32_t *out, int32_t k,
                             int32_t n, const glider_q8_requant *q);

/* A pruned dense layer in compressed sparse rows (passes/sparsify.h): row i's nonzero
 * weights are val[row_ptr[i] .. row_ptr[i+1]) at input columns col[...]. Bit-exact with the
 * dense kernels on the same (zero-filled) weights: the int32 sums skip only zero terms. */
void glider_q8_dense_csr_ref(const uint8_t *in, const int32_t *row_ptr, const uint16_t *col, const int8_t *val,
                             const int32_t *bias, uint8_t *out, int32_t n, const glider_q8_requant *q);
void glider_q8_dense_csr_i32_ref(const uint8_t *in, const int32_t *row_ptr, const uint16_t *col, const int8_t *val,
                                 const int32_t *bias, int32_t *out, int32_t n, const glider_q8_requant *q);

/* One tile of a pruned dense layer on GAP8, compressed rows with 16-bit row pointers and
 * tile-local columns: rows [n0, n1) of the tile. _tile requantises (bias and requant
 * indexed by tile row; writes out_u8 or, when it is NULL, out_i32); _tile_acc adds the
 * partial sums into acc[n0 .. n1). */
void glider_q8_dense_csr_tile(const uint8_t *in, const uint16_t *row_ptr, const uint16_t *col, const int8_t *val,
                              const int32_t *bias, uint8_t *out_u8, int32_t *out_i32, int32_t n0, int32_t n1,
                              const glider_q8_requant *q);
void glider_q8_dense_csr_tile_acc(const uint8_t *in, const uint16_t *row_ptr, const uint16_t *col, const int8_t *val,
                                  int32_t in_zp, int32_t n0, int32_t n1, int32_t *acc);

/* The part of a convolution's output with rows [row0, row1) and channels [ch0, ch1):
 * what one core computes when a tile is split across cores. The _ref kernel is the whole
 * range. */
void glider_q8_conv2d_hwc_part(const uint8_t *in, const int8_t *weight, const int32_t *bias, uint8_t *out,
                               const glider_window_params *p, const glider_q8_requant *q, int32_t row0, int32_t row1,
                               int32_t ch0, int32_t ch1);

/* acc[i] += sum_j (in[j] - in_zp) * weight[i][j] for i in [n0, n1), weight rows k long:
 * one input chunk of a dense layer whose K is tiled. */
void glider_q8_dense_acc(const uint8_t *in, const int8_t *weight, int32_t k, int32_t in_zp, int32_t n0, int32_t n1,
                         int32_t *acc);

/* out[i] = requant(acc[i]) for i in [n0, n1), channel i of `q`; u8 or int32 outputs. */
void glider_q8_requant_u8(const int32_t *acc, uint8_t *out, int32_t n0, int32_t n1, const glider_q8_requant *q);
void glider_q8_requant_i32(const int32_t *acc, int32_t *out, int32_t n0, int32_t n1, const glider_q8_requant *q);

/* Rows [row0, row1) and channels [ch0, ch1) of a max-pool. */
void glider_q8_maxpool2d_hwc_part(const uint8_t *in, uint8_t *out, const glider_window_params *p, int32_t row0,
                                  int32_t row1, int32_t ch0, int32_t ch1);

/* Max over each window; padded positions ignored. Quantisation is monotonic, so this is
 * the max of the real values. */
void glider_q8_maxpool2d_hwc_ref(const uint8_t *in, uint8_t *out, const glider_window_params *p);

/* out = max(in, zero_point): ReLU on a quantised tensor; in == out is allowed. */
void glider_q8_relu_ref(const uint8_t *in, uint8_t *out, int32_t n, int32_t zero_point);

/* Index of the largest element, the first on ties. */
int32_t glider_i32_argmax(const int32_t *in, int32_t n);

#ifdef __cplusplus
}
#endif

#endif /* GLIDER_Q8_H */
