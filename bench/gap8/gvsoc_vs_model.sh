#!/usr/bin/env bash
# bench/gap8/gvsoc_vs_model.sh NAME MODEL.json [glider flags...]
#
# Per-layer cycles of glider's emitted GAP8 code measured on GVSoC (or a board) beside
# `glider sim`'s prediction (bench/gap8/compare.py). glider does not ship or build GVSoC,
# a PULP runtime or the GAP SDK (docs/gap8.md, "Checking on GVSoC"): set
#
#   GLIDER_GVSOC_RUN   a command `$GLIDER_GVSOC_RUN DIR CFLAGS...` that builds the emitted
#                      code in DIR (its glider_manifest.json lists the sources) with a main
#                      calling policy_init() and policy_run() at least once, runs it, and
#                      prints the program's output;
#
# without it the script says so and exits 0. Output in ${GLIDER_BENCH_DIR:-/tmp/glider-gvsoc}/NAME.
set -euo pipefail
name="$1"; model="$2"; shift 2
src="$(cd "$(dirname "$0")/../.." && pwd)"
glider="${GLIDER:-$src/build/bin/glider}"
if [ -z "${GLIDER_GVSOC_RUN:-}" ]; then
  echo "skipped: set GLIDER_GVSOC_RUN to a command that builds and runs emitted GAP8 code (docs/gap8.md)"; exit 0
fi
w="${GLIDER_BENCH_DIR:-/tmp/glider-gvsoc}/$name"; mkdir -p "$w"
"$glider" tune "$model" -o "$w/tiles.json" "$@" > "$w/tune.txt"
"$glider" compile "$model" --target gap8 --tiles "$w/tiles.json" -o "$w/code" "$@" > /dev/null
"$glider" sim "$model" --tiles "$w/tiles.json" --report "$w/sim.json" "$@" > "$w/sim.txt"
$GLIDER_GVSOC_RUN "$w/code" -DGLIDER_XPULP_ASM -DGLIDER_LAYER_CYCLES > "$w/run.txt" 2>&1
/usr/bin/python3 "$src/bench/gap8/compare.py" "$w/run.txt" "$w/sim.json" ${GLIDER_MARKDOWN:+--markdown}
