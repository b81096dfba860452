#!/usr/bin/python3
# SPDX-License-Identifier: BSD-3-Clause
"""Checks that the relative links of the repository's hand-written Markdown pages resolve.

Usage: scripts/check_links.py [REPO_ROOT]

Pages: every *.md outside build*/, out/, hidden folders and docs/bench/ (the benchmark's
generated summaries, kept as written). Checked in each: the targets of `[text](target)` and
`![alt](target)` that are not URLs, relative to the page's folder (an anchor `#...` is dropped; a
bare anchor is not checked); and, in README.md, CHANGELOG.md and docs/, backticked paths that
start with a top-level folder of the repository (`docs/api.md`, `scripts/test.sh`), from the
repository root, and backticked bare page names (`design.md`), from the page's folder, except
summary*.md, which names a benchmark's output. Names in prose without a folder
(`collision.cpp`) are not checked. Exit status 1 on any broken link.
"""
import pathlib
import re
import sys

LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
TICK = re.compile(r"`([\w./-]+\.(?:md|cpp|hpp|py|sh|png))`")
ROOTS = ("docs/", "examples/", "scripts/", "include/", "tests/", "python/", "apps/", "planner/",
         "bench/", "baselines/", "cmake/")


def skipped(rel):
    first = rel.parts[0]
    return (first.startswith("build") or first in {"out", "install", "dist"}
            or rel.parts[:2] == ("docs", "bench") or any(p.startswith(".") for p in rel.parts))


def main():
    root = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else ".").resolve()
    broken = links = 0
    for md in sorted(root.rglob("*.md")):
        rel = md.relative_to(root)
        if skipped(rel):
            continue
        text = md.read_text(encoding="utf-8")
        for n, line in enumerate(text.split("\n"), 1):
            for target in LINK.findall(line):
                if re.match(r"^[a-z]+:", target) or target.startswith("#"):
                    continue
                links += 1
                path = target.split("#", 1)[0]
                if not (md.parent / path).exists():
                    print(f"BROKEN {rel}:{n}: {target}")
                    broken += 1
            if rel.parts[0] in {"docs", "README.md", "CHANGELOG.md"}:
                for name in TICK.findall(line):
                    if "*" in name:
                        continue
                    if name.startswith(ROOTS):
                        base = root
                    elif "/" not in name and name.endswith(".md") and not name.startswith("summary"):
                        base = md.parent
                    else:
                        continue  # a name in prose, relative to something the text says
                    links += 1
                    if not (base / name).exists():
                        print(f"BROKEN {rel}:{n}: `{name}`")
                        broken += 1
    print(f"{links} links checked, {broken} broken")
    return 1 if broken else 0


if __name__ == "__main__":
    sys.exit(main())
