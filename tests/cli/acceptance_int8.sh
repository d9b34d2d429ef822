#!/usr/bin/env bash
# Issue 3's acceptance: int8 golden bit-exact on init-model models of both architectures
# at 64x48 and 259x195 (50 images x every instruction), with logits SQNR >= 25 dB and
# action agreement >= 95% against float; one case calibrates from a .npy file.
set -euo pipefail
glider="$1"; work="$2"
rm -rf "$work" && mkdir -p "$work"
check() {  # check LOG: the golden summary passed and the accuracy floors hold
  grep -q "cases pass (target x86, quant int8, bit-exact" "$1" && ! grep -q -- "-- FAILED" "$1" \
    || { echo "FAIL: int8 golden"; exit 1; }
  local line; line=$(grep "^logits SQNR" "$1")
  awk -v l="$line" 'BEGIN { split(l, f, " "); sqnr = f[3]; sub(/.*\(/, "", l); sub(/%.*/, "", l);
    if (sqnr + 0 < 25 || l + 0 < 95) { print "FAIL: " sqnr " dB, " l "% agreement"; exit 1 } }'
}
for arch in paper minigrid; do
  for size in 64x48 259x195; do
    "$glider" init-model --arch $arch --image $size -o "$work/$arch-$size" > /dev/null
    "$glider" golden "$work/$arch-$size/model.json" --target x86 --quant int8 --inputs 50 --quiet --compare-float \
      | tee "$work/$arch-$size.log" | grep -E "^(logits|golden)"
    check "$work/$arch-$size.log"
  done
done
# Calibration from recorded frames (.npy, N x H x W x C uint8).
"$glider" make-image "$work/paper-64x48/model.json" --count 24 --seed 777 -o "$work/calib.npy"
"$glider" golden "$work/paper-64x48/model.json" --quant int8 --calib "$work/calib.npy" --inputs 20 --quiet --compare-float \
  | tee "$work/calib.log" | grep -E "^(logits|golden)"
! grep -q "synthetic" "$work/calib.log" || { echo "FAIL: --calib was not used"; exit 1; }
check "$work/calib.log"
echo "PASS"
