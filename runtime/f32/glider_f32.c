/* glider runtime: float reference kernels. See glider_f32.h. */
#include "glider_f32.h"

void glider_f32_from_u8(const uint8_t *in, float scale, float *out, int32_t n) {
  int32_t i;
  for (i = 0; i < n; ++i) out[i] = (float)in[i] * scale;
}

void glider_f32_conv2d_hwc_ref(const float *in, const float *weight, const float *bias, float *out,
                               const glider_window_params *p) {
  int32_t oy, ox, co, ky, kx, ci;
  for (oy = 0; oy < p->out_h; ++oy) {
    for (ox = 0; ox < p->out_w; ++ox) {
      float *o = out + ((int64_t)oy * p->out_w + ox) * p->out_c;
      for (co = 0; co < p->out_c; ++co) {
        const float *w = weight + (int64_t)co * p->k_h * p->k_w * p->in_c;
        float acc = bias[co];
        for (ky = 0; ky < p->k_h; ++ky) {
          const int32_t iy = oy * p->stride_h + ky - p->pad_top;
          if (iy < 0 || iy >= p->in_h) continue;
          for (kx = 0; kx < p->k_w; ++kx) {
            const int32_t ix = ox * p->stride_w + kx - p->pad_left;
            const float *x;
            const float *wk;
            if (ix < 0 || ix >= p->in_w) continue;
            x = in + ((int64_t)iy * p->in_w + ix) * p->in_c;
            wk = w + ((int64_t)ky * p->k_w + kx) * p->in_c;
            for (ci = 0; ci < p->in_c; ++ci) acc += x[ci] * wk[ci];
          }
        }
        o[co] = acc;
      }
    }
  }
}

void glider_f32_maxpool2d_hwc_ref(const float *in, float *out, const glider_window_params *p) {
  int32_t oy, ox, c, ky, kx;
  for (oy = 0; oy < p->out_h; ++oy) {
    for (ox = 0; ox < p->out_w; ++ox) {
      float *o = out + ((int64_t)oy * p->out_w + ox) * p->out_c;
      for (c = 0; c < p->out_c; ++c) {
        int have = 0;
        float best = 0.0f;
        for (ky = 0; ky < p->k_h; ++ky) {
          const int32_t iy = oy * p->stride_h + ky - p->pad_top;
          if (iy < 0 || iy >= p->in_h) continue;
          for (kx = 0; kx < p->k_w; ++kx) {
            const int32_t ix = ox * p->stride_w + kx - p->pad_left;
            float v;
            if (ix < 0 || ix >= p->in_w) continue;
            v = in[((int64_t)iy * p->in_w + ix) * p->in_c + c];
            if (!have || v > best) best = v;
            have = 1;
          }
        }
        o[c] = best;
      }
    }
  }
}

void glider_f32_dense_ref(const float *in, const float *weight, const float *bias, float *out, int32_t k,
                          int32_t n) {
  int32_t i, j;
  for (i = 0; i < n; ++i) {
    const float *w = weight + (int64_t)i * k;
    float acc = bias[i];
    for (j = 0; j < k; ++j) acc += w[j] * in[j];
    out[i] = acc;
  }
}

void glider_f32_relu_ref(const float *in, float *out, int32_t n) {
  int32_t i;
  for (i = 0; i < n; ++i) out[i] = in[i] > 0.0f ? in[i] : 0.0f;
}

int32_t glider_f32_argmax(const float *in, int32_t n) {
  int32_t i, best = 0;
  for (i = 1; i < n; ++i) {
    if (in[i] > in[best]) best = i;
  }
  return best;
}
