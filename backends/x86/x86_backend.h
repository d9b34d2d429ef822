// The x86 backend (float): a self-contained C99 library per model.
//
//   PREFIX.h            the API: PREFIX_init(), PREFIX_run(image, instruction_id, logits)
//   PREFIX.c            one kernel call per layer, static activation buffers
//   PREFIX_weights.c    weights as const arrays (or PREFIX_weights.bin, a blob loaded
//                       by PREFIX_init, when they exceed EmitOptions::embed_limit_bytes)
//   glider_f32.{h,c}    the runtime kernels it calls
//
// Output is deterministic and compiles with -std=c99 -Wall -Wextra -Werror.
#pragma once

#include <vector>

#include "backends/backend.h"

namespace glider::backends::x86 {

// Requires a deployed graph: no embedding or GRU left (run gru_to_vector_map), static
// shapes, one image input, and exactly one output with role action_logits.
std::vector<EmittedFile> emit(const ir::Graph& deployed, const EmitOptions& options);

}  // namespace glider::backends::x86
