#!/usr/bin/env bash
# The emitted int8 code uses no floating point: built for 32-bit RISC-V without an FPU
# (rv32imac/ilp32, Debian's riscv64-unknown-elf-gcc + picolibc), neither its objects nor
# the linked program reference a soft-float helper (__addsf3, __floatsisf, ...). The float
# build of the same model must reference them, which shows the check can fail.
set -euo pipefail
glider="$1"; work="$2"
rm -rf "$work" && mkdir -p "$work"
cc=riscv64-unknown-elf-gcc
command -v $cc >/dev/null || { echo "FAIL: $cc missing (scripts/setup.sh installs gcc-riscv64-unknown-elf)"; exit 1; }
flags=(-march=rv32imac -mabi=ilp32 -specs=picolibc.specs -std=c99 -O2 -Wall -Wextra -Werror)
softfloat='^__[a-z]*(sf|df|tf)[a-z0-9]*$'

"$glider" init-model --arch paper --image 64x48 --text-dim 32 -o "$work/m"
for quant in int8 float; do
  "$glider" compile "$work/m/model.json" --target x86 --quant $quant -o "$work/$quant" > /dev/null
  cat > "$work/$quant/main.c" <<'C'
#include "policy.h"
static uint8_t frame[POLICY_IMAGE_BYTES];
int main(void) { return policy_init() == 0 ? policy_run(frame, 0, 0) : 1; }
C
  objs=()
  for src in "$work/$quant"/*.c; do
    $cc "${flags[@]}" -I "$work/$quant" -c "$src" -o "${src%.c}.o"
    objs+=("${src%.c}.o")
  done
  # The QEMU virt machine's memory map: RAM at 0x80000000; picolibc's default regions are tiny.
  $cc "${flags[@]}" "${objs[@]}" -Wl,--defsym=__flash=0x80000000 -Wl,--defsym=__flash_size=0x01000000 \
    -Wl,--defsym=__ram=0x81000000 -Wl,--defsym=__ram_size=0x01000000 -o "$work/$quant/policy.elf"
  riscv64-unknown-elf-nm -u "${objs[@]}" | awk 'NF && $NF !~ /:$/ {print $NF}' | sort -u > "$work/$quant.undefined"
  riscv64-unknown-elf-nm "$work/$quant/policy.elf" | awk '{print $NF}' | sort -u > "$work/$quant.linked"
done
if grep -E "$softfloat" "$work/int8.undefined" "$work/int8.linked"; then
  echo "FAIL: the int8 build references soft-float helpers (above)"; exit 1
fi
grep -qE "$softfloat" "$work/float.undefined" || { echo "FAIL: the check saw no float in the float build"; exit 1; }
echo "int8 objects reference: $(tr '\n' ' ' < "$work/int8.undefined")"
echo "float objects reference soft-float: $(grep -E "$softfloat" "$work/float.undefined" | tr '\n' ' ')"
echo "PASS"
