/* glider runtime: host (x86) int8 dense layers stored as compressed rows (pruned weights,
 * --fc-density), every variant (glider_q8_x86.h). */
#include "glider_q8_x86_internal.h"

/* Byte gathers do not pay on x86 (a 32-bit gather per byte, and its reads would run past
 * the input's end): plain C with four independent partial sums, rows across threads. */
static void dense_csr_x86(const uint8_t *in, const int32_t *row_ptr, const uint16_t *col, const int8_t *val,
                          const int32_t *bias, uint8_t *out_u8, int32_t *out_i32, int32_t n, const glider_q8_requant *q) {
  int32_t i;
  GLIDER_PARALLEL_FOR(i, n, (int64_t)row_ptr[n], {
    const int32_t zp = q->in_zp;
    int32_t s0 = bias[i], s1 = 0, s2 = 0, s3 = 0, j = row_ptr[i], v;
    const int32_t end = row_ptr[i + 1];
    for (; j + 4 <= end; j += 4) {
      s0 += ((int32_t)in[col[j]] - zp) * val[j];
      s1 += ((int32_t)in[col[j + 1]] - zp) * val[j + 1];
      s2 += ((int32_t)in[col[j + 2]] - zp) * val[j + 2];
      s3 += ((int32_t)in[col[j + 3]] - zp) * val[j + 3];
    }
    for (; j < end; ++j) s0 += ((int32_t)in[col[j]] - zp) * val[j];
    v = glider_q8_requantize(s0 + s1 + s2 + s3, i, q);
    if (out_u8) {
      out_u8[i] = (uint8_t)v;
    } else {
      out_i32[i] = v;
    }
  })
}

void glider_q8_dense_csr_x86(const uint8_t *in, const int32_t *row_ptr, const uint16_t *col, const int8_t *val,
                             const int32_t *bias, uint8_t *out, int32_t n, const glider_q8_requant *q) {
  dense_csr_x86(in, row_ptr, col, val, bias, out, NULL, n, q);
}

void glider_q8_dense_csr_i32_x86(const uint8_t *in, const int32_t *row_ptr, const uint16_t *col, const int8_t *val,
                                 const int32_t *bias, int32_t *out, int32_t n, const glider_q8_requant *q) {
  dense_csr_x86(in, row_ptr, col, val, bias, NULL, out, n, q);
}
