#!/usr/bin/python3
"""Draws cknn-plan's outputs: DIR/convergence.png (best cost and tree size against time) and
DIR/scene.png (top-down view of the environment, the tree and the best path).

Usage: /usr/bin/python3 scripts/plot_plan.py DIR
Needs Debian's python3-matplotlib (the python3 first on PATH may lack it)."""
import csv
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.collections import LineCollection, PolyCollection  # noqa: E402


def read_rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def plot_convergence(out):
    rows = read_rows(os.path.join(out, "convergence.csv"))
    t = [float(r["time"]) for r in rows]
    cost = [float(r["best_cost"]) if r["best_cost"] != "inf" else math.nan for r in rows]
    size = [int(r["tree_size"]) for r in rows]
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(t, cost, color="tab:blue", label="best cost")
    ax.set_xlabel("wall time (s)")
    ax.set_ylabel("best path cost", color="tab:blue")
    ax2 = ax.twinx()
    ax2.plot(t, size, color="tab:gray", linestyle="--", label="tree size")
    ax2.set_ylabel("tree size (nodes)", color="tab:gray")
    ax.set_title("PRRT* convergence")
    fig.tight_layout()
    fig.savefig(os.path.join(out, "convergence.png"), dpi=120)
    plt.close(fig)


def plot_scene(out):
    tris = read_rows(os.path.join(out, "environment.csv"))
    polys = [[(float(r["x0"]), float(r["y0"])), (float(r["x1"]), float(r["y1"])),
              (float(r["x2"]), float(r["y2"]))] for r in tris]
    edges = [[(float(r["x0"]), float(r["y0"])), (float(r["x1"]), float(r["y1"]))]
             for r in read_rows(os.path.join(out, "tree.csv"))]
    fig, ax = plt.subplots(figsize=(7, 7))
    ax.add_collection(PolyCollection(polys, facecolors="black", edgecolors="none", alpha=0.08))
    ax.add_collection(LineCollection(edges, colors="tab:green", linewidths=0.3, alpha=0.5))
    path_file = os.path.join(out, "path.txt")
    if os.path.exists(path_file):
        with open(path_file) as f:
            pts = [tuple(map(float, line.split()[:2])) for line in f if line.strip()]
        if pts:
            ax.plot([p[0] for p in pts], [p[1] for p in pts], color="tab:red", linewidth=2, label="best path")
            ax.plot(*pts[0], "o", color="tab:blue", label="start")
            ax.plot(*pts[-1], "*", color="tab:orange", markersize=12, label="goal")
            ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=3)
    ax.autoscale()
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_title("top-down: environment (grey), tree (green), path (red)")
    fig.tight_layout()
    fig.savefig(os.path.join(out, "scene.png"), dpi=120)
    plt.close(fig)


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    out = sys.argv[1]
    plot_convergence(out)
    plot_scene(out)


if __name__ == "__main__":
    main()
