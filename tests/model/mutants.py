#!/usr/bin/env python3
# SPDX-License-Identifier: BSD-3-Clause
"""Mutants the Relacy model must kill.

Every memory order named by a tag of docs/concurrency.md's table is weakened by one step
(release -> relaxed, acquire -> relaxed, acq_rel -> release or acquire, seq_cst -> acq_rel) in a
copy of include/, plus the classic protocol bugs; each copy is compiled with tests/model and run.
A mutant is killed when a scenario fails. Prints a markdown table (tag, mutant, killed by) and
exits 1 if the unmutated model fails or a mutant survives that SURVIVORS does not explain; also
checks that every tag of the table has a row here (tags whose orders are all relaxed are listed
with the reason).

  tests/model/mutants.py --relacy ../shared/peers/relacy [--iterations 5000] [--jobs 2]
"""
import argparse
import concurrent.futures
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

# (tag, file under include/cknn, the unique text of the site, its replacement, what it breaks)
WEAKENED = [
    ("[child.read]", "detail/kd/search.hpp",
     "visit(c, c.root->child.load(std::memory_order_acquire), q, set);",
     "visit(c, c.root->child.load(std::memory_order_relaxed), q, set);", "query: root"),
    ("[child.read]", "detail/kd/search.hpp",
     "visit(c, l0->child.load(std::memory_order_acquire), q, set);",
     "visit(c, l0->child.load(std::memory_order_relaxed), q, set);", "query: nearer child"),
    ("[child.read]", "detail/kd/insert.hpp",
     "node* n = at_link->child.load(std::memory_order_acquire);",
     "node* n = at_link->child.load(std::memory_order_relaxed);", "insert's descent"),
    ("[child.read]", "detail/kd/erase.hpp",
     "node* n = at->child.load(std::memory_order_acquire);  // [child.read]",
     "node* n = at->child.load(std::memory_order_relaxed);", "erase's descent"),
    ("[child.read]", "detail/kd/search.hpp",
     "walk(c, lay.link_of(n, i)->child.load(std::memory_order_acquire), f);",
     "walk(c, lay.link_of(n, i)->child.load(std::memory_order_relaxed), f);", "for_each"),
    ("[branch.publish]", "detail/kd/insert.hpp",
     "at_link->child.store(replacement, std::memory_order_release);",
     "at_link->child.store(replacement, std::memory_order_relaxed);", "split"),
    ("[rebuild.publish]", "detail/kd/rebuild.hpp",
     "l.child.store(fresh, std::memory_order_release);",
     "l.child.store(fresh, std::memory_order_relaxed);", "rebuild"),
    ("[bulk.publish]", "detail/kd/insert.hpp",
     "c.root->child.store(fresh, std::memory_order_release);",
     "c.root->child.store(fresh, std::memory_order_relaxed);", "bulk insert"),
    ("[leaf.replaced]", "detail/kd/rebuild.hpp",
     "lay.leaf(leaf).replaced.store(true, std::memory_order_release);",
     "lay.leaf(leaf).replaced.store(true, std::memory_order_relaxed);", "rebuild's store"),
    ("[leaf.replaced]", "detail/kd/insert.hpp",
     "if (leaf.replaced.load(std::memory_order_acquire)) at_link = c.root, path.clear();",
     "if (leaf.replaced.load(std::memory_order_relaxed)) at_link = c.root, path.clear();",
     "insert's load"),
    ("[leaf.replaced]", "detail/kd/erase.hpp",
     "leaf.replaced.load(std::memory_order_acquire))",
     "leaf.replaced.load(std::memory_order_relaxed))", "erase's load"),
    ("[leaf.replaced]", "detail/kd/insert.hpp",
     "leaf.replaced.store(true, std::memory_order_release);",
     "leaf.replaced.store(true, std::memory_order_relaxed);", "bulk insert's store"),
    ("[leaf.read]", "detail/kd/search.hpp",
     "const std::uint32_t m = lay.leaf(n).size.load(std::memory_order_acquire);\n      //",
     "const std::uint32_t m = lay.leaf(n).size.load(std::memory_order_relaxed);\n      //",
     "query"),
    ("[leaf.read]", "detail/kd/erase.hpp",
     "std::uint32_t m = leaf.size.load(std::memory_order_acquire);  // [leaf.read]",
     "std::uint32_t m = leaf.size.load(std::memory_order_relaxed);", "erase"),
    ("[leaf.publish]", "detail/kd/insert.hpp",
     "leaf.size.store(m + 1, std::memory_order_release);",
     "leaf.size.store(m + 1, std::memory_order_relaxed);", "append"),
    ("[leaf.compact]", "detail/kd/split.hpp",
     "at.child.store(fresh, std::memory_order_release);",
     "at.child.store(fresh, std::memory_order_relaxed);", "compaction"),
    ("[lock.acquire]", "detail/sync.hpp",
     "!locked_.exchange(true, std::memory_order_acquire);",
     "!locked_.exchange(true, std::memory_order_relaxed);", "spin_lock"),
    ("[lock.release]", "detail/sync.hpp",
     "locked_.store(false, std::memory_order_release);",
     "locked_.store(false, std::memory_order_relaxed);", "spin_lock"),
    ("[rebalance.pending]", "detail/kd/rebuild.hpp",
     "c.deep_pending.exchange(n, std::memory_order_acq_rel);",
     "c.deep_pending.exchange(n, std::memory_order_release);", "insert's exchange -> release"),
    ("[rebalance.pending]", "detail/kd/rebuild.hpp",
     "c.deep_pending.exchange(0, std::memory_order_acq_rel);",
     "c.deep_pending.exchange(0, std::memory_order_release);", "settle's exchange -> release"),
    ("[rebalance.pending]", "detail/kd/rebuild.hpp",
     "c.deep_pending.exchange(0, std::memory_order_acq_rel);",
     "c.deep_pending.exchange(0, std::memory_order_acquire);", "settle's exchange -> acquire"),
    ("[rebalance.pending]", "detail/kd/rebuild.hpp",
     "C::lock_atomics::fence(std::memory_order_seq_cst);  // [rebalance.pending]",
     "C::lock_atomics::fence(std::memory_order_acq_rel);", "settle's fence -> acq_rel"),
    ("[phase.read]", "detail/reclaim.hpp",
     "const std::uint32_t phase = phase_.load(std::memory_order_acquire);",
     "const std::uint32_t phase = phase_.load(std::memory_order_relaxed);", "reader"),
    ("[phase.flip]", "detail/reclaim.hpp",
     "phase_.store(phase + 1, std::memory_order_release);",
     "phase_.store(phase + 1, std::memory_order_relaxed);", "reclaimer"),
    ("[reader.fence]", "detail/reclaim.hpp",
     "Atomics::fence(std::memory_order_seq_cst);\n    return c;",
     "Atomics::fence(std::memory_order_acq_rel);\n    return c;", "-> acq_rel"),
    ("[retire.fence]", "detail/reclaim.hpp",
     "Atomics::fence(std::memory_order_seq_cst);\n    retired_link* to_free = nullptr;\n    {",
     "Atomics::fence(std::memory_order_acq_rel);\n    retired_link* to_free = nullptr;\n    {",
     "-> acq_rel"),
    ("[reclaim.fence]", "detail/reclaim.hpp",
     "Atomics::fence(std::memory_order_seq_cst);\n    const std::uint32_t phase",
     "Atomics::fence(std::memory_order_acq_rel);\n    const std::uint32_t phase", "-> acq_rel"),
    ("[reader.leave]", "detail/reclaim.hpp",
     "counter_->fetch_sub(1, std::memory_order_release);",
     "counter_->fetch_sub(1, std::memory_order_relaxed);", "reader"),
    ("[reclaim.check]", "detail/reclaim.hpp",
     "if (s.readers[(phase + 1) & 1].load(std::memory_order_acquire) != 0) return nullptr;",
     "if (s.readers[(phase + 1) & 1].load(std::memory_order_relaxed) != 0) return nullptr;",
     "reclaimer"),
]

# (name, file, text, replacement): the classic protocol bugs.
PROTOCOL = [
    ("publish the size before writing the slot", "detail/kd/insert.hpp",
     """      try {
        path.push_back(at_link);  // before the value is published: nothing may throw after it
        ::new (lay.value_slot(n, m)) typename C::value_type(value);""",
     """      leaf.size.store(m + 1, std::memory_order_release);
      try {
        path.push_back(at_link);
        ::new (lay.value_slot(n, m)) typename C::value_type(value);"""),
    ("free a replaced leaf without waiting for readers", "detail/kd/nodes.hpp",
     "    c.reclaimer.retire(n);", "    free_node(c.layout, n);"),
    ("grow a region after publishing", "detail/kd/insert.hpp",
     """      lay.grow_box(lay.region(at_link), rp);  // [region.grow], under the leaf's lock
      // [leaf.publish] release: makes slot m's value, its key and the regions grown above visible
      // to any reader that acquires size >= m + 1; pairs with [leaf.read].
      leaf.size.store(m + 1, std::memory_order_release);  // LINEARIZES insert (case 1)""",
     """      leaf.size.store(m + 1, std::memory_order_release);
      lay.grow_box(lay.region(at_link), rp);"""),
    ("skip the tie bit: erase descends one side of a tie", "detail/kd/descent.hpp",
     "  return x != b.split;", "  return true;"),
]

# Mutants the model does not kill, each with the reason; a survivor not listed here fails the run.
# Relacy makes a seq_cst fence synchronise with every earlier seq_cst fence (stronger than C++),
# and every read guard and every retirement issues one, so an order that only those fences would
# otherwise have to supply cannot be shown necessary by this model.
SURVIVORS = {
    ("[child.read]", "for_each"):
        "the walk's inner loads are ordered by the read guards' seq_cst fences in Relacy",
    ("[bulk.publish]", "bulk insert"):
        "redundant in C++ too: the read guard's seq_cst fence lies between the build and the "
        "store and releases the built tree; kept so that the publish does not depend on it",
    ("[leaf.replaced]", "rebuild's store"): "progress, not safety: see the insert's load",
    ("[leaf.replaced]", "insert's load"):
        "progress, not safety: a writer that restarts descends by [child.read] loads, which "
        "synchronise with [rebuild.publish]; the pair only makes one restart enough",
    ("[leaf.replaced]", "erase's load"): "progress, not safety: as the insert's load",
    ("[leaf.replaced]", "bulk insert's store"): "progress, not safety: as the insert's load",
    ("[rebalance.pending]", "insert's exchange -> release"):
        "no scenario leaves a pending rebalance that a running rebuild does not make moot; "
        "rests on section 2's proof and rebuild_depth_test",
    ("[rebalance.pending]", "settle's exchange -> release"): "as the insert's exchange",
    ("[rebalance.pending]", "settle's exchange -> acquire"): "as the insert's exchange",
    ("[rebalance.pending]", "settle's fence -> acq_rel"):
        "as the insert's exchange, and seq_cst fences are globally ordered in Relacy",
    ("[phase.read]", "reader"):
        "a reader that reads a stale phase counts itself where the next attempt looks, and the "
        "fences carry the unlinks; rests on section 4's proof",
    ("[phase.flip]", "reclaimer"): "as [phase.read]",
    ("[retire.fence]", "-> acq_rel"):
        "the store-buffering outcome these fences exclude was not produced (also not in 1.6 "
        "million schedules with at most 2 preemptions); rests on section 4's proof",
    ("[reclaim.fence]", "-> acq_rel"): "as [retire.fence]",
}

# Tags whose every order is relaxed: there is no weaker order to try.
RELAXED = {
    "[region.grow]": "relaxed CAS loops; the protocol bug 'grow a region after publishing' "
                     "tests their place",
    "[region.tighten]": "relaxed stores under the leaf lock, published by [leaf.compact]",
    "[region.read]": "relaxed loads",
    "[erase.mark]": "relaxed store under the leaf lock",
    "[erase.read]": "relaxed load",
    "[size.count]": "a statistic",
    "[stats.count]": "statistics",
    "[survey.count]": "a heuristic trigger",
}


def table_tags():
    text = (ROOT / "docs" / "concurrency.md").read_text()
    tags = set()
    for line in text.splitlines():
        if line.startswith("| `["):
            tags.update(re.findall(r"`(\[[a-z.]+\])`", line.split("|")[1]))
    return tags


def mutate(include, rel, text, replacement):
    path = include / "cknn" / rel
    src = path.read_text()
    if src.count(text) != 1:
        raise SystemExit(f"mutants.py: {rel}: the site {text!r} occurs {src.count(text)} times")
    path.write_text(src.replace(text, replacement))


def run_model(args, include, work):
    binary = work / "cknn_model"
    compile_cmd = [args.cxx, "-std=c++20", "-O1", "-g0", "-w", f"-I{args.relacy}", f"-I{include}",
                   "-I/usr/include/eigen3", str(ROOT / "tests/model/tree_model.cpp"), "-o",
                   str(binary)]
    built = subprocess.run(compile_cmd, capture_output=True, text=True)
    if built.returncode != 0:
        return None, built.stderr[-2000:]
    ran = subprocess.run([str(binary), str(args.iterations)], capture_output=True, text=True)
    failed = re.findall(r"^== (\w+): FAILED", ran.stdout, re.M)
    kinds = re.findall(r"^(DATA RACE|USER ASSERT FAILED|ACCESS TO FREED MEMORY|[A-Z ]+LEAK|"
                       r"DEADLOCK|LIVELOCK|DOUBLE FREE)", ran.stdout, re.M)
    return (ran.returncode, failed, kinds), ""


def one(args, name, edits):
    with tempfile.TemporaryDirectory(prefix="cknn-mutant-") as tmp:
        work = Path(tmp)
        include = work / "include"
        shutil.copytree(ROOT / "include", include)
        for rel, text, replacement in edits:
            mutate(include, rel, text, replacement)
        result, error = run_model(args, include, work)
    if result is None:
        raise SystemExit(f"mutants.py: {name}: does not compile:\n{error}")
    return result


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--relacy", required=True, help="Relacy's folder (holding relacy/)")
    parser.add_argument("--iterations", type=int, default=5000)
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--cxx", default="g++")
    args = parser.parse_args()
    if not (Path(args.relacy) / "relacy" / "relacy.hpp").exists():
        print(f"SKIPPED: Relacy not found at {args.relacy}")
        return 0

    missing = table_tags() - {t for t, *_ in WEAKENED} - set(RELAXED)
    if missing:
        raise SystemExit(f"mutants.py: tags of docs/concurrency.md without a mutant: {missing}")

    def order(text):
        return text.split("memory_order_")[1].split(")")[0]

    jobs = [("(none)", "unmutated", "", [])]
    jobs += [(tag, f"{where}: {order(text)} -> {order(replacement)}", where,
              [(rel, text, replacement)]) for tag, rel, text, replacement, where in WEAKENED]
    jobs += [("protocol", name, name, [(rel, text, replacement)])
             for name, rel, text, replacement in PROTOCOL]
    with concurrent.futures.ThreadPoolExecutor(max_workers=args.jobs) as pool:
        results = list(pool.map(lambda j: one(args, j[1], j[3]), jobs))

    unexplained = explained = 0
    print("| tag | mutant | killed by |")
    print("|---|---|---|")
    for (tag, name, where, _), (rc, failed, kinds) in zip(jobs, results):
        if tag == "(none)":
            if rc != 0:
                raise SystemExit(f"mutants.py: the unmutated model fails: {failed}")
            continue
        reason = SURVIVORS.get((tag, where))
        if rc == 0 and reason:
            explained += 1
            verdict = f"survives: {reason}"
        elif rc == 0:
            unexplained += 1
            verdict = "**survives, unexplained**"
        else:
            verdict = ", ".join(f"{s} ({k.lower()})" for s, k in zip(failed, kinds)) or f"rc {rc}"
            if reason:
                verdict += " (listed as a survivor: update SURVIVORS)"
        label = "protocol" if tag == "protocol" else f"`{tag}`"
        print(f"| {label} | {name} | {verdict} |")
    for tag, why in RELAXED.items():
        print(f"| `{tag}` | none: {why} | - |")
    killed = len(jobs) - 1 - explained - unexplained
    print(f"\n{len(jobs) - 1} mutants: {killed} killed, {explained} survive with a reason, "
          f"{unexplained} survive unexplained ({args.iterations} schedules per scenario)")
    return 1 if unexplained else 0


if __name__ == "__main__":
    sys.exit(main())
