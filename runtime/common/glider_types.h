/* glider runtime: types shared by the float and the integer kernels. C99, no floating
 * point, depends on nothing but <stdint.h>. */
#ifndef GLIDER_TYPES_H
#define GLIDER_TYPES_H

#include <stdint.h>

/* Alignment of the emitted weights and activations, where the compiler has a way to ask. */
#if defined(__GNUC__) || defined(__clang__)
#define GLIDER_ALIGNED(n) __attribute__((aligned(n)))
#else
#define GLIDER_ALIGNED(n)
#endif

/* A 2-D window (conv or pool) over an HWC tensor. Bottom/right padding is implied by
 * the output size. */
typedef struct {
  int32_t in_h, in_w, in_c;
  int32_t out_h, out_w, out_c;
  int32_t k_h, k_w;
  int32_t stride_h, stride_w;
  int32_t pad_top, pad_left;
} glider_window_params;

#endif /* GLIDER_TYPES_H */
