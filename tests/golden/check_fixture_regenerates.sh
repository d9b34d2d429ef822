#!/usr/bin/env bash
# Labelled test (torch): regenerates the PyTorch fixture into a scratch directory and
# checks it is byte-identical to the committed one, so the committed fixture is exactly
# what the script makes. Needs Debian's python3-torch (run with /usr/bin/python3).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
out="$1"
rm -rf "$out" && mkdir -p "$out"
# The fixture was made with Debian's reference BLAS; OpenBLAS (bench/x86 installs it) rounds
# the matrix products differently in the last bits. Pin the reference one when present.
refblas=/usr/lib/x86_64-linux-gnu/blas
if [ -d "$refblas" ]; then export LD_LIBRARY_PATH="$refblas${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"; fi
/usr/bin/python3 "$here/make_torch_reference.py" "$out"
for f in model.json model.safetensors reference.json; do
  if ! cmp "$out/$f" "$here/torch_small/$f"; then
    echo "FAIL: regenerated $f differs from tests/golden/torch_small/$f"
    echo "  (if the change is intended: /usr/bin/python3 tests/golden/make_torch_reference.py and commit)"
    exit 1
  fi
done
echo "PASS: the committed fixture regenerates byte-identically"
