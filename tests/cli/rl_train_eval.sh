#!/usr/bin/env bash
# glider-rl train (a tiny run), record, and eval with the float, int8 and compiled policies;
# errors for mismatched models and bad options (exit 2 with a message).
set -euo pipefail
rl="$1"; work="$2"
rm -rf "$work" && mkdir -p "$work"
"$rl" train --env drone --image 32x24 --steps 512 --envs 4 --rollout 32 --minibatches 2 --epochs 1 --text-dim 16 \
  --threads 1 --checkpoint-every 2 -o "$work/run" | tee "$work/train.txt"
grep -q "^\[drone\] step 128/512 " "$work/train.txt"
grep -q "ETA" "$work/train.txt"
for f in config.json log.csv model/model.json model/model.safetensors checkpoint/state.json; do
  [ -s "$work/run/$f" ] || { echo "FAIL: missing $f"; exit 1; }
done
[ "$(wc -l < "$work/run/log.csv")" -eq 5 ] || { echo "FAIL: log.csv should hold a header and 4 rows"; exit 1; }
# --steps rounds up to whole rollouts (4 x 32 = 128 steps each) and says so.
"$rl" train --env drone --image 32x24 --steps 500 --envs 4 --rollout 32 --minibatches 2 --epochs 1 --text-dim 16 \
  --threads 1 --stop-after 1 -o "$work/rounded" > "$work/rounded.txt"
grep -q "^training 512 steps: 500 rounded up to 4 whole rollouts of 4 environments x 32 steps" "$work/rounded.txt" || {
  echo "FAIL: no rounding message"; cat "$work/rounded.txt"; exit 1; }
grep -q "^\[drone\] step 128/512 " "$work/rounded.txt"
grep -q '"update": 1,' "$work/rounded/checkpoint/state.json" || { echo "FAIL: --stop-after 1 wrote no checkpoint"; exit 1; }
# Running the same command again finds the finished run and changes nothing.
"$rl" train --env drone --image 32x24 --steps 512 --envs 4 --rollout 32 --minibatches 2 --epochs 1 --text-dim 16 \
  --threads 1 --checkpoint-every 2 -o "$work/run" > "$work/rerun.txt"
grep -q "resuming" "$work/rerun.txt"
[ "$(wc -l < "$work/run/log.csv")" -eq 5 ] || { echo "FAIL: a re-run changed the log"; exit 1; }

"$rl" record --env drone --size 32x24 --episodes 4 --max-frames 100 -o "$work/calib.npy" > "$work/record.txt"
grep -q "recorded" "$work/record.txt"
head -c 6 "$work/calib.npy" | od -An -c | grep -q "N   U   M   P   Y"
m="$work/run/model/model.json"
for p in float int8 compiled; do
  "$rl" eval "$m" --env drone --episodes 5 --policy "$p" --calib "$work/calib.npy" | tee "$work/eval_$p.txt"
  grep -qE "success [0-9.]+% \([0-9]+/5\)" "$work/eval_$p.txt"
  # Timed-out episodes are described by their last actions, and the counts agree.
  n=$(grep -oE "[0-9]+ timed out$" "$work/eval_$p.txt" | grep -oE "^[0-9]+")
  if [ "$n" -gt 0 ]; then
    grep -qE "^timed out: $n episodes, [0-9]+ of them repeating one action for their last 50 steps; their last 50 actions: " \
      "$work/eval_$p.txt" || { echo "FAIL: no account of the $n timed-out episodes"; exit 1; }
    timeouts_seen=1
  fi
done
[ "${timeouts_seen:-0}" = 1 ] || { echo "FAIL: the tiny policy no longer times out: the timeout account went untested"; exit 1; }
# The int8 reference and the emitted code take the same actions: identical results.
[ "$(grep -o 'success.*' "$work/eval_int8.txt")" = "$(grep -o 'success.*' "$work/eval_compiled.txt")" ] || {
  echo "FAIL: compiled and int8 reference disagree"; exit 1; }
"$rl" eval "$m" --env drone --episodes 3 --instructions heldout --sample > "$work/heldout.txt"
grep -q "heldout instructions, float policy, sampled actions" "$work/heldout.txt"
# A temperature near 0 samples the argmax: the greedy run's result; T=1 is plain --sample.
"$rl" eval "$m" --env drone --episodes 3 --sample --temperature 0.01 > "$work/cold.txt"
"$rl" eval "$m" --env drone --episodes 3 > "$work/greedy3.txt"
grep -q "sampled actions, temperature 0.01" "$work/cold.txt"
[ "$(grep -o 'success.*' "$work/cold.txt")" = "$(grep -o 'success.*' "$work/greedy3.txt")" ] || {
  echo "FAIL: sampling at temperature 0.01 is not the argmax"; exit 1; }

source "$(dirname "$0")/lib.sh"
expect_error "8 actions, but boxroom has 3" -- "$rl" eval "$m" --env boxroom --episodes 1
expect_error "holds a checkpoint of a different configuration" -- \
  "$rl" train --env drone --image 32x24 --steps 512 --envs 4 --rollout 32 --minibatches 2 --epochs 1 --text-dim 16 \
  --threads 1 --checkpoint-every 2 --seed 5 -o "$work/run"
expect_error "--minibatches must divide" -- "$rl" train --env drone --minibatches 3 -o "$work/x"
# Training under domain randomisation is part of the run's identity; its model carries
# calibration frames recorded under it.
"$rl" train --env drone --image 32x24 --steps 256 --envs 4 --rollout 32 --minibatches 2 --epochs 1 --text-dim 16 \
  --threads 1 --seed 5 --domain-randomization -o "$work/dr" > "$work/dr.txt"
grep -q '"domain_randomization": true' "$work/dr/config.json"
grep -q '"calibration": "calibration.npy"' "$work/dr/model/model.json"
expect_error "holds a checkpoint of a different configuration" -- \
  "$rl" train --env drone --image 32x24 --steps 256 --envs 4 --rollout 32 --minibatches 2 --epochs 1 --text-dim 16 \
  --threads 1 --seed 5 -o "$work/dr"
expect_error "--domain-randomization is for boxroom and the drone arenas" -- "$rl" train --env gotodoor --domain-randomization -o "$work/y"
expect_error "--randomized-fraction needs --domain-randomization" -- "$rl" train --env drone --randomized-fraction 0.5 -o "$work/y"
expect_error "--randomized-fraction must be in (0, 1]" -- "$rl" train --env drone --domain-randomization --randomized-fraction 0 -o "$work/y"
expect_error "no such file" -- "$rl" eval "$work/nope.json" --env drone
expect_error "--temperature needs --sample" -- "$rl" eval "$m" --env drone --episodes 1 --temperature 0.5
echo "PASS"
