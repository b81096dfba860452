#!/usr/bin/env python3
# SPDX-License-Identifier: BSD-3-Clause
"""Summarises scripts/compare_ompl.sh's runs: per scene and planner, the median (over seeds) time
to first solution and best cost at each checkpoint; unsolved runs count as infinite.

Usage: summarise_compare.py [--samples] [--plot | --runs] OUT CHECKPOINT...
With --samples the checkpoints are sample counts and the first solution is counted in samples
(convergence.csv's samples column); otherwise both are seconds. With --plot (needs matplotlib,
e.g. /usr/bin/python3), writes OUT/convergence.png instead of the table; with --runs, prints one
CSV row per run (first solution, best cost at each checkpoint, tree nodes) instead.

The table is followed, for each scene with both cknn_t1 and ompl_rrtstar_paired runs (OMPL's
RRT* fed PRRT*'s samples and motion checks), by the paired comparison at each checkpoint: per
seed, PRRT*'s cost against OMPL's on the same sample stream."""
import csv
import json
import math
import os
import statistics
import sys


def best_at(rows, t):
    best = math.inf
    for time, cost in rows:
        if time <= t:
            best = min(best, cost)
    return best


def load_run(run_dir, axis):
    with open(os.path.join(run_dir, "stats.json")) as f:
        stats = json.load(f)
    rows = []
    with open(os.path.join(run_dir, "convergence.csv"), newline="") as f:
        for r in csv.DictReader(f):
            if r["best_cost"] not in ("inf", ""):
                rows.append((float(r[axis]), float(r["best_cost"])))
    first = stats.get("first_solution_samples" if axis == "samples" else "first_solution_s")
    return (math.inf if first is None else float(first)), rows, stats.get("tree_nodes")


def fmt(v, digits=1):
    return "none" if math.isinf(v) else f"{v:.{digits}f}"


def main():
    args = sys.argv[1:]
    axis = "time"
    if args and args[0] == "--samples":
        axis, args = "samples", args[1:]
    plot = bool(args) and args[0] == "--plot"
    per_run = bool(args) and args[0] == "--runs"
    if plot or per_run:
        args = args[1:]
    unit = "samples" if axis == "samples" else "s"
    if len(args) < 2:
        sys.exit(__doc__)
    out, checkpoints = args[0], [float(c) for c in args[1:]]
    table = []
    curves = {}
    at_checkpoints = {}  # (scene, planner) -> {run: best cost at each checkpoint}
    first_of = {}  # (scene, planner) -> {run: first solution}
    run_rows = []
    for scene in sorted(os.listdir(out)):
        sdir = os.path.join(out, scene)
        if not os.path.isdir(sdir):
            continue
        for planner in sorted(os.listdir(sdir)):
            pdir = os.path.join(sdir, planner)
            names = [s for s in sorted(os.listdir(pdir)) if os.path.exists(os.path.join(pdir, s, "stats.json"))]
            runs = [load_run(os.path.join(pdir, s), axis) for s in names]
            if not runs:
                continue
            for name, (first, rows, nodes) in zip(names, runs):
                costs = [best_at(rows, c) for c in checkpoints]
                at_checkpoints.setdefault((scene, planner), {})[name] = costs
                first_of.setdefault((scene, planner), {})[name] = first
                run_rows.append([scene, planner, name, "" if math.isinf(first) else f"{first:.{0 if axis == 'samples' else 4}f}"]
                                + ["" if math.isinf(c) else f"{c:.1f}" for c in costs] + ["" if nodes is None else nodes])
            firsts = [r[0] for r in runs]
            at = [statistics.median([best_at(r[1], c) for r in runs]) for c in checkpoints]
            solved = sum(1 for f in firsts if not math.isinf(f))
            table.append((scene, planner, len(runs), solved, statistics.median(firsts), at))
            grid = [checkpoints[-1] * i / 100 for i in range(1, 101)]
            curves[(scene, planner)] = (grid, [statistics.median([best_at(r[1], g) for r in runs]) for g in grid])
    if per_run:
        writer = csv.writer(sys.stdout, lineterminator="\n")
        writer.writerow(["scene", "planner", "run", f"first_solution_{unit}"]
                        + [f"best_cost_{c:g}{unit}" for c in checkpoints] + ["tree_nodes"])
        writer.writerows(run_rows)
        return
    if plot:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        # Scenes where no planner solved anything have no curve to draw.
        scenes = sorted({k[0] for k, (_, med) in curves.items() if any(not math.isinf(m) for m in med)})
        if not scenes:
            return
        fig, axes = plt.subplots(1, len(scenes), figsize=(6 * len(scenes), 4), squeeze=False)
        for ax, scene in zip(axes[0], scenes):
            for (s, planner), (grid, med) in sorted(curves.items()):
                if s == scene:
                    ax.plot(grid, [m if not math.isinf(m) else math.nan for m in med], label=planner)
            ax.set_title(f"{scene}: median best cost")
            ax.set_xlabel("samples" if axis == "samples" else "wall time (s)")
            ax.set_ylabel("path cost")
            ax.legend()
        fig.tight_layout()
        fig.savefig(os.path.join(out, "convergence.png"), dpi=120)
        return
    head = f"| scene | planner | runs | solved | median first solution ({unit}) | " + " | ".join(
        f"median best cost at {c:g} {unit}" for c in checkpoints) + " |"
    print(head)
    print("|" + "---|" * (5 + len(checkpoints)))
    for scene, planner, n, solved, first, at in table:
        print(f"| {scene} | {planner} | {n} | {solved} | {fmt(first, 0 if axis == 'samples' else 2)} | "
              + " | ".join(fmt(a) for a in at) + " |")
    paired = [(scene, at_checkpoints[(scene, "cknn_t1")], at_checkpoints[(scene, "ompl_rrtstar_paired")])
              for scene in sorted({k[0] for k in at_checkpoints})
              if (scene, "cknn_t1") in at_checkpoints and (scene, "ompl_rrtstar_paired") in at_checkpoints]
    if paired:
        print("\nPaired: PRRT* (cknn_t1) against OMPL's RRT* on PRRT*'s samples and motion checks"
              " (ompl_rrtstar_paired), seed by seed.\n")
        print(f"| scene | at ({unit}) | seeds | solved by both | by PRRT* only | by OMPL only |"
              " PRRT* cheaper / level / dearer | median cost ratio PRRT* / OMPL |")
        print("|---|---|---|---|---|---|---|---|")
    for scene, c_all, o_all in paired:
        for i, checkpoint in enumerate(checkpoints):
            c = {r: v[i] for r, v in c_all.items()}
            o = {r: v[i] for r, v in o_all.items()}
            seeds = sorted(set(c) & set(o))
            both = [(c[r], o[r]) for r in seeds if not math.isinf(c[r]) and not math.isinf(o[r])]
            only_c = sum(1 for r in seeds if not math.isinf(c[r]) and math.isinf(o[r]))
            only_o = sum(1 for r in seeds if math.isinf(c[r]) and not math.isinf(o[r]))
            # Level: equal to 1e-8 relative (both convergence.csv files carry 10 significant digits).
            level = sum(1 for a, b in both if abs(a - b) <= 1e-8 * b)
            cheaper = sum(1 for a, b in both if a < b and abs(a - b) > 1e-8 * b)
            ratio = f"{statistics.median(a / b for a, b in both):.3f}" if both else "none"
            print(f"| {scene} | {checkpoint:g} | {len(seeds)} | {len(both)} | {only_c} | {only_o} | "
                  f"{cheaper} / {level} / {len(both) - cheaper - level} | {ratio} |")
    if paired and axis == "time":
        # On the same samples both reach the goal at the same sample, so this ratio is the ratio
        # of their times per sample up to it.
        print("\n| scene | seeds solved by both | PRRT*'s first solution sooner | median first-solution time ratio PRRT* / OMPL |")
        print("|---|---|---|---|")
        for scene, _, _ in paired:
            c, o = first_of[(scene, "cknn_t1")], first_of[(scene, "ompl_rrtstar_paired")]
            both = [(c[r], o[r]) for r in sorted(set(c) & set(o)) if not math.isinf(c[r]) and not math.isinf(o[r])]
            ratio = f"{statistics.median(a / b for a, b in both):.2f}" if both else "none"
            print(f"| {scene} | {len(both)} | {sum(1 for a, b in both if a < b)} | {ratio} |")


if __name__ == "__main__":
    main()
