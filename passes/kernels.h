// The kernels of glider's GAP8 runtime (runtime/gap8/) that a lowered layer calls: one
// row each, the one place the compiler spells their names. lower() picks a Kernel, the
// lowered IR's text names it (and its parser reads it back) through this table, and the
// GAP8 backend emits the row's worker, the function each cluster core runs on its share
// of a tile, which calls the runtime kernel.
#pragma once

#include <cstdint>
#include <optional>
#include <string_view>

#include "ir/ops.h"

namespace glider::passes {

enum class Kernel : uint8_t {
  Gap8Conv,        // im2col and 4x2 SIMD blocks (Xpulp dot products)
  Q8ConvPortable,  // a convolution too wide for the im2col scratch: the portable kernel
  Gap8MaxPool,
  Gap8Dense,       // one input chunk: the dot products and the requantisation at once
  Gap8DenseAcc,    // several input chunks accumulated in L1 (int32), requantised after the last
  Q8DenseCsr,      // a pruned layer: compressed rows, the portable kernels
  kCount
};
constexpr int kNumKernels = static_cast<int>(Kernel::kCount);

struct KernelInfo {
  Kernel kernel;
  ir::TiledKind kind;  // the layers it computes
  const char* name;    // in the lowered IR's text
  const char* worker;  // the emitted worker function, after the prefix ("conv_worker": policy_conv_worker)
  // The worker's C (PREFIX stands for the symbol prefix); rows that share a worker share
  // its text, which the backend emits once.
  const char* worker_c;
};

const KernelInfo& kernel_info(Kernel k);
// The kernel whose lowered-IR name is `name`.
std::optional<Kernel> parse_kernel(std::string_view name);

}  // namespace glider::passes
