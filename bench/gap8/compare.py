#!/usr/bin/python3
"""Per-layer cycles measured on GVSoC (or a board) beside `glider sim`'s prediction.

  bench/gap8/compare.py RUN_OUTPUT SIM_REPORT.json [--markdown]

RUN_OUTPUT: what a -DGLIDER_LAYER_CYCLES build of the emitted code printed
("glider layer cycles LAYER N" per layer per inference; the last inference counts, warm
caches). SIM_REPORT.json: `glider sim MODEL --report` for the same model, target and
tiles. Prints per layer: measured, predicted, error, MACs and MAC/cycle, and the whole
model; exits 1 if a layer is missing on either side."""
import json
import re
import sys


def main():
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    markdown = "--markdown" in sys.argv
    if len(args) != 2:
        sys.exit(__doc__)
    measured = {}
    order = []
    with open(args[0]) as f:
        for line in f:
            m = re.search(r"glider layer cycles (\S+) (\d+)", line)
            if m and int(m.group(2)) > 0:  # a host build (no cycle counter) prints 0
                if m.group(1) not in measured:
                    order.append(m.group(1))
                measured[m.group(1)] = int(m.group(2))
    if not measured:
        sys.exit(f"{args[0]}: no 'glider layer cycles' lines (build the emitted code with -DGLIDER_LAYER_CYCLES)")
    report = json.load(open(args[1]))
    predicted = {l["name"]: l for l in report["layers"]}
    missing = [n for n in order if n not in predicted] + [n for n in predicted if n not in measured]
    if missing:
        sys.exit(f"layers on one side only: {', '.join(missing)}")
    rows = []
    tm = tp = tmacs = 0
    for n in order:
        l = predicted[n]
        meas, pred, macs = measured[n], l["cycles"], l["macs"]
        rows.append((n, meas, pred, 100.0 * (pred - meas) / meas, macs, macs / meas))
        tm, tp, tmacs = tm + meas, tp + pred, tmacs + macs
    rows.append(("total", tm, tp, 100.0 * (tp - tm) / tm, tmacs, tmacs / tm))
    if markdown:
        print("| layer | GVSoC cycles | glider sim | error | MACs | MAC/cycle (GVSoC) |")
        print("|---|---:|---:|---:|---:|---:|")
        for n, meas, pred, err, macs, rate in rows:
            print(f"| {n} | {meas:,} | {pred:,} | {err:+.1f}% | {macs:,} | {rate:.2f} |")
    else:
        print(f"{'layer':12s} {'measured':>10s} {'predicted':>10s} {'error':>8s} {'MACs':>10s} {'MAC/cyc':>8s}")
        for n, meas, pred, err, macs, rate in rows:
            print(f"{n:12s} {meas:10d} {pred:10d} {err:+7.1f}% {macs:10d} {rate:8.2f}")


if __name__ == "__main__":
    main()
