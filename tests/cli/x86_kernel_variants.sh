#!/usr/bin/env bash
# The x86 int8 code with each kernel variant of runtime/int8/glider_q8_x86_*.c (portable,
# AVX2, AVX-VNNI, AVX-512 VNNI, and AVX-512 VNNI with two OpenMP threads): bit-exact with
# glider's int8 reference on models with padding, max-pools, odd channel counts, a pruned
# FC1, the paper's strides, and the paper's 259x195 model, whose 18 MB FC1 takes the column
# layout that skips zero inputs. A variant this CPU cannot run is reported and skipped.
set -euo pipefail
glider="$1"; work="$2"
rm -rf "$work" && mkdir -p "$work"
root="$(cd "$(dirname "$0")/../.." && pwd)"
models=("$root/models/zoo/paper-64x48-t128/model.json" "$root/models/zoo/gotodoor-7x7-t128/model.json"
        "$root/tests/onnx/pool_pad_op13.onnx" "$root/tests/onnx/odd_channels_op14.onnx")
has() { grep -qw "$1" /proc/cpuinfo; }
variants=("portable|-O2")
if has avx2; then variants+=("avx2|-O3 -mavx2 -mfma"); else echo "skip avx2: not on this CPU"; fi
if has avx2 && has avx_vnni; then variants+=("avxvnni|-O3 -mavx2 -mfma -mavxvnni"); else echo "skip avxvnni: not on this CPU"; fi
if has avx512f && has avx512bw && has avx512vl && has avx512_vnni; then
  variants+=("avx512vnni|-O3 -mavx512f -mavx512bw -mavx512vl -mavx512vnni"
             "avx512vnni+openmp|-O3 -march=native -fopenmp")
else
  echo "skip avx512vnni: not on this CPU"
fi
# users build the emitted code with other compilers too: clang's warnings differ from gcc's
# (-Wunused-function stopped a portable -Werror build once)
if command -v clang > /dev/null; then
  variants+=("portable+clang|-O2|clang" "native+clang|-O3 -march=native|clang")
else
  echo "skip clang: not installed"
fi
"$glider" compile "${models[0]}" --target x86 --quant int8 -o "$work/code" > /dev/null
grep -q "glider_q8_conv2d_hwc_x86" "$work/code/policy.c"
grep -q "glider_q8_dense_i32_x86" "$work/code/policy.c"
"$glider" init-model --arch paper --image 259x195 --text-dim 128 --seed 0 -o "$work/paper259" > /dev/null
"$glider" compile "$work/paper259/model.json" --target x86 --quant int8 -o "$work/code259" > /dev/null
grep -q "glider_q8_dense_cols_x86" "$work/code259/policy.c" || { echo "FAIL: the 259x195 FC1 is not in the column layout"; exit 1; }
models+=("$work/paper259/model.json")
n=0
for v in "${variants[@]}"; do
  IFS='|' read -r name flags compiler <<< "$v"
  cc_args=()
  if [ -n "${compiler:-}" ]; then cc_args=(--cc "$compiler"); fi
  for m in "${models[@]}"; do
    inputs=3; [[ "$m" == */paper259/* ]] && inputs=2  # the big one: 8 cases, 1-2 s of reference each
    OMP_NUM_THREADS=2 "$glider" golden "$m" --target x86 --quant int8 --inputs "$inputs" --cflags "$flags" "${cc_args[@]}" \
      > "$work/g.txt" || {
      cat "$work/g.txt"; echo "FAIL: $name on $m"; exit 1; }
    grep -q "bit-exact" "$work/g.txt" || { cat "$work/g.txt"; echo "FAIL: $name on $m not bit-exact"; exit 1; }
    n=$((n + 1))
  done
  OMP_NUM_THREADS=2 "$glider" golden "${models[0]}" --target x86 --quant int8 --fc-density 0.25 --inputs 3 \
    --cflags "$flags" "${cc_args[@]}" > "$work/g.txt" || { cat "$work/g.txt"; echo "FAIL: $name pruned"; exit 1; }
  grep -q "bit-exact" "$work/g.txt"
  n=$((n + 1))
  echo "$name: bit-exact on ${#models[@]} models and a pruned FC1"
done
echo "x86 kernel variants: $n golden runs bit-exact"
