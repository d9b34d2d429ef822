#!/usr/bin/env bash
# The golden check can fail: after one weight in the emitted C is changed it reports FAIL
# and exits 1; a corrupted external blob is refused when loaded.
set -euo pipefail
glider="$1"; work="$2"
rm -rf "$work" && mkdir -p "$work"
"$glider" init-model --arch paper --image 64x48 --text-dim 32 -o "$work/m"
"$glider" golden "$work/m/model.json" --inputs 3 --dir "$work/c" --quiet
# Change the first weight of conv1 to a large value.
sed -i '0,/^const float policy_w_conv1_weight/{n;s/^  [^,]*,/  1000.0f,/}' "$work/c/policy_weights.c"
grep -q "1000.0f" "$work/c/policy_weights.c" || { echo "FAIL: the corruption was not applied"; exit 1; }
set +e
"$glider" golden "$work/m/model.json" --inputs 3 --dir "$work/c" --no-emit > "$work/out.txt" 2>&1
status=$?
set -e
cat "$work/out.txt"
[ $status -eq 1 ] || { echo "FAIL: expected exit 1 for corrupted weights, got $status"; exit 1; }
grep -q "^FAIL image" "$work/out.txt" && grep -q -- "-- FAILED" "$work/out.txt"

# External blob: flip one byte in the payload.
"$glider" golden "$work/m/model.json" --inputs 2 --dir "$work/b" --embed-limit-mb 0 --quiet
printf '\x55' | dd of="$work/b/policy_weights.bin" bs=1 seek=4000 conv=notrunc status=none
set +e
"$glider" golden "$work/m/model.json" --inputs 2 --dir "$work/b" --no-emit > "$work/out2.txt" 2>&1
status=$?
set -e
cat "$work/out2.txt"
[ $status -ne 0 ] || { echo "FAIL: a corrupted weights blob was accepted"; exit 1; }
grep -q "cannot load weights" "$work/out2.txt"

# int8: the check is bit-exact, so changing one int8 weight by one step must fail.
"$glider" golden "$work/m/model.json" --quant int8 --inputs 3 --dir "$work/q" --quiet
awk 'done == 0 && /^const int8_t policy_w_conv1_weight/ { print; getline; n = split($0, v, ",");
       v[1] = (v[1] + 0 >= 127) ? "  126" : "  " (v[1] + 1); line = v[1]; for (i = 2; i <= n; ++i) line = line "," v[i];
       print line; done = 1; next } { print }' "$work/q/policy_weights.c" > "$work/q/w.tmp"
cmp -s "$work/q/w.tmp" "$work/q/policy_weights.c" && { echo "FAIL: the int8 corruption was not applied"; exit 1; }
mv "$work/q/w.tmp" "$work/q/policy_weights.c"
set +e
"$glider" golden "$work/m/model.json" --quant int8 --inputs 3 --dir "$work/q" --no-emit > "$work/out3.txt" 2>&1
status=$?
set -e
tail -3 "$work/out3.txt"
[ $status -eq 1 ] || { echo "FAIL: expected exit 1 for a one-step int8 weight change, got $status"; exit 1; }
echo "PASS"
