#!/usr/bin/env python3
"""A small lit/FileCheck: runs one pass-test file and checks its output.

A case file (NAME.ir) holds its input (IR text, where `#` starts a comment), the commands and the
expected output, all as comment lines:

  # RUN: %glider opt %s --passes fuse          (%glider, %s the file, %S its folder, %t a scratch path)
  # RUN: not %glider opt %s --passes nope      (`not`: the command must fail)
  # CHECK: text        the next line (after the previous match) containing text
  # CHECK-NEXT: text   the line right after the previous match must contain text
  # CHECK-NOT: text    no line between the previous match and the next one contains text

The RUN lines run in order with bash (stderr merged into stdout) and their outputs are
checked as one. Usage: lit.py GLIDER CASE SCRATCH_DIR. Exit 0 on pass, 1 with a report.
"""
import os
import shutil
import subprocess
import sys


def main():
    glider, case, scratch = sys.argv[1], os.path.abspath(sys.argv[2]), sys.argv[3]
    shutil.rmtree(scratch, ignore_errors=True)
    os.makedirs(scratch)
    runs, checks = [], []
    with open(case) as f:
        for number, line in enumerate(f, 1):
            line = line.rstrip("\n")
            for kind in ("RUN", "CHECK-NEXT", "CHECK-NOT", "CHECK"):
                tag = "# " + kind + ":"
                if line.startswith(tag):
                    body = line[len(tag):].strip()
                    (runs if kind == "RUN" else checks).append((kind, body, number))
                    break
    if not runs:
        print(f"{case}: no RUN line")
        return 1
    output = []
    for _, command, number in runs:
        expect_failure = command.startswith("not ")
        if expect_failure:
            command = command[4:]
        command = (command.replace("%glider", glider).replace("%s", case)
                   .replace("%S", os.path.dirname(case)).replace("%t", os.path.join(scratch, "t")))
        result = subprocess.run(["bash", "-c", "set -o pipefail; " + command], stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True, timeout=600)
        output += result.stdout.splitlines()
        if (result.returncode != 0) != expect_failure:
            print(result.stdout)
            print(f"{case}:{number}: exit status {result.returncode}, expected "
                  f"{'non-zero' if expect_failure else '0'}: {command}")
            return 1
    pos = 0          # the next line a CHECK may match
    last = -1        # the line the previous CHECK matched
    pending_not = []  # CHECK-NOTs to apply up to the next match
    def fail(number, message):
        print("\n".join(output))
        print(f"{case}:{number}: {message}")
        return 1
    for kind, text, number in checks:
        if kind == "CHECK-NOT":
            pending_not.append((text, number))
            continue
        if kind == "CHECK-NEXT":
            if last + 1 >= len(output) or text not in output[last + 1]:
                return fail(number, f"CHECK-NEXT: {text!r} is not on the line after line {last + 1} of the output")
            found = last + 1
        else:
            found = next((i for i in range(pos, len(output)) if text in output[i]), -1)
            if found < 0:
                return fail(number, f"CHECK: {text!r} not found after line {pos} of the output")
        for banned, banned_number in pending_not:
            for i in range(pos, found):
                if banned in output[i]:
                    return fail(banned_number, f"CHECK-NOT: {banned!r} found at line {i + 1} of the output")
        pending_not = []
        last, pos = found, found + 1
    for banned, banned_number in pending_not:
        for i in range(pos, len(output)):
            if banned in output[i]:
                return fail(banned_number, f"CHECK-NOT: {banned!r} found at line {i + 1} of the output")
    print(f"PASS {os.path.basename(case)}: {len(runs)} commands, {len(checks)} checks")
    return 0


if __name__ == "__main__":
    sys.exit(main())
