#!/usr/bin/env bash
# Training speed of glider-rl (PPO on libtorch) on the drone environment: steps/s of the
# rollout, of the PPO update and of training as a whole, per image size, for each BLAS
# asked for. At 64x48 and above the network is the seed paper's CNN (32@8x8/4, 64@4x4/2,
# 64@3x3/1, FC 512; chosen by default_net for images of at least 36x36), at 32x24 the
# small one. Not a timed test: numbers depend on the machine and its load.
#
#   bench/rl_speed.sh [options]
#     --rl [LABEL=]PATH  glider-rl binary (default build/bin/glider-rl); repeat it to compare
#                        builds side by side, e.g. --rl before=/tmp/old/glider-rl --rl after=build/bin/glider-rl
#     --sizes "A B ..."  image sizes (default "32x24 64x48 129x97")
#     --big              add 259x195 (on a smaller batch, see below)
#     --blas "X Y"       BLAS libraries to load, side by side: reference, openblas, system
#                        (default "system": what libblas.so.3 points to)
#     --updates N        PPO updates per run (default 3; the first is reported apart,
#                        it includes one-time set-up: oneDNN's primitives, the heap's growth)
#     --threads N        libtorch threads (default 1, the trainer's default)
#     --envs N --rollout N   batch (default 16 x 128 = 2048 steps per update, the trainer's default)
#     --work DIR         scratch directory (default a fresh mktemp -d)
#
# 259x195 runs 4 environments x 64 steps per update (256 steps, minibatches of 64) to keep
# it to minutes; its figures are per step like the others, but from a smaller batch.
#
# Output: one line per (size, BLAS, build): the BLAS library the process mapped (from
# /proc/PID/maps); steps/s of the rollout, the update and training (rollout + update), each
# the median over the updates after the first, with the best update beside update and
# training; training steps per CPU-second of the process (all its threads: with one
# thread, the figure a busy machine disturbs least); the first update's steps/s; the run's wall clock and the load average when it
# started. On a shared machine the best update is the least disturbed figure; compare rows
# measured at similar load.
set -euo pipefail
cd "$(dirname "$0")/.."

rls=()
sizes="32x24 64x48 129x97"
blas_list=system
updates=3
threads=1
envs=16
rollout=128
work=""
while [ $# -gt 0 ]; do
  case "$1" in
    --rl) rls+=("$2"); shift 2 ;;
    --sizes) sizes="$2"; shift 2 ;;
    --big) sizes="$sizes 259x195"; shift ;;
    --blas) blas_list="$2"; shift 2 ;;
    --updates) updates="$2"; shift 2 ;;
    --threads) threads="$2"; shift 2 ;;
    --envs) envs="$2"; shift 2 ;;
    --rollout) rollout="$2"; shift 2 ;;
    --work) work="$2"; shift 2 ;;
    *) echo "rl_speed.sh: unknown option $1" >&2; exit 2 ;;
  esac
done
[ ${#rls[@]} -gt 0 ] || rls=(build/bin/glider-rl)
for x in "${rls[@]}"; do
  p="${x#*=}"
  [ -x "$p" ] || { echo "rl_speed.sh: $p is not built (cmake --build build --target glider-rl)" >&2; exit 2; }
done
[ -n "$work" ] || work=$(mktemp -d)
mkdir -p "$work"

libdir=/usr/lib/x86_64-linux-gnu
blas_path() {  # the directory whose libblas.so.3 / liblapack.so.3 to put first
  case "$1" in
    reference) echo "$libdir/blas:$libdir/lapack" ;;
    openblas) echo "$libdir/openblas-pthread" ;;
    system) echo "" ;;
    *) echo "rl_speed.sh: unknown BLAS $1 (reference, openblas, system)" >&2; exit 2 ;;
  esac
}

echo "# glider-rl training speed, drone env, $threads threads, $(nproc) cores, $(git rev-parse --short HEAD 2>/dev/null || echo '?')$(git diff --quiet 2>/dev/null || echo '+changes'), $(date -u +%Y-%m-%dT%H:%MZ)"
for x in "${rls[@]}"; do echo "# build ${x%%=*}: ${x#*=}"; done
printf "%-8s %-9s %-8s %-30s %6s %8s %8s %8s %9s %9s %9s %10s %7s %5s\n" build blas size "library mapped" batch rollout update "(best)" training "(best)" "per cpu-s" "1st update" wall_s load
# Builds and BLAS libraries alternate within each size, so that a change of load on a shared
# machine hits all of them alike; the load column is the 1-minute average at the start.
for size in $sizes; do
  e=$envs; r=$rollout
  if [ "$size" = 259x195 ]; then e=4; r=64; fi
  b=$((e * r))
  for blas in $blas_list; do
    lp=$(blas_path "$blas")
    if [ "$blas" = openblas ] && [ ! -e "$libdir/openblas-pthread/libblas.so.3" ]; then
      echo "rl_speed.sh: OpenBLAS is not installed (apt-get install libopenblas0-pthread)" >&2; exit 2
    fi
    for x in "${rls[@]}"; do
      label="${x%%=*}"; rl="${x#*=}"
      [ "$label" != "$x" ] || label=build
      dir="$work/$label-$blas-$size"
      rm -rf "$dir"
      load=$(cut -d' ' -f1 /proc/loadavg)
      start=$(date +%s.%N)
      LD_LIBRARY_PATH="$lp${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}" GLIDER_RL_PROFILE=1 \
        "$rl" train --env drone --image "$size" --steps $((b * updates)) --envs $e --rollout $r --threads "$threads" \
        --checkpoint-every 100000 --quiet -o "$dir" > "$dir.out" 2> "$dir.err" &
      pid=$!
      sleep 1
      mapped=$(grep -oE '/[^ ]*blas[^ ]*\.so[^ ]*' "/proc/$pid/maps" 2>/dev/null | sort -u | head -1 || true)
      wait "$pid"
      end=$(date +%s.%N)
      # "rollout X s, update Y s" per update, from GLIDER_RL_PROFILE.
      awk -v b="$b" -v label="$label" -v blas="$blas" -v size="$size" -v lib="${mapped#$libdir/}" \
          -v wall="$(echo "$end - $start" | bc)" -v load="$load" '
        function median(a, k,   i, j, t) {  # of a[1..k], sorted in place
          for (i = 2; i <= k; i++) { t = a[i]; for (j = i - 1; j >= 1 && a[j] > t; j--) a[j + 1] = a[j]; a[j + 1] = t }
          return k % 2 ? a[(k + 1) / 2] : (a[k / 2] + a[k / 2 + 1]) / 2
        }
        /^rollout / { n++; ro[n] = $2; up[n] = $5; cpu[n] = $8 }
        END {
          if (n == 0) { print "rl_speed.sh: no profile lines" > "/dev/stderr"; exit 1 }
          first = n > 1 ? 2 : 1; k = 0; bu = 0; bt = 0
          for (i = first; i <= n; i++) {
            k++; r[k] = b / ro[i]; u[k] = b / up[i]; t[k] = b / (ro[i] + up[i]); c[k] = cpu[i] > 0 ? b / cpu[i] : 0
            if (u[k] > bu) bu = u[k]; if (t[k] > bt) bt = t[k]
          }
          printf "%-8s %-9s %-8s %-30s %6d %8.1f %8.2f %8.2f %9.2f %9.2f %9.2f %10.2f %7.1f %5s\n", label, blas, size, lib, b,
                 median(r, k), median(u, k), bu, median(t, k), bt, median(c, k), b / up[1], wall, load
          # (per cpu-s is 0 for a build whose GLIDER_RL_PROFILE lines carry no CPU time)
        }' "$dir.err"
    done
  done
done
echo "# steps/s; rollout = acting in the environments (forward passes only); update = the PPO update"
echo "# (epochs x minibatches of forward + backward + Adam); training = rollout + update; per cpu-s = training"
echo "# steps per CPU-second of the process"
