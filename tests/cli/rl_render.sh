#!/usr/bin/env bash
# `glider-rl render` writes PNG frames (view + top-down map) and an episode log for every
# environment; bad options are exit 2 with a message naming the option.
set -euo pipefail
rl="$1"; work="$2"
rm -rf "$work" && mkdir -p "$work"
for env in gotodoor boxroom drone drone-obstacles drone-relations; do
  "$rl" render --env "$env" --seed 1 --steps 5 -o "$work/$env"
  for f in view_000.png map_000.png view_005.png map_005.png episode.txt; do
    [ -s "$work/$env/$f" ] || { echo "FAIL: $env: missing $f"; exit 1; }
  done
  head -c 8 "$work/$env/view_000.png" | od -An -c | grep -q "P   N   G" || { echo "FAIL: $env: not a PNG"; exit 1; }
  grep -q "^instruction " "$work/$env/episode.txt"
  ls "$work/$env" | grep -q '\.tmp$' && { echo "FAIL: $env: temporary file left behind"; exit 1; }
done
# The acceptance command, as written in the issue (default 20 steps, default 324x244 camera).
"$rl" render --env drone-obstacles --seed 1 -o "$work/frames"
# PNG header: width and height are the big-endian words at byte 16.
od -An -tx1 -j16 -N8 "$work/frames/view_000.png" | grep -q "00 00 01 44 00 00 00 f4" || { echo "FAIL: view is not 324x244"; exit 1; }
"$rl" render --env boxroom --size 129x97 --domain-randomization --policy random --seed 3 -o "$work/b"
"$rl" list > "$work/list.txt"
grep -q "^drone-obstacles: observation 324x244x3" "$work/list.txt"

source "$(dirname "$0")/lib.sh"
expect_error 'unknown environment "minigrid" (known: gotodoor, boxroom, drone, drone-obstacles, drone-relations)' -- \
  "$rl" render --env minigrid -o "$work/x"
expect_error '--size "80by60": expected WIDTHxHEIGHT' -- "$rl" render --env boxroom --size 80by60 -o "$work/x"
expect_error 'multiple of 7' -- "$rl" render --env gotodoor --size 64x48 -o "$work/x"
expect_error 'out of range (8..1024' -- "$rl" render --env drone --size 2000x10 -o "$work/x"
expect_error 'cannot create the output directory' -- "$rl" render --env drone --size 64x48 -o /proc/nope/x
echo "PASS"
