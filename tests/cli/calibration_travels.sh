#!/usr/bin/env bash
# Issue 27: the default model carries its calibration frames, so the README's compile line
# without --calib gives int8 code that acts like the float policy in the environment
# (greedy, 500 episodes, within 1 point); `glider-rl export` records such frames for any
# model; a model without them gets the loud synthetic warning with the measured agreement.
set -euo pipefail
glider="$1"; rl="$2"; work="$3"
rm -rf "$work" && mkdir -p "$work"
root="$(cd "$(dirname "$0")/../.." && pwd)"
m="$root/models/zoo/gotodoor-7x7-t128/model.json"

"$glider" compile "$m" --target x86 --quant int8 -o "$work/code" > "$work/compile.txt" 2>&1
grep -q "calibrating on the model's own 256 recorded frames" "$work/compile.txt" || {
  cat "$work/compile.txt"; echo "FAIL: compile did not use the model's calibration.npy"; exit 1; }
! grep -q "synthetic" "$work/compile.txt" || { echo "FAIL: synthetic calibration with frames at hand"; exit 1; }
pct() { grep -o "success [0-9.]*%" "$1" | head -1 | tr -dc '0-9.'; }
"$rl" eval "$m" --env gotodoor --episodes 500 --policy float > "$work/float.txt"
"$rl" eval "$m" --env gotodoor --episodes 500 --policy compiled --code "$work/code" > "$work/compiled.txt"
f=$(pct "$work/float.txt"); c=$(pct "$work/compiled.txt")
echo "greedy success: float $f%, compiled int8 (no --calib) $c%"
awk -v f="$f" -v c="$c" 'BEGIN { d = f - c; if (d < 0) d = -d; exit !(d <= 1.0) }' || {
  echo "FAIL: compiled int8 is more than 1 point from float"; exit 1; }

# A copy without the frames: synthetic calibration, said loudly, with the agreement measured.
mkdir -p "$work/bare"
cp "$root/models/zoo/gotodoor-7x7-t128/model.safetensors" "$work/bare/"
/usr/bin/python3 -c 'import json, sys; d = json.load(open(sys.argv[1])); d.pop("calibration"); json.dump(d, open(sys.argv[2], "w"), indent=2)' \
  "$m" "$work/bare/model.json"
"$glider" compile "$work/bare/model.json" --target x86 --quant int8 -o "$work/bare-code" > "$work/bare.txt" 2>&1
grep -q "WARNING: no calibration frames" "$work/bare.txt" && grep -q "int8 vs float action agreement on the 16 synthetic" "$work/bare.txt" || {
  cat "$work/bare.txt"; echo "FAIL: the synthetic fallback is not said plainly"; exit 1; }
# glider-rl export gives it frames; then compile uses them.
"$rl" export "$work/bare/model.json" --env gotodoor --frames 64 > "$work/export.txt"
grep -q '"calibration": "calibration.npy"' "$work/bare/model.json"
"$glider" compile "$work/bare/model.json" --target x86 --quant int8 -o "$work/bare-code2" > "$work/bare2.txt" 2>&1
grep -q "model's own 64 recorded frames" "$work/bare2.txt" || { cat "$work/bare2.txt"; echo "FAIL: exported frames not used"; exit 1; }
# A model.json naming frames that are not there is refused with the field.
rm "$work/bare/calibration.npy"
source "$root/tests/cli/lib.sh"
expect_error "field 'calibration'" -- "$glider" compile "$work/bare/model.json" --target x86 --quant int8 -o "$work/x"
echo "PASS"
