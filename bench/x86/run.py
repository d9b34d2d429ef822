#!/usr/bin/python3
"""glider's x86 backend against ONNX Runtime and PyTorch, side by side (bench/x86/run.sh).

For each model: compile it with glider (int8 and float, x86), check that every runtime
computes the same function (the int8 code bit-exact with glider's int8 reference through
`glider golden`; glider float, PyTorch and ONNX Runtime within 1e-4 of each other), then
time batch-1 latency with 1 and 2 threads, runtimes interleaved, and bound it by this
CPU's roofline (roofline.c). Prints one table and writes results.csv / results.txt.

    run.py --glider build/bin/glider --out DIR [--quick]
"""

import argparse
import csv
import json
import os
import re
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
CFLAGS = ["-std=c99", "-O3", "-march=native", "-fopenmp", "-Wall", "-Wextra", "-Werror"]
BLAS = {"openblas": "/usr/lib/x86_64-linux-gnu/openblas-pthread", "refblas": "/usr/lib/x86_64-linux-gnu/blas"}


def sh(cmd, env=None, capture=True):
    """Runs cmd; on failure prints its output and stops the benchmark."""
    r = subprocess.run(cmd, env=env, text=True, stdout=subprocess.PIPE if capture else None,
                       stderr=subprocess.STDOUT if capture else None)
    if r.returncode != 0:
        sys.exit(f"bench/x86: command failed ({r.returncode}): {' '.join(cmd)}\n{r.stdout or ''}")
    return r.stdout or ""


def last_json(text):
    for line in reversed(text.strip().splitlines()):
        if line.startswith("{"):
            return json.loads(line)
    sys.exit(f"bench/x86: no JSON result in:\n{text}")


def deployed_layers(glider, model):
    """(name, op, MACs, weight bytes) of the deployed int8 graph, from `glider inspect`."""
    text = sh([glider, "inspect", model, "--quant", "int8"])
    part = text.split("== deployed (after the passes) ==", 1)[1]
    layers = []
    for line in part.splitlines()[2:]:
        cols = line.split()
        if not cols or cols[0] == "total" or len(cols) < 7:
            break
        num = [int(c.replace(",", "")) for c in cols[-5:]]
        layers.append({"name": cols[0], "op": cols[1], "macs": num[1], "weight_bytes": num[3]})
    return layers


def compile_glider(glider, model, quant, work):
    """The emitted x86 code's directory."""
    out = os.path.join(work, f"glider_{quant}")
    sh([glider, "compile", model, "--target", "x86", "--quant", quant, "--embed-limit-mb", "0", "-o", out])
    return out


def build_latency(out, name="latency", arch=("-march=native",), harness=os.path.join(HERE, "glider_latency.c"),
                  exe_dir=None, skip=()):
    """The emitted code in out with the timing harness (or another: skip names the emitted
    files it includes itself); arch replaces -march=native (another kernel variant of the same
    emitted files). The executable goes in exe_dir (default: out)."""
    exe = os.path.join(exe_dir or out, name)
    sources = [os.path.join(out, f) for f in sorted(os.listdir(out)) if f.endswith(".c") and f not in skip]
    weights = os.path.abspath(os.path.join(out, "policy_weights.bin"))
    flags = [f for f in CFLAGS if f != "-march=native"] + list(arch)
    sh(["cc", *flags, "-I", out, f'-DPOLICY_WEIGHTS_FILE="{weights}"', harness, *sources, "-o", exe, "-lm"])
    return exe


def skipped_work(out, image):
    """The weight bytes (and as many MACs) that the column-layout dense kernels skip on this
    frame: for each layer the backend put in that layout (glider_q8_dense_cols_x86, which
    reads only the columns of nonzero inputs), its rows times its zero inputs. A probe runs
    the emitted code once on the frame and counts the zero bytes of each such layer's input
    buffer. Returns (skipped bytes, [(buffer, inputs, nonzero inputs, rows)])."""
    src = open(os.path.join(out, "policy.c")).read()
    calls = re.findall(r"glider_q8_dense_cols(?:_i32)?_x86\((\w+), .*?, (\d+), (\d+), &", src)
    if not calls:
        return 0, []
    probe = os.path.join(os.path.dirname(out), "cols_probe.c")  # beside the code: build_latency takes its *.c
    counts = "".join(f'  count("{b}", {b}, {k});\n' for b, k, _ in calls)
    with open(probe + ".tmp", "w") as f:
        f.write(f"""/* bench/x86/run.py: the zero inputs of the column-layout dense layers on one frame */
#include <stdio.h>
#include "policy.c"
static void count(const char *name, const uint8_t *in, long k) {{
  long i, nz = 0;
  for (i = 0; i < k; ++i) nz += in[i] != 0;
  printf("%s %ld %ld\\n", name, k, nz);
}}
int main(int argc, char **argv) {{
  static uint8_t image[POLICY_IMAGE_BYTES];
  int32_t logits[POLICY_NUM_ACTIONS];
  FILE *f = argc > 1 ? fopen(argv[1], "rb") : NULL;
  if (!f || fread(image, 1, sizeof image, f) != sizeof image || policy_init() != 0 || policy_run(image, 0, logits) < 0)
    return 1;
  fclose(f);
{counts}  return 0;
}}
""")
    os.replace(probe + ".tmp", probe)
    exe = build_latency(out, "cols_probe", harness=probe, exe_dir=os.path.dirname(out), skip=("policy.c",))
    layers, skipped = [], 0
    for line, (_, _, rows) in zip(sh([exe, image]).strip().splitlines(), calls):
        name, k, nz = line.split()
        layers.append((name, int(k), int(nz), int(rows)))
        skipped += (int(k) - int(nz)) * int(rows)
    return skipped, layers


def cpu_flags():
    try:
        with open("/proc/cpuinfo") as f:
            return set(next(l for l in f if l.startswith("flags")).split(":", 1)[1].split())
    except (OSError, StopIteration):
        return set()


def instruction_text(model):
    with open(model) as f:
        return json.load(f)["instructions"][0]


def image_for(model, work):
    """A fixed pseudo-random frame of the model's input size (the same bytes every run)."""
    with open(model) as f:
        image = next(i for i in json.load(f)["inputs"] if i["kind"] == "image")
    shape, scale = image["shape"], image.get("scale", 1 / 255)
    n = shape[0] * shape[1] * shape[2]
    state, data = 12345, bytearray(n)
    for i in range(n):  # a small LCG: no numpy needed, identical everywhere
        state = (state * 1103515245 + 12345) & 0x7FFFFFFF
        data[i] = state >> 23
    path = os.path.join(work, "image.u8")
    with open(path, "wb") as f:
        f.write(data)
    return path, scale


def logits_of(path):
    with open(path) as f:
        return json.load(f)["logits"]


def max_rel(a, b):
    scale = max(max(abs(x) for x in a), 1e-6)
    return max(abs(x - y) for x, y in zip(a, b)) / scale


def int8_scale(header):
    m = re.search(r"real = logit \* ([0-9.eE+-]+)", open(header).read())
    return float(m.group(1))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--glider", required=True)
    ap.add_argument("--out", required=True, help="work directory (models, emitted code, logs)")
    ap.add_argument("--ort-prefix", required=True, help="npm prefix holding onnxruntime-node")
    ap.add_argument("--quick", action="store_true", help="few runs (a smoke test of the script, not a measurement)")
    args = ap.parse_args()
    glider = os.path.abspath(args.glider)
    os.makedirs(args.out, exist_ok=True)

    p259 = os.path.join(args.out, "paper-259x195-t128")
    if not os.path.exists(os.path.join(p259, "model.json")):
        sh([glider, "init-model", "--arch", "paper", "--image", "259x195", "--text-dim", "128", "--seed", "0", "-o", p259])
    models = [("paper 259x195/128", os.path.join(p259, "model.json")),
              ("paper 64x48/128", os.path.join(ROOT, "models/zoo/paper-64x48-t128/model.json")),
              ("zoo drone 32x24/128", os.path.join(ROOT, "models/zoo/drone-32x24-t128/model.json"))]

    roof = os.path.join(args.out, "roofline")
    sh(["cc", "-std=c99", "-O3", "-march=native", os.path.join(HERE, "roofline.c"), "-o", roof])
    peak = last_json(sh(["taskset", "-c", "1", roof, "peak"]))["int8_macs_per_s"]

    rows = []
    for label, model in models:
        work = os.path.join(args.out, os.path.basename(os.path.dirname(model)))
        os.makedirs(work, exist_ok=True)
        image, scale = image_for(model, work)
        text = instruction_text(model)
        print(f"== {label}: {model}", file=sys.stderr)

        # ---- agreement, before any timing ----
        sh([glider, "golden", model, "--target", "x86", "--quant", "int8", "--inputs", "3", "--cflags",
            " ".join(CFLAGS[1:4])], env={**os.environ, "OMP_NUM_THREADS": "2"})
        q8_dir = compile_glider(glider, model, "int8", work)
        q8 = build_latency(q8_dir)
        f32 = build_latency(compile_glider(glider, model, "float", work))
        # the AVX-VNNI variant (256-bit vpdpbusd, no AVX-512: Intel's client cores), when this
        # CPU can run it beside the native one: the same emitted files, checked bit-exact below
        q8_vnni256 = None
        if {"avx2", "avx_vnni", "avx512f"} <= cpu_flags():
            q8_vnni256 = build_latency(q8_dir, "latency_avxvnni", ("-mavx2", "-mfma", "-mavxvnni"))
        onnx = os.path.join(work, "policy.onnx")
        sh(["/usr/bin/python3", os.path.join(HERE, "torch_policy.py"), model, "--image", image, "--instruction", text,
            "--export", onnx, "--logits", os.path.join(work, "torch.json")])
        ort_env = {**os.environ, "GLIDER_ORT_PREFIX": args.ort_prefix}
        sh(["node", os.path.join(HERE, "ort_policy.js"), onnx, image, repr(scale), "--threads", "1", "--runs", "1",
            "--warmup", "0", "--logits", os.path.join(work, "ort.json")], env=ort_env)
        sh([f32, image, "0", "0", "1", os.path.join(work, "glider_float.json")])
        sh([q8, image, "0", "0", "1", os.path.join(work, "glider_int8.json")])
        if q8_vnni256:
            sh([q8_vnni256, image, "0", "0", "1", os.path.join(work, "glider_int8_avxvnni.json")])
            if logits_of(os.path.join(work, "glider_int8_avxvnni.json")) != logits_of(
                    os.path.join(work, "glider_int8.json")):
                sys.exit(f"bench/x86: {label}: the AVX-VNNI build's int8 logits differ from the native build's")
        ref = logits_of(os.path.join(work, "torch.json"))
        for name in ("ort", "glider_float"):
            err = max_rel(ref, logits_of(os.path.join(work, name + ".json")))
            if err > 1e-4:
                sys.exit(f"bench/x86: {label}: {name} logits differ from PyTorch's by {err:.2e} (relative)")
        q = [v * int8_scale(os.path.join(work, "glider_int8", "policy.h")) for v in
             logits_of(os.path.join(work, "glider_int8.json"))]
        int8_err = max_rel(ref, q)
        print(f"   agree: ORT and glider float within 1e-4 of PyTorch; int8 bit-exact with glider's reference, "
              f"{int8_err:.3f} from float (relative to the largest logit)", file=sys.stderr)

        # ---- roofline ----
        layers = deployed_layers(glider, model)
        macs = sum(l["macs"] for l in layers)
        wbytes = sum(l["weight_bytes"] for l in layers)
        # The best pass is the machine's limit; the median pass is what a median latency
        # meets (the bandwidth drifts between minutes): a ratio compares like with like.
        roof_bw = last_json(sh(["taskset", "-c", "1", roof, "bandwidth", str(max(wbytes, 4096))]))
        bw, bw_median = roof_bw["bytes_per_s"], roof_bw["median_bytes_per_s"]
        bw_orders = f'{roof_bw["best_pattern"]} / {roof_bw["median_pattern"]}'
        compute_ms, memory_ms, memory_median_ms = macs / peak * 1e3, wbytes / bw * 1e3, wbytes / bw_median * 1e3
        layer_ms = sum(max(l["macs"] / peak, l["weight_bytes"] / bw) for l in layers) * 1e3
        layer_median_ms = sum(max(l["macs"] / peak, l["weight_bytes"] / bw_median) for l in layers) * 1e3
        # The bounds above count every weight and MAC. On this frame glider skips the columns
        # of zero inputs in its column-layout layers: the bound of the work it does.
        skipped, cols_layers = skipped_work(q8_dir, image)
        done_ms = max((macs - skipped) / peak, (wbytes - skipped) / bw) * 1e3
        done_median_ms = max((macs - skipped) / peak, (wbytes - skipped) / bw_median) * 1e3
        cols_text = "; ".join(f"{b}: {nz} of {k} inputs nonzero" for b, k, nz, _ in cols_layers) or "none"

        big = macs > 20e6
        warm, runs = (3, 10) if args.quick else ((30, 300) if big else (100, 1000))

        # ---- paired rounds: bandwidth passes, then glider int8 on one thread, in turn, so
        # that each ratio sets glider against the bandwidth of the same minute ----
        paired = []
        for _ in range(2 if args.quick else 5):
            rb = last_json(sh(["taskset", "-c", "1", roof, "bandwidth", str(max(wbytes, 4096))]))
            rg = last_json(sh(["taskset", "-c", "1", q8, image, "0", str(warm), str(max(10, runs // 3))],
                              env={**os.environ, "OMP_NUM_THREADS": "1"}))
            paired.append((rg["min_ms"] / max(compute_ms, wbytes / rb["bytes_per_s"] * 1e3),
                           rg["median_ms"] / max(compute_ms, wbytes / rb["median_bytes_per_s"] * 1e3)))
        paired_min = sorted(x[0] for x in paired)
        paired_median = sorted(x[1] for x in paired)

        # ---- latency, runtimes interleaved per thread count ----
        for threads in (1, 2):
            cpus = "1" if threads == 1 else "0,1"
            tenv = {**os.environ, "OMP_NUM_THREADS": str(threads), "OPENBLAS_NUM_THREADS": str(threads)}
            results = {}
            results["glider int8"] = sh(["taskset", "-c", cpus, q8, image, "0", str(warm), str(runs)], env=tenv)
            if q8_vnni256:
                results["glider int8 (avxvnni build)"] = sh(["taskset", "-c", cpus, q8_vnni256, image, "0", str(warm),
                                                             str(runs)], env=tenv)
            results["glider float"] = sh(["taskset", "-c", cpus, f32, image, "0", str(warm),
                                          str(max(10, runs // 10))], env=tenv)
            results["onnxruntime fp32"] = sh(["taskset", "-c", cpus, "node", os.path.join(HERE, "ort_policy.js"), onnx,
                                              image, repr(scale), "--threads", str(threads), "--warmup", str(warm),
                                              "--runs", str(runs)], env={**tenv, **ort_env})
            for blas, libdir in BLAS.items():
                if not os.path.isdir(libdir):
                    continue
                results[f"pytorch fp32 ({blas})"] = sh(
                    ["taskset", "-c", cpus, "/usr/bin/python3", os.path.join(HERE, "torch_policy.py"), model, "--image",
                     image, "--instruction", text, "--time", "--threads", str(threads), "--warmup", str(warm),
                     "--runs", str(max(20, runs // 5))], env={**tenv, "LD_LIBRARY_PATH": libdir})
            base = last_json(results["glider int8"])["median_ms"]
            for runtime, out in results.items():
                r = last_json(out)
                rows.append({"model": label, "threads": threads, "runtime": runtime, "median_ms": r["median_ms"],
                             "p10_ms": r["p10_ms"], "p90_ms": r["p90_ms"], "min_ms": r.get("min_ms", ""),
                             "runs": r["runs"], "vs_glider_int8": r["median_ms"] / base, "macs": macs,
                             "weight_bytes": wbytes, "compute_bound_ms": compute_ms, "memory_bound_ms": memory_ms,
                             "memory_bound_median_bw_ms": memory_median_ms, "read_orders_best_median": bw_orders,
                             "layer_bound_ms": layer_ms,
                             "layer_bound_median_bw_ms": layer_median_ms,
                             "skipped_weight_bytes": skipped, "column_layers": cols_text,
                             "done_bound_ms": done_ms, "done_bound_median_bw_ms": done_median_ms,
                             "paired_min_over_bound": " ".join(f"{v:.3f}" for v in paired_min),
                             "paired_median_over_bound_median": " ".join(f"{v:.3f}" for v in paired_median)})

    # ---- report ----
    lines = [f"int8 peak {peak / 1e9:.0f} GMAC/s (one thread, roofline.c); bandwidth measured at each model's "
             "weight size", ""]
    lines.append(f"{'model':22} {'thr':>3} {'runtime':28} {'median ms':>10} {'p10':>8} {'p90':>8} {'x glider int8':>14}")
    for r in rows:
        lines.append(f"{r['model']:22} {r['threads']:>3} {r['runtime']:28} {r['median_ms']:>10.3f} {r['p10_ms']:>8.3f} "
                     f"{r['p90_ms']:>8.3f} {r['vs_glider_int8']:>14.2f}")
    lines.append("")
    lines.append("Bounds, one thread. memory: the weights at the best pass's bandwidth, and (med) at the median")
    lines.append("pass's, each the fastest of roofline.c's read orders; layer-wise: each layer's own bound, summed.")
    lines.append("glider's best run is set against the best bandwidth, its median run against the median bandwidth.")
    lines.append(f"{'model':22} {'MACs':>11} {'weight B':>11} {'compute ms':>11} {'memory ms':>10} {'(med)':>7} "
                 f"{'layer-wise':>11} {'(med)':>7} {'glider min':>11} {'median':>8} {'min / bound':>12} "
                 f"{'median / bound(med)':>20} {'median / layer-wise(med)':>25}")
    for label, _ in models:
        r = next(x for x in rows if x["model"] == label and x["threads"] == 1 and x["runtime"] == "glider int8")
        bound = max(r["compute_bound_ms"], r["memory_bound_ms"])
        bound_median = max(r["compute_bound_ms"], r["memory_bound_median_bw_ms"])
        lines.append(f"{label:22} {r['macs']:>11,} {r['weight_bytes']:>11,} {r['compute_bound_ms']:>11.3f} "
                     f"{r['memory_bound_ms']:>10.3f} {r['memory_bound_median_bw_ms']:>7.3f} "
                     f"{r['layer_bound_ms']:>11.3f} {r['layer_bound_median_bw_ms']:>7.3f} {r['min_ms']:>11.3f} "
                     f"{r['median_ms']:>8.3f} {r['min_ms'] / bound:>12.2f} {r['median_ms'] / bound_median:>20.2f} "
                     f"{r['median_ms'] / r['layer_bound_median_bw_ms']:>25.2f}")
    lines.append("")
    lines.append("The work glider does on this frame, one thread: the column-layout dense layers read only the")
    lines.append("columns (and do only the MACs) of their nonzero inputs; the bound of what is left, as above.")
    lines.append(f"{'model':22} {'skipped B':>11} {'bound ms':>9} {'(med)':>7} {'min / bound':>12} "
                 f"{'median / bound(med)':>20}  column-layout layers")
    for label, _ in models:
        r = next(x for x in rows if x["model"] == label and x["threads"] == 1 and x["runtime"] == "glider int8")
        done = max(r["done_bound_ms"], 1e-9)
        done_median = max(r["done_bound_median_bw_ms"], 1e-9)
        lines.append(f"{label:22} {r['skipped_weight_bytes']:>11,} {done:>9.3f} {done_median:>7.3f} "
                     f"{r['min_ms'] / done:>12.2f} {r['median_ms'] / done_median:>20.2f}  {r['column_layers']}")
    lines.append("")
    lines.append("Paired rounds (one thread): bandwidth passes, then glider int8, five times in turn; each ratio")
    lines.append("sets glider's best (median) run of a round against that round's best (median) pass.")
    lines.append(f"{'model':22} {'min / bound: median of rounds (range)':>40} {'median / bound(med): median (range)':>40}")
    for label, _ in models:
        r = next(x for x in rows if x["model"] == label and x["threads"] == 1 and x["runtime"] == "glider int8")
        pm = [float(v) for v in r["paired_min_over_bound"].split()]
        pd = [float(v) for v in r["paired_median_over_bound_median"].split()]
        lines.append(f"{label:22} {f'{pm[len(pm) // 2]:.2f} ({pm[0]:.2f}-{pm[-1]:.2f})':>40} "
                     f"{f'{pd[len(pd) // 2]:.2f} ({pd[0]:.2f}-{pd[-1]:.2f})':>40}")
    lines.append("read orders (best pass / median pass): " + "; ".join(
        f"{label} {next(x for x in rows if x['model'] == label)['read_orders_best_median']}" for label, _ in models))
    report = "\n".join(lines) + "\n"
    print(report)
    for name, write in (("results.txt", lambda f: f.write(report)),
                        ("results.csv", lambda f: (lambda w: (w.writeheader(), w.writerows(rows)))(
                            csv.DictWriter(f, fieldnames=list(rows[0].keys()))))):
        path = os.path.join(args.out, name)
        with open(path + ".tmp", "w", newline="") as f:
            write(f)
        os.replace(path + ".tmp", path)
    print(f"wrote {os.path.join(args.out, 'results.csv')} and results.txt", file=sys.stderr)


if __name__ == "__main__":
    main()
