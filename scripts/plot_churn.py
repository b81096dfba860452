#!/usr/bin/python3
# SPDX-License-Identifier: BSD-3-Clause
"""Plots the churn workload of cknn-bench's results.csv (`--workloads churn`).

usage: /usr/bin/python3 scripts/plot_churn.py RESULTS_CSV OUT_DIR

Writes OUT_DIR/<workload>.png for every churn-* workload: one row per thread mode (1: one thread
churns; 2q: one churns, one queries; 2c: two churn), one column per ratio against a fresh structure
holding the same values -- bytes per live value, 1-nearest and 16-nearest time, and erase+insert
time over the insert time into the fresh one -- against the windows of churn done (a window is n
erase+insert steps). One line per structure and size; 1.25 (and 2 for erase+insert) dashed.
Needs matplotlib (Debian: python3-matplotlib; use /usr/bin/python3).
"""
import csv
import sys
from collections import defaultdict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

PANELS = [
    ("bytes", "bytes per live value, churned / fresh", 1.25),
    ("nearest-1", "1-nearest time, churned / fresh", 1.25),
    ("nearest-16", "16-nearest time, churned / fresh", 1.25),
    ("erase+insert", "erase+insert / insert into fresh at n", 2.0),
]
MODES = ["1", "2q", "2c"]


def read(path):
    with open(path) as f:
        return list(csv.DictReader(line for line in f if not line.startswith("#")))


def number(s):
    return float(s) if s not in ("", None) else float("nan")


def ratios(rows):
    """{(workload, mode, structure, size): {panel: [(windows, ratio)]}}"""
    cells = {}
    for r in rows:
        if not r["workload"].startswith("churn-"):
            continue
        mode, w, *what = r["op"].split("/")
        cells[(r["workload"], mode, r["structure"], int(r["size"]), int(w[1:]), "/".join(what))] = r
    out = defaultdict(lambda: defaultdict(list))
    for (wl, mode, s, n, w, what), r in cells.items():
        key = (wl, mode, s, n)
        if what.endswith("/churned"):
            fresh = cells.get((wl, mode, s, n, w, what.replace("/churned", "/fresh")))
            if not fresh:
                continue
            op = what.split("/")[0]
            out[key][op].append((w, number(r["ns_per_op_median"]) / number(fresh["ns_per_op_median"])))
            if op == "nearest-1":
                out[key]["bytes"].append((w, number(r["bytes_per_value"]) / number(fresh["bytes_per_value"])))
        elif what == "erase+insert":
            # an insert into the fresh structure at n values (older runs: the mean of its build)
            ins = cells.get((wl, mode, s, n, w, "insert-at-n")) or cells.get((wl, mode, s, n, w, "insert-fresh"))
            if ins:
                out[key]["erase+insert"].append((w, number(r["ns_per_op_median"]) / number(ins["ns_per_op_median"])))
    return out


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    data = ratios(read(sys.argv[1]))
    out_dir = sys.argv[2]
    series = sorted({(s, n) for (_, _, s, n) in data})
    cmap = plt.get_cmap("tab10" if len(series) <= 10 else "tab20")
    color = {sn: cmap(i % cmap.N) for i, sn in enumerate(series)}
    for workload in sorted({k[0] for k in data}):
        fig, axes = plt.subplots(len(MODES), len(PANELS), figsize=(4.2 * len(PANELS), 3.2 * len(MODES) + 0.8),
                                 squeeze=False)
        for mi, mode in enumerate(MODES):
            for pi, (panel, title, target) in enumerate(PANELS):
                ax = axes[mi][pi]
                for (wl, m, s, n), panels in sorted(data.items()):
                    if wl != workload or m != mode or not panels.get(panel):
                        continue
                    pts = sorted(panels[panel])
                    ax.plot([p[0] for p in pts], [p[1] for p in pts], "-", marker="o", markersize=3,
                            color=color[(s, n)], label=f"{s}, n={n}")
                ax.axhline(target, color="grey", linestyle="--", linewidth=0.8)
                ax.set_xscale("log")
                ax.set_title(f"{title}, threads {mode}", fontsize=9)
                ax.set_xlabel("windows of churn")
                ax.grid(True, which="both", alpha=0.3)
        handles = {}
        for ax in axes.flat:
            for h, lab in zip(*ax.get_legend_handles_labels()):
                handles.setdefault(lab, h)
        fig.legend(list(handles.values()), list(handles.keys()), loc="lower center", ncol=4, fontsize=8,
                   frameon=False)
        fig.suptitle(workload + ": churned against a fresh structure of the same values", fontsize=10)
        fig.tight_layout(rect=(0, 0.08, 1, 0.96))
        fig.savefig(f"{out_dir}/{workload}.png", dpi=110)
        plt.close(fig)


if __name__ == "__main__":
    main()
