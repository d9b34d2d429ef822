#!/usr/bin/env bash
# --fc-density: FC1 pruned by magnitude, stored as compressed rows in the x86 int8 code,
# bit-exact against the int8 reference; float golden against the pruned float graph; the
# GAP8 backend refuses pruned layers with a clear message (not supported there yet).
set -euo pipefail
glider="$1"; work="$2"
rm -rf "$work" && mkdir -p "$work"
m="$(cd "$(dirname "$0")/../.." && pwd)/models/zoo/paper-64x48-t128/model.json"
"$glider" golden "$m" --target x86 --quant int8 --fc-density 0.25 --inputs 8 | tee "$work/g.txt"
grep -q "bit-exact" "$work/g.txt"
"$glider" golden "$m" --target x86 --quant float --fc-density 0.25 --inputs 4 > /dev/null
"$glider" compile "$m" --target x86 --quant int8 --fc-density 0.1 -o "$work/sparse" > /dev/null
"$glider" compile "$m" --target x86 --quant int8 -o "$work/dense" > /dev/null
grep -q "glider_q8_dense_csr_ref" "$work/sparse/policy.c"
grep -qE "fc1: [0-9]+ of 262144 weights nonzero" "$work/sparse/policy.c"
"$glider" inspect "$m" --fc-density fc1=0.5 --print-after=sparsify 2>&1 | grep -q "sparse=\[1\]"

expect_error() {  # expect_error SUBSTRING -- command...
  local want="$1"; shift 2
  set +e; "$@" > "$work/err.txt" 2>&1; local status=$?; set -e
  cat "$work/err.txt"
  [ $status -eq 2 ] || { echo "FAIL: expected exit 2, got $status: $*"; exit 1; }
  grep -qF -- "$want" "$work/err.txt" || { echo "FAIL: message lacks '$want'"; exit 1; }
}
expect_error 'the GAP8 code does not yet stream compressed weights' -- "$glider" golden "$m" --target gap8 --quant int8 --fc-density 0.25
expect_error '--fc-density "2": a density is a number in (0, 1]' -- "$glider" compile "$m" --target x86 --fc-density 2 -o "$work/x"
expect_error '"conv1", which is not a dense layer' -- "$glider" inspect "$m" --fc-density conv1=0.5
echo "PASS"
