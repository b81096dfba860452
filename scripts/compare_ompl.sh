#!/usr/bin/env bash
# PRRT* (cknn, 1 and 2 threads) against OMPL's own single-threaded RRT*
# (ompl::geometric::RRTstar via SimpleSetup, default GNAT) on OMPL.app's Home and Cubicles, with
# the same metric, motion resolution, range, goal bias and FCL collision checker. cknn-plan runs
# with --no-certify so that both planners accept exactly the same motions (OMPL has no continuous
# certification). Reports time to first solution and best cost at the checkpoints, medians over
# seeds, as a Markdown table in OUT/summary.md (and OUT/convergence.png with matplotlib).
#
#   scripts/compare_ompl.sh                       # the full run: 5 seeds x 60 s (~30 min on 2 cores)
#   SEEDS="1 2 3" TIME=20 CHECKPOINTS="5 10 20" scripts/compare_ompl.sh   # a reduced run
#
# Environment: BUILD (build folder, default build/release), SCENARIOS (folder with Home.cfg,
# default ../shared/scenarios/omplapp), OUT (default out/compare_ompl), SEEDS, TIME, CHECKPOINTS,
# SCENES (default "Home cubicles"), THREADS (cknn thread counts, default "1 2").
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${BUILD:-build/release}
SCENARIOS=${SCENARIOS:-../shared/scenarios/omplapp}
OUT=${OUT:-out/compare_ompl}
SEEDS=${SEEDS:-1 2 3 4 5}
TIME=${TIME:-60}
CHECKPOINTS=${CHECKPOINTS:-10 30 60}
SCENES=${SCENES:-Home cubicles}
THREADS=${THREADS:-1 2}
plan=$BUILD/apps/plan/cknn-plan
ompl=$BUILD/apps/plan/cknn-plan-ompl
for exe in "$plan" "$ompl"; do
  [ -x "$exe" ] || { echo "compare_ompl: $exe not built (cmake --build $BUILD --target cknn-plan cknn-plan-ompl)" >&2; exit 2; }
done
for scene in $SCENES; do
  [ -f "$SCENARIOS/$scene.cfg" ] || { echo "compare_ompl: no $SCENARIOS/$scene.cfg" >&2; exit 2; }
done
mkdir -p "$OUT"
{
  echo "date: $(date -u +%FT%TZ)"; echo "cpu: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)"
  echo "cores: $(nproc)"; echo "seeds: $SEEDS"; echo "time: $TIME s"; echo "compiler/flags: see $BUILD/CMakeCache.txt"
} > "$OUT/machine.txt"
for scene in $SCENES; do
  for seed in $SEEDS; do
    for t in $THREADS; do
      dir=$OUT/$scene/cknn_t$t/seed$seed
      echo "== $scene cknn $t thread(s) seed $seed"
      "$plan" --scene "$SCENARIOS/$scene.cfg" --threads "$t" --time "$TIME" --seed "$seed" --nn cknn \
        --no-certify --no-plot --quiet --out "$dir" | sed -n 2p || true
    done
    dir=$OUT/$scene/ompl_rrtstar/seed$seed
    echo "== $scene OMPL RRT* seed $seed"
    "$ompl" --scene "$SCENARIOS/$scene.cfg" --time "$TIME" --seed "$seed" --out "$dir" || true
  done
done
python3 scripts/summarise_compare.py "$OUT" $CHECKPOINTS | tee "$OUT/summary.md"
if /usr/bin/python3 -c 'import matplotlib' 2>/dev/null; then
  /usr/bin/python3 scripts/summarise_compare.py --plot "$OUT" $CHECKPOINTS
fi
