#!/usr/bin/env bash
# `glider run` on a PNG: declared instructions, free text through the GRU, and the errors
# for undeclared instructions and unknown words (exit 2, message lists what is allowed).
set -euo pipefail
glider="$1"; work="$2"
rm -rf "$work" && mkdir -p "$work"
"$glider" init-model --arch minigrid --image 56x56 --text-dim 32 -o "$work/m"
"$glider" make-image "$work/m/model.json" -o "$work/frame.png" --seed 4
"$glider" run "$work/m/model.json" --instruction "go to the red door" --image "$work/frame.png" | tee "$work/run.txt"
grep -qE "^action [0-6] \((left|right|forward|pickup|drop|toggle|done)\)" "$work/run.txt"
[ "$(grep -cE '^ +[0-9]+ ' "$work/run.txt")" -eq 7 ] || { echo "FAIL: expected 7 logits"; exit 1; }

source "$(dirname "$0")/lib.sh"
expect_error 'declared instructions are "go to the red door"' -- \
  "$glider" run "$work/m/model.json" --instruction "go to the door please" --image "$work/frame.png"
"$glider" run "$work/m/model.json" --instruction "go through the red door" --image "$work/frame.png" --any-instruction \
  | grep -q "free text through the GRU"
expect_error 'unknown word "please"' -- \
  "$glider" run "$work/m/model.json" --instruction "go to the door please" --image "$work/frame.png" --any-instruction
"$glider" init-model --arch paper --image 64x48 -o "$work/p"
expect_error 'resize the image' -- "$glider" run "$work/p/model.json" --instruction "fly to the red sphere" --image "$work/frame.png"
echo "PASS"
