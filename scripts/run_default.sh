#!/usr/bin/env bash
# README command (a): install what is needed, build, and run the main job on the shipped
# default model: inspect it (layer table before/after the passes), compile it to x86 C,
# and check the emitted code against the reference interpreter.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
model=models/zoo/paper-64x48-t128/model.json
out=build/out/paper-64x48-t128
build/bin/glider inspect "$model"
build/bin/glider compile "$model" --target x86 --quant float -o "$out"
build/bin/glider golden "$model" --target x86 --quant float --inputs 20 --quiet
echo "main job done: C library in $out"
