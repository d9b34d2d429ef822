#!/usr/bin/env bash
# Data-parallel training speed of glider-rl: one process of one thread against N ranks of
# one thread each (--world-size N, gloo over loopback), on the drone environment, same
# global batch, side by side and alternating, so that a change of load hits both alike.
# Not a timed test: the figures depend on the machine and on what else runs on it (N ranks
# can only gain with N free cores; docs/distributed-training.md).
#
#   bench/rl_parallel.sh [--rl PATH] [--sizes "64x48 129x97"] [--ranks 2] [--updates 5]
#                        [--repeats 2] [--envs 16] [--minibatches 4] [--work DIR]
#
# Output: per size, ranks and repeat: steps/s of training (rollout + update, rank 0's
# GLIDER_RL_PROFILE lines; the median over the updates after the first, which includes
# one-time set-up), its rollout and update, and the seconds of each update rank 0 spent
# waiting for the gradient sums; then per size the ratio of the medians (N ranks / one).
set -euo pipefail
cd "$(dirname "$0")/.."

rl=build/bin/glider-rl
sizes="64x48 129x97"
ranks=2
updates=5
repeats=2
envs=16
minibatches=4
work=""
while [ $# -gt 0 ]; do
  case "$1" in
    --rl) rl="$2"; shift 2 ;;
    --sizes) sizes="$2"; shift 2 ;;
    --ranks) ranks="$2"; shift 2 ;;
    --updates) updates="$2"; shift 2 ;;
    --repeats) repeats="$2"; shift 2 ;;
    --envs) envs="$2"; shift 2 ;;
    --minibatches) minibatches="$2"; shift 2 ;;
    --work) work="$2"; shift 2 ;;
    *) echo "rl_parallel.sh: unknown option $1" >&2; exit 2 ;;
  esac
done
[ -x "$rl" ] || { echo "rl_parallel.sh: $rl is not built (cmake --build build --target glider-rl)" >&2; exit 2; }
[ $((envs % ranks)) -eq 0 ] || { echo "rl_parallel.sh: --envs $envs is not a multiple of --ranks $ranks" >&2; exit 2; }
[ -n "$work" ] || work=$(mktemp -d)
mkdir -p "$work"
export OPENBLAS_NUM_THREADS=1 GLIDER_RL_PROFILE=1  # one BLAS thread per process

b=$((envs * 128))
port=$((29600 + RANDOM % 300))
echo "# glider-rl data-parallel speed, drone, $envs envs x 128 steps, $minibatches minibatches x 4 epochs, 1 thread per process, $(nproc) cores, $(git rev-parse --short HEAD 2>/dev/null || echo '?')$(git diff --quiet 2>/dev/null || echo '+changes'), $(date -u +%Y-%m-%dT%H:%MZ)"
printf "%-8s %5s %6s %9s %8s %8s %8s %5s\n" size ranks repeat training rollout update wait_s load
summarise() {  # $1 = rank 0's stderr; prints "training rollout update wait" (medians over updates 2..)
  awk -v b="$b" '
    function median(a, k,   i, j, t) {
      for (i = 2; i <= k; i++) { t = a[i]; for (j = i - 1; j >= 1 && a[j] > t; j--) a[j + 1] = a[j]; a[j + 1] = t }
      return k % 2 ? a[(k + 1) / 2] : (a[k / 2] + a[k / 2 + 1]) / 2
    }
    /^rollout / { n++; ro[n] = $2; up[n] = $5; w[n] = ($0 ~ /all-reduce/) ? $(NF - 1) : 0 }
    END {
      if (n < 2) { print "rl_parallel.sh: fewer than 2 profile lines" > "/dev/stderr"; exit 1 }
      for (i = 2; i <= n; i++) { k++; t[k] = b / (ro[i] + up[i]); r[k] = b / ro[i]; u[k] = b / up[i]; ww[k] = w[i] }
      printf "%.1f %.1f %.1f %.3f\n", median(t, k), median(r, k), median(u, k), median(ww, k)
    }' "$1"
}
for size in $sizes; do
  declare -a one=() many=()
  for rep in $(seq 1 "$repeats"); do
    for n in 1 "$ranks"; do
      dir="$work/$size-$n-$rep"
      rm -rf "$dir"
      load=$(cut -d' ' -f1 /proc/loadavg)
      args=(train --env drone --image "$size" --steps $((b * updates)) --envs "$envs" --minibatches "$minibatches"
            --threads 1 --seed 5 --checkpoint-every 100000 --quiet)
      if [ "$n" -eq 1 ]; then
        "$rl" "${args[@]}" -o "$dir" > "$dir.out" 2> "$dir.err"
      else
        port=$((port + 1))
        pids=()
        for r in $(seq 1 $((n - 1))); do
          "$rl" "${args[@]}" --world-size "$n" --rank "$r" --store "127.0.0.1:$port" -o "$dir-r$r" \
            > "$dir-r$r.out" 2> "$dir-r$r.err" &
          pids+=($!)
        done
        "$rl" "${args[@]}" --world-size "$n" --rank 0 --store "127.0.0.1:$port" -o "$dir" > "$dir.out" 2> "$dir.err"
        for p in "${pids[@]}"; do wait "$p"; done
      fi
      read -r tr ro up wt < <(summarise "$dir.err")
      printf "%-8s %5d %6d %9.1f %8.1f %8.1f %8.3f %5s\n" "$size" "$n" "$rep" "$tr" "$ro" "$up" "$wt" "$load"
      if [ "$n" -eq 1 ]; then one+=("$tr"); else many+=("$tr"); fi
    done
  done
  m1=$(printf "%s\n" "${one[@]}" | sort -g | awk '{a[NR]=$1} END {print NR % 2 ? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2}')
  mn=$(printf "%s\n" "${many[@]}" | sort -g | awk '{a[NR]=$1} END {print NR % 2 ? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2}')
  echo "# $size: $ranks ranks $mn steps/s against one process $m1: $(echo "scale=3; $mn / $m1" | bc)x"
  unset one many
done
echo "# training = B / (rollout + update) per update, rank 0; wait_s = time in the gradient sums not hidden"
echo "# behind backward (waiting for the other ranks included)"
