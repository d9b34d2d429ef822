// The x86 backend: a self-contained C99 library per model, float or integer-only int8.
//
//   PREFIX.h            the API: PREFIX_init(), PREFIX_run(image, instruction_id, logits)
//   PREFIX.c            one kernel call per layer, static activation buffers
//   PREFIX_weights.c    weights as const arrays (or PREFIX_weights.bin, a blob loaded
//                       by PREFIX_init, when they exceed EmitOptions::embed_limit_bytes)
//   runtime             float: glider_f32.{h,c}; int8: glider_q8.{h,c} and the host kernels
//                       glider_q8_x86.{h,c} (AVX-512 VNNI, AVX-VNNI, AVX2 or portable, as
//                       the C compiler's flags allow; weights packed at compile time)
//
// Output is deterministic and compiles with -std=c99 -Wall -Wextra -Werror. Whole layers:
// it reads no tiles (it is registered as not needing a target, backends/backend.cpp).
#pragma once

#include <vector>

#include "backends/backend.h"

namespace glider::backends::x86 {

// Requires a deployed graph: no embedding or GRU left (run gru_to_vector_map), static
// shapes, one image input, and exactly one output with role action_logits.
EmitResult emit(const ir::Graph& deployed, const EmitOptions& options);
std::string unsupported(const ir::Graph& deployed, const ir::Node& node);  // "" if supported
std::vector<const char*> runtime_files(bool int8);

}  // namespace glider::backends::x86
