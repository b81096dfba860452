# SPDX-License-Identifier: BSD-3-Clause
"""Build and query times of cknn.KDTree against scipy's cKDTree (R^3), and SE(3), which cKDTree
cannot do. Run with the module on PYTHONPATH:

    PYTHONPATH=build/release/python /usr/bin/python3 python/bench.py [--sizes 100000 1000000] [--repeats 5]

Prints one row per measurement: the median of the repeats (and min, max) in seconds. Each cKDTree
query row and the cknn row below it are timed alternately, repeat by repeat.
"""
import argparse
import os
import platform
import time

import numpy as np
import scipy
from scipy.spatial import cKDTree

import cknn


def stats(times):
    return np.median(times), min(times), max(times)


def timed(f, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return stats(times)


def timed_pair(ref, f, repeats):
    """Times ref and f alternately, so that both see the same machine state; returns both stats."""
    a, b = [], []
    for _ in range(repeats):
        for g, times in ((ref, a), (f, b)):
            t0 = time.perf_counter()
            g()
            times.append(time.perf_counter() - t0)
    return stats(a), stats(b)


def pair(what_ref, what, n, workers, ref, f, repeats):
    r, c = timed_pair(ref, f, repeats)
    row(what_ref, n, workers, r)
    row(what, n, workers, c, r)


def row(what, n, workers, stats, ref=None):
    med, lo, hi = stats
    ratio = f"{ref[0] / med:6.2f}x" if ref else ""
    print(f"{what:<34} n={n:<8} workers={workers:<3} median {med:9.4f} s  (min {lo:.4f}, max {hi:.4f})  {ratio}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[100_000, 1_000_000])
    ap.add_argument("--queries", type=int, default=100_000)
    ap.add_argument("--k", type=int, default=8)
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args()
    print(f"# numpy {np.__version__}, scipy {scipy.__version__}, {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cpus, load {os.getloadavg()[0]:.2f}, seed 0, k={a.k}, {a.queries} queries")
    print("# ratio column: cKDTree time / cknn time (above 1: cknn faster)")
    rng = np.random.default_rng(0)
    for n in a.sizes:
        pts = rng.uniform(-1, 1, (n, 3))
        q = rng.uniform(-1, 1, (a.queries, 3))
        ref_build = timed(lambda: cKDTree(pts), a.repeats)
        row("cKDTree build", n, 1, ref_build)
        for w in (1, -1):
            row("cknn build (insert into empty)", n, w, timed(lambda: cknn.KDTree("l2", dim=3).insert(pts, workers=w), a.repeats), ref_build)
        ref_tree = cKDTree(pts)
        t = cknn.KDTree("l2", dim=3)
        t.insert(pts)
        for w in (1, -1):
            pair(f"cKDTree query k={a.k}", f"cknn query k={a.k}", n, w,
                 lambda: ref_tree.query(q, k=a.k, workers=w), lambda: t.query(q, k=a.k, workers=w), a.repeats)
        pair(f"cKDTree query k={a.k} eps=0.5", f"cknn query k={a.k} eps=0.5", n, 1,
             lambda: ref_tree.query(q, k=a.k, eps=0.5), lambda: t.query(q, k=a.k, eps=0.5), a.repeats)
        r = 0.05
        for w in (1, -1):
            pair(f"cKDTree query_ball_point r={r}", f"cknn query_ball_point r={r}", n, w,
                 lambda: ref_tree.query_ball_point(q, r, workers=w), lambda: t.query_ball_point(q, r, workers=w),
                 a.repeats)
    # SE(3): poses (x, y, z, qx, qy, qz, qw), distance |dp| + 100 acos|q1.q2|
    for n in a.sizes:
        quat = rng.normal(size=(n, 4))
        poses = np.column_stack([rng.uniform(-1, 1, (n, 3)), quat / np.linalg.norm(quat, axis=1, keepdims=True)])
        qq = rng.normal(size=(a.queries, 4))
        qs = np.column_stack([rng.uniform(-1, 1, (a.queries, 3)), qq / np.linalg.norm(qq, axis=1, keepdims=True)])
        row("cknn se3 build", n, 1, timed(lambda: cknn.KDTree("se3", weights=(1, 100)).insert(poses), a.repeats))
        t = cknn.KDTree("se3", weights=(1, 100))
        t.insert(poses)
        for w in (1, -1):
            row(f"cknn se3 query k={a.k}", n, w, timed(lambda: t.query(qs, k=a.k, workers=w), a.repeats))


if __name__ == "__main__":
    main()
