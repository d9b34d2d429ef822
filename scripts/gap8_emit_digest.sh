#!/usr/bin/env bash
# Digests of the emitted GAP8 code of the paper's 20 sweep models (5 image sizes x 4 text
# widths, `glider init-model --arch paper`) and of every zoo model, blocking and
# overlapped DMA: one line per emitted file, "MODEL MODE FILE SHA256", with the header's
# command-line comment left out (it names the output directory). Two glider builds that
# print the same digests emit the same code; a refactoring of the GAP8 backend checks
# itself this way:
#   scripts/gap8_emit_digest.sh OLD/build/bin/glider /tmp/old > old.txt
#   scripts/gap8_emit_digest.sh build/bin/glider /tmp/new > new.txt && diff old.txt new.txt
# About 10 minutes on 2 cores (the 259x195 and 324x244 models emit 18-30 MB weight files).
#   scripts/gap8_emit_digest.sh GLIDER WORK_DIR [--quick]   (--quick: 64x48 and 129x97 only)
set -euo pipefail
glider="$(realpath "$1")"; work="$2"; quick="${3:-}"
cd "$(dirname "$0")/.."
mkdir -p "$work"
images=(324x244 259x195 194x146 129x97 64x48)
[ "$quick" = "--quick" ] && images=(129x97 64x48)

digest_dir() {  # model mode dir
  local f
  for f in $(cd "$3" && find . -type f | LC_ALL=C sort); do
    printf '%s %s %s %s\n' "$1" "$2" "${f#./}" "$(grep -a -v '^ \* command: ' "$3/$f" | sha256sum | cut -d' ' -f1)"
  done
}

emit() {  # name model.json [extra args]
  local name="$1" model="$2" mode
  shift 2
  for mode in blocking double_buffered; do
    rm -rf "$work/$name-$mode"
    "$glider" compile "$model" --target gap8 --quant int8 --target-desc targets/gap8.json --dma "$mode" "$@" \
      -o "$work/$name-$mode" > "$work/$name-$mode.log" 2>&1 || { cat "$work/$name-$mode.log" >&2; exit 1; }
    digest_dir "$name" "$mode" "$work/$name-$mode"
    rm -rf "$work/$name-$mode"
  done
}

for image in "${images[@]}"; do
  for text in 256 128 64 32; do
    m="$work/paper-$image-t$text"
    [ -f "$m/model.json" ] || "$glider" init-model --arch paper --image "$image" --text-dim "$text" -o "$m" > /dev/null
    emit "paper-$image-t$text" "$m/model.json" --calib-synthetic 2
  done
done
for z in models/zoo/*/model.json; do
  emit "$(basename "$(dirname "$z")")" "$z"
done
