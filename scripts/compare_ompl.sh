#!/usr/bin/env bash
# SPDX-License-Identifier: BSD-3-Clause
# PRRT* (cknn-plan at its defaults, 1 and 2 threads) against OMPL's own single-threaded optimal
# planners (cknn-plan-ompl --planner: RRT*, Informed RRT*, BIT*, ABIT*, AIT* via SimpleSetup, their
# default structures) and, when ../shared/peers/mpt exists, the paper authors' PRRT* (MPT on
# nigh), on OMPL.app's Home, Cubicles, Easy and bugtrap, with the same metric (rotation weight
# 100) and FCL collision checker; RRT*'s range and goal bias are cknn-plan's. cknn-plan plans with
# sampled checks, as OMPL and MPT do, and certifies only its returned path (its default), so its
# tree is the one of --no-certify.
#
# Two kinds of rows, both medians over seeds, in OUT/summary.md (and OUT/convergence*.png; every
# run on its own in OUT/per_run.csv and OUT/per_run_samples.csv):
# - equal samples (SAMPLES > 0): cknn-plan at 1 thread and OMPL's RRT* stop after SAMPLES samples
#   (iterations); the cost there does not depend on machine load. MPT has no sample budget, so it
#   has no row here. With PAIRED (default 1), OMPL's RRT* runs a second time fed cknn-plan's own
#   samples and motion checks for the seed (ompl_rrtstar_paired): the same tree nodes as
#   cknn-plan's, so the two costs differ only by how each connects them, seed by seed.
#   At equal time it runs the same way, so that cknn-plan's 1-thread costs compare, seed by
#   seed, with OMPL's RRT* on the same sample stream, drawn as far as each gets in the time.
# - equal time (TIME > 0): first-solution time and best cost at the CHECKPOINTS seconds, for
#   cknn-plan at THREADS, each of OMPL_PLANNERS and MPT at each of THREADS (OMP_NUM_THREADS).
#
#   scripts/compare_ompl.sh                                  # the full protocol (hours on 2 cores)
#   SEEDS="1 2 3" TIME=0 SAMPLES=20000 scripts/compare_ompl.sh   # equal samples only
#   SEEDS="1 2" SAMPLES=0 PAIRED=0 TIME=15 CHECKPOINTS="10 15" scripts/compare_ompl.sh  # reduced
#
# Environment: BUILD (default build/release), SCENARIOS (default ../shared/scenarios/omplapp),
# OUT (default out/compare_ompl), SEEDS (default 1-5), SCENES (default "Home cubicles Easy bugtrap"),
# SAMPLES (default 20000; 0 skips), TIME (seconds, default 60; 0 skips), CHECKPOINTS (default
# "10 30 60"), THREADS (default "1 2"), MPT (default ../shared/peers/mpt), MPT_THREADS (which of
# THREADS MPT runs at, default all of them), PAIRED (default 1; 0 skips the paired OMPL runs),
# OMPL (default 1; 0 skips OMPL's planners at equal time), OMPL_PLANNERS (default "rrtstar
# informed-rrtstar bitstar abitstar aitstar"), PLAN_ARGS (more cknn-plan options for every
# cknn-plan run, e.g. --certify edges; default none).
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${BUILD:-build/release}
SCENARIOS=${SCENARIOS:-../shared/scenarios/omplapp}
OUT=${OUT:-out/compare_ompl}
SEEDS=${SEEDS:-1 2 3 4 5}
SCENES=${SCENES:-Home cubicles Easy bugtrap}
SAMPLES=${SAMPLES:-20000}
TIME=${TIME:-60}
CHECKPOINTS=${CHECKPOINTS:-10 30 60}
THREADS=${THREADS:-1 2}
MPT=${MPT:-../shared/peers/mpt}
MPT_THREADS=${MPT_THREADS:-$THREADS}
PAIRED=${PAIRED:-1}
OMPL=${OMPL:-1}
OMPL_PLANNERS=${OMPL_PLANNERS:-rrtstar informed-rrtstar bitstar abitstar aitstar}
read -r -a plan_args <<< "${PLAN_ARGS:-}"
plan=$BUILD/apps/plan/cknn-plan
ompl=$BUILD/apps/plan/cknn-plan-ompl
for exe in "$plan" "$ompl"; do
  [ -x "$exe" ] || { echo "compare_ompl: $exe not built (cmake --build $BUILD --target cknn-plan cknn-plan-ompl)" >&2; exit 2; }
done
for scene in $SCENES; do
  [ -f "$SCENARIOS/$scene.cfg" ] || { echo "compare_ompl: no $SCENARIOS/$scene.cfg" >&2; exit 2; }
done
mkdir -p "$OUT"

# MPT's PRRT*, built once in a private copy whose SO(3) weight is 100 (its demo's is 50), so that
# its metric is cknn-plan's; the build line is the one in ../shared/peers/README.md.
mpt_exe=""
if [ "$TIME" != 0 ] && [ -d "$MPT/demo" ] && [ -d "$MPT/../nigh/src" ]; then
  copy=$BUILD/mpt
  mpt_exe=$copy/mpt/demo/mpt-se3
  if [ ! -x "$mpt_exe" ]; then
    rm -rf "$copy" && mkdir -p "$copy"
    cp -r "$MPT" "$copy/mpt" && cp -r "$MPT/../nigh" "$copy/nigh"
    sed -i 's/SO3_WEIGHT = 50;/SO3_WEIGHT = 100;/' "$copy/mpt/demo/se3_rigid_body_scenario.hpp"
    grep -q 'SO3_WEIGHT = 100;' "$copy/mpt/demo/se3_rigid_body_scenario.hpp" ||
      { echo "compare_ompl: could not set MPT's SO3_WEIGHT to 100" >&2; exit 2; }
    echo "compare_ompl: building MPT's PRRT* in $copy"
    (cd "$copy/mpt/demo" &&
      g++ -std=c++17 -O3 -fopenmp -include utility -include mutex -include algorithm -include atomic \
        -include optional -include shared_mutex -DNDEBUG -DNN_TYPE=KDTreeBatch -DSCALAR_TYPE=double -DMT=1 \
        -I../src -I../../nigh/src -I/usr/include/eigen3 se3_rigid_body_planning.cpp -o mpt-se3 \
        -lfcl -lccd -lassimp -lpthread)
  fi
elif [ "$TIME" != 0 ]; then
  echo "compare_ompl: no MPT at $MPT (or no nigh beside it): its column is skipped"
fi

{
  echo "date: $(date -u +%FT%TZ)"; echo "cpu: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)"
  echo "cores: $(nproc)"; echo "load before: $(uptime)"; echo "seeds: $SEEDS"; echo "samples: $SAMPLES"
  echo "time: $TIME s"; echo "threads: $THREADS"; echo "mpt: ${mpt_exe:-none} at threads $MPT_THREADS"
  echo "cknn-plan options: ${PLAN_ARGS:-(defaults)}"; echo "ompl planners: $OMPL_PLANNERS"
} > "$OUT/machine.txt"

# MPT's log -> convergence.csv (time, best cost) and stats.json (first solution, best cost).
mpt_outputs() {
  python3 - "$1" <<'EOF'
import json, re, sys
d = sys.argv[1]
rows = []
nodes = None
for line in open(f"{d}/log.txt", errors="replace"):
    m = re.search(r"(?:solution (?:improved|changed), new cost|solution found with cost|initial solution with cost) ([0-9.eE+-]+), after ([0-9.eE+-]+)", line)
    if m:
        rows.append((float(m.group(2)), float(m.group(1))))
    m = re.search(r"planner generated (\d+) states", line)
    if m:
        nodes = int(m.group(1))
with open(f"{d}/convergence.csv", "w") as f:
    f.write("time,best_cost\n")
    for t, c in rows:
        f.write(f"{t},{c}\n")
best = min((c for _, c in rows), default=None)
json.dump({"planner": "mpt PRRT*", "first_solution_s": rows[0][0] if rows else None,
           "best_cost": best, "tree_nodes": nodes}, open(f"{d}/stats.json", "w"), indent=2)
EOF
}

for scene in $SCENES; do
  cfg=$SCENARIOS/$scene.cfg
  for seed in $SEEDS; do
    if [ "$SAMPLES" != 0 ]; then
      echo "== $scene equal samples ($SAMPLES) seed $seed"
      "$plan" --scene "$cfg" --threads 1 --samples "$SAMPLES" --time 3600 --seed "$seed" --no-plot \
        --quiet "${plan_args[@]}" --out "$OUT/samples/$scene/cknn_t1/seed$seed" | sed -n 2p || true
      "$ompl" --scene "$cfg" --samples "$SAMPLES" --time 3600 --seed "$seed" \
        --out "$OUT/samples/$scene/ompl_rrtstar/seed$seed" || true
      if [ "$PAIRED" != 0 ]; then
        "$ompl" --scene "$cfg" --samples "$SAMPLES" --time 3600 --seed "$seed" --cknn-samples --cknn-motion-checks \
          --out "$OUT/samples/$scene/ompl_rrtstar_paired/seed$seed" || true
      fi
    fi
    if [ "$TIME" != 0 ]; then
      for t in $THREADS; do
        echo "== $scene $TIME s cknn $t thread(s) seed $seed"
        "$plan" --scene "$cfg" --threads "$t" --time "$TIME" --seed "$seed" --no-plot --quiet \
          "${plan_args[@]}" --out "$OUT/time/$scene/cknn_t$t/seed$seed" | sed -n 2p || true
        if [ -n "$mpt_exe" ] && [[ " $MPT_THREADS " == *" $t "* ]]; then  # MPT takes no seed: each run is one more draw
          dir=$OUT/time/$scene/mpt_t$t/seed$seed
          mkdir -p "$dir"
          echo "== $scene $TIME s MPT $t thread(s) run $seed"
          OMP_NUM_THREADS=$t "$mpt_exe" -t "$((TIME * 1000))" "$(realpath "$cfg")" > "$dir/log.txt" 2>&1 || true
          mpt_outputs "$dir"
        fi
      done
      if [ "$OMPL" != 0 ]; then
        for planner in $OMPL_PLANNERS; do
          echo "== $scene $TIME s OMPL $planner seed $seed"
          "$ompl" --scene "$cfg" --time "$TIME" --seed "$seed" --planner "$planner" \
            --out "$OUT/time/$scene/ompl_${planner//-/_}/seed$seed" 2>/dev/null | tail -1 || true
        done
      fi
      if [ "$OMPL" != 0 ] && [ "$PAIRED" != 0 ]; then
        echo "== $scene $TIME s OMPL RRT* on cknn-plan's samples and checks, seed $seed"
        "$ompl" --scene "$cfg" --time "$TIME" --seed "$seed" --cknn-samples --cknn-motion-checks \
          --out "$OUT/time/$scene/ompl_rrtstar_paired/seed$seed" || true
      fi
    fi
  done
done
echo "load after: $(uptime)" >> "$OUT/machine.txt"
{
  [ "$SAMPLES" != 0 ] && python3 scripts/summarise_compare.py --samples "$OUT/samples" $((SAMPLES / 4)) $((SAMPLES / 2)) "$SAMPLES"
  [ "$TIME" != 0 ] && python3 scripts/summarise_compare.py "$OUT/time" $CHECKPOINTS
  true
} | tee "$OUT/summary.md"
[ "$SAMPLES" != 0 ] && python3 scripts/summarise_compare.py --samples --runs "$OUT/samples" $((SAMPLES / 4)) $((SAMPLES / 2)) "$SAMPLES" > "$OUT/per_run_samples.csv"
[ "$TIME" != 0 ] && python3 scripts/summarise_compare.py --runs "$OUT/time" $CHECKPOINTS > "$OUT/per_run.csv"
if /usr/bin/python3 -c 'import matplotlib' 2>/dev/null; then
  [ "$SAMPLES" != 0 ] && /usr/bin/python3 scripts/summarise_compare.py --samples --plot "$OUT/samples" $((SAMPLES / 4)) $((SAMPLES / 2)) "$SAMPLES"
  [ "$TIME" != 0 ] && /usr/bin/python3 scripts/summarise_compare.py --plot "$OUT/time" $CHECKPOINTS
fi
true
