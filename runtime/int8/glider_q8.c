/* glider runtime: integer-only reference kernels. See glider_q8.h. */
#include "glider_q8.h"

#ifdef GLIDER_SIM
#include "glider_sim.h" /* simulator accounting: host builds of --target sim only */
#define GLIDER_SIM_CSR(rows, nonzeros) glider_sim_work(GLIDER_SIM_DENSE_CSR, (rows), (int32_t)(nonzeros), 0, 0)
#define GLIDER_SIM_CONV_REF(pixels, channels, k) glider_sim_work(GLIDER_SIM_CONV_REF, (pixels), (channels), (k), 0)
#else
#define GLIDER_SIM_CONV_REF(pixels, channels, k) ((void)0)
#define GLIDER_SIM_CSR(rows, nonzeros) ((void)0)
#endif

void glider_q8_conv2d_hwc_part(const uint8_t *in, const int8_t *weight, const int32_t *bias, uint8_t *out,
                               const glider_window_params *p, const glider_q8_requant *q, int32_t row0, int32_t row1,
                               int32_t ch0, int32_t ch1) {
  int32_t oy, ox, co, ky, kx, ci;
  if (row1 > row0 && ch1 > ch0) GLIDER_SIM_CONV_REF((row1 - row0) * p->out_w, ch1 - ch0, p->k_h * p->k_w * p->in_c);
  for (oy = row0; oy < row1; ++oy) {
    for (ox = 0; ox < p->out_w; ++ox) {
      uint8_t *o = out + ((int32_t)oy * p->out_w + ox) * p->out_c;
      for (co = ch0; co < ch1; ++co) {
        const int8_t *w = weight + co * p->k_h * p->k_w * p->in_c;
        int32_t acc = bias[co];
        for (ky = 0; ky < p->k_h; ++ky) {
          const int32_t iy = oy * p->stride_h + ky - p->pad_top;
          if (iy < 0 || iy >= p->in_h) continue;
          for (kx = 0; kx < p->k_w; ++kx) {
            const int32_t ix = ox * p->stride_w + kx - p->pad_left;
            const uint8_t *x;
            const int8_t *wk;
            if (ix < 0 || ix >= p->in_w) continue;
            x = in + (iy * p->in_w + ix) * p->in_c;
            wk = w + (ky * p->k_w + kx) * p->in_c;
            for (ci = 0; ci < p->in_c; ++ci) acc += ((int32_t)x[ci] - q->in_zp) * wk[ci];
          }
        }
        o[co] = (uint8_t)glider_q8_requantize(acc, co, q);
      }
    }
  }
}

void glider_q8_conv2d_hwc_ref(const uint8_t *in, const int8_t *weight, const int32_t *bias, uint8_t *out,
                              const glider_window_params *p, const glider_q8_requant *q) {
  glider_q8_conv2d_hwc_part(in, weight, bias, out, p, q, 0, p->out_h, 0, p->out_c);
}

void glider_q8_dense_acc(const uint8_t *in, const int8_t *weight, int32_t k, int32_t in_zp, int32_t n0, int32_t n1,
                         int32_t *acc) {
  int32_t i, j;
  GLIDER_SIM_CSR(n1 - n0, (n1 - n0) * k); /* a pruned layer's tile stored dense */
  for (i = n0; i < n1; ++i) {
    const int8_t *w = weight + i * k;
    int32_t sum = acc[i];
    for (j = 0; j < k; ++j) sum += ((int32_t)in[j] - in_zp) * w[j];
    acc[i] = sum;
  }
}

void glider_q8_requant_u8(const int32_t *acc, uint8_t *out, int32_t n0, int32_t n1, const glider_q8_requant *q) {
  int32_t i;
  for (i = n0; i < n1; ++i) out[i] = (uint8_t)glider_q8_requantize(acc[i], i, q);
}

void glider_q8_requant_i32(const int32_t *acc, int32_t *out, int32_t n0, int32_t n1, const glider_q8_requant *q) {
  int32_t i;
  for (i = n0; i < n1; ++i) out[i] = glider_q8_requantize(acc[i], i, q);
}

static int32_t dot_q8(const uint8_t *in, const int8_t *w, int32_t k, int32_t in_zp, int32_t acc) {
  int32_t j;
  for (j = 0; j < k; ++j) acc += ((int32_t)in[j] - in_zp) * w[j];
  return acc;
}

void glider_q8_dense_ref(const uint8_t *in, const int8_t *weight, const int32_t *bias, uint8_t *out, int32_t k,
                         int32_t n, const glider_q8_requant *q) {
  int32_t i;
  GLIDER_SIM_CSR(n, n * k);
  for (i = 0; i < n; ++i) out[i] = (uint8_t)glider_q8_requantize(dot_q8(in, weight + i * k, k, q->in_zp, bias[i]), i, q);
}

void glider_q8_dense_i32_ref(const uint8_t *in, const int8_t *weight, const int32_t *bias, int32_t *out, int32_t k,
                             int32_t n, const glider_q8_requant *q) {
  int32_t i;
  GLIDER_SIM_CSR(n, n * k);
  for (i = 0; i < n; ++i) out[i] = glider_q8_requantize(dot_q8(in, weight + i * k, k, q->in_zp, bias[i]), i, q);
}

static int32_t dot_q8_csr(const uint8_t *in, const uint16_t *col, const int8_t *val, int32_t j0, int32_t j1,
                          int32_t in_zp, int32_t acc) {
  int32_t j;
  for (j = j0; j < j1; ++j) acc += ((int32_t)in[col[j]] - in_zp) * val[j];
  return acc;
}

void glider_q8_dense_csr_ref(const uint8_t *in, const int32_t *row_ptr, const uint16_t *col, const int8_t *val,
                             const int32_t *bias, uint8_t *out, int32_t n, const glider_q8_requant *q) {
  int32_t i;
  for (i = 0; i < n; ++i)
    out[i] = (uint8_t)glider_q8_requantize(dot_q8_csr(in, col, val, row_ptr[i], row_ptr[i + 1], q->in_zp, bias[i]), i, q);
}

void glider_q8_dense_csr_i32_ref(const uint8_t *in, const int32_t *row_ptr, const uint16_t *col, const int8_t *val,
                                 const int32_t *bias, int32_t *out, int32_t n, const glider_q8_requant *q) {
  int32_t i;
  for (i = 0; i < n; ++i)
    out[i] = glider_q8_requantize(dot_q8_csr(in, col, val, row_ptr[i], row_ptr[i + 1], q->in_zp, bias[i]), i, q);
}

void glider_q8_dense_csr_tile(const uint8_t *in, const uint16_t *row_ptr, const uint16_t *col, const int8_t *val,
                              const int32_t *bias, uint8_t *out_u8, int32_t *out_i32, int32_t n0, int32_t n1,
                              const glider_q8_requant *q) {
  int32_t i;
  GLIDER_SIM_CSR(n1 - n0, row_ptr[n1] - row_ptr[n0]);
  for (i = n0; i < n1; ++i) {
    const int32_t r = glider_q8_requantize(dot_q8_csr(in, col, val, row_ptr[i], row_ptr[i + 1], q->in_zp, bias[i]), i, q);
    if (out_u8) {
      out_u8[i] = (uint8_t)r;
    } else {
      out_i32[i] = r;
    }
  }
}

void glider_q8_dense_csr_tile_acc(const uint8_t *in, const uint16_t *row_ptr, const uint16_t *col, const int8_t *val,
                                  int32_t in_zp, int32_t n0, int32_t n1, int32_t *acc) {
  int32_t i;
  GLIDER_SIM_CSR(n1 - n0, row_ptr[n1] - row_ptr[n0]);
  for (i = n0; i < n1; ++i) acc[i] = dot_q8_csr(in, col, val, row_ptr[i], row_ptr[i + 1], in_zp, acc[i]);
}

void glider_q8_maxpool2d_hwc_part(const uint8_t *in, uint8_t *out, const glider_window_params *p, int32_t row0,
                                  int32_t row1, int32_t ch0, int32_t ch1) {
  int32_t oy, ox, c, ky, kx;
  for (oy = row0; oy < row1; ++oy) {
    for (ox = 0; ox < p->out_w; ++ox) {
      uint8_t *o = out + (oy * p->out_w + ox) * p->out_c;
      for (c = ch0; c < ch1; ++c) {
        int32_t best = 0;
        for (ky = 0; ky < p->k_h; ++ky) {
          const int32_t iy = oy * p->stride_h + ky - p->pad_top;
          if (iy < 0 || iy >= p->in_h) continue;
          for (kx = 0; kx < p->k_w; ++kx) {
            const int32_t ix = ox * p->stride_w + kx - p->pad_left;
            int32_t v;
            if (ix < 0 || ix >= p->in_w) continue;
            v = in[(iy * p->in_w + ix) * p->in_c + c];
            if (v > best) best = v;
          }
        }
        o[c] = (uint8_t)best;
      }
    }
  }
}

void glider_q8_maxpool2d_hwc_ref(const uint8_t *in, uint8_t *out, const glider_window_params *p) {
  glider_q8_maxpool2d_hwc_part(in, out, p, 0, p->out_h, 0, p->out_c);
}

void glider_q8_relu_ref(const uint8_t *in, uint8_t *out, int32_t n, int32_t zero_point) {
  int32_t i;
  for (i = 0; i < n; ++i) out[i] = in[i] > zero_point ? in[i] : (uint8_t)zero_point;
}

int32_t glider_i32_argmax(const int32_t *in, int32_t n) {
  int32_t i, best = 0;
  for (i = 1; i < n; ++i) {
    if (in[i] > in[best]) best = i;
  }
  return best;
}
