#!/usr/bin/env bash
# Issue 28 item 5: instructions outside the declared set. --instructions novel (other
# verbs, nouns and word order; unknown words -> the unknown token) and the probes
# --probe scramble (non-colour words replaced) and --probe rotate-colors (the next colour
# named: the control) run the float model with its GRU; deployed code cannot, and says so.
set -euo pipefail
rl="$1"; work="$2"
rm -rf "$work" && mkdir -p "$work"
root="$(cd "$(dirname "$0")/../.." && pwd)"
m="$root/models/zoo/drone-32x24-t128/model.json"
pct() { grep -o "success [0-9.]*%" "$1" | head -1 | tr -dc '0-9.'; }
for mode in "--instructions train" "--instructions novel" "--probe scramble" "--probe rotate-colors"; do
  f="$work/$(echo "$mode" | tr -dc 'a-z-').txt"
  "$rl" eval "$m" --env drone --episodes 60 --seed 515 $mode > "$f"
  echo "$mode: $(pct "$f")%"
done
grep -q "(novel instructions, float policy, greedy)" "$work/--instructionsnovel.txt"
grep -q "(train instructions, probe scramble, float policy, greedy)" "$work/--probescramble.txt"
train=$(pct "$work/--instructionstrain.txt"); rot=$(pct "$work/--proberotate-colors.txt")
# Naming another colour must send the policy elsewhere: that is what makes the probes mean something.
awk -v t="$train" -v r="$rot" 'BEGIN { exit !(t >= 80 && r <= 40) }' || {
  echo "FAIL: train $train%, rotated colours $rot%: the colour word should decide"; exit 1; }
source "$root/tests/cli/lib.sh"
set +e; "$rl" eval "$m" --env drone --episodes 5 --instructions novel --policy compiled > "$work/err.txt" 2>&1; st=$?; set -e
[ $st -ne 0 ] && grep -q "use --policy float" "$work/err.txt" || { cat "$work/err.txt"; echo "FAIL: novel with deployed code not refused"; exit 1; }
echo "PASS"
