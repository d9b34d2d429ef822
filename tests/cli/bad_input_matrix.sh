#!/usr/bin/env bash
# The bad-input matrix (docs/reliability.md): each row is one malformed file or option,
# one change away from a valid tiny model, with the exit code it must give (2: a user
# error) and the words its message must contain (the file, field, node or word at fault,
# and what would fix it). No row may crash, hang or write an output.
set -euo pipefail
glider="$1"; work="$2"
rm -rf "$work" && mkdir -p "$work"
root="$(cd "$(dirname "$0")/../.." && pwd)"
py=python3
rows=0

# row CODE 'EXTENDED REGEX' -- command...
row() {
  local code="$1" want="$2"; shift 3
  set +e; timeout 60 "$@" > "$work/out.txt" 2>&1; local status=$?; set -e
  rows=$((rows + 1))
  if [ "$status" -ne "$code" ] || ! grep -aqE -- "$want" "$work/out.txt"; then
    cat "$work/out.txt"; echo "FAIL row $rows: expected exit $code and /$want/, got exit $status: $*"; exit 1
  fi
  echo "row $rows: exit $status: $(grep -a -m1 -E -- "$want" "$work/out.txt")" >> "$work/matrix.txt"
}

m="$work/m"
"$glider" init-model --arch minigrid --image 7x7 --text-dim 16 --word-dim 8 --seed 1 -o "$m" > /dev/null
"$glider" make-image "$m/model.json" -o "$work/frame.png" > /dev/null
# variant NAME 'python statement on d (the JSON)': a copy of the model with one change
variant() {
  mkdir -p "$work/$1"; cp "$m/model.safetensors" "$work/$1/"
  $py - "$m/model.json" "$work/$1/model.json" "$2" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
exec(sys.argv[3])
open(sys.argv[2], "w").write(json.dumps(d) if not isinstance(d, str) else d)
PY
}

# ---- model JSON ----
variant notjson 'd = "{\"format\": \"glider-model\", "'
row 2 'notjson/model.json.*(JSON|json)' -- "$glider" inspect "$work/notjson/model.json"
variant fmt 'd["format"] = "keras"'
row 2 'fmt/model.json.*format' -- "$glider" inspect "$work/fmt/model.json"
variant ver 'd["version"] = 2'
row 2 'ver/model.json.*version' -- "$glider" inspect "$work/ver/model.json"
variant op 'd["nodes"][2]["op"] = "conv3d"'
row 2 'conv3d' -- "$glider" inspect "$work/op/model.json"
variant attr 'd["nodes"][2]["atrs"] = d["nodes"][2].pop("attrs", {})'
row 2 'atrs' -- "$glider" inspect "$work/attr/model.json"
variant dangling 'd["nodes"][3]["inputs"][0] = "nowhere"'
row 2 'nowhere' -- "$glider" inspect "$work/dangling/model.json"
variant dup 'd["nodes"][3]["name"] = d["nodes"][2]["name"]'
row 2 '(duplicate|twice|already)' -- "$glider" inspect "$work/dup/model.json"
variant negimg 'd["inputs"][0]["shape"] = [-7, 7, 3]'
row 2 'image' -- "$glider" inspect "$work/negimg/model.json"
variant bigimg 'd["inputs"][0]["shape"] = [100000, 100000, 3]'
row 2 'image|shape|conv' -- "$glider" inspect "$work/bigimg/model.json"
variant noinstr 'd["instructions"] = []'
row 2 'instruction' -- "$glider" compile "$work/noinstr/model.json" --target x86 -o "$work/never"
variant unkword 'd["instructions"][0] = "go to the magenta door"'
row 2 'magenta' -- "$glider" inspect "$work/unkword/model.json"
variant emptyinstr 'd["instructions"][0] = "   "'
row 2 'instruction' -- "$glider" inspect "$work/emptyinstr/model.json"
variant weightsout 'd["weights"] = "../../etc/passwd"'
row 2 'weights' -- "$glider" inspect "$work/weightsout/model.json"
variant noweights 'd["weights"] = "missing.safetensors"'
row 2 'missing.safetensors' -- "$glider" inspect "$work/noweights/model.json"
variant actions 'd["actions"] = d["actions"][:2]'
row 2 'action' -- "$glider" inspect "$work/actions/model.json"
variant stride 'd["nodes"][2].setdefault("attrs", {})["stride"] = [0, 1]'
row 2 'stride' -- "$glider" inspect "$work/stride/model.json"
# non-UTF-8 text: a vocabulary word and an instruction with a Latin-1 byte
mkdir -p "$work/latin1"; cp "$m/model.safetensors" "$work/latin1/"
sed 's/"door"/"d\xf6or"/' "$m/model.json" > "$work/latin1/model.json"
row 2 'latin1/model.json.*(UTF-8|JSON|json)' -- "$glider" inspect "$work/latin1/model.json"
printf 'go to the r\xe9d door\n' > "$work/latin1.txt"
row 2 '(UTF-8|word|vocabulary)' -- "$glider" run "$m/model.json" --image "$work/frame.png" --instruction "$(cat "$work/latin1.txt")" --any-instruction

# ---- safetensors ----
mkdir -p "$work/trunc"; cp "$m/model.json" "$work/trunc/"; head -c 5000 "$m/model.safetensors" > "$work/trunc/model.safetensors"
row 2 'trunc/model.safetensors' -- "$glider" inspect "$work/trunc/model.json"
mkdir -p "$work/hdr"; cp "$m/model.json" "$work/hdr/"
$py -c "import struct,sys; open(sys.argv[1],'wb').write(struct.pack('<Q', 1 << 40) + b'{}')" "$work/hdr/model.safetensors"
row 2 'hdr/model.safetensors.*header' -- "$glider" inspect "$work/hdr/model.json"
edit_st() {  # edit_st NAME 'python on h (the header dict)'
  mkdir -p "$work/$1"; cp "$m/model.json" "$work/$1/"
  $py - "$m/model.safetensors" "$work/$1/model.safetensors" "$2" <<'PY'
import json, struct, sys
b = open(sys.argv[1], "rb").read(); n = struct.unpack("<Q", b[:8])[0]
h = json.loads(b[8:8 + n]); data = bytearray(b[8 + n:])
exec(sys.argv[3])
hb = json.dumps(h).encode(); open(sys.argv[2], "wb").write(struct.pack("<Q", len(hb)) + hb + bytes(data))
PY
}
edit_st f64 'k = sorted(x for x in h if x != "__metadata__")[0]; h[k]["dtype"] = "F64"'
row 2 'F64' -- "$glider" inspect "$work/f64/model.json"
edit_st nan 'k = sorted(x for x in h if x != "__metadata__" and h[x]["dtype"] == "F32")[0]; o = h[k]["data_offsets"][0]; data[o:o+4] = struct.pack("<f", float("nan"))'
row 2 '(NaN|finite)' -- "$glider" inspect "$work/nan/model.json"
edit_st overlap 'ks = sorted(x for x in h if x != "__metadata__"); h[ks[1]]["data_offsets"] = [h[ks[0]]["data_offsets"][0], h[ks[0]]["data_offsets"][0] + h[ks[1]]["data_offsets"][1] - h[ks[1]]["data_offsets"][0]]'
row 2 'overlap' -- "$glider" inspect "$work/overlap/model.json"
edit_st shape 'k = sorted(x for x in h if x != "__metadata__")[0]; h[k]["shape"] = [h[k]["shape"][0] + 1] + h[k]["shape"][1:]'
row 2 '(shape|bytes|size)' -- "$glider" inspect "$work/shape/model.json"
edit_st i8w 'k = [x for x in h if x.endswith("conv1.weight")][0]; h[k]["dtype"] = "I8"; h[k]["data_offsets"][1] = h[k]["data_offsets"][0] + (h[k]["data_offsets"][1] - h[k]["data_offsets"][0]) // 4'
row 2 'conv1.weight' -- "$glider" inspect "$work/i8w/model.json"

# ---- ONNX ----
row 2 'LeakyRelu' -- "$glider" inspect "$root/tests/onnx/unsupported_leakyrelu.onnx"
row 2 'bidirectional' -- "$glider" inspect "$root/tests/onnx/bidirectional_gru.onnx"
head -c 3000 "$root/tests/onnx/matmul_fc_op13.onnx" > "$work/trunc.onnx"
row 2 'trunc.onnx' -- "$glider" inspect "$work/trunc.onnx"
printf 'not a protobuf at all' > "$work/garbage.onnx"
row 2 'garbage.onnx.*ONNX' -- "$glider" inspect "$work/garbage.onnx"

# edit_json SRC NAME 'python on d': $work/NAME.json is SRC with one change
edit_json() {
  $py - "$1" "$work/$2.json" "$3" <<'PY'
import json, sys
d = json.load(open(sys.argv[1])); exec(sys.argv[3]); open(sys.argv[2], "w").write(json.dumps(d))
PY
}

# ---- target descriptions ----
tgt() { edit_json "$root/targets/gap8.json" "$@"; }
tgt l1zero 'd["memory"]["l1"]["bytes"]["value"] = 0'
row 2 'l1zero.json.*l1' -- "$glider" tune "$m/model.json" --target-desc "$work/l1zero.json"
tgt l2huge 'd["memory"]["l2"]["bytes"]["value"] = 10 ** 18'
row 2 'l2huge.json.*l2' -- "$glider" tune "$m/model.json" --target-desc "$work/l2huge.json"
tgt cores0 'd["cores"]["value"] = 0'
row 2 'cores0.json.*cores' -- "$glider" tune "$m/model.json" --target-desc "$work/cores0.json"
tgt nodma 'del d["dma"]'
row 2 'nodma.json.*dma' -- "$glider" tune "$m/model.json" --target-desc "$work/nodma.json"
tgt clockneg 'd["cluster_clock_hz"]["value"] = -5'
row 2 'clockneg.json.*clock' -- "$glider" sim "$m/model.json" --target-desc "$work/clockneg.json"
tgt l1tiny 'd["memory"]["l1"]["bytes"]["value"] = 8192'
row 2 'l1tiny.json.*L1' -- "$glider" tune "$m/model.json" --target-desc "$work/l1tiny.json"

# ---- tiles files ----
"$glider" tune "$m/model.json" --target-desc "$root/targets/gap8.json" -o "$work/tiles.json" > /dev/null
tiles() { edit_json "$work/tiles.json" "$@"; }
tiles bigtile 'd["layers"][0]["tile"] = [1000, 1000, 1000]'
row 2 'tiles for "conv1".*outside' -- "$glider" compile "$m/model.json" --target gap8 --quant int8 --target-desc "$root/targets/gap8.json" --tiles "$work/bigtile.json" -o "$work/never"
tiles zerotile 'd["layers"][0]["tile"] = [0, 1, 1]'
row 2 'zerotile.json.*tile' -- "$glider" compile "$m/model.json" --target gap8 --quant int8 --target-desc "$root/targets/gap8.json" --tiles "$work/zerotile.json" -o "$work/never"
tiles nolayer 'd["layers"][0]["name"] = "conv99"'
row 2 'conv99' -- "$glider" compile "$m/model.json" --target gap8 --quant int8 --target-desc "$root/targets/gap8.json" --tiles "$work/nolayer.json" -o "$work/never"
tiles tilefmt 'd["format"] = "tiles"'
row 2 'tilefmt.json.*glider-tiles' -- "$glider" compile "$m/model.json" --target gap8 --quant int8 --target-desc "$root/targets/gap8.json" --tiles "$work/tilefmt.json" -o "$work/never"

# ---- calibration images and quantisation options ----
$py -c "
import struct, sys
def npy(path, descr, shape, payload):
    h = \"{'descr': '%s', 'fortran_order': False, 'shape': %s, }\" % (descr, shape)
    h += ' ' * (63 - (10 + len(h)) % 64) + '\n'
    open(path, 'wb').write(b'\x93NUMPY\x01\x00' + struct.pack('<H', len(h)) + h.encode() + payload)
npy(sys.argv[1] + '/f32.npy', '<f4', '(1, 7, 7, 3)', bytes(4 * 147))
npy(sys.argv[1] + '/shape.npy', '|u1', '(2, 8, 8, 3)', bytes(2 * 192))
npy(sys.argv[1] + '/trunc.npy', '|u1', '(4, 7, 7, 3)', bytes(100))
npy(sys.argv[1] + '/empty.npy', '|u1', '(0, 7, 7, 3)', b'')
" "$work"
row 2 'f32.npy' -- "$glider" compile "$m/model.json" --target x86 --quant int8 --calib "$work/f32.npy" -o "$work/never"
row 2 'shape.npy' -- "$glider" compile "$m/model.json" --target x86 --quant int8 --calib "$work/shape.npy" -o "$work/never"
row 2 'trunc.npy' -- "$glider" compile "$m/model.json" --target x86 --quant int8 --calib "$work/trunc.npy" -o "$work/never"
row 2 'empty.npy' -- "$glider" compile "$m/model.json" --target x86 --quant int8 --calib "$work/empty.npy" -o "$work/never"
row 2 'percentile' -- "$glider" compile "$m/model.json" --target x86 --quant int8 --calib-percentile 0 -o "$work/never"
row 2 'percentile' -- "$glider" compile "$m/model.json" --target x86 --quant int8 --calib-percentile 101 -o "$work/never"
row 2 'quant' -- "$glider" compile "$m/model.json" --target x86 --quant int4 -o "$work/never"
row 2 '(fc-density|density)' -- "$glider" compile "$m/model.json" --target x86 --quant int8 --fc-density 1.5 -o "$work/never"
row 2 'fc9' -- "$glider" compile "$m/model.json" --target x86 --quant int8 --fc-density fc9=0.5 -o "$work/never"
row 2 'int8' -- "$glider" compile "$m/model.json" --target gap8 --quant float --target-desc "$root/targets/gap8.json" -o "$work/never"

# ---- run-time inputs and other options ----
row 2 'magenta' -- "$glider" run "$m/model.json" --image "$work/frame.png" --instruction "go to the magenta door" --any-instruction
row 2 '(declared|instruction)' -- "$glider" run "$m/model.json" --image "$work/frame.png" --instruction "go to the door please"
printf 'not a png' > "$work/bad.png"
row 2 'bad.png' -- "$glider" run "$m/model.json" --image "$work/bad.png" --instruction "$($py -c "import json;print(json.load(open('$m/model.json'))['instructions'][0])")"
row 2 'prefix' -- "$glider" compile "$m/model.json" --target x86 --prefix "my-policy" -o "$work/never"
row 2 '(image|size)' -- "$glider" init-model --arch paper --image 0x0 -o "$work/never"
row 2 'riscv|target' -- "$glider" compile "$m/model.json" --target riscv -o "$work/never"

[ ! -e "$work/never" ] || { echo "FAIL: a failing command left output in $work/never"; exit 1; }
echo "bad-input matrix: $rows rows, each with its exit code and message"
[ "$rows" -ge 40 ]
