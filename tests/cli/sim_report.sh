#!/usr/bin/env bash
# Issue 6 (part): `glider sim` on the paper model at 259x195/128 prints the per-layer table
# and writes the report and a VCD trace that parses; golden --target sim is bit-exact; on
# smaller models the simulator's MACs and bytes equal the analytical counts exactly and
# its cycles agree with the cost model within 5% per layer.
set -euo pipefail
glider="$1"; work="$2"
src="$(cd "$(dirname "$0")/../.." && pwd)"
target="$src/targets/gap8.json"
rm -rf "$work" && mkdir -p "$work"
check_vcd() {  # a well-formed VCD: header, declared ids only, non-decreasing times
  awk '
    /\$var/ { ids[$4] = 1; next }
    /\$enddefinitions/ { defs = 1; next }
    !defs || /^\$/ { next }
    /^#/ { t = substr($0, 2) + 0; if (t < last) { print "time goes back at " NR; bad = 1 } last = t; n++; next }
    /^b/ { if (!($2 in ids)) { print "unknown id " $2; bad = 1 } next }
    /^[01]/ { if (!(substr($0, 2) in ids)) { print "unknown id " substr($0, 2); bad = 1 } next }
    END { if (!defs || n < 10 || bad) { print "bad VCD (" n " time steps)"; exit 1 } print "VCD ok: " n " time steps, " length(ids) " signals" }
  ' "$1"
}
check_report() {  # the report's counts against the analytical ones
  /usr/bin/python3 - "$1" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
assert r["format"] == "glider-sim-report" and r["layers"], "not a sim report"
for l in r["layers"]:
    for k in ("macs", "l2_to_l1_bytes", "l1_to_l2_bytes", "l3_to_l2_bytes"):
        assert l[k] == l["model_" + k], f'{l["name"]}: {k} simulated {l[k]}, analytical {l["model_" + k]}'
    ratio = l["cycles"] / l["model_cycles"]
    assert abs(ratio - 1) <= 0.05, f'{l["name"]}: simulated {l["cycles"]} cycles, the cost model {l["model_cycles"]}'
print(f'report ok: {len(r["layers"])} layers, latency {r["latency_ms"]:.3f} ms, {r["energy_mj"]:.3f} mJ')
PY
}
for spec in paper:64x48 paper:129x97 minigrid:64x48; do
  arch=${spec%%:*}; size=${spec##*:}; m="$work/$arch-$size"
  "$glider" init-model --arch $arch --image $size -o "$m" > /dev/null
  "$glider" sim "$m/model.json" --target-desc "$target" --calib-synthetic 4 --report "$m/r.json" --trace "$m/t.vcd" > "$m/sim.txt"
  grep -E "^total " "$m/sim.txt"
  check_report "$m/r.json"
  check_vcd "$m/t.vcd"
done
"$glider" golden "$work/paper-64x48/model.json" --target sim --quant int8 --target-desc "$target" --inputs 5 --quiet \
  | grep -E "^golden: [0-9]+/[0-9]+ cases pass \(target sim, quant int8, bit-exact" || { echo "FAIL: sim golden"; exit 1; }
# The acceptance command on the paper's model.
m="$work/paper-259x195"
"$glider" init-model --arch paper --image 259x195 --text-dim 128 -o "$m" > /dev/null
# As the issue writes it: the target defaults to targets/gap8.json, the quantisation to int8.
"$glider" sim "$m/model.json" --report "$m/r.json" --trace "$m/t.vcd" | tee "$m/sim.txt"
for layer in conv1 conv2 conv3 fc1 logits; do grep -qE "^$layer +[0-9]+ " "$m/sim.txt"; done
grep -qE "^fc1 .* 9[0-9]%" "$m/sim.txt" || { echo "FAIL: FC1 should keep the HyperBus busy"; exit 1; }
check_report "$m/r.json"
check_vcd "$m/t.vcd"
# The paper's deployment (no fold, heuristic tiles) against glider's, side by side.
"$glider" sim "$m/model.json" --target-desc "$target" --calib-synthetic 2 --compare-baseline | tee "$m/baseline.txt" | tail -6
grep -qE "^latency_ms +[0-9.]+ +[0-9.]+ +[0-9.]+x" "$m/baseline.txt" && grep -q "550 ms" "$m/baseline.txt"
echo "PASS"
