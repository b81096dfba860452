#!/usr/bin/env bash
# SPDX-License-Identifier: BSD-3-Clause
# The paper's Figs. 4-5 (b), (c) and the time split of (a) on the planner's workload: PRRT* with
# each nearest-neighbour structure, same scene, threads, seeds and time. Writes per-run outputs
# under OUT/<scene>/<nn>/seed<N>/, a Markdown table OUT/summary.md (first solution, best cost at
# the checkpoints, medians over seeds) and OUT/split.md (median per-iteration NN time, lock wait and
# collision time), plus OUT/convergence.png when /usr/bin/python3 has matplotlib.
#
#   scripts/compare_nn.sh                                   # Home, all cores, 5 seeds x 60 s
#   SCENES=cubicles NNS="cknn gnat" SEEDS="1 2" TIME=10 CHECKPOINTS="5 10" scripts/compare_nn.sh
#
# Environment: BUILD (default build/release), SCENARIOS (default ../shared/scenarios/omplapp; the
# scene "builtin" needs none), OUT (default out/compare_nn), SCENES (default Home), NNS (default:
# every structure cknn-plan was built with), THREADS (default: all cores), SEEDS, TIME, CHECKPOINTS,
# EXTRA (more cknn-plan options, e.g. --no-certify).
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${BUILD:-build/release}
SCENARIOS=${SCENARIOS:-../shared/scenarios/omplapp}
OUT=${OUT:-out/compare_nn}
SCENES=${SCENES:-Home}
THREADS=${THREADS:-$(nproc)}
SEEDS=${SEEDS:-1 2 3 4 5}
TIME=${TIME:-60}
CHECKPOINTS=${CHECKPOINTS:-10 30 60}
EXTRA=${EXTRA:-}
plan=$BUILD/apps/plan/cknn-plan
[ -x "$plan" ] || { echo "compare_nn: $plan not built" >&2; exit 2; }
if [ -z "${NNS:-}" ]; then
  NNS="cknn cknn-locked linear gnat"
  "$plan" --help | grep -q lockfree && NNS="$NNS lockfree"
fi
mkdir -p "$OUT"
for scene in $SCENES; do
  arg=$scene
  [ "$scene" = builtin ] || arg=$SCENARIOS/$scene.cfg
  for seed in $SEEDS; do
    for nn in $NNS; do
      echo "== $scene $nn $THREADS thread(s) seed $seed"
      # shellcheck disable=SC2086
      "$plan" --scene "$arg" --threads "$THREADS" --time "$TIME" --seed "$seed" --nn "$nn" $EXTRA \
        --no-plot --quiet --out "$OUT/$scene/$nn/seed$seed" | sed -n 2,3p || true
    done
  done
done
python3 scripts/summarise_compare.py "$OUT" $CHECKPOINTS | tee "$OUT/summary.md"
python3 - "$OUT" <<'PY' | tee "$OUT/split.md"
import json, os, statistics, sys
out = sys.argv[1]
print("| scene | nn | median us/iteration: nn | lock wait | collision | total |")
print("|---|---|---|---|---|---|")
for scene in sorted(os.listdir(out)):
    sdir = os.path.join(out, scene)
    if not os.path.isdir(sdir):
        continue
    for nn in sorted(os.listdir(sdir)):
        runs = []
        for seed in sorted(os.listdir(os.path.join(sdir, nn))):
            f = os.path.join(sdir, nn, seed, "stats.json")
            if os.path.exists(f):
                runs.append(json.load(open(f))["per_iteration_us"])
        if runs:
            med = {k: statistics.median(r[k] for r in runs) for k in ("nn", "lock_wait", "collision", "total")}
            print(f"| {scene} | {nn} | {med['nn']:.1f} | {med['lock_wait']:.1f} | {med['collision']:.1f} | {med['total']:.1f} |")
PY
if /usr/bin/python3 -c 'import matplotlib' 2>/dev/null; then
  /usr/bin/python3 scripts/summarise_compare.py --plot "$OUT" $CHECKPOINTS
fi
