#!/usr/bin/env python3
"""The lengths of the Rust functions of the repository, longest first.

    python3 scripts/fn-lengths.py [--max N] [--top K] [--exclude PREFIX]... [--all]

A function's length is the number of lines from its `fn` line to the line of its closing
brace (comments and blank lines included; a nested function counts in its parent as well).
Test code is left out unless --all: files under a `tests/` directory, `#[cfg(test)]` modules
and `#[test]` functions. With --max N the script lists the functions longer than N lines and
exits with status 1 if there is one. Files are those `git ls-files` lists (run it from the
repository); --exclude leaves out paths starting with PREFIX (repeatable).
"""

import argparse
import re
import subprocess
import sys


def blank_literals(text):
    """`text` with comments, string and char literals replaced by spaces (newlines kept), so
    that braces and keywords inside them are not seen."""
    out = []
    i, n = 0, len(text)

    def blank(s):
        out.append(re.sub(r"[^\n]", " ", s))

    while i < n:
        c = text[i]
        if text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            blank(text[i:j])
            i = j
        elif text.startswith("/*", i):
            depth, j = 1, i + 2
            while j < n and depth:
                if text.startswith("/*", j):
                    depth, j = depth + 1, j + 2
                elif text.startswith("*/", j):
                    depth, j = depth - 1, j + 2
                else:
                    j += 1
            blank(text[i:j])
            i = j
        elif re.match(r'b?r#*"', text[i:i + 10]) and (i == 0 or not (text[i - 1].isalnum() or text[i - 1] == "_")):
            m = re.match(r'b?r(#*)"', text[i:])
            end = '"' + m.group(1)
            j = text.find(end, i + m.end())
            j = n if j < 0 else j + len(end)
            blank(text[i:j])
            i = j
        elif c == '"':
            j = i + 1
            while j < n and text[j] != '"':
                j += 2 if text[j] == "\\" else 1
            blank(text[i:j + 1])
            i = j + 1
        elif c == "'":
            # A char literal ('x', '\n', '\u{7f}') or a lifetime ('a): only the former is blanked.
            m = re.match(r"'(\\.[^']*|[^\\'])'", text[i:])
            if m:
                blank(m.group(0))
                i += m.end()
            else:
                out.append(c)
                i += 1
        else:
            out.append(c)
            i += 1
    return "".join(out)


def matching_brace(code, open_at):
    depth = 0
    for j in range(open_at, len(code)):
        if code[j] == "{":
            depth += 1
        elif code[j] == "}":
            depth -= 1
            if depth == 0:
                return j
    return len(code) - 1


def body_start(code, after):
    """The index of the `{` that opens the body of the fn whose signature starts at `after`,
    or None for a declaration without body (`fn f();`)."""
    depth = 0
    for j in range(after, len(code)):
        c = code[j]
        if c in "([":
            depth += 1
        elif c in ")]":
            depth -= 1
        elif depth == 0 and c == ";":
            return None
        elif depth == 0 and c == "{":
            return j
    return None


def test_spans(code):
    """Character spans of `#[cfg(test)]` items and `#[test]` functions."""
    spans = []
    for m in re.finditer(r"#\[(cfg\(test\)|test)\]", code):
        j = code.find("{", m.end())
        semi = code.find(";", m.end())
        if j < 0 or (0 <= semi < j and m.group(1) == "cfg(test)" and "mod" not in code[m.end():semi]):
            continue
        spans.append((m.start(), matching_brace(code, j)))
    return spans


def functions(path, text, with_tests):
    code = blank_literals(text)
    skip = [] if with_tests else test_spans(code)
    line_of = lambda k: code.count("\n", 0, k) + 1
    for m in re.finditer(r"\bfn\s+([A-Za-z_][A-Za-z0-9_]*)", code):
        if any(a <= m.start() <= b for a, b in skip):
            continue
        start = body_start(code, m.end())
        if start is None:
            continue
        end = matching_brace(code, start)
        first, last = line_of(m.start()), line_of(end)
        yield (last - first + 1, path, first, m.group(1))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--max", type=int, help="list the functions longer than this; exit 1 if any")
    ap.add_argument("--top", type=int, default=20, help="without --max: how many to list")
    ap.add_argument("--exclude", action="append", default=[], help="leave out paths starting with this")
    ap.add_argument("--all", action="store_true", help="include test code")
    args = ap.parse_args()
    files = subprocess.run(["git", "ls-files", "*.rs"], capture_output=True, text=True, check=True).stdout.split()
    found = []
    for f in files:
        if any(f.startswith(p) for p in args.exclude):
            continue
        if not args.all and (f.startswith("tests/") or "/tests/" in f):
            continue
        with open(f, encoding="utf-8") as fh:
            found.extend(functions(f, fh.read(), args.all))
    found.sort(key=lambda x: (-x[0], x[1], x[2]))
    shown = [x for x in found if x[0] > args.max] if args.max is not None else found[: args.top]
    for length, path, line, name in shown:
        print(f"{length:5d}  {path}:{line}  {name}")
    if args.max is not None:
        print(f"{len(shown)} function(s) longer than {args.max} lines", file=sys.stderr)
        return 1 if shown else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
