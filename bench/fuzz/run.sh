#!/usr/bin/env bash
# Runs every libFuzzer target (fuzz/) for a set time and reports executions and findings.
#   bench/fuzz/run.sh [SECONDS_PER_TARGET=600] [TARGET...]
# Builds with clang (ASan + UBSan + coverage; signed overflow and float-to-int casts trap)
# in build-fuzz/. Each target reads the dictionary of extreme values for its format
# (fuzz/dict/: INT32/INT64 min and max, 2^31, 2^63 - 1, NaN and Inf) and starts from its
# committed seed corpus (fuzz/corpus/NAME, copied to build-fuzz/corpus/NAME, which keeps
# what the run finds interesting) under these limits: 5 s per input (a hang), 2 GB RSS,
# and no single allocation above 512 MB (an oversize allocation counts as a finding).
# Crashing inputs land in build-fuzz/findings/NAME/; after the fix, copy them to
# fuzz/regressions/NAME/ so the test suite replays them. Two targets run at a time.
set -euo pipefail
cd "$(dirname "$0")/../.."
seconds="${1:-600}"
shift || true
all=(compile const_graph model_json npy onnx safetensors target_desc tiles)
targets=("$@")
[ "${#targets[@]}" -gt 0 ] || targets=("${all[@]}")

scripts/setup.sh --no-build
if ! command -v clang++ >/dev/null || ! ls /usr/lib/llvm-*/lib/clang/*/lib/linux/libclang_rt.fuzzer-x86_64.a >/dev/null 2>&1; then
  sudo_cmd=()
  if [ "$(id -u)" -ne 0 ]; then sudo_cmd=(sudo); fi
  "${sudo_cmd[@]}" apt-get update
  "${sudo_cmd[@]}" apt-get install -y --no-install-recommends clang libclang-rt-14-dev
fi
CC=clang CXX=clang++ cmake -S . -B build-fuzz -DCMAKE_BUILD_TYPE=RelWithDebInfo -DGLIDER_FUZZ=ON -DGLIDER_BUILD_RL=OFF \
  -DGLIDER_BUILD_TESTS=OFF -DGLIDER_WERROR=OFF > /dev/null
cmake --build build-fuzz -j"$(nproc)" --target $(printf 'glider_fuzz_%s ' "${targets[@]}")

# The dictionary of extreme values each target starts from (fuzz/dict/).
dict_of() {
  case "$1" in
    onnx | const_graph) echo fuzz/dict/binary.dict ;;
    npy) echo fuzz/dict/npy.dict ;;
    *) echo fuzz/dict/json.dict ;;
  esac
}

run_one() {
  local t="$1" corpus="build-fuzz/corpus/$1" findings="build-fuzz/findings/$1"
  mkdir -p "$corpus" "$findings"
  cp -n fuzz/corpus/"$t"/* "$corpus"/ 2>/dev/null || true
  ASAN_OPTIONS=detect_leaks=1:allocator_may_return_null=0 \
    build-fuzz/bin/glider_fuzz_"$t" "$corpus" -max_total_time="$seconds" -timeout=5 -rss_limit_mb=2048 \
    -malloc_limit_mb=512 -max_len=262144 -print_final_stats=1 -artifact_prefix="$findings/" -dict="$(dict_of "$t")" \
    > "build-fuzz/$t.log" 2>&1 || true  # a finding exits non-zero: counted below
  grep -q 'stat::number_of_executed_units' "build-fuzz/$t.log" || { cat "build-fuzz/$t.log"; echo "fuzz: $t did not run"; exit 1; }
}
for ((i = 0; i < ${#targets[@]}; i += 2)); do
  run_one "${targets[i]}" &
  if [ $((i + 1)) -lt ${#targets[@]} ]; then run_one "${targets[i + 1]}" & fi
  wait
done

{
  echo "fuzzing: ${seconds} s per target, $(date -u +%Y-%m-%d), $(clang --version | head -1)"
  printf '%-12s %14s %10s %8s %9s\n' target executions exec/s corpus findings
  for t in "${targets[@]}"; do
    log="build-fuzz/$t.log"
    execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo "?")
    rate=$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo "?")
    n=$(ls "build-fuzz/corpus/$t" | wc -l)
    found=$(ls "build-fuzz/findings/$t" | wc -l)
    printf '%-12s %14s %10s %8s %9s\n' "$t" "$execs" "$rate" "$n" "$found"
  done
} | tee build-fuzz/summary.txt
# Any finding fails the run (counted outside the pipeline, whose subshell cannot set it).
status=0
for t in "${targets[@]}"; do
  [ -z "$(ls "build-fuzz/findings/$t")" ] || status=1
done
exit "$status"
