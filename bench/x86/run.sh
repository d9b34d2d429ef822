#!/usr/bin/env bash
# glider x86 int8/float against ONNX Runtime 1.30 and PyTorch on the same models and
# inputs, plus this CPU's roofline. Installs what it needs, builds glider, prints the
# table and leaves bench/x86/results.{txt,csv}. Run on an otherwise idle machine.
#   bench/x86/run.sh           the measurement (about 2 minutes once glider is built)
#   bench/x86/run.sh --quick   a few runs per runtime: checks the script, measures nothing
set -euo pipefail
cd "$(dirname "$0")/../.."

scripts/setup.sh
extra=(libopenblas0-pthread)  # PyTorch's second column; Debian's default BLAS is the reference one
command -v node >/dev/null || extra+=(nodejs npm)
missing=()
for p in "${extra[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ "${#missing[@]}" -gt 0 ]; then
  sudo_cmd=()
  if [ "$(id -u)" -ne 0 ]; then sudo_cmd=(sudo); fi
  export DEBIAN_FRONTEND=noninteractive
  "${sudo_cmd[@]}" apt-get update
  "${sudo_cmd[@]}" apt-get install -y --no-install-recommends "${missing[@]}"
fi

ort=build/bench-x86/ort
if [ ! -f "$ort/node_modules/onnxruntime-node/package.json" ]; then
  mkdir -p "$ort"
  # --ignore-scripts: the package's install script downloads extras; its native library
  # for linux/x64 is already in the tarball.
  npm install --ignore-scripts --no-audit --no-fund --prefix "$ort" onnxruntime-node@1.30.0
fi

/usr/bin/python3 bench/x86/run.py --glider build/bin/glider --out build/bench-x86 --ort-prefix "$PWD/$ort" "$@"
if [ "${1:-}" != "--quick" ]; then
  cp build/bench-x86/results.txt bench/x86/results.txt.tmp && mv bench/x86/results.txt.tmp bench/x86/results.txt
  cp build/bench-x86/results.csv bench/x86/results.csv.tmp && mv bench/x86/results.csv.tmp bench/x86/results.csv
fi
