/* glider runtime: host (x86) int8 max-pool, every variant (glider_q8_x86.h). */
#include "glider_q8_x86_internal.h"

void glider_q8_maxpool2d_hwc_x86(const uint8_t *in, uint8_t *out, const glider_window_params *p) {
  int32_t oy;
  GLIDER_PARALLEL_FOR(oy, p->out_h, (int64_t)p->out_h * p->out_w * p->out_c * p->k_h * p->k_w, {
    int32_t ox, ky, kx, c;
    for (ox = 0; ox < p->out_w; ++ox) {
      uint8_t *o = out + ((int64_t)oy * p->out_w + ox) * p->out_c;
      memset(o, 0, (size_t)p->out_c);
      for (ky = 0; ky < p->k_h; ++ky) {
        const int32_t iy = oy * p->stride_h + ky - p->pad_top;
        if (iy < 0 || iy >= p->in_h) continue;
        for (kx = 0; kx < p->k_w; ++kx) {
          const int32_t ix = ox * p->stride_w + kx - p->pad_left;
          const uint8_t *x;
          if (ix < 0 || ix >= p->in_w) continue;
          x = in + ((int64_t)iy * p->in_w + ix) * p->in_c;
          for (c = 0; c < p->out_c; ++c) o[c] = x[c] > o[c] ? x[c] : o[c];
        }
      }
    }
  })
}
