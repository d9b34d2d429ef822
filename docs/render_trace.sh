#!/usr/bin/env bash
# Renders a glider VCD trace (glider sim --trace) as a PNG timing diagram with gnuplot:
# one row per core, the cluster DMA and the L3 DMA, busy intervals filled.
#   docs/render_trace.sh trace.vcd out.png [start_ms end_ms]
set -euo pipefail
vcd="$1"; png="$2"; t0="${3:-}"; t1="${4:-}"
data="$(mktemp)"
trap 'rm -f "$data"' EXIT
# Busy intervals: "row start_ms end_ms" for every 1..0 pulse of a 1-bit signal.
awk '
  /\$var wire 1/ { row[$4] = n++; name[n - 1] = $5; next }
  /\$enddefinitions/ { defs = 1; next }
  !defs || /^\$/ { next }
  /^#/ { t = substr($0, 2) / 1e6; next }
  /^[01]/ {
    id = substr($0, 2); v = substr($0, 1, 1)
    if (!(id in row)) next
    if (v == "1") { start[id] = t } else if (id in start) { print row[id], start[id], t; delete start[id] }
  }
  END { for (i = 0; i < n; i++) print name[i] > "/dev/stderr" }
' "$vcd" > "$data" 2> "$data.names"
labels=$(awk '{ printf "%s\"%s\" %d", (NR > 1 ? ", " : ""), $1, NR - 1 }' "$data.names")
range=""
[ -n "$t0" ] && range="set xrange [$t0:$t1]"
gnuplot <<GP
set terminal pngcairo size 1200,420 font ",10" noenhanced
set output "$png"
set title "glider sim trace: busy intervals per resource"
set xlabel "time (ms)"
set ytics ($labels)
set yrange [-0.6:$(wc -l < "$data.names")-0.4]
$range
set grid xtics
unset key
plot "$data" using ((\$2+\$3)/2):1:((\$3-\$2)/2):(0.35) with boxxyerrorbars fill solid 0.8 lc rgb "#3060c0"
GP
rm -f "$data.names"
echo "wrote $png"
