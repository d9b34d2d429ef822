/* glider runtime: host (x86) integer kernels, bit-exact with the reference kernels of
 * glider_q8.h. One C99 source, three variants chosen when the emitted code is compiled:
 *
 *   avx512vnni  -mavx512f -mavx512bw -mavx512vl -mavx512vnni (or -march=native where the CPU
 *               has them): vpdpbusd, 64 u8 x s8 products per instruction, exact in int32;
 *   avxvnni     -mavx2 -mavxvnni without AVX-512 (-march=native on Intel's Alder Lake and
 *               later client cores, which have no AVX-512): the 256-bit VEX vpdpbusd, 32
 *               products per instruction, on the same layouts;
 *   avx2        -mavx2: u8/s8 widened to int16 and vpmaddwd (vpmaddubsw would saturate);
 *   portable    anything else: plain C on the same layouts.
 *
 * The trick that lets unsigned activations meet the u8 x s8 instructions is to move the
 * input zero point into the bias at compile time:
 *
 *   sum_k (x[k] - zp) w[k] + b  =  sum_k x[k] w[k] + (b - zp sum_k w[k]),
 *
 * so these kernels take a *corrected* bias bc = b - zp * sum_k w (the backend computes it
 * and checks every partial sum fits in int32). A padded position counts as x = zp, which
 * adds exactly the zp w[k] that bc removed: the reference's "padding adds nothing".
 *
 * With OpenMP (-fopenmp) and more than one thread, conv row bands and dense outputs are
 * split across threads (one thread runs plain loops, no parallel region); each
 * output is computed by one thread in the same order, so the result does not depend on
 * the thread count.
 */
#ifndef GLIDER_Q8_X86_H
#define GLIDER_Q8_X86_H

#include <stdint.h>

#include "glider_q8.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Packed conv weights: for each kernel row ky, the kw*in_c weights of a window row are
 * padded with zeros to a multiple of 4 (KWP = round_up(kw*in_c, 4)), and channels to a
 * multiple of 16 (COP = round_up(out_c, 16)). Layout [kh][KWP/4][COP][4] int8: the 4
 * consecutive input bytes of one group times 16 channels are 64 contiguous bytes. */
static inline int32_t glider_q8x86_conv_kwp(int32_t k_w, int32_t in_c) { return (k_w * in_c + 3) / 4 * 4; }
static inline int32_t glider_q8x86_conv_cop(int32_t out_c) { return (out_c + 15) / 16 * 16; }
static inline int64_t glider_q8x86_conv_packed_size(int32_t k_h, int32_t k_w, int32_t in_c, int32_t out_c) {
  return (int64_t)k_h * glider_q8x86_conv_kwp(k_w, in_c) * glider_q8x86_conv_cop(out_c);
}

/* Packed dense weights: rows padded with zero rows to a multiple of 16 (NP), k with zero
 * weights to a multiple of 4 (KP). Rows in passes of up to 256 (the last pass holds what
 * is left), a pass's rows in vectors of 16; the inputs in groups of 4 and the groups in
 * chunks of 8 (32 inputs; the last chunk holds what is left):
 *
 *   [pass][chunk][vector of the pass][group of the chunk][16 rows][4] int8
 *
 * A group's 4 input bytes, broadcast to all lanes, meet 64 contiguous weight bytes: 16
 * rows' products. A pass is one sequential stream of weights while a chunk's 8 broadcast
 * groups and up to 16 vectors of row sums stay in registers; 2 vectors of a chunk are 1 KB
 * in a row (what the AVX2 kernel reads at a time). */
static inline int32_t glider_q8x86_dense_kp(int32_t k) { return (k + 3) / 4 * 4; }
static inline int32_t glider_q8x86_dense_np(int32_t n) { return (n + 15) / 16 * 16; }
enum { GLIDER_Q8X86_DENSE_PASS = 256, GLIDER_Q8X86_DENSE_CHUNK = 8 };
static inline int64_t glider_q8x86_dense_packed_size(int32_t k, int32_t n) {
  return (int64_t)glider_q8x86_dense_np(n) * glider_q8x86_dense_kp(k);
}

/* Dense weights by column, for a layer whose inputs are often zero (ReLU outputs with zero
 * point 0: about half of them on the paper model's FC1). Rows padded with zero rows to a
 * multiple of 64 (NPC) and taken in passes of up to 256 (the last pass holds what is
 * left); within a pass each input's weights are contiguous:
 *
 *   [pass][input][rows of the pass] int8
 *
 * glider_q8_dense_cols_x86 reads only the columns of the inputs that are not zero, so the
 * bytes it streams fall with the input's zeros (its products are the same as
 * glider_q8_dense_x86's: a zero input adds nothing, whatever the zero point). */
static inline int32_t glider_q8x86_dense_cols_np(int32_t n) { return (n + 63) / 64 * 64; }
static inline int64_t glider_q8x86_dense_cols_packed_size(int32_t k, int32_t n) {
  return (int64_t)glider_q8x86_dense_cols_np(n) * k;
}

/* Compile-time helpers (the backend calls them; the emitted code does not).
 * pack_conv: weights [out_c][k_h][k_w][in_c] into the packed layout above
 * (glider_q8x86_conv_packed_size bytes, zero-filled padding).
 * correct_bias: bc[i] = bias[i] - in_zp * sum_j w[i][j] for n rows of k weights. Returns 0,
 * or -1 when bc or a partial sum of u8 x s8 products could leave int32 (then use the
 * reference kernels). */
void glider_q8x86_pack_conv(const int8_t *weight, int32_t out_c, int32_t k_h, int32_t k_w, int32_t in_c, int8_t *packed);
/* pack_dense: weights [n][k] row-major into the packed dense layout above
 * (glider_q8x86_dense_packed_size bytes, zero-filled padding). */
void glider_q8x86_pack_dense(const int8_t *weight, int32_t n, int32_t k, int8_t *packed);
/* pack_dense_cols: weights [n][k] row-major into the column layout above
 * (glider_q8x86_dense_cols_packed_size bytes, zero-filled padding). */
void glider_q8x86_pack_dense_cols(const int8_t *weight, int32_t n, int32_t k, int8_t *packed);
int glider_q8x86_correct_bias(const int8_t *weight, const int32_t *bias, int32_t n, int32_t k, int32_t in_zp,
                              int32_t *bias_corrected);

/* Convolution, HWC u8 in/out, packed weights, corrected bias (out_c entries). */
void glider_q8_conv2d_hwc_x86(const uint8_t *in, const int8_t *packed_weight, const int32_t *bias_corrected,
                              uint8_t *out, const glider_window_params *p, const glider_q8_requant *q);

/* Dense, packed weights (glider_q8x86_pack_dense), corrected bias; u8 or int32 outputs. */
void glider_q8_dense_x86(const uint8_t *in, const int8_t *packed_weight, const int32_t *bias_corrected, uint8_t *out,
                         int32_t k, int32_t n, const glider_q8_requant *q);
void glider_q8_dense_i32_x86(const uint8_t *in, const int8_t *packed_weight, const int32_t *bias_corrected, int32_t *out,
                             int32_t k, int32_t n, const glider_q8_requant *q);

/* Dense on the column layout (glider_q8x86_pack_dense_cols), corrected bias; outputs equal
 * glider_q8_dense_x86's. */
void glider_q8_dense_cols_x86(const uint8_t *in, const int8_t *packed_weight, const int32_t *bias_corrected,
                              uint8_t *out, int32_t k, int32_t n, const glider_q8_requant *q);
void glider_q8_dense_cols_i32_x86(const uint8_t *in, const int8_t *packed_weight, const int32_t *bias_corrected,
                                  int32_t *out, int32_t k, int32_t n, const glider_q8_requant *q);

/* Compressed-row dense (as glider_q8_dense_csr_ref: plain bias, zero point inside). */
void glider_q8_dense_csr_x86(const uint8_t *in, const int32_t *row_ptr, const uint16_t *col, const int8_t *val,
                             const int32_t *bias, uint8_t *out, int32_t n, const glider_q8_requant *q);
void glider_q8_dense_csr_i32_x86(const uint8_t *in, const int32_t *row_ptr, const uint16_t *col, const int8_t *val,
                                 const int32_t *bias, int32_t *out, int32_t n, const glider_q8_requant *q);

/* Max-pool with the channel loop innermost (vectorised across channels). */
void glider_q8_maxpool2d_hwc_x86(const uint8_t *in, uint8_t *out, const glider_window_params *p);

/* "avx512vnni", "avx2" or "portable": the variant this file was compiled as. */
const char *glider_q8x86_variant(void);

#ifdef __cplusplus
}
#endif

#endif /* GLIDER_Q8_X86_H */
