#!/usr/bin/env bash
# Issue 5's acceptance: the GAP8 code, with tiles from `glider tune --tuner nlopt`, is
# bit-exact with the int8 reference on the host (host PMSIS, under ASan + UBSan) for 20
# images and on 32-bit RISC-V under QEMU for 5, on paper 64x48, paper 129x97 (FC1's
# weights stream from L3) and minigrid 64x48 (max-pool); the rv32 build references no
# soft-float helper.
set -euo pipefail
glider="$1"; work="$2"
src="$(cd "$(dirname "$0")/../.." && pwd)"
target="$src/targets/gap8.json"
rm -rf "$work" && mkdir -p "$work"
for spec in paper:64x48 paper:129x97 minigrid:64x48; do
  arch=${spec%%:*}; size=${spec##*:}; m="$work/$arch-$size"
  "$glider" init-model --arch $arch --image $size -o "$m" > /dev/null
  "$glider" tune "$m/model.json" --target-desc "$target" --tuner nlopt -o "$m/tiles.json" > "$m/tune.txt"
  common=(--quant int8 --target-desc "$target" --tiles "$m/tiles.json")
  "$glider" compile "$m/model.json" --target gap8 "${common[@]}" -o "$m/c" > /dev/null
  grep -q "pi_cl_team_fork" "$m/c/policy.c" && grep -q "pi_cl_dma_cmd_2d" "$m/c/policy.c"
  "$glider" golden "$m/model.json" --target gap8 "${common[@]}" --inputs 20 --sanitize --quiet | tee "$m/gap8.txt" | grep "^golden: [0-9]"
  grep -q "cases pass (target gap8, quant int8, bit-exact" "$m/gap8.txt" && ! grep -q -- "-- FAILED" "$m/gap8.txt"
  "$glider" golden "$m/model.json" --target rv32 "${common[@]}" --inputs 5 --quiet --dir "$m/rv32" | tee "$m/rv32.txt" \
    | grep -E "^golden: [0-9]|golden.elf"
  grep -q "cases pass (target rv32, quant int8, bit-exact" "$m/rv32.txt" && ! grep -q -- "-- FAILED" "$m/rv32.txt"
  if riscv64-unknown-elf-nm "$m/rv32/.golden/golden.elf" | awk '{print $NF}' | grep -E '^__[a-z]*(sf|df|tf)[a-z0-9]*$'; then
    echo "FAIL: the rv32 build references soft-float helpers"; exit 1
  fi
done
# Bring-up checksums: every layer's, on host and rv32, equal the reference interpreter's.
m="$work/paper-129x97"
"$glider" golden "$m/model.json" --target gap8 --quant int8 --target-desc "$target" --tiles "$m/tiles.json" --inputs 2 \
  --quiet --checksums | tee "$m/sum.txt" | grep "checksums"
grep -q "per-layer checksums compared with the reference interpreter, all equal" "$m/sum.txt"
"$glider" golden "$m/model.json" --target rv32 --quant int8 --target-desc "$target" --tiles "$m/tiles.json" --inputs 1 \
  --quiet --checksums | tee "$m/sum32.txt" | grep "checksums"
grep -q "all equal" "$m/sum32.txt"
grep -q "weights from L3" "$work/paper-129x97/c/policy.c" && grep -q "pi_cl_ram_read(" "$work/paper-129x97/c/policy.c" \
  || { echo "FAIL: paper 129x97 should stream FC1 from L3"; exit 1; }
# The paper's deployment keeps the vector map as FC1's input (--fold never): a quantised
# concat of the image features and the table row, still bit-exact, on the host and rv32.
m="$work/paper-64x48"
for t in gap8 rv32; do
  "$glider" golden "$m/model.json" --target $t --quant int8 --fold never --target-desc "$target" --inputs 3 --quiet \
    | grep -E "^golden: [0-9]+/[0-9]+ cases pass \(target $t, quant int8, bit-exact" || { echo "FAIL: $t --fold never"; exit 1; }
done
# The issue's own form: the GAP8 targets default to int8 and targets/gap8.json (tuning the tiles).
"$glider" golden "$work/paper-64x48/model.json" --target gap8 --inputs 2 --quiet | grep -q "cases pass (target gap8, quant int8, bit-exact"
"$glider" golden "$work/paper-64x48/model.json" --target rv32 --inputs 1 --quiet | grep -q "cases pass (target rv32, quant int8, bit-exact"
# The emitted GAP8 code compiles strictly on its own against the host PMSIS headers.
cc -std=c99 -Wall -Wextra -Werror -pedantic -I "$work/paper-64x48/c" -I "$work/paper-64x48/rv32/.golden/pmsis_host" \
  -c "$work/paper-64x48/c/policy.c" -o "$work/policy.o"
echo "PASS"
