#!/usr/bin/env bash
# Compiling the same model twice gives byte-identical C, for embedded and external weights.
set -euo pipefail
glider="$1"; work="$2"
rm -rf "$work" && mkdir -p "$work"
"$glider" init-model --arch minigrid --image 56x56 --text-dim 32 -o "$work/m"
for mode in embedded external; do
  limit=16; [ "$mode" = external ] && limit=0
  # The same command twice (the header records the command line, -o included).
  "$glider" compile "$work/m/model.json" --target x86 --quant float --embed-limit-mb $limit -o "$work/$mode"
  mv "$work/$mode" "$work/$mode.first"
  "$glider" compile "$work/m/model.json" --target x86 --quant float --embed-limit-mb $limit -o "$work/$mode"
  diff -r "$work/$mode.first" "$work/$mode" || { echo "FAIL: $mode output differs between runs"; exit 1; }
done
# GAP8: tuned, tiled, int8.
gap8=(--target gap8 --quant int8 --target-desc "$(cd "$(dirname "$0")/../.." && pwd)/targets/gap8.json")
"$glider" compile "$work/m/model.json" "${gap8[@]}" -o "$work/gap8" > /dev/null
mv "$work/gap8" "$work/gap8.first"
"$glider" compile "$work/m/model.json" "${gap8[@]}" -o "$work/gap8" > /dev/null
diff -r "$work/gap8.first" "$work/gap8" || { echo "FAIL: gap8 output differs between runs"; exit 1; }
test -f "$work/embedded/policy_weights.c" && test -f "$work/external/policy_weights.bin"
# The emitted library compiles on its own, strictly.
cc -std=c99 -Wall -Wextra -Werror -pedantic -c "$work/embedded/policy.c" -o "$work/policy.o" -I "$work/embedded"
echo "PASS"
