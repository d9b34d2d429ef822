/* glider runtime: host (x86) int8 weight packing and bias correction, run at compile
 * time by the x86 backend (the layouts are in glider_q8_x86.h), and the variant name. */
#include "glider_q8_x86_internal.h"

const char *glider_q8x86_variant(void) {
#if defined(GLIDER_Q8X86_AVX512VNNI)
  return "avx512vnni";
#elif defined(GLIDER_Q8X86_AVXVNNI)
  return "avxvnni";
#elif defined(GLIDER_Q8X86_AVX2)
  return "avx2";
#else
  return "portable";
#endif
}

void glider_q8x86_pack_conv(const int8_t *weight, int32_t out_c, int32_t k_h, int32_t k_w, int32_t in_c, int8_t *packed) {
  const int32_t kwp = glider_q8x86_conv_kwp(k_w, in_c), cop = glider_q8x86_conv_cop(out_c), row = k_w * in_c;
  int32_t co, ky, j;
  memset(packed, 0, (size_t)glider_q8x86_conv_packed_size(k_h, k_w, in_c, out_c));
  for (co = 0; co < out_c; ++co) {
    for (ky = 0; ky < k_h; ++ky) {
      for (j = 0; j < row; ++j) {
        packed[(((int64_t)ky * (kwp / 4) + j / 4) * cop + co) * 4 + j % 4] = weight[((int64_t)co * k_h + ky) * row + j];
      }
    }
  }
}

/* Where the weights of input group g (inputs 4g..4g+3) of row r start. */
static int64_t dense_offset(int32_t n, int32_t k, int32_t r, int32_t g) {
  const int32_t r0 = r / GLIDER_Q8X86_DENSE_PASS * GLIDER_Q8X86_DENSE_PASS, left = glider_q8x86_dense_np(n) - r0;
  const dense_pass d = {NULL, NULL, left < GLIDER_Q8X86_DENSE_PASS ? left : GLIDER_Q8X86_DENSE_PASS, k};
  return (int64_t)r0 * glider_q8x86_dense_kp(k) + chunk_offset(&d, g / GLIDER_Q8X86_DENSE_CHUNK, (r - r0) / 16) +
         (g % GLIDER_Q8X86_DENSE_CHUNK) * 64 + (r % 16) * 4;
}

void glider_q8x86_pack_dense(const int8_t *weight, int32_t n, int32_t k, int8_t *packed) {
  int32_t r, j;
  memset(packed, 0, (size_t)glider_q8x86_dense_packed_size(k, n));
  for (r = 0; r < n; ++r) {
    for (j = 0; j < k; ++j) packed[dense_offset(n, k, r, j / 4) + j % 4] = weight[(int64_t)r * k + j];
  }
}

int glider_q8x86_correct_bias(const int8_t *weight, const int32_t *bias, int32_t n, int32_t k, int32_t in_zp,
                              int32_t *bias_corrected) {
  int32_t i, j;
  for (i = 0; i < n; ++i) {
    int64_t sum = 0, pos = 0, neg = 0, bc;
    for (j = 0; j < k; ++j) {
      const int32_t w = weight[(int64_t)i * k + j];
      sum += w;
      if (w > 0) pos += w;
      if (w < 0) neg += w;
    }
    bc = (int64_t)bias[i] - (int64_t)in_zp * sum;
    /* every partial sum lies in [bc + 255 neg, bc + 255 pos] */
    if (bc + 255 * neg < INT32_MIN || bc + 255 * pos > INT32_MAX) return -1;
    bias_corrected[i] = (int32_t)bc;
  }
  return 0;
}

void glider_q8x86_pack_dense_cols(const int8_t *weight, int32_t n, int32_t k, int8_t *packed) {
  const int32_t np = glider_q8x86_dense_cols_np(n);
  int32_t r, j;
  memset(packed, 0, (size_t)glider_q8x86_dense_cols_packed_size(k, n));
  for (r = 0; r < n; ++r) {
    const int32_t p = r / GLIDER_COLS_PASS, rows = cols_pass_rows(np, p);
    int8_t *pass = packed + (int64_t)p * GLIDER_COLS_PASS * k;
    for (j = 0; j < k; ++j) pass[(int64_t)j * rows + r % GLIDER_COLS_PASS] = weight[(int64_t)r * k + j];
  }
}
