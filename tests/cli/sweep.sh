#!/usr/bin/env bash
# Issue 6: `glider sweep` tunes and simulates the paper's 20 models (5 image sizes x 4 text
# widths) and writes 20 CSV rows, the table with what lives outside L2, and the PNG chart.
set -euo pipefail
glider="$1"; work="$2"
src="$(cd "$(dirname "$0")/../.." && pwd)"
rm -rf "$work" && mkdir -p "$work"
start=$(date +%s)
"$glider" sweep -o "$work/sweep" | tail -25  # the target defaults to targets/gap8.json
echo "sweep took $(( $(date +%s) - start )) s"
rows=$(tail -n +2 "$work/sweep/sweep.csv" | wc -l)
[ "$rows" -eq 20 ] || { echo "FAIL: $rows rows in sweep.csv, expected 20"; exit 1; }
head -c 8 "$work/sweep/energy.png" | od -An -c | grep -q "P   N   G" || { echo "FAIL: energy.png is not a PNG"; exit 1; }
grep -q "^paper-324x244-t128: outside L2: .*fc1.weights flash" "$work/sweep/sweep.txt"
grep -q "^paper-64x48-t128: everything in L2" "$work/sweep/sweep.txt"
echo "PASS"
