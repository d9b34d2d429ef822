#!/usr/bin/env bash
# --fc-density: FC1 pruned by magnitude and stored compressed: bit-exact against the int8
# reference on x86, GAP8 (host PMSIS), the simulator and rv32 under QEMU; float golden
# against the pruned float graph; sim prints the pruned/dense ratios.
set -euo pipefail
glider="$1"; work="$2"
rm -rf "$work" && mkdir -p "$work"
m="$(cd "$(dirname "$0")/../.." && pwd)/models/zoo/paper-64x48-t128/model.json"
"$glider" golden "$m" --target x86 --quant int8 --fc-density 0.25 --inputs 8 | tee "$work/g.txt"
grep -q "bit-exact" "$work/g.txt"
"$glider" golden "$m" --target x86 --quant float --fc-density 0.25 --inputs 4 > /dev/null
for t in gap8 sim; do
  "$glider" golden "$m" --target "$t" --quant int8 --fc-density 0.25 --inputs 4 > "$work/$t.txt" || { tail "$work/$t.txt"; exit 1; }
  grep -q "bit-exact" "$work/$t.txt"
done
"$glider" golden "$m" --target rv32 --quant int8 --fc-density 0.1 --inputs 2 > "$work/rv32.txt" || { tail "$work/rv32.txt"; exit 1; }
"$glider" compile "$m" --target gap8 --quant int8 --fc-density 0.25 -o "$work/gap8" > /dev/null
grep -q "pruned, [0-9]* tiles in" "$work/gap8/policy.c"
"$glider" tune "$m" --fc-density 0.1 > "$work/tune.txt"
grep -qE "^  fc1: weights [0-9]+ -> [0-9]+ B \(x0\.[0-9]+\), MACs 262144 -> 26214, cycles" "$work/tune.txt" || {
  cat "$work/tune.txt"; echo "FAIL: tune shows no pruned/dense comparison"; exit 1; }
"$glider" sim "$m" --fc-density 0.1 > "$work/sim.txt"
# Fewer bytes always; fewer cycles only where the bytes bound the layer: an L2-resident
# FC1 runs the scalar compressed-row kernel (14 cycles a stored weight, measured on
# GVSoC) against the SIMD dense one, and is slower at 10% density (docs/sparse.md).
grep -qE "^  fc1: L3->L2 [0-9]+ -> [0-9]+ B \(x[0-9.]+\), L2->L1 [0-9]+ -> [0-9]+ B \(x0\.[0-9]+\), cycles [0-9]+ -> [0-9]+ \(x[0-9.]+\)" "$work/sim.txt" || {
  cat "$work/sim.txt"; echo "FAIL: sim shows no pruned/dense L2->L1 ratio for fc1 below 1"; exit 1; }
"$glider" compile "$m" --target x86 --quant int8 --fc-density 0.1 -o "$work/sparse" > /dev/null
"$glider" compile "$m" --target x86 --quant int8 -o "$work/dense" > /dev/null
grep -q "glider_q8_dense_csr_x86" "$work/sparse/policy.c"
grep -qE "fc1: [0-9]+ of 262144 weights nonzero" "$work/sparse/policy.c"
"$glider" inspect "$m" --fc-density fc1=0.5 --print-after=sparsify > "$work/inspect.txt" 2>&1
grep -q "sparse=\[1\]" "$work/inspect.txt"

source "$(dirname "$0")/lib.sh"
expect_error '--fc-density "2": a density is a number in (0, 1]' -- "$glider" compile "$m" --target x86 --fc-density 2 -o "$work/x"
expect_error '"conv1", which is not a dense layer' -- "$glider" inspect "$m" --fc-density conv1=0.5
echo "PASS"
