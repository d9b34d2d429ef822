#!/usr/bin/env bash
# A policy that reads its previous action (glider-rl train --previous-action), end to end:
# the emitted x86 and GAP8 code are bit-exact with the int8 reference for every previous
# action (the golden harness cycles them), the compiled policy acts as the int8 reference
# in the environment, the header says the code reads it, and glider run takes it.
set -euo pipefail
glider="$1"; rl="$2"; work="$3"
rm -rf "$work" && mkdir -p "$work"
source "$(dirname "$0")/lib.sh"
"$rl" train --env drone-obstacles --image 32x24 --steps 256 --envs 4 --rollout 32 --minibatches 2 --epochs 1 \
  --text-dim 16 --threads 1 --previous-action -o "$work/run" > "$work/train.txt"
m="$work/run/model/model.json"
grep -q '"kind": "previous_action"' "$m" || { echo "FAIL: the model does not declare its previous-action input"; exit 1; }
calib="$work/run/model/calibration.npy"
[ -s "$calib" ] || { echo "FAIL: no calibration frames"; exit 1; }
# Orthogonal initialisation gives the previous action's FC1 columns real weight, so a wrong
# row in the emitted code shows as a mismatch.
for t in x86 gap8; do
  "$glider" golden "$m" --quant int8 --calib "$calib" --target "$t" --inputs 2 --quiet | tee "$work/golden_$t.txt"
  grep -q "cases pass (target $t, quant int8, bit-exact" "$work/golden_$t.txt"
done
"$glider" golden "$m" --target x86 --inputs 2 --quiet | tee "$work/golden_float.txt"
grep -q "cases pass (target x86, quant float" "$work/golden_float.txt"
"$glider" compile "$m" --quant int8 --calib "$calib" -o "$work/code" > /dev/null
grep -q "#define POLICY_PREVIOUS_ACTION 1" "$work/code/policy.h" || { echo "FAIL: the header does not say it reads the previous action"; exit 1; }
grep -q "int policy_set_previous_action(int action);" "$work/code/policy.h"
for p in int8 compiled; do
  "$rl" eval "$m" --env drone-obstacles --episodes 6 --policy "$p" | tee "$work/eval_$p.txt"
done
[ "$(grep -o 'success.*' "$work/eval_int8.txt")" = "$(grep -o 'success.*' "$work/eval_compiled.txt")" ] || {
  echo "FAIL: compiled and int8 reference disagree on a previous-action policy"; exit 1; }
"$glider" make-image "$m" -o "$work/frame.png" > /dev/null
"$glider" run "$m" --image "$work/frame.png" --instruction "fly to the red sphere" --previous-action yaw_left | tee "$work/run.txt"
grep -q "previous action 4" "$work/run.txt"
# The logits depend on the previous action: over all eight, they are not all the same.
for a in 0 1 2 3 4 5 6 7; do
  "$glider" run "$m" --image "$work/frame.png" --instruction "fly to the red sphere" --previous-action $a | sed -n '2,$p'
done | sort -u > "$work/logits.txt"
[ "$(wc -l < "$work/logits.txt")" -gt 9 ] || { echo "FAIL: the previous action changes no logit"; cat "$work/logits.txt"; exit 1; }
# The zoo's previous-action policy: its FC1 reads concat(image features, one-hot) and still
# gets the x86 column layout that skips zero inputs (1.8x faster there, docs/results.md).
zoo="$(dirname "$0")/../../models/zoo/drone-obstacles-paper-memory-129x97-t128/model.json"
"$glider" compile "$zoo" --quant int8 -o "$work/zoo_code" > /dev/null
grep -q "weights by column" "$work/zoo_code/policy.c" || { echo "FAIL: the memory model's FC1 lost the column layout"; exit 1; }
expect_error "not an action of" -- "$glider" run "$m" --image "$work/frame.png" --instruction "fly to the red sphere" --previous-action 8
echo "rl_previous_action: ok"
