// What every fuzz target shares. A target is one function,
//
//   GLIDER_FUZZ_TARGET(name) { ...parse `data`/`size`... }
//
// that feeds the bytes to one reader (or the whole compile path). A UserError is the
// expected outcome for bad input and is swallowed; anything else escaping -- an
// InternalError, a std::exception from a library, a sanitizer report, a crash, a hang,
// an allocation above libFuzzer's -malloc_limit_mb -- is a finding.
//
// Built twice (fuzz/CMakeLists.txt): with libFuzzer under clang (GLIDER_FUZZ=ON,
// bench/fuzz/run.sh), and always as a replay binary that runs the committed corpus and
// regression inputs through the same function in the ordinary test suite.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>
#include <typeinfo>

#include "ir/support.h"

namespace glider::fuzz {

// Runs body(); returns normally on success or UserError, aborts on anything else.
template <typename Body>
void run_guarded(const char* target, Body&& body) {
  try {
    body();
  } catch (const UserError&) {
    // bad input, reported the way it should be
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fuzz target %s: %s escaped: %s\n", target, typeid(e).name(), e.what());
    std::abort();
  }
}

}  // namespace glider::fuzz

#define GLIDER_FUZZ_TARGET(name)                                                  \
  static void glider_fuzz_body(const uint8_t* data, size_t size);                \
  extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {      \
    glider::fuzz::run_guarded(name, [&] { glider_fuzz_body(data, size); });      \
    return 0;                                                                     \
  }                                                                               \
  static void glider_fuzz_body(const uint8_t* data, size_t size)
