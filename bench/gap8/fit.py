#!/usr/bin/python3
"""Fits the constants of glider's GAP8 kernel cycle formulas (runtime/gap8/glider_gap8_model.h)
to the cycles bench/gap8/kernel_bench.c measured, by non-negative least squares per kernel.

  bench/gap8/fit.py BENCH_OUTPUT [--write targets/gap8.json --source "measured on ..."]

Prints each kernel's constants and the fit's error on every case (median and largest
|error|); --write puts the constants into the target description with the given source.
Needs only /usr/bin/python3 and numpy (Debian's python3-numpy)."""
import argparse
import json
import re
import sys

import numpy as np

CONV = ["call", "pixel", "im2col_row", "im2col_byte", "block_4x2", "word_4x2", "block_4x1", "word_4x1", "dot_1", "word_1",
        "tail_term"]
DENSE = ["call", "block_4", "word_4", "row_1", "word_1", "tail_term", "init", "requant"]
POOL = ["call", "pixel", "group_4", "tap_4", "channel_1", "tap_1"]
CONV_PORTABLE = ["call", "pixel", "output", "mac"]
CSR = ["call", "row", "nonzero"]


def conv_features(kh, kw, cin, pixels, channels):
    k = kh * kw * cin
    rows = 0 if kh == 1 and kw == 1 else kh
    words, tail = k // 4, k % 4
    pairs, odd = pixels // 2, pixels % 2
    blocks, single = channels // 4, channels % 4
    return [1, pixels, pixels * rows, pixels * k * (rows > 0), pairs * blocks, pairs * blocks * words, odd * blocks,
            odd * blocks * words, pixels * single, pixels * single * words, tail * pixels * channels]


def dense_features(rows, k, first, last):
    words, tail = k // 4, k % 4
    blocks, single = rows // 4, rows % 4
    return [1, blocks, blocks * words, single, single * words, tail * rows, first * rows, last * rows]


def pool_features(kh, kw, pixels, channels):
    taps = kh * kw
    groups, single = channels // 4, channels % 4
    return [1, pixels, pixels * groups, pixels * groups * taps, pixels * single, pixels * single * taps]


def conv_portable_features(kh, kw, cin, pixels, channels):
    return [1, pixels, pixels * channels, pixels * channels * kh * kw * cin]


def nnls(a, b):
    """Least squares with non-negative coefficients: refit without the negative ones."""
    keep = np.ones(a.shape[1], bool)
    while True:
        x = np.zeros(a.shape[1])
        x[keep] = np.linalg.lstsq(a[:, keep], b, rcond=None)[0]
        if (x >= 0).all():
            return x
        keep &= x > 0


def fit(name, names, rows, cycles):
    a, b = np.array(rows, float), np.array(cycles, float)
    unused = ~a.any(axis=0)
    x = nnls(a[:, ~unused], b)
    full = np.zeros(a.shape[1])
    full[~unused] = x
    pred = a @ full
    err = np.abs(pred - b) / b
    print(f"{name}: {len(b)} cases, |error| median {100 * np.median(err):.1f}%, max {100 * err.max():.1f}%")
    for n, v in zip(names, full):
        print(f"  {n:12s} {v:10.3f}" + ("   (no case exercises it)" if unused[names.index(n)] else ""))
    return dict(zip(names, full)), len(b), float(np.median(err)), float(err.max())


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("bench_output")
    ap.add_argument("--write", help="target description to update")
    ap.add_argument("--source", default="", help="where the measurement comes from (required with --write)")
    args = ap.parse_args()
    conv, conv_portable, dense, pool, forks, dma, csr = [], [], [], [], [], [], []
    with open(args.bench_output) as f:
        for line in f:
            if line.startswith("FAIL"):
                sys.exit(f"{args.bench_output}: the bench reports a kernel that differs from the reference: {line.strip()}")
            m = re.match(r"bench (\w+) ([\d ]+)$", line.strip())
            if not m:
                continue
            v = [int(t) for t in m.group(2).split()]
            {"conv": conv, "conv_portable": conv_portable, "dense": dense, "pool": pool, "fork": forks, "dma": dma, "csr": csr}[m.group(1)].append(v)
    if not conv or not conv_portable or not dense or not pool or not forks or not dma or not csr:
        sys.exit(f"{args.bench_output}: no complete bench run (conv, dense, pool, fork and dma lines expected)")
    c = fit("conv2d", CONV, [conv_features(*r[:5]) for r in conv], [r[5] for r in conv])
    d = fit("dense", DENSE, [dense_features(*r[:4]) for r in dense], [r[4] for r in dense])
    p = fit("pool", POOL, [pool_features(*r[:4]) for r in pool], [r[4] for r in pool])
    cs = fit("dense_csr", CSR, [[1, r[0], r[0] * r[1]] for r in csr], [r[2] for r in csr])
    cp = fit("conv2d_portable", CONV_PORTABLE, [conv_portable_features(*r[:5]) for r in conv_portable],
             [r[5] for r in conv_portable])
    fork = max(r[1] for r in forks if r[0] > 1)
    print(f"fork: {fork} cycles on {max(r[0] for r in forks)} cores")
    a = np.array([[1, r[0]] for r in dma], float)
    setup, per_byte = nnls(a, np.array([r[2] for r in dma], float))
    print(f"dma L2->L1: setup {setup:.1f} cycles, {1 / per_byte:.2f} B/cycle ({len(dma)} transfers, 1-D and 2-D)")
    if args.write:
        if not args.source:
            sys.exit("--write needs --source: where and how the cycles were measured")
        text = open(args.write).read()

        def put(path, value, how):
            nonlocal text
            key = path.split(".")[-1]
            # the entry of `key` inside the block of its parent, in the file's own layout
            parent = path.split(".")[-2]
            start = text.index(f'"{parent}": {{')
            at = text.index(f'"{key}": {{', start)
            end = text.index("}", at) + 1
            entry = json.dumps({"value": round(value, 3), "source": f"{args.source}; {how}"})
            text = text[:at] + f'"{key}": ' + entry + text[end:]

        for group, (values, n, med, mx) in (("conv2d", c), ("dense", d), ("pool", p), ("conv2d_portable", cp),
                                              ("dense_csr", cs)):
            for k, v in values.items():
                put(f"kernels.{group}.{k}", v, f"fitted by bench/gap8/fit.py over {n} cases (median |error| "
                    f"{100 * med:.1f}%, max {100 * mx:.1f}%)")
        put("kernels.fork_cycles", fork, "pi_cl_team_fork of an empty worker on 8 cores, barrier included")
        put("l2_l1.setup_cycles", setup, f"fitted over {len(dma)} transfers of 4 B to 8 KB, 1-D and 2-D, command to wait")
        put("l2_l1.bytes_per_cycle", 1 / per_byte, f"fitted over {len(dma)} transfers of 4 B to 8 KB, 1-D and 2-D")
        json.loads(text)  # still valid
        tmp = args.write + ".tmp"
        with open(tmp, "w") as f:
            f.write(text)
        import os
        os.replace(tmp, args.write)
        print(f"wrote {args.write}")


if __name__ == "__main__":
    main()
