#!/usr/bin/env bash
# The whole default test suite under AddressSanitizer + UndefinedBehaviorSanitizer
# (docs/reliability.md): a separate build in build-asan/. About 40 minutes on 2 cores, so
# not part of .ci/run; run it after changing a reader, a pass or the runtime.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh --no-build
# -Werror off: instrumented builds raise maybe-uninitialized warnings inside libtorch headers.
cmake -S . -B build-asan -DCMAKE_BUILD_TYPE=RelWithDebInfo -DGLIDER_SANITIZE=ON -DGLIDER_WERROR=OFF
cmake --build build-asan -j"$(nproc)"
# Leak checking stays on; a sanitizer report fails the test that triggered it.
export ASAN_OPTIONS=abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
ctest --test-dir build-asan -j2 --output-on-failure -LE torch "$@"
