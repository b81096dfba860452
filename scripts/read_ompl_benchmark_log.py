#!/usr/bin/python3
# SPDX-License-Identifier: BSD-3-Clause
"""Reads and validates an OMPL benchmark log file (the text format of OMPL's
ompl::tools::Benchmark::saveResultsToStream, as described by OMPL's "benchmark log file format"
page) and prints a summary of it, or names the first line that breaks the format and exits 1.
It checks the preamble (optional library version line, experiment name, experiment properties,
host, start time, setup and CPU blocks, seed, limits, run count, total time, enums), the planner
count, and for each planner its common properties, the typed run property declarations, one value
of the declared type per property in every run line, the optional progress properties with one
row of time points per run, and the trailing '.' line. Options check what a test expects of the
contents. Python standard library only (Debian's /usr/bin/python3).

  read_ompl_benchmark_log.py run.log
  read_ompl_benchmark_log.py run.log --planner geometric_PRRTstar --runs 3 \\
      --property "time REAL" --progress "best cost REAL" --stats out/stats.json
"""
import argparse
import json
import re
import sys

TYPES = ("BOOLEAN", "INTEGER", "REAL", "ENUM")


class LogError(Exception):
    """A violation of the format, with the 1-based line number it was found at."""


class Lines:
    """The log's lines, read one at a time with the current line number."""

    def __init__(self, text):
        self.lines = text.split("\n")
        if self.lines and self.lines[-1] == "":
            self.lines.pop()  # the newline that ends the last line
        self.at = 0

    def peek(self):
        return self.lines[self.at] if self.at < len(self.lines) else None

    def next(self, what):
        if self.at >= len(self.lines):
            raise LogError(f"line {self.at + 1}: the file ends where {what} was expected")
        self.at += 1
        return self.lines[self.at - 1]

    def fail(self, message):
        raise LogError(f"line {self.at}: {message}")


def count_line(lines, suffix, what):
    """An 'N <suffix>' line; returns N."""
    line = lines.next(what)
    m = re.fullmatch(r"(\d+) " + re.escape(suffix), line)
    if not m:
        lines.fail(f"expected '<count> {suffix}', got {line!r}")
    return int(m.group(1))


def number_line(lines, suffix, what, kind=float):
    line = lines.next(what)
    if not line.endswith(" " + suffix):
        lines.fail(f"expected '<number> {suffix}', got {line!r}")
    try:
        return kind(line[: -len(suffix) - 1])
    except ValueError:
        lines.fail(f"{line[: -len(suffix) - 1]!r} is not a number ({what})")


def multi_line(lines, what):
    if lines.next(what) != "<<<|":
        lines.fail(f"expected '<<<|' opening the {what}")
    body = []
    while True:
        line = lines.next(f"'|>>>' closing the {what}")
        if line.endswith("|>>>"):
            body.append(line[:-4])
            return "\n".join(body).rstrip("\n")
        body.append(line)


def declaration(lines, what):
    """A 'name TYPE' property declaration; returns (name, TYPE)."""
    line = lines.next(what)
    name, _, kind = line.rpartition(" ")
    if not name or kind not in TYPES:
        lines.fail(f"expected '<name> <{'|'.join(TYPES)}>', got {line!r}")
    return name, kind


def value(lines, text, kind, name, enum_size):
    """A run or progress value of the declared type; None for '', 'inf' and 'nan' as OMPL's
    ompl_benchmark_statistics.py stores them (REAL keeps inf and nan as floats here)."""
    if text == "":
        return None
    try:
        if kind == "BOOLEAN":
            if text not in ("0", "1"):
                raise ValueError
            return text == "1"
        if kind in ("INTEGER", "ENUM"):
            v = int(text)
            if kind == "ENUM" and not 0 <= v < enum_size:
                lines.fail(f"{name}: enum value {v} outside 0..{enum_size - 1}")
            return v
        return float(text)
    except ValueError:
        lines.fail(f"{name}: {text!r} is not a {kind} value")


def read_planner(lines, enum_size):
    planner = {"name": lines.next("a planner name")}
    common = {}
    for _ in range(count_line(lines, "common properties", "the common property count")):
        line = lines.next("a common property")
        if " = " not in line:
            lines.fail(f"expected '<name> = <value>', got {line!r}")
        k, _, v = line.partition(" = ")
        common[k] = v
    planner["common"] = common
    props = [declaration(lines, "a run property")
             for _ in range(count_line(lines, "properties for each run", "the property count"))]
    planner["properties"] = props
    runs = []
    for _ in range(count_line(lines, "runs", "the run count")):
        line = lines.next("a run")
        if not line.endswith("; ") and props:
            lines.fail("a run line ends with '; '")
        fields = line.split("; ")[:-1]
        if len(fields) != len(props):
            lines.fail(f"a run has {len(fields)} values for {len(props)} properties")
        runs.append({n: value(lines, f, t, n, enum_size) for (n, t), f in zip(props, fields)})
    planner["runs"] = runs
    planner["progress_properties"], planner["progress"] = [], []
    if lines.peek() != ".":
        progress = [declaration(lines, "a progress property") for _ in range(
            count_line(lines, "progress properties for each run", "the progress property count"))]
        planner["progress_properties"] = progress
        for _ in range(count_line(lines, "runs", "the progress run count")):
            line = lines.next("a run's progress")
            if line and not line.endswith(";"):
                lines.fail("a progress line ends with ';'")
            points = []
            for point in line.split(";")[:-1]:
                fields = point.split(",")
                if fields[-1] != "" or len(fields) - 1 != len(progress):
                    lines.fail(f"a time point {point!r} lacks one '<value>,' per progress property")
                points.append({n: value(lines, f, t, n, enum_size)
                               for (n, t), f in zip(progress, fields[:-1])})
            planner["progress"].append(points)
        if len(planner["progress"]) != len(runs):
            lines.fail(f"{len(planner['progress'])} progress rows for {len(runs)} runs")
    if lines.next("'.' ending the planner") != ".":
        lines.fail("expected '.' ending the planner's data")
    return planner


def read_log(text):
    """The log as a dict: its preamble fields and a list of planners."""
    lines = Lines(text)
    log = {"version": None}
    first = lines.peek()
    if first is not None and " version " in first and not first.startswith("Experiment "):
        log["version"] = lines.next("the version")
    line = lines.next("the experiment name")
    if not line.startswith("Experiment "):
        lines.fail(f"expected 'Experiment <name>', got {line!r}")
    log["experiment"] = line[len("Experiment "):]
    log["experiment_properties"] = {}
    if re.fullmatch(r"\d+ experiment properties", lines.peek() or ""):
        for _ in range(count_line(lines, "experiment properties", "")):
            line = lines.next("an experiment property")
            name, _, num = line.partition("=")
            if not name.strip() or not num.strip():
                lines.fail(f"expected '<name> <type>=<number>', got {line!r}")
            log["experiment_properties"][name.strip()] = num.strip()
    line = lines.next("the host")
    if not line.startswith("Running on "):
        lines.fail(f"expected 'Running on <host>', got {line!r}")
    log["host"] = line[len("Running on "):]
    line = lines.next("the start time")
    if not line.startswith("Starting at "):
        lines.fail(f"expected 'Starting at <date>', got {line!r}")
    log["date"] = line[len("Starting at "):]
    log["setup"] = multi_line(lines, "setup")
    log["cpuinfo"] = multi_line(lines, "CPU information") if lines.peek() == "<<<|" else None
    log["seed"] = number_line(lines, "is the random seed", "the seed", int)
    log["time_limit"] = number_line(lines, "seconds per run", "the time limit")
    log["memory_limit"] = number_line(lines, "MB per run", "the memory limit")
    log["runs_per_planner"] = None
    if (lines.peek() or "").endswith(" runs per planner"):
        log["runs_per_planner"] = number_line(lines, "runs per planner", "the run count", int)
    log["total_time"] = number_line(lines, "seconds spent to collect the data", "the total time")
    log["enums"] = {}
    if re.fullmatch(r"\d+ enum types?", lines.peek() or ""):
        line = lines.next("the enum count")
        for _ in range(int(line.split()[0])):
            name, *values = lines.next("an enum").split("|")
            if not values:
                lines.fail("an enum line is '<name>|<value>|...'")
            log["enums"][name] = values
    enum_size = len(log["enums"].get("status", []))
    count = count_line(lines, "planners", "the planner count")
    log["planners"] = [read_planner(lines, enum_size) for _ in range(count)]
    if lines.peek() is not None:
        lines.next("")
        lines.fail("text after the last planner")
    return log


def check(log, args):
    """The expectations given on the command line; returns the list of failures."""
    problems = []
    planners = {p["name"]: p for p in log["planners"]}
    if args.planner and args.planner not in planners:
        problems.append(f"no planner {args.planner!r} (have {sorted(planners)})")
        return problems
    planner = planners[args.planner] if args.planner else log["planners"][0]
    if args.runs is not None:
        if len(planner["runs"]) != args.runs:
            problems.append(f"{len(planner['runs'])} runs, expected {args.runs}")
        if log["runs_per_planner"] != args.runs:
            problems.append(f"'{log['runs_per_planner']} runs per planner', expected {args.runs}")
    declared = {f"{n} {t}" for n, t in planner["properties"]}
    for p in args.property:
        if p not in declared:
            problems.append(f"run property {p!r} is not declared")
    progress = {f"{n} {t}" for n, t in planner["progress_properties"]}
    for p in args.progress:
        if p not in progress:
            problems.append(f"progress property {p!r} is not declared")
    if args.seeds is not None:
        seeds = [r.get("seed") for r in planner["runs"]]
        want = list(range(args.seeds, args.seeds + len(seeds)))
        if seeds != want or log["seed"] != args.seeds:
            problems.append(f"seeds {seeds}, expected {want}")
    for i, points in enumerate(planner["progress"]):
        times = [pt.get("time") for pt in points]
        if any(t is None for t in times) or times != sorted(times):
            problems.append(f"run {i + 1}: progress times {times} are not ascending")
        costs = [pt.get("best cost") for pt in points if pt.get("best cost") is not None]
        if any(b > a for a, b in zip(costs, costs[1:])):
            problems.append(f"run {i + 1}: the best cost rises during the run")
        if costs and points and planner["runs"][i].get("best cost") != costs[-1]:
            problems.append(f"run {i + 1}: best cost differs from its last progress point")
    if args.stats:
        with open(args.stats) as f:
            stats = json.load(f)
        first = planner["runs"][0]
        want = {"best cost": stats["best_cost"], "graph states": stats["tree_nodes"],
                "solved": stats["solved"], "iterations": stats["samples"]}
        for name, v in want.items():
            if first.get(name) != v:  # the log's numbers read back exactly
                problems.append(f"run 1's {name!r} is {first.get(name)!r}, stats.json says {v!r}")
    return problems


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("log")
    parser.add_argument("--planner", help="expect a planner of this name (default: the first)")
    parser.add_argument("--runs", type=int, help="expect this many runs")
    parser.add_argument("--seeds", type=int, help="expect 'seed' properties from this on")
    parser.add_argument("--property", action="append", default=[],
                        help="expect this run property declaration, e.g. 'time REAL'")
    parser.add_argument("--progress", action="append", default=[],
                        help="expect this progress property declaration")
    parser.add_argument("--stats", help="cknn-plan's stats.json: run 1 must agree with it")
    args = parser.parse_args()
    try:
        with open(args.log) as f:
            log = read_log(f.read())
    except OSError as e:
        sys.exit(f"read_ompl_benchmark_log: {e}")
    except LogError as e:
        sys.exit(f"read_ompl_benchmark_log: {args.log}: {e}")
    problems = check(log, args)
    for p in problems:
        print(f"read_ompl_benchmark_log: {args.log}: {p}", file=sys.stderr)
    print(f"{args.log}: experiment {log['experiment']!r} on {log['host']}, "
          f"{len(log['planners'])} planner(s)")
    for p in log["planners"]:
        solved = sum(1 for r in p["runs"] if r.get("solved"))
        print(f"  {p['name']}: {len(p['runs'])} runs ({solved} solved), "
              f"{len(p['properties'])} run properties, "
              f"{len(p['progress_properties'])} progress properties")
    sys.exit(1 if problems else 0)


if __name__ == "__main__":
    main()
