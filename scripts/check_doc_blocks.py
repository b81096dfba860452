#!/usr/bin/python3
# SPDX-License-Identifier: BSD-3-Clause
"""Checks that the code blocks of README.md and docs/*.md are the files CI builds and runs.

Usage: scripts/check_doc_blocks.py [--fix] [REPO_ROOT]
(--fix rewrites each marked block from its file instead of reporting a difference.)

Which blocks are checked:
- A fenced block whose nearest non-blank line above is `<!-- example: PATH -->` must equal the
  file PATH (relative to the repository root), less the file's leading SPDX comment line. The
  files live in examples/, where CMake builds and ctest runs them.
- Every `cpp`, `c++` or `python` block must carry that marker, or `<!-- unchecked: REASON -->`
  for a fragment that is not a whole program (the reason is printed).
- Other blocks (`sh`, `cmake`, `ini`, untagged) only show commands or file formats; in `sh`
  blocks every path that starts with scripts/, examples/, docs/ or python/ must exist.
docs/reports/ (lab notebooks) is not checked. Exit status 1 on any difference or missing marker.
"""
import pathlib
import re
import sys

CODE_LANGS = {"cpp", "c++", "python", "py"}
MARK = re.compile(r"^<!--\s*(example|unchecked):\s*(.*?)\s*-->$")
PATH = re.compile(r"(?<![\w./-])((?:scripts|examples|docs|python)/[\w./-]*[\w])")


def strip_spdx(text):
    lines = text.split("\n")
    while lines and "SPDX-License-Identifier" in lines[0]:
        lines.pop(0)
    return "\n".join(lines)


def blocks(md):
    """Yields (line number, language, body, marker kind, marker value) for each fenced block."""
    lines = md.read_text(encoding="utf-8").split("\n")
    i = 0
    while i < len(lines):
        m = re.match(r"^(\s*)(`{3,})(.*)$", lines[i])
        if not m:
            i += 1
            continue
        fence, lang, start = m.group(2), m.group(3).strip().lower(), i
        j = i + 1
        while j < len(lines) and not lines[j].strip().startswith(fence):
            j += 1
        body = "\n".join(lines[start + 1:j]) + "\n"
        k = start - 1
        while k >= 0 and not lines[k].strip():
            k -= 1
        mark = MARK.match(lines[k].strip()) if k >= 0 else None
        yield start + 1, lang, body, (mark.group(1) if mark else None), (mark.group(2) if mark else None)
        i = j + 1


def fix(md, root):
    """Rewrites every block of md marked `<!-- example: PATH -->` from its file."""
    lines = md.read_text(encoding="utf-8").split("\n")
    for line, _, body, kind, value in reversed(list(blocks(md))):
        target = root / value if kind == "example" else None
        if target is not None and target.is_file():
            n = body.count("\n")
            lines[line:line + n] = strip_spdx(target.read_text(encoding="utf-8")).rstrip("\n").split("\n")
    md.write_text("\n".join(lines), encoding="utf-8")


def main():
    args = [a for a in sys.argv[1:] if a != "--fix"]
    root = pathlib.Path(args[0] if args else ".").resolve()
    if "--fix" in sys.argv[1:]:
        for md in [root / "README.md"] + sorted((root / "docs").glob("*.md")):
            fix(md, root)
    pages = [root / "README.md"] + sorted((root / "docs").glob("*.md"))
    failures = checked = 0
    for md in pages:
        rel = md.relative_to(root)
        for line, lang, body, kind, value in blocks(md):
            where = f"{rel}:{line}"
            if kind == "example":
                target = root / value
                if not target.is_file():
                    print(f"FAIL {where}: {value} does not exist")
                    failures += 1
                elif strip_spdx(target.read_text(encoding="utf-8")) != body:
                    print(f"FAIL {where}: the block differs from {value}")
                    failures += 1
                else:
                    print(f"ok   {where}: equals {value}")
                    checked += 1
            elif lang in CODE_LANGS:
                if kind == "unchecked":
                    print(f"skip {where}: {value}")
                else:
                    print(f"FAIL {where}: a {lang} block without <!-- example: PATH -->")
                    failures += 1
            elif lang in {"sh", "bash", "shell"}:
                for p in PATH.findall(body):
                    if not (root / p).exists():
                        print(f"FAIL {where}: {p} does not exist")
                        failures += 1
    print(f"{checked} blocks equal their files, {failures} failures")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
