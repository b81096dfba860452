# SPDX-License-Identifier: BSD-3-Clause
"""Build and k-nearest query times of cknn.cKDTree and cknn.KDTree against scipy's cKDTree,
pykdtree, scikit-learn's KDTree and faiss's IndexFlatL2 (brute force, smallest size only), on the
same uniform R^3 points, in one process. Run with the module on PYTHONPATH:

    PYTHONPATH=build/release/python /usr/bin/python3 python/bench.py [--sizes 100000 1000000]
        [--queries 100000] [--repeats 3] [--quick]

For each size and measurement the libraries run one after another, repeat by repeat, so that
all see the same machine state; each cell is the median of the repeats in seconds. Every answer
is checked against scipy's in the same run: the distances of the returned indices, recomputed
in float64, must equal scipy's (rtol 1e-9; 1e-4 for faiss, which computes in float32). Prints
one markdown table per size; "-" where a library has no such mode (scipy, pykdtree and
scikit-learn build on one thread, cknn.cKDTree on every core; scikit-learn's KDTree queries on
one thread). Libraries that are not installed are left out (Debian: python3-scipy,
python3-pykdtree, python3-sklearn, python3-faiss; threadpoolctl for pykdtree's thread count).
"""
import argparse
import importlib
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree as ScipyTree

# This script's folder holds the package's sources without the compiled extension: cknn must
# come from PYTHONPATH (the build) instead.
sys.path = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]
import cknn  # noqa: E402

KS = (1, 8, 16)


def optional(module):
    try:
        return importlib.import_module(module)
    except ImportError:
        return None


pykdtree_kdtree = optional("pykdtree.kdtree")
sklearn_neighbors = optional("sklearn.neighbors")
faiss = optional("faiss")
threadpoolctl = optional("threadpoolctl")


class Library:
    """How one library builds a tree and queries it; build and query take the thread count
    (None: this library has no such mode). query returns (distances, indices) of shape (q, k)."""

    def __init__(self, name, build, query, tolerance=1e-9):
        self.name, self.build, self.query, self.tolerance = name, build, query, tolerance


def openmp_threads(threads):
    """A context limiting OpenMP to `threads` (pykdtree reads no argument for it)."""
    return threadpoolctl.threadpool_limits(limits=threads, user_api="openmp")


def libraries(all_cores, n, faiss_max):
    out = [
        Library("scipy cKDTree",
                lambda pts, w: ScipyTree(pts) if w == 1 else None,
                lambda t, q, k, w: t.query(q, k=k, workers=w)),
        Library("cknn.cKDTree",
                lambda pts, w: cknn.cKDTree(pts) if w == all_cores else None,
                lambda t, q, k, w: t.query(q, k=k, workers=w)),
        Library("cknn.KDTree",
                lambda pts, w: make_cknn(pts, w),
                lambda t, q, k, w: t.query(q, k=k, workers=w)),
    ]
    if pykdtree_kdtree and threadpoolctl:
        out.append(Library("pykdtree",
                           lambda pts, w: pykdtree_kdtree.KDTree(pts) if w == 1 else None,
                           query_pykdtree))
    if sklearn_neighbors:
        out.append(Library("scikit-learn KDTree",
                           lambda pts, w: sklearn_neighbors.KDTree(pts) if w == 1 else None,
                           lambda t, q, k, w: t.query(q, k=k) if w == 1 else None))
    if faiss and n <= faiss_max:
        out.append(Library("faiss IndexFlatL2", make_faiss, query_faiss, tolerance=1e-4))
    return out


def make_cknn(pts, workers):
    tree = cknn.KDTree("l2", dim=3)
    tree.insert(pts, workers=workers)
    return tree


def query_pykdtree(tree, q, k, workers):
    with openmp_threads(workers):
        return tree.query(q, k=k)


def make_faiss(pts, workers):
    if workers != 1:
        return None
    index = faiss.IndexFlatL2(pts.shape[1])
    index.add(np.ascontiguousarray(pts, dtype=np.float32))
    return index


def query_faiss(index, q, k, workers):
    faiss.omp_set_num_threads(workers)
    d, i = index.search(np.ascontiguousarray(q, dtype=np.float32), k)
    return np.sqrt(np.maximum(d, 0)), i


def timed(f):
    t0 = time.perf_counter()
    result = f()
    return time.perf_counter() - t0, result


def answers_match(pts, q, answer, reference, tolerance):
    """Whether the indices' distances, recomputed in float64, equal scipy's distances."""
    _, idx = answer
    idx = np.asarray(idx).reshape(len(q), -1).astype(np.int64)
    ref = reference.reshape(len(q), -1)
    if idx.shape != ref.shape or (idx < 0).any() or (idx >= len(pts)).any():
        return False
    again = np.linalg.norm(pts[idx] - q[:, None, :], axis=-1)
    return bool(np.allclose(again, ref, rtol=tolerance, atol=tolerance * 1e-6))


def measure(n, a, all_cores):
    rng = np.random.default_rng(0)
    pts = rng.uniform(-1, 1, (n, 3))
    q = rng.uniform(-1, 1, (a.queries, 3))
    libs = libraries(all_cores, n, a.faiss_max)
    worker_counts = tuple(sorted({1, all_cores}))
    columns = [("build", None, w) for w in worker_counts]
    columns += [("query", k, w) for k in KS for w in worker_counts]
    times = {(lib.name, c): [] for lib in libs for c in columns}
    checked = {lib.name: True for lib in libs}
    trees = {}
    for _ in range(a.repeats):
        for w in worker_counts:
            for lib in libs:
                seconds, tree = timed(lambda: lib.build(pts, w))
                if tree is not None:
                    times[(lib.name, ("build", None, w))].append(seconds)
                    trees[lib.name] = tree
    reference = {k: ScipyTree(pts).query(q, k=k, workers=-1)[0] for k in KS}
    for k in KS:
        for _ in range(a.repeats):
            for w in worker_counts:
                for lib in libs:
                    seconds, answer = timed(lambda: lib.query(trees[lib.name], q, k, w))
                    if answer is None:
                        continue
                    times[(lib.name, ("query", k, w))].append(seconds)
                    checked[lib.name] &= answers_match(pts, q, answer, reference[k],
                                                       lib.tolerance)
    return libs, columns, times, checked


def cell(values):
    return f"{np.median(values):.4f}" if values else "-"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[100_000, 1_000_000])
    ap.add_argument("--queries", type=int, default=100_000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--faiss-max", type=int, default=100_000,
                    help="largest size faiss's brute force runs at (default 100000)")
    ap.add_argument("--quick", action="store_true",
                    help="a smoke run: 20000 points, 2000 queries (overrides --sizes, --queries)")
    a = ap.parse_args()
    if a.quick:
        a.sizes, a.queries, a.faiss_max = [20_000], 2_000, 20_000
    all_cores = os.cpu_count() or 1
    missing = [name for name, module in (("pykdtree+threadpoolctl", pykdtree_kdtree and
                                          threadpoolctl), ("scikit-learn", sklearn_neighbors),
                                         ("faiss", faiss)) if not module]
    print(f"numpy {np.__version__}, {platform.processor() or platform.machine()}, {all_cores} "
          f"cpus, 1-minute load {os.getloadavg()[0]:.2f} at start, uniform [-1, 1]^3, seed 0, "
          f"{a.queries} queries, median of {a.repeats}, seconds"
          + (f"; not installed: {', '.join(missing)}" if missing else ""))
    for n in a.sizes:
        libs, columns, times, checked = measure(n, a, all_cores)
        heads = [f"build, {w} thr" if what == "build" else f"k={k}, {w} thr"
                 for what, k, w in columns]
        print(f"\n{n} points (1-minute load {os.getloadavg()[0]:.2f} at the end)\n")
        print("| library | " + " | ".join(heads) + " | answers |")
        print("|---|" + "---|" * len(heads) + "---|")
        for lib in libs:
            row = [cell(times[(lib.name, c)]) for c in columns]
            verdict = "= scipy" if checked[lib.name] else "MISMATCH"
            print(f"| {lib.name} | " + " | ".join(row) + f" | {verdict} |")


if __name__ == "__main__":
    main()
