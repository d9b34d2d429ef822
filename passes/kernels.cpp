#include "passes/kernels.h"

#include "ir/support.h"

namespace glider::passes {
namespace {

// The workers: each splits a tile among the cores as the cost model assumes
// (runtime/gap8/glider_gap8_model.h) and calls the runtime kernel on its share.
constexpr const char* kConvWorker = R"(static void PREFIX_conv_worker(void *arg) {
  const PREFIX_window_job *j = (const PREFIX_window_job *)arg;
  int32_t p0, p1, c0, c1;
  PREFIX_window_share(j, &p0, &p1, &c0, &c1);
  glider_gap8_conv_hwc(j->in, j->w, j->bias, j->out, &j->p, &j->q, p0, p1, c0, c1, j->col + pi_core_id() * j->col_bytes);
  pi_cl_team_barrier();
}

)";

constexpr const char* kConvPortableWorker = R"(/* A convolution too wide for the im2col scratch: the portable kernel, by output rows
 * or output channels (the bias not corrected). */
static void PREFIX_conv_portable_worker(void *arg) {
  const PREFIX_window_job *j = (const PREFIX_window_job *)arg;
  int32_t lo, hi;
  if (j->channel_groups > 1) {
    glider_gap8_share(j->p.out_c, 1, PREFIX_CORES, (int32_t)pi_core_id(), &lo, &hi);
    if (lo < hi) glider_q8_conv2d_hwc_part(j->in, j->w, j->bias, j->out, &j->p, &j->q, 0, j->p.out_h, lo, hi);
  } else {
    glider_gap8_share(j->p.out_h, 1, PREFIX_CORES, (int32_t)pi_core_id(), &lo, &hi);
    if (lo < hi) glider_q8_conv2d_hwc_part(j->in, j->w, j->bias, j->out, &j->p, &j->q, lo, hi, 0, j->p.out_c);
  }
  pi_cl_team_barrier();
}

)";

constexpr const char* kPoolWorker = R"(static void PREFIX_pool_worker(void *arg) {
  const PREFIX_window_job *j = (const PREFIX_window_job *)arg;
  int32_t p0, p1, c0, c1;
  PREFIX_window_share(j, &p0, &p1, &c0, &c1);
  glider_gap8_maxpool_hwc(j->in, j->out, &j->p, p0, p1, c0, c1);
  pi_cl_team_barrier();
}

)";

constexpr const char* kDenseWorker = R"(static void PREFIX_dense_worker(void *arg) {
  const PREFIX_dense_job *j = (const PREFIX_dense_job *)arg;
  int32_t lo, hi;
  PREFIX_share(j->n, GLIDER_GAP8_CHANNEL_GRANULE, &lo, &hi);
  if (lo < hi) {
    glider_q8_requant q = j->q;
    uint8_t *out_u8 = j->last && !j->i32 ? j->out : NULL;
    int32_t *out_i32 = j->last && j->i32 ? (int32_t *)(void *)j->out : NULL;
    glider_gap8_dense(j->in, j->w, j->first ? j->bias : NULL, j->acc, out_u8, out_i32, j->k, lo, hi, &q);
  }
  pi_cl_team_barrier();
}

)";

constexpr const char* kSparseWorker = R"(/* Compressed tiles: rows split so that each core gets an equal share of the nonzeros. */
static void PREFIX_share_nnz(const uint16_t *row_ptr, int32_t n, int32_t *lo, int32_t *hi) {
  const int32_t total = row_ptr[n], id = pi_core_id();
  const int32_t t0 = (int32_t)(((int64_t)total * id) / PREFIX_CORES);
  const int32_t t1 = (int32_t)(((int64_t)total * (id + 1)) / PREFIX_CORES);
  int32_t r = 0;
  while (r < n && row_ptr[r] < t0) ++r;
  *lo = id == 0 ? 0 : r;
  while (r < n && row_ptr[r] < t1) ++r;
  *hi = id == PREFIX_CORES - 1 ? n : r;
}

/* A pruned layer: the portable kernels with the zero point per term (its bias is not
 * corrected), compressed rows where they are smaller than the dense block. */
static void PREFIX_sparse_worker(void *arg) {
  const PREFIX_dense_job *j = (const PREFIX_dense_job *)arg;
  int32_t lo, hi, i;
  const uint16_t *row_ptr = (const uint16_t *)(const void *)j->w;
  const uint16_t *col = row_ptr + j->n + 1;
  const int8_t *val = (const int8_t *)(const void *)(col + (j->csr ? row_ptr[j->n] : 0));
  if (j->csr) {
    PREFIX_share_nnz(row_ptr, j->n, &lo, &hi);
  } else {
    PREFIX_share(j->n, 1, &lo, &hi);
  }
  if (lo < hi && j->acc == NULL) {
    /* One input chunk: the whole dot product and its requantisation at once. */
    glider_q8_requant q = j->q;
    if (j->csr) {
      glider_q8_dense_csr_tile(j->in, row_ptr, col, val, j->bias, j->i32 ? NULL : j->out,
                               j->i32 ? (int32_t *)(void *)j->out : NULL, lo, hi, &q);
    } else {
      q.multiplier += lo;
      q.shift += lo;
      if (j->i32) {
        glider_q8_dense_i32_ref(j->in, j->w + lo * j->k, j->bias + lo, (int32_t *)(void *)j->out + lo, j->k, hi - lo, &q);
      } else {
        glider_q8_dense_ref(j->in, j->w + lo * j->k, j->bias + lo, j->out + lo, j->k, hi - lo, &q);
      }
    }
  } else if (lo < hi) {
    if (j->first) {
      for (i = lo; i < hi; ++i) j->acc[i] = j->bias[i];
    }
    if (j->csr) {
      glider_q8_dense_csr_tile_acc(j->in, row_ptr, col, val, j->q.in_zp, lo, hi, j->acc);
    } else {
      glider_q8_dense_acc(j->in, j->w, j->k, j->q.in_zp, lo, hi, j->acc);
    }
    if (j->last) {
      if (j->i32) {
        glider_q8_requant_i32(j->acc, (int32_t *)(void *)j->out, lo, hi, &j->q);
      } else {
        glider_q8_requant_u8(j->acc, j->out, lo, hi, &j->q);
      }
    }
  }
  pi_cl_team_barrier();
}

)";

constexpr KernelInfo kKernels[] = {
    {Kernel::Gap8Conv, ir::TiledKind::Conv, "glider_gap8_conv_hwc", "conv_worker", kConvWorker},
    {Kernel::Q8ConvPortable, ir::TiledKind::Conv, "glider_q8_conv2d_hwc_part", "conv_portable_worker", kConvPortableWorker},
    {Kernel::Gap8MaxPool, ir::TiledKind::Pool, "glider_gap8_maxpool_hwc", "pool_worker", kPoolWorker},
    {Kernel::Gap8Dense, ir::TiledKind::Dense, "glider_gap8_dense", "dense_worker", kDenseWorker},
    // The lowered IR names the accumulating use apart; the C function is glider_gap8_dense
    // with an accumulator (the worker passes j->acc).
    {Kernel::Gap8DenseAcc, ir::TiledKind::Dense, "glider_gap8_dense_acc", "dense_worker", kDenseWorker},
    {Kernel::Q8DenseCsr, ir::TiledKind::Dense, "glider_q8_dense_csr_tile", "sparse_worker", kSparseWorker},
};
static_assert(sizeof(kKernels) / sizeof(kKernels[0]) == kNumKernels, "one row per Kernel");

}  // namespace

const KernelInfo& kernel_info(Kernel k) {
  const KernelInfo& info = kKernels[static_cast<int>(k)];
  GLIDER_INTERNAL_CHECK(info.kernel == k, "the kernel table is out of order");
  return info;
}

std::optional<Kernel> parse_kernel(std::string_view name) {
  for (const KernelInfo& k : kKernels) {
    if (name == k.name) return k.kernel;
  }
  return std::nullopt;
}

}  // namespace glider::passes
