#!/usr/bin/python3
# SPDX-License-Identifier: BSD-3-Clause
"""Draws cknn-plan's outputs: DIR/convergence.png (best cost and tree size against time and
against samples), DIR/scene.png (top-down view of the environment, the tree and the best path)
and DIR/scene3d.png (the environment in 3D with the robot drawn at states along the path: the
simplified path when DIR/path_simplified.txt exists, else the raw one).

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
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402


def read_rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def plot_convergence(out):
    rows = read_rows(os.path.join(out, "convergence.csv"))
    t = [float(r["time"]) for r in rows]
    cost = [float(r["best_cost"]) if r["best_cost"] != "inf" else math.nan for r in rows]
    size = [int(r["tree_size"]) for r in rows]
    samples = [int(r["samples"]) for r in rows]
    fig, (ax, axs) = plt.subplots(1, 2, figsize=(12, 4))
    ax.plot(t, cost, color="tab:blue", label="best cost")
    ax.set_xlabel("wall time (s)")
    ax.set_ylabel("best path cost", color="tab:blue")
    ax2 = ax.twinx()
    ax2.plot(t, size, color="tab:gray", linestyle="--", label="tree size")
    ax2.set_ylabel("tree size (nodes)", color="tab:gray")
    ax.set_title("PRRT* convergence against time")
    axs.plot(samples, cost, color="tab:blue")
    axs.set_xlabel("samples drawn (all threads)")
    axs.set_ylabel("best path cost")
    axs.set_title("against samples")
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


def read_path(path_file):
    with open(path_file) as f:
        return [tuple(map(float, line.split())) for line in f if line.strip()]


def rotate(q, v):
    """v rotated by the unit quaternion q = (x, y, z, w)."""
    x, y, z, w = q
    # v + 2 w (u x v) + 2 u x (u x v), u = (x, y, z)
    cx, cy, cz = y * v[2] - z * v[1], z * v[0] - x * v[2], x * v[1] - y * v[0]
    dx, dy, dz = y * cz - z * cy, z * cx - x * cz, x * cy - y * cx
    return (v[0] + 2 * (w * cx + dx), v[1] + 2 * (w * cy + dy), v[2] + 2 * (w * cz + dz))


def triangles(rows):
    return [[(float(r[f"x{k}"]), float(r[f"y{k}"]), float(r[f"z{k}"])) for k in range(3)] for r in rows]


def plot_scene_3d(out, max_robots=8, max_robot_triangles=400):
    env = triangles(read_rows(os.path.join(out, "environment.csv")))
    robot_file = os.path.join(out, "robot.csv")
    robot = triangles(read_rows(robot_file)) if os.path.exists(robot_file) else []
    if len(robot) > max_robot_triangles:
        robot = robot[:: math.ceil(len(robot) / max_robot_triangles)]
    path_file = os.path.join(out, "path_simplified.txt")
    label = "simplified path"
    if not os.path.exists(path_file):
        path_file, label = os.path.join(out, "path.txt"), "path"
    fig = plt.figure(figsize=(8, 7))
    ax = fig.add_subplot(projection="3d")
    ax.add_collection3d(Poly3DCollection(env, facecolors="lightgray", edgecolors="none", alpha=0.15))
    pts = []
    if os.path.exists(path_file):
        states = read_path(path_file)
        pts = [s[:3] for s in states]
        ax.plot([p[0] for p in pts], [p[1] for p in pts], [p[2] for p in pts], color="tab:red", linewidth=2,
                label=label)
        step = max(1, math.ceil(len(states) / max_robots))
        shown = states[::step] + ([states[-1]] if (len(states) - 1) % step else [])
        cmap = plt.get_cmap("viridis")
        for i, s in enumerate(shown):
            placed = [[tuple(p + o for p, o in zip(rotate(s[3:], v), s[:3])) for v in tri] for tri in robot]
            colour = cmap(i / max(1, len(shown) - 1))
            ax.add_collection3d(Poly3DCollection(placed, facecolors=colour, edgecolors="none", alpha=0.6))
        ax.legend(loc="upper left")
    corners = [v for tri in env for v in tri] + list(pts)
    for k, setter in enumerate((ax.set_xlim, ax.set_ylim, ax.set_zlim)):
        lo, hi = min(c[k] for c in corners), max(c[k] for c in corners)
        setter(lo, hi if hi > lo else lo + 1)
    ax.set_box_aspect([max(1e-9, max(c[k] for c in corners) - min(c[k] for c in corners)) for k in range(3)])
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_zlabel("z")
    ax.set_title("robot along the path (start purple, goal yellow)")
    fig.tight_layout()
    fig.savefig(os.path.join(out, "scene3d.png"), dpi=120)
    plt.close(fig)


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    out = sys.argv[1]
    plot_convergence(out)
    plot_scene(out)
    plot_scene_3d(out)


if __name__ == "__main__":
    main()
