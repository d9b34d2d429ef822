#!/usr/bin/env bash
# An interrupted `glider-rl train` (SIGKILL, mid-update) resumes from its last checkpoint
# with the same command and loses no logged progress: the resumed run's log.csv and model
# equal an uninterrupted run's (wall-clock columns aside), and no temporary file is left.
set -euo pipefail
rl="$1"; work="$2"
rm -rf "$work" && mkdir -p "$work"
args=(train --env gotodoor --steps 12288 --envs 4 --rollout 64 --threads 1 --checkpoint-every 2 --quiet --seed 3)
"$rl" "${args[@]}" -o "$work/whole" > /dev/null
"$rl" "${args[@]}" -o "$work/cut" > /dev/null &
pid=$!
# Kill it once a few updates are logged (a checkpoint exists) but before it ends.
for _ in $(seq 1 600); do
  if [ -f "$work/cut/log.csv" ] && [ "$(wc -l < "$work/cut/log.csv")" -ge 8 ]; then break; fi
  sleep 0.05
done
kill -9 "$pid" 2>/dev/null || { echo "FAIL: the run ended before it could be killed"; exit 1; }
wait "$pid" 2>/dev/null || true
logged=$(($(wc -l < "$work/cut/log.csv") - 1))
[ -d "$work/cut/checkpoint" ] || [ -d "$work/cut/checkpoint.old" ] || { echo "FAIL: no checkpoint after the kill"; exit 1; }
"$rl" "${args[@]}" -o "$work/cut" > /dev/null
learning() { cut -d, -f1,2,5- "$1"; }  # columns 3-4 are wall-clock time and steps/s
diff <(learning "$work/whole/log.csv") <(learning "$work/cut/log.csv") || { echo "FAIL: the resumed log differs"; exit 1; }
cmp "$work/whole/model/model.safetensors" "$work/cut/model/model.safetensors"
if find "$work/cut" -name '*.tmp*' | grep -q .; then echo "FAIL: temporary files left behind"; exit 1; fi
echo "killed after $logged logged updates, resumed: log and model equal the uninterrupted run's"
