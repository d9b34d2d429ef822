#!/usr/bin/env bash
# README command (a): install what is needed, build, and run the main job on the shipped
# default model, a PPO-trained gotodoor policy (models/zoo/gotodoor-7x7-t128): inspect it
# (layer table before/after the passes), tune its GAP8 tiles with NLopt, compile it to GAP8 C with those tiles, check the emitted
# code bit for bit against the int8 reference (host build with glider's host PMSIS, then
# 32-bit RISC-V under QEMU), and run the emitted int8 code inside the environment to
# measure its success rate against the float policy's, greedy (what policy_run does) and
# sampled. int8 is calibrated on the 256 frames the model carries (its calibration.npy).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
name=gotodoor-7x7-t128
model=models/zoo/$name/model.json
out=build/out/$name
target=targets/gap8.json
mkdir -p "$out"
build/bin/glider inspect "$model"
q=(--quant int8 --target-desc "$target")
build/bin/glider tune "$model" "${q[@]}" --tuner nlopt -o "$out/tiles.json"
build/bin/glider compile "$model" --target gap8 "${q[@]}" --tiles "$out/tiles.json" -o "$out/gap8"
build/bin/glider golden "$model" --target gap8 "${q[@]}" --tiles "$out/tiles.json" --inputs 20 --quiet
build/bin/glider golden "$model" --target rv32 "${q[@]}" --tiles "$out/tiles.json" --inputs 5 --quiet
build/bin/glider compile "$model" --target x86 --quant int8 -o "$out/x86"
build/bin/glider-rl eval "$model" --env gotodoor --episodes 500 --policy float
build/bin/glider-rl eval "$model" --env gotodoor --episodes 500 --policy compiled --code "$out/x86"
build/bin/glider-rl eval "$model" --env gotodoor --episodes 500 --policy float --sample
build/bin/glider-rl eval "$model" --env gotodoor --episodes 500 --policy compiled --code "$out/x86" --sample
echo "main job done: GAP8 C in $out/gap8 (tiles: $out/tiles.json), x86 int8 C in $out/x86"
