#!/usr/bin/env python3
"""No function over 120 lines outside tests (part of `make lint`).

Scans the Rust sources of the library and the binary (crates/*/src, src/, python/src) for
`fn` items whose body, from the `fn` line to its closing brace, spans more than LIMIT
lines. Test code is skipped: files named tests.rs and items under `#[cfg(test)]`
(the `mod tests { .. }` blocks). Comments, strings and character literals are blanked
before braces are counted, so a `{` inside a string does not open a block.

Prints `path:line: fn name spans N lines (limit 120)` per offender and exits 1 when there
is one, 0 otherwise. Usage: scripts/fn-length.py [ROOT]; `--self-test` checks the
scanner on a small tree it writes (a long function found; one in a test module, one of
exactly LIMIT lines and braces inside strings, chars and comments not).
"""
import pathlib
import re
import sys

LIMIT = 120
FN = re.compile(r"\bfn\s+([A-Za-z_][A-Za-z0-9_]*)")
CFG_TEST = re.compile(r"#\[cfg\(test\)\]")


def blank(src: str) -> str:
    """The source with comments, strings and char literals replaced by spaces (newlines kept)."""
    out = []
    i, n = 0, len(src)
    while i < n:
        c = src[i]
        if src.startswith("//", i):
            j = src.find("\n", i)
            j = n if j < 0 else j
            out.append(" " * (j - i))
            i = j
        elif src.startswith("/*", i):
            depth, j = 1, i + 2
            while j < n and depth:
                if src.startswith("/*", j):
                    depth, j = depth + 1, j + 2
                elif src.startswith("*/", j):
                    depth, j = depth - 1, j + 2
                else:
                    j += 1
            out.append(re.sub(r"[^\n]", " ", src[i:j]))
            i = j
        elif c == "r" and re.match(r'r#*"', src[i:]) and not (i and (src[i - 1].isalnum() or src[i - 1] == "_")):
            hashes = re.match(r'r(#*)"', src[i:]).group(1)
            end = src.find('"' + hashes, i + 2 + len(hashes))
            j = n if end < 0 else end + 1 + len(hashes)
            out.append(re.sub(r"[^\n]", " ", src[i:j]))
            i = j
        elif c == '"':
            j = i + 1
            while j < n and src[j] != '"':
                j += 2 if src[j] == "\\" else 1
            j += 1
            out.append(re.sub(r"[^\n]", " ", src[i:j]))
            i = j
        elif c == "'":
            # A char literal ('a', '\n', '\u{..}', '{') or a lifetime ('a): only literals close.
            m = re.match(r"'(\\u\{[0-9a-fA-F]+\}|\\.|[^\\'\n])'", src[i:])
            if m:
                out.append(" " * len(m.group(0)))
                i += len(m.group(0))
            else:
                out.append(c)
                i += 1
        else:
            out.append(c)
            i += 1
    return "".join(out)


def matching(code: str, open_at: int) -> int:
    """Index of the brace closing the one at `open_at`."""
    depth = 0
    for j in range(open_at, len(code)):
        if code[j] == "{":
            depth += 1
        elif code[j] == "}":
            depth -= 1
            if depth == 0:
                return j
    return len(code) - 1


def test_spans(code: str) -> list:
    """(start, end) offsets of the items under `#[cfg(test)]`."""
    spans = []
    for m in CFG_TEST.finditer(code):
        brace, semi = code.find("{", m.end()), code.find(";", m.end())
        if brace >= 0 and (semi < 0 or brace < semi):
            spans.append((m.start(), matching(code, brace)))
    return spans


def offenders(path: pathlib.Path):
    code = blank(path.read_text())
    skip = test_spans(code)
    for m in FN.finditer(code):
        if any(a <= m.start() <= b for a, b in skip):
            continue
        # The body opens at the first `{` after the signature; a `;` first is a declaration.
        k, depth = m.end(), 0
        while k < len(code):
            ch = code[k]
            if ch in "(<[":
                depth += 1
            elif ch in ")>]":
                depth -= 1 if ch != ">" or code[k - 1] != "-" else 0
            elif ch == ";" and depth <= 0:
                k = -1
                break
            elif ch == "{" and depth <= 0:
                break
            k += 1
        if k < 0 or k >= len(code):
            continue
        first = code.count("\n", 0, m.start()) + 1
        last = code.count("\n", 0, matching(code, k)) + 1
        if last - first + 1 > LIMIT:
            yield first, m.group(1), last - first + 1


def self_test() -> int:
    import tempfile

    body = lambda n: "\n".join(f"    let x{i} = {i};" for i in range(n - 2))
    src = (
        f"fn long_one() {{\n{body(LIMIT + 1)}\n}}\n"
        f"fn at_limit() {{\n{body(LIMIT)}\n}}\n"
        "fn strings() -> char { let s = \"{{\"; /* { */ // {\n    let r = r#\"}\"#; '{' }\n"
        "trait T { fn declared(&self) -> Vec<u8>; }\n"
        f"#[cfg(test)]\nmod tests {{\n    fn in_tests() {{\n{body(LIMIT + 5)}\n    }}\n}}\n"
    )
    with tempfile.TemporaryDirectory() as d:
        p = pathlib.Path(d) / "crates/x/src"
        p.mkdir(parents=True)
        (p / "lib.rs").write_text(src)
        (p / "tests.rs").write_text(f"fn in_tests_file() {{\n{body(LIMIT + 5)}\n}}\n")
        found = [(name, n) for _, name, n in offenders(p / "lib.rs")]
    assert found == [("long_one", LIMIT + 1)], found
    print("fn-length self-test: ok")
    return 0


def main() -> int:
    if sys.argv[1:] == ["--self-test"]:
        return self_test()
    root = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else pathlib.Path(__file__).resolve().parent.parent)
    files = sorted(
        p
        for pattern in ("crates/*/src/**/*.rs", "src/**/*.rs", "python/src/**/*.rs")
        for p in root.glob(pattern)
        if p.name != "tests.rs"
    )
    bad = 0
    for p in files:
        for line, name, n in offenders(p):
            print(f"{p.relative_to(root)}:{line}: fn {name} spans {n} lines (limit {LIMIT})")
            bad += 1
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
