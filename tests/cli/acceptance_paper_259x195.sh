#!/usr/bin/env bash
# Issue 2's acceptance on the paper's model at 259x195, text width 128: the layer table
# has MAC totals, the deployed graph has no embedding/GRU and a zero-MAC text branch, and
# the emitted x86 C passes the golden check on 20 images x every instruction.
set -euo pipefail
glider="$1"; work="$2"
rm -rf "$work" && mkdir -p "$work"
"$glider" init-model --arch paper --image 259x195 --text-dim 128 -o "$work/m"
"$glider" inspect "$work/m/model.json" > "$work/inspect.txt"
cat "$work/inspect.txt"
grep -q "^total .* 79,189,504" "$work/inspect.txt" || { echo "FAIL: as-trained MAC total missing"; exit 1; }
deployed=$(sed -n '/== deployed/,$p' "$work/inspect.txt")
if grep -qE "^(embed|gru) " <<<"$deployed"; then echo "FAIL: embedding/gru survive the passes"; exit 1; fi
grep -q "text-branch MACs per inference: 372736 as trained, 0 deployed" "$work/inspect.txt" \
  || { echo "FAIL: the text branch still costs MACs"; exit 1; }
"$glider" golden "$work/m/model.json" --target x86 --quant float --inputs 20 --quiet
echo "PASS"
