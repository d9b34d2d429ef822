#!/usr/bin/env bash
# Regenerates the ONNX fixtures into a scratch directory and checks them against the
# committed ones in tests/onnx/: every NAME.ref.json's logits and values within 1e-6
# (and the same cases, tokens, shapes and scale), every NAME.images.npy byte for byte,
# and the same set of fixture files. Each committed .onnx is also evaluated (with the
# generator's NumPy evaluator): it must reproduce its committed .ref.json within 1e-5,
# and agree with the regenerated .onnx (outputs within 1e-6, same metadata and inputs/
# outputs). A byte difference between the .onnx files alone is only reported (the files
# embed the exporter's version), not a failure.
#
# Usage: tests/onnx/check_fixtures_regenerate.sh [SCRATCH_DIR]
# With SCRATCH_DIR the fixtures are regenerated into SCRATCH_DIR/onnx-fixtures-regen
# (that subdirectory is replaced); without it, into a temporary directory that is
# removed afterwards. Needs Debian's python3-torch, python3-onnx, python3-numpy
# (/usr/bin/python3). Exit status: 0 match, 1 a fixture differs, 2 could not regenerate.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
py=/usr/bin/python3
hint="if the change is intended: $py tests/onnx/make_policies.py, then commit tests/onnx/"

if [[ $# -gt 1 ]]; then
  echo "usage: $0 [SCRATCH_DIR]" >&2
  exit 2
fi
if [[ $# -eq 1 ]]; then
  mkdir -p "$1"
  out="$(cd "$1" && pwd)/onnx-fixtures-regen"
  rm -rf "$out"
  mkdir -p "$out"
else
  out="$(mktemp -d "${TMPDIR:-/tmp}/onnx-fixtures-regen.XXXXXX")"
  trap 'rm -rf "$out"' EXIT
fi

if ! "$py" "$here/make_policies.py" --out "$out" >"$out/generator.log" 2>&1; then
  cat "$out/generator.log" >&2
  echo "FAIL: tests/onnx/make_policies.py did not run (see above)" >&2
  exit 2
fi
rm -f "$out/generator.log"

"$py" - "$here" "$out" "$hint" <<'EOF'
import json
import os
import sys

committed_dir, regen_dir, hint = sys.argv[1:4]
TOL = 1e-6
FIXTURE_EXT = (".onnx", ".ref.json", ".images.npy")


def fixture_files(d):
    return sorted(f for f in os.listdir(d) if f.endswith(FIXTURE_EXT))


def fixture_of(f):
    for ext in FIXTURE_EXT:
        if f.endswith(ext):
            return f[:-len(ext)]


def load(path):
    with open(path) as f:
        return json.load(f)


def compare_ref(a, b):
    """Returns a description of the first difference between two .ref.json, or None."""
    for key in ("format", "version", "opset", "image_shape_hwc", "image_scale",
                "vocabulary", "actions"):
        if a.get(key) != b.get(key):
            return "%s: committed %r, regenerated %r" % (key, a.get(key), b.get(key))
    if a["format"] != "glider-onnx-fixture" or a["version"] != 1:
        return "unknown format %r version %r" % (a["format"], a["version"])
    ca, cb = a["cases"], b["cases"]
    if len(ca) != len(cb):
        return "%d cases committed, %d regenerated" % (len(ca), len(cb))
    for k, (x, y) in enumerate(zip(ca, cb)):
        for key in ("image", "instruction", "tokens"):
            if x[key] != y[key]:
                return "case %d %s: committed %r, regenerated %r" % (k, key, x[key], y[key])
        if len(x["logits"]) != len(y["logits"]):
            return "case %d: %d logits committed, %d regenerated" % (
                k, len(x["logits"]), len(y["logits"]))
        for j, (p, q) in enumerate(zip(x["logits"], y["logits"])):
            if not abs(p - q) <= TOL:
                return "case %d (image %d, %r) logits[%d]: committed %r, regenerated %r" % (
                    k, x["image"], x["instruction"], j, p, q)
        if not abs(x["value"] - y["value"]) <= TOL:
            return "case %d (image %d, %r) value: committed %r, regenerated %r" % (
                k, x["image"], x["instruction"], x["value"], y["value"])
    return None


failed = []
committed, regen = fixture_files(committed_dir), fixture_files(regen_dir)
for f in sorted(set(committed) ^ set(regen)):
    where = "tests/onnx/" if f in committed else "the regenerated set"
    failed.append((fixture_of(f), "%s is only in %s" % (f, where)))
if not committed:
    failed.append(("(all)", "no committed fixtures in tests/onnx/"))

sys.dont_write_bytecode = True   # no __pycache__ in tests/onnx/
sys.path.insert(0, committed_dir)
import numpy as np  # noqa: E402
import onnx  # noqa: E402
from make_policies import run_onnx, tokenize  # noqa: E402


def signature(m):
    return [(v.name, v.type.tensor_type.elem_type,
             [d.dim_param or d.dim_value for d in v.type.tensor_type.shape.dim])
            for v in list(m.graph.input) + list(m.graph.output)]


def compare_onnx(name):
    """Semantic checks of the committed NAME.onnx; returns a difference or None."""
    try:
        a = onnx.load(os.path.join(committed_dir, name + ".onnx"))
        onnx.checker.check_model(a)
    except Exception as e:  # a truncated or corrupted file
        return "%s.onnx does not load: %s" % (name, str(e).splitlines()[0] if str(e) else e)
    b = onnx.load(os.path.join(regen_dir, name + ".onnx"))
    meta_a = [(p.key, p.value) for p in a.metadata_props]
    if meta_a != [(p.key, p.value) for p in b.metadata_props]:
        return "%s.onnx metadata_props differ" % name
    if signature(a) != signature(b):
        return "%s.onnx inputs/outputs differ: %s vs %s" % (name, signature(a), signature(b))
    meta = dict(meta_a)
    vocab = json.loads(meta["glider.vocabulary"])
    scale = np.float32(float(meta["glider.image_scale"]))
    _, c, h, w = signature(a)[0][2]
    img = np.random.RandomState(7).randint(0, 256, size=(h, w, c)).astype(np.float32) * scale
    img = img.transpose(2, 0, 1)[None].astype(np.float64)
    for text in json.loads(meta["glider.instructions"]):
        feeds = {"image": img, "tokens": np.array([tokenize(vocab, text)], dtype=np.int64)}
        ya, yb = run_onnx(a, feeds), run_onnx(b, feeds)
        for out in ya:
            d = float(np.max(np.abs(ya[out] - yb[out])))
            if not d <= TOL:
                return "%s.onnx %s for %r differs from the regenerated graph's by %g" % (
                    name, out, text, d)
    ref_path = os.path.join(committed_dir, name + ".ref.json")
    if os.path.exists(ref_path):
        ref = load(ref_path)
        images = np.load(os.path.join(committed_dir, ref["images_file"]))
        for k, case in enumerate(ref["cases"]):
            x = images[case["image"]].astype(np.float32) * np.float32(ref["image_scale"])
            y = run_onnx(a, {"image": x.transpose(2, 0, 1)[None].astype(np.float64),
                             "tokens": np.array([case["tokens"]], dtype=np.int64)})
            d = max(float(np.max(np.abs(y["logits"][0] - case["logits"]))),
                    abs(float(y["value"][0, 0]) - case["value"]))
            if not d <= 1e-5:
                return "%s.onnx does not reproduce %s.ref.json case %d (|diff| %g)" % (
                    name, name, k, d)
    return None


onnx_notes = []
for f in sorted(set(committed) & set(regen)):
    with open(os.path.join(committed_dir, f), "rb") as fa, \
         open(os.path.join(regen_dir, f), "rb") as fb:
        same = fa.read() == fb.read()
    if f.endswith(".images.npy") and not same:
        failed.append((fixture_of(f), "%s differs byte for byte" % f))
    elif f.endswith(".onnx"):
        why = compare_onnx(fixture_of(f))
        if why:
            failed.append((fixture_of(f), why))
        elif not same:
            onnx_notes.append(f)
    elif f.endswith(".ref.json"):
        why = compare_ref(load(os.path.join(committed_dir, f)), load(os.path.join(regen_dir, f)))
        if why:
            failed.append((fixture_of(f), "%s: %s" % (f, why)))

for f in onnx_notes:
    print("note: regenerated %s is not byte-identical to the committed one (e.g. another "
          "exporter version), but computes the same outputs" % f)
if failed:
    for name, why in failed:
        print("FAIL: fixture %s: %s" % (name, why))
    print("  (%s)" % hint)
    sys.exit(1)
n = len({fixture_of(f) for f in committed})
print("PASS: %d ONNX fixtures regenerate (references within %g, images byte-identical%s)"
      % (n, TOL, ", .onnx byte-identical" if not onnx_notes else ""))
EOF
