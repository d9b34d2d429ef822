/* glider runtime: float reference kernels for the x86 backend's float path.
 *
 * C99, no allocation, flat arguments (pointers + a small params struct). Layouts are
 * glider's: activations HWC row-major, conv weights [Cout][Kh][Kw][Cin], dense weights
 * [N][K]. Emitted programs include this file; the compiler copies it beside them.
 * Depends on nothing but the C standard library.
 */
#ifndef GLIDER_F32_H
#define GLIDER_F32_H

#include <stdint.h>

#include "glider_types.h"

#ifdef __cplusplus
extern "C" {
#endif



/* out[i] = in[i] * scale: camera pixels to the network's float input. */
void glider_f32_from_u8(const uint8_t *in, float scale, float *out, int32_t n);

/* Cross-correlation with zero padding, plus bias. */
void glider_f32_conv2d_hwc_ref(const float *in, const float *weight, const float *bias, float *out,
                               const glider_window_params *p);

/* Max over each window; padded positions are ignored (as -infinity). out_c == in_c. */
void glider_f32_maxpool2d_hwc_ref(const float *in, float *out, const glider_window_params *p);

/* out = weight[n][k] * in[k] + bias[n]. */
void glider_f32_dense_ref(const float *in, const float *weight, const float *bias, float *out, int32_t k,
                          int32_t n);

/* out = max(in, 0); in == out is allowed. */
void glider_f32_relu_ref(const float *in, float *out, int32_t n);

/* Index of the largest element, the first on ties. */
int32_t glider_f32_argmax(const float *in, int32_t n);

#ifdef __cplusplus
}
#endif

#endif /* GLIDER_F32_H */
