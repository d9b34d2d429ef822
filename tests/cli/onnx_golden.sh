#!/usr/bin/env bash
# The ONNX fixtures (tests/onnx, exported from PyTorch) through every glider command that
# takes a model: inspect shows the GRU gone after the vector-map passes, and golden passes
# bit-exact in int8 on x86, GAP8 (host PMSIS) and the simulator; tune and compile accept
# .onnx too. Unsupported ops and attributes are exit 2 with the node named.
set -euo pipefail
glider="$1"; work="$2"
rm -rf "$work" && mkdir -p "$work"
src="$(cd "$(dirname "$0")/../onnx" && pwd)"
for f in pool_pad_op13 odd_channels_op14 paper_like_op17 matmul_fc_op13 \
         static_pad_paper_op13 static_timemajor_nofold_op15 dynamic_ylast_matmul_op16 \
         maxtokens_timemajor_ylast_op14 static_matmul_nofold_op17; do
  m="$src/$f.onnx"
  "$glider" inspect "$m" > "$work/$f.inspect.txt"
  grep -q "text-branch MACs per inference: [0-9]* as trained, 0 deployed" "$work/$f.inspect.txt" || {
    cat "$work/$f.inspect.txt"; echo "FAIL: $f: text branch not folded away"; exit 1; }
  sed -n '/== as trained/,/== passes/p' "$work/$f.inspect.txt" | grep -qE '^[a-z0-9_]+ +gru ' || {
    echo "FAIL: $f: the imported graph has no GRU"; exit 1; }
  if sed -n '/== deployed/,$p' "$work/$f.inspect.txt" | grep -qE '^[a-z0-9_]+ +(gru|embedding) '; then
    echo "FAIL: $f: a GRU or embedding is left after the vector-map passes"; exit 1; fi
  for t in x86 gap8 sim; do
    "$glider" golden "$m" --target "$t" --quant int8 > "$work/$f.$t.txt" 2>&1 || {
      tail -20 "$work/$f.$t.txt"; echo "FAIL: $f golden --target $t"; exit 1; }
    grep -q "bit-exact" "$work/$f.$t.txt"
  done
  "$glider" golden "$m" --target x86 --quant float --inputs 4 > /dev/null
done
"$glider" tune "$src/paper_like_op17.onnx" -o "$work/tiles.json" > /dev/null
"$glider" compile "$src/paper_like_op17.onnx" --target gap8 --tiles "$work/tiles.json" -o "$work/gap8" > /dev/null
[ -s "$work/gap8/policy.c" ]

source "$(dirname "$0")/lib.sh"
expect_error '(LeakyRelu): operator LeakyRelu is not supported (supported: Gather, GRU' -- \
  "$glider" inspect "$src/unsupported_leakyrelu.onnx"
expect_error 'node "/gru/GRU" (GRU): direction "bidirectional" is not supported' -- \
  "$glider" golden "$src/bidirectional_gru.onnx" --target x86
echo "PASS"
