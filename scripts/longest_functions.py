#!/usr/bin/env python3
"""The longest function bodies in glider's C++ sources, for the 150-line rule.

    python3 scripts/longest_functions.py [--top N] [--max N] [FOLDER_OR_FILE ...]

Scans *.cpp, *.h, *.hpp and *.cc under the given folders (default: backends passes tools
frontend ir support models) and prints one line per function, longest first:

    LINES  path:line  name

A function's length is counted from the line where its signature starts (its first token
after the previous declaration, so a `template <...>` line counts, its leading comment does
not) to the line of its closing brace, inclusive; `path:line` is that first line. Counted
are top-level function definitions: free functions, functions in namespaces (named or not)
and in `extern "C" { }` blocks, member functions defined inside a class, struct or union
body (nested classes too; named Class::f, as if defined outside) and namespace-scope
lambdas assigned to a variable. A lambda or local class inside a function counts toward
that function. Class, enum and initialiser braces are not functions.

The scanner is a heuristic, not a C++ parser (it needs no compiler and no include paths):
comments, string and character literals (raw strings R"delim(...)delim" too, and the digit
separators of 1'000) are blanked before braces are counted, preprocessor lines are ignored
(both branches of an #if are read, so a brace opened differently in each would confuse it:
it warns when a file's braces do not balance), and constructor initialiser lists with brace
initialisers (`: a_{x}, b_(y) {`) are recognised.

--top N prints the N longest (default 20). --max N prints every function longer than N
lines instead and exits 1 if there is one (0 otherwise).
"""

import argparse
import bisect
import os
import re
import sys

DEFAULT_FOLDERS = ["backends", "passes", "tools", "frontend", "ir", "support", "models"]
EXTENSIONS = (".cpp", ".h", ".hpp", ".cc")


def blank(text):
    """The text with comments, literals' contents and preprocessor lines replaced by spaces.

    Same length and same newlines as the input, so that offsets still give line numbers.
    String and character literals keep their quotes (`extern "C"` reads `extern " "`).
    """
    out = list(text)
    n = len(text)
    i = 0
    line_start = True  # only whitespace since the last newline: a '#' starts a directive

    def wipe(a, b):
        for k in range(a, b):
            if out[k] != "\n":
                out[k] = " "

    def skip_quoted(start, quote):
        # A string or character literal from its opening quote: blanked, escapes honoured,
        # ended by its closing quote or the line's end; returns the index after it.
        j = start + 1
        while j < n and text[j] != quote and text[j] != "\n":
            j += 2 if text[j] == "\\" else 1
        wipe(start + 1, min(j, n))
        return j + 1

    while i < n:
        c = text[i]
        if c == "\n":
            line_start = True
            i += 1
            continue
        if c in " \t\r\f\v":
            i += 1
            continue
        if line_start and c == "#":
            # A directive runs to the end of the line, continued by a trailing backslash;
            # comments inside it are wiped with it.
            j = i
            while j < n:
                if text.startswith("/*", j):
                    e = text.find("*/", j + 2)
                    j = n if e < 0 else e + 2
                    continue
                if text[j] == "\n":
                    k = j - 1
                    while k > i and text[k] in " \t\r":
                        k -= 1
                    if text[k] != "\\":
                        break
                j += 1
            wipe(i, j)
            i = j
            continue
        line_start = False
        if text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            wipe(i, j)
            i = j
            continue
        if text.startswith("/*", i):
            j = text.find("*/", i + 2)
            j = n if j < 0 else j + 2
            wipe(i, j)
            i = j
            continue
        if c == '"':
            # A raw string: R"delim( ... )delim", the R possibly after an encoding prefix.
            m = re.search(r"(?:\b|(?<=[^\w]))(?:u8|u|U|L)?R$", text[max(0, i - 3):i])
            if m:
                d = re.match(r'"([^()\\\s]{0,16})\(', text[i:])
                if d:
                    close = ")" + d.group(1) + '"'
                    e = text.find(close, i + len(d.group(0)))
                    e = n if e < 0 else e + len(close)
                    wipe(i + 1, e - 1)
                    i = e
                    continue
            i = skip_quoted(i, '"')
            continue
        if c == "'":
            # A digit separator (1'000'000, 0xFF'FF) when the token it is in began with a digit.
            k = i
            while k > 0 and (text[k - 1].isalnum() or text[k - 1] in "_.'"):
                k -= 1
            if k < i and text[k].isdigit():
                i += 1
                continue
            i = skip_quoted(i, "'")
            continue
        i += 1
    return "".join(out)


def match_brace(text, i):
    """The offset just past the '}' that closes the '{' at i (text already blanked)."""
    depth = 0
    n = len(text)
    while i < n:
        c = text[i]
        if c == "{":
            depth += 1
        elif c == "}":
            depth -= 1
            if depth == 0:
                return i + 1
        i += 1
    return n


def top_level_groups(s, open_c="(", close_c=")"):
    """(start, end) of each outermost bracket group of s, end exclusive."""
    groups, depth, start = [], 0, 0
    for k, c in enumerate(s):
        if c == open_c:
            if depth == 0:
                start = k
            depth += 1
        elif c == close_c and depth > 0:
            depth -= 1
            if depth == 0:
                groups.append((start, k + 1))
    return groups


def at_top_level(s, pos):
    """True when offset pos of s is outside every (), [] and {} group."""
    depth = 0
    for c in s[:pos]:
        if c in "([{":
            depth += 1
        elif c in ")]}":
            depth -= 1
    return depth == 0


ACCESS = re.compile(r"^\s*(?:(?:public|private|protected)\s*:(?!:)\s*)+")
ATTRIBUTES = re.compile(r"^\s*(?:\[\[.*?\]\]\s*)+", re.S)
CLASS_KEY = re.compile(r"^(?:typedef\s+)?(?:(?:static|inline|constexpr|const|volatile|extern)\s+)*"
                       r"(?:class|struct|union|enum)\b")
# The colon that starts a constructor's initialiser list: after the parameter list and
# any noexcept, not a scope operator.
CTOR_INIT = re.compile(r"\)\s*(?:noexcept\s*(?:\([^()]*\))?\s*)?:(?!:)")
TRAILING_QUALIFIERS = re.compile(
    r"\s*(?:\bconst|\bvolatile|&&|&|\bnoexcept|\boverride|\bfinal|\btry|=\s*0)\s*$")
CONTROL = {"if", "for", "while", "switch", "catch", "return", "sizeof", "alignof", "decltype"}


def strip_template_clause(h):
    """h without a leading `template <...>` (possibly several)."""
    while True:
        m = re.match(r"template\s*<", h)
        if not m:
            return h
        depth, k = 0, m.end() - 1
        while k < len(h):
            if h[k] == "<":
                depth += 1
            elif h[k] == ">":
                depth -= 1
                if depth == 0:
                    break
            k += 1
        h = h[k + 1:].lstrip()


def qualified_name_before(prefix):
    """The (possibly qualified) declarator name at the end of prefix, e.g. `Emitter::run`."""
    p = prefix.rstrip()
    op = None
    for m in re.finditer(r"\boperator\b", p):
        op = m
    end = len(p)
    if op is not None and not re.search(r"[\w)]\s*\(", p[op.end():]):
        name = "operator" + re.sub(r"\s+", "", p[op.end():])
        end = op.start()
    else:
        m = re.search(r"~?[A-Za-z_]\w*$", p)
        if not m:
            return None
        name = m.group(0)
        end = m.start()
    # Scopes before it: `A::`, `B<T>::`.
    while True:
        q = p[:end].rstrip()
        if not q.endswith("::"):
            break
        q = q[:-2].rstrip()
        k = len(q)
        if q.endswith(">"):
            depth = 0
            while k > 0:
                k -= 1
                if q[k] == ">":
                    depth += 1
                elif q[k] == "<":
                    depth -= 1
                    if depth == 0:
                        break
        m = re.search(r"[A-Za-z_]\w*$", q[:k])
        if not m:
            break
        name = q[m.start():].replace(" ", "") + "::" + name
        end = m.start()
    return name


def classify(header):
    """What the '{' after header opens: ('namespace'|'extern'|'class'|'function'|'initbrace'|
    'other', name). header is the text since the previous declaration, blanked."""
    h = " ".join(header.split())
    h = ATTRIBUTES.sub("", ACCESS.sub("", h)).strip()
    if re.match(r"^(?:inline\s+)?namespace\b", h):
        return "namespace", None
    if re.fullmatch(r'extern\s*"\s*"', h):
        return "extern", None
    body = strip_template_clause(h)
    ctor = None
    for m in CTOR_INIT.finditer(body):
        if at_top_level(body, m.start() + 1):  # past the ')'
            ctor = m
            break
    if CLASS_KEY.match(body) and ctor is None:
        m = re.search(r"\b(?:class|struct|union)\s+(?:(?:alignas\s*\([^()]*\)|\[\[.*?\]\])\s*)*([A-Za-z_]\w*)", body)
        return "class", m.group(1) if m and m.group(1) not in ("final", "alignas") else None
    if ctor is not None:
        # In the initialiser list: a brace after a member or base name initialises it; the
        # body's brace follows a ')' or a '}'.
        if re.search(r"[\w>]$", body):
            return "initbrace", None
        if body.endswith(")") or body.endswith("}"):
            name = qualified_name_before(body[:top_level_groups(body[:ctor.start() + 1])[-1][0]])
            return ("function", name) if name else ("other", None)
        return "other", None
    # A namespace- or class-scope lambda: `auto f = [...](...) {`.
    m = re.search(r"([A-Za-z_]\w*)\s*(?:\[[^\]]*\])?\s*=\s*\[[^\]]*\]\s*(?:\([^()]*(?:\([^()]*\)[^()]*)*\))?[^=;]*$",
                  body)
    if m and at_top_level(body, m.start()):
        return "function", m.group(1) + " (lambda)"
    # A function: the parameter list (then qualifiers, noexcept(...), a trailing return type).
    s = body
    arrow = [k.start() for k in re.finditer(r"->", s) if at_top_level(s, k.start())
             and not re.search(r"\boperator\s*$", s[:k.start()])]
    if arrow:
        s = s[:arrow[-1]].rstrip()
    while True:
        t = TRAILING_QUALIFIERS.sub("", s)
        if t != s:
            s = t
            continue
        groups = top_level_groups(s)
        if groups and groups[-1][1] == len(s) and re.search(r"\b(?:noexcept|throw|requires)\s*$",
                                                             s[:groups[-1][0]]):
            s = re.sub(r"\b(?:noexcept|throw|requires)\s*$", "", s[:groups[-1][0]]).rstrip()
            continue
        break
    if not s.endswith(")"):
        return "other", None
    groups = top_level_groups(s)
    if not groups or groups[-1][1] != len(s):
        return "other", None
    prefix = s[:groups[-1][0]]
    name = qualified_name_before(prefix)
    if not name or name in CONTROL:
        return "other", None
    if re.fullmatch(r"[A-Z][A-Z0-9_]*", name) and not prefix[:-len(name)].strip():
        name = name + s[groups[-1][0]:]  # a macro such as TEST(Suite, Case): its arguments name it
    return "function", name


def scan_file(path, skipped=None):
    """[(lines, first_line, name)] for the functions of one file, and a warning or None.
    skipped, a list, receives (lines, first_line, header) of the braces read as initialisers."""
    with open(path, encoding="utf-8", errors="replace") as f:
        raw = f.read()
    text = blank(raw)
    newlines = [k for k, c in enumerate(text) if c == "\n"]

    def line_of(offset):
        return bisect.bisect_right(newlines, offset - 1) + 1

    found = []
    n = len(text)

    def scope(i, owner=""):
        # Reads declarations from i to the '}' that closes this scope (or the end of the
        # file); returns the offset after it. owner: "Class::" inside a class body, so that
        # its member functions are named as they would be defined outside it.
        header_start = i
        depth = 0  # () and [] within the current declaration
        while i < n:
            c = text[i]
            if c in "([":
                depth += 1
            elif c in ")]":
                depth = max(0, depth - 1)
            elif c == ";" and depth == 0:
                header_start = i + 1
            elif c == "}" and depth == 0:
                return i + 1
            elif c == "{":
                if depth > 0:  # a braced initialiser in a default argument or a macro's arguments
                    i = match_brace(text, i)
                    continue
                header = text[header_start:i]
                kind, name = classify(header)
                if kind in ("namespace", "extern", "class"):
                    i = scope(i + 1, owner + name + "::" if kind == "class" and name else owner)
                    header_start = i
                    continue
                if kind == "function":
                    end = match_brace(text, i)
                    lead = ACCESS.match(header)
                    skip = lead.end() if lead else 0
                    skip += len(header[skip:]) - len(header[skip:].lstrip())
                    first = line_of(header_start + skip)
                    found.append((line_of(end - 1) - first + 1, first, owner + name))
                    i = end
                    header_start = i
                    continue
                # An initialiser (or a constructor's member initialiser): the declaration
                # goes on after it.
                end = match_brace(text, i)
                if skipped is not None and kind == "other":
                    skipped.append((line_of(end - 1) - line_of(i) + 1, line_of(i), " ".join(header.split())[-60:]))
                i = end
                continue
            i += 1
        return n

    i = 0
    while i < n:
        i = scope(i)  # a stray '}' at file scope ends a scope early: carry on after it
    warning = None
    if text.count("{") != text.count("}"):
        warning = "%s: %d '{' and %d '}' after blanking comments, literals and directives; results may be off" % (
            path, text.count("{"), text.count("}"))
    return found, warning


def sources(paths):
    for p in paths:
        if os.path.isfile(p):
            yield p
            continue
        if not os.path.isdir(p):
            print("longest_functions.py: %s: no such file or folder" % p, file=sys.stderr)
            continue
        for root, dirs, files in os.walk(p):
            # Not hidden folders nor CMake build trees (their generated sources are not ours).
            dirs[:] = sorted(d for d in dirs if not d.startswith(".")
                             and not os.path.exists(os.path.join(root, d, "CMakeCache.txt")))
            for f in sorted(files):
                if f.endswith(EXTENSIONS):
                    yield os.path.join(root, f)


def main():
    ap = argparse.ArgumentParser(description="The longest function bodies in C++ sources.")
    ap.add_argument("paths", nargs="*", default=DEFAULT_FOLDERS, help="folders or files (default: %(default)s)")
    ap.add_argument("--top", type=int, default=20, help="how many to print (default 20)")
    ap.add_argument("--max", type=int, default=None,
                    help="print the functions longer than this many lines and exit 1 if there are any")
    ap.add_argument("--show-skipped", type=int, default=None, metavar="N",
                    help="also list (on stderr) braces longer than N lines that were not read as functions, "
                         "classes or namespaces: to check the scanner on new code")
    args = ap.parse_args()
    rows = []
    for path in sources(args.paths):
        skipped = [] if args.show_skipped is not None else None
        found, warning = scan_file(path, skipped)
        if warning:
            print("longest_functions.py: warning: " + warning, file=sys.stderr)
        for lines, line, header in skipped or []:
            if lines > args.show_skipped:
                print("skipped %5d  %s:%d  %s" % (lines, path, line, header), file=sys.stderr)
        rows += [(lines, path, line, name) for lines, line, name in found]
    rows.sort(key=lambda r: (-r[0], r[1], r[2]))
    if args.max is not None:
        over = [r for r in rows if r[0] > args.max]
        for lines, path, line, name in over:
            print("%5d  %s:%d  %s" % (lines, path, line, name))
        if over:
            print("longest_functions.py: %d function(s) longer than %d lines" % (len(over), args.max),
                  file=sys.stderr)
            return 1
        return 0
    for lines, path, line, name in rows[:args.top]:
        print("%5d  %s:%d  %s" % (lines, path, line, name))
    return 0


if __name__ == "__main__":
    sys.exit(main())
