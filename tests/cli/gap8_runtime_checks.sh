#!/usr/bin/env bash
# The host PMSIS runtime stops with a message naming the layer and the tile when a tile
# plan is wrong: an L1 buffer too small for its transfer, and a DMA past its L2 buffer.
set -euo pipefail
glider="$1"; work="$2"
src="$(cd "$(dirname "$0")/../.." && pwd)"
rm -rf "$work" && mkdir -p "$work"
"$glider" init-model --arch paper --image 64x48 --text-dim 32 -o "$work/m" > /dev/null
args=(--target gap8 --quant int8 --target-desc "$src/targets/gap8.json" --inputs 1 --quiet)
"$glider" golden "$work/m/model.json" "${args[@]}" --dir "$work/c" | grep "^golden: [0-9]"
cp -r "$work/c" "$work/l1" && cp -r "$work/c" "$work/l2"

expect_stop() {  # expect_stop DIR WANT...
  local dir="$1"; shift
  set +e; "$glider" golden "$work/m/model.json" "${args[@]}" --dir "$dir" --no-emit > "$dir.out" 2>&1; local status=$?; set -e
  cat "$dir.out"
  [ $status -ne 0 ] || { echo "FAIL: the corrupted plan ran to the end"; exit 1; }
  for want in "$@"; do grep -qF -- "$want" "$dir.out" || { echo "FAIL: no '$want' in the message"; exit 1; }; done
}
# conv2's L1 input buffer shrunk to half: the input DMA overflows it.
perl -0pi -e 's/(GLIDER_DMA_CHECK\("conv2 input", [^,]+, [^,]+, \d+, [^,]+, policy_L1 \+ \d+, )(\d+)/$1 . int($2 \/ 2)/e' "$work/l1/policy.c"
cmp -s "$work/c/policy.c" "$work/l1/policy.c" && { echo "FAIL: corruption 1 not applied"; exit 1; }
expect_stop "$work/l1" "glider host runtime: layer conv2, tile 0:" "conv2 input DMA" "overflows its" "L1 buffer"
# The logits' L2 buffer declared 8 bytes shorter: the output DMA runs past it.
sed -i -E 's/(GLIDER_DMA_CHECK\("logits output", [^,]+, \(policy_L2 \+ [0-9]+\), )24,/\116,/' "$work/l2/policy.c"
cmp -s "$work/c/policy.c" "$work/l2/policy.c" && { echo "FAIL: corruption 2 not applied"; exit 1; }
expect_stop "$work/l2" "glider host runtime: layer logits, tile 0:" "logits output DMA" "past the buffer"
echo "PASS"
