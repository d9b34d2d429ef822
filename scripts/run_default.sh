#!/usr/bin/env bash
# README command (a): install what is needed, build, and run the main job on the shipped
# default model: inspect it (layer table before/after the passes), tune its GAP8 tiles
# with NLopt, compile it to GAP8 C with those tiles, and check the emitted code bit for
# bit against the int8 reference (host build with glider's host PMSIS, then 32-bit
# RISC-V under QEMU); the float x86 library and its golden check too.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
model=models/zoo/paper-64x48-t128/model.json
out=build/out/paper-64x48-t128
target=targets/gap8.json
build/bin/glider inspect "$model"
build/bin/glider tune "$model" --target-desc "$target" --tuner nlopt -o "$out/tiles.json"
build/bin/glider compile "$model" --target gap8 --quant int8 --target-desc "$target" --tiles "$out/tiles.json" -o "$out/gap8"
build/bin/glider golden "$model" --target gap8 --quant int8 --target-desc "$target" --tiles "$out/tiles.json" --inputs 20 --quiet
build/bin/glider golden "$model" --target rv32 --quant int8 --target-desc "$target" --tiles "$out/tiles.json" --inputs 5 --quiet
build/bin/glider compile "$model" --target x86 --quant float -o "$out/x86"
build/bin/glider golden "$model" --target x86 --quant float --inputs 20 --quiet
echo "main job done: GAP8 C in $out/gap8 (tiles: $out/tiles.json), x86 float C in $out/x86"
