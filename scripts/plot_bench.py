#!/usr/bin/python3
# SPDX-License-Identifier: BSD-3-Clause
"""Plots cknn-bench's results.csv in the style of the paper's Figs. 4a and 5a.

usage: /usr/bin/python3 scripts/plot_bench.py RESULTS_CSV OUT_DIR

Writes OUT_DIR/<workload>.png for every workload in the CSV: one panel per operation (columns) and
thread count (rows), log-log time per operation against the number of stored values. Concurrent
structures are solid, locked ones dotted (single-thread dashed, static dash-dot); for structures
behind the bench's reader/writer lock the share of time spent waiting for the lock is shaded
between the time spent working (lower edge) and the time including the wait (the line), as in the
paper. Needs matplotlib (Debian: python3-matplotlib; use /usr/bin/python3).
"""
import csv
import sys
from collections import defaultdict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

STYLE = {
    "concurrent": "-",
    "locked (library)": ":",
    "locked (bench rwlock)": ":",
    "single thread": "--",
    "static, read-only": "-.",
}
OPS = [
    ("insert", "insert"),
    ("build", "static build, per value"),
    ("nearest", "1-nearest"),
    ("knn", "k-nearest (k = 16)"),
    ("radius", "radius (~16 results)"),
    ("step", "step: insert + 1-nearest + k-nearest"),
]
TITLES = {
    "r3": "uniform R^3",
    "so3": "uniform SO(3)",
    "se3": "SE(3): [-250, 250]^3, rotation weight 100",
    "planner": "planner-like loop in SE(3)",
    "se3-unit": "SE(3), OMPL scaling (unit workspace, rotation weight 1)",
    "planner-unit": "planner-like loop in SE(3), OMPL scaling",
}


def read(path):
    with open(path, newline="") as f:
        lines = [line for line in f if not line.startswith("#")]
    return list(csv.DictReader(lines))


def number(text):
    return float(text) if text not in ("", "nan") else float("nan")


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    rows = read(sys.argv[1])
    out_dir = sys.argv[2]
    structures = sorted({r["structure"] for r in rows})
    cmap = plt.get_cmap("tab10" if len(structures) <= 10 else "tab20")
    color = {s: cmap(i % cmap.N) for i, s in enumerate(structures)}

    by_workload = defaultdict(list)
    for r in rows:
        by_workload[r["workload"]].append(r)
    for workload, wrows in by_workload.items():
        if workload.startswith("churn-"):  # ratios against windows of churn: scripts/plot_churn.py
            continue
        ops = [(op, title) for op, title in OPS if any(r["op"] == op for r in wrows)]
        threads = sorted({int(r["threads"]) for r in wrows})
        width = max(4.2 * len(ops), 8.0)
        fig, axes = plt.subplots(len(threads), len(ops), figsize=(width, 3.6 * len(threads) + 0.8),
                                 squeeze=False)
        for ti, t in enumerate(threads):
            for oi, (op, title) in enumerate(ops):
                ax = axes[ti][oi]
                lines = defaultdict(list)
                for r in wrows:
                    if r["op"] == op and int(r["threads"]) == t:
                        lines[r["structure"]].append(r)
                for s, pts in sorted(lines.items()):
                    pts.sort(key=lambda r: int(r["size"]))
                    x = [int(r["size"]) for r in pts]
                    y = [number(r["ns_per_op_median"]) / 1e3 for r in pts]
                    style = STYLE.get(pts[0]["locking"], "-")
                    ax.plot(x, y, style, marker="o", markersize=3, color=color[s], label=s)
                    share = [number(r["lock_wait_share"]) for r in pts]
                    if t > 1 and any(v == v and v > 0 for v in share):
                        work = [yy * (1 - (v if v == v else 0)) for yy, v in zip(y, share)]
                        ax.fill_between(x, work, y, color=color[s], alpha=0.2, linewidth=0)
                ax.set_xscale("log")
                ax.set_yscale("log")
                ax.set_title(f"{title}, {t} thread{'s' if t > 1 else ''}", fontsize=9)
                ax.set_xlabel("values stored")
                ax.set_ylabel("us per operation")
                ax.grid(True, which="both", alpha=0.3)
        handles, labels = {}, {}
        for ax in axes.flat:
            for h, lab in zip(*ax.get_legend_handles_labels()):
                handles.setdefault(lab, h)
        fig.legend(list(handles.values()), list(handles.keys()), loc="lower center",
                   ncol=max(1, min(len(handles), int(width // 1.7))), fontsize=8, frameon=False)
        fig.suptitle(TITLES.get(workload, workload) + "\nsolid: concurrent, dotted: locked, dashed: single "
                     "thread, dash-dot: static; shaded: waiting for the lock", fontsize=9)
        fig.tight_layout(rect=(0, 0.1, 1, 0.94))
        fig.savefig(f"{out_dir}/{workload}.png", dpi=110)
        plt.close(fig)


if __name__ == "__main__":
    main()
    if any(r["workload"].startswith("churn-") for r in read(sys.argv[1])):
        import plot_churn  # noqa: E402  (beside this script)

        plot_churn.main()
