#!/usr/bin/env bash
# SPDX-License-Identifier: BSD-3-Clause
# Sanitizer builds, each in its own folder:
#   ThreadSanitizer (clang): the concurrency, stress, churn, rebuild depth, reclaimer and
#   linearizability tests (kd_tree under concurrent and locked, linear's concurrent erase), at a
#   reduced stress scale;
#   AddressSanitizer + UndefinedBehaviorSanitizer (gcc): the test suite (library, planner, OMPL
#   adapter), without the bench and the examples;
#   the operation fuzzer (clang, libFuzzer + ASan + UBSan) for 60 s: scripts/fuzz.sh.
# Any report fails the run (halt_on_error / -fno-sanitize-recover). No suppressions.
set -euo pipefail
cd "$(dirname "$0")/.."
jobs="$(nproc)"

echo "== ThreadSanitizer: concurrency, stress, churn, rebuild depth, reclaim, linearizability"
cmake --preset tsan -DCKNN_BUILD_BENCH=OFF -DCKNN_BUILD_PLANNER=OFF -DCKNN_BUILD_EXAMPLES=OFF >/dev/null
cmake --build --preset tsan -j "$jobs" --target concurrency_test stress_test linear_test churn_test \
  rebuild_depth_test reclaim_test linearizability_test
TSAN_OPTIONS="halt_on_error=1 second_deadlock_stack=1" CKNN_STRESS_SCALE=0.1 \
  ctest --preset tsan -j "$jobs" \
  -R '^(concurrent_use|concurrent_erase|linear_concurrent|stress|churn_stress|churn_differential|'\
'rebuild_depth|reclaim|linearizability)\.'

echo "== AddressSanitizer + UndefinedBehaviorSanitizer: the test suite"
# Left out here, checked in the release suite instead: the Python module (an instrumented extension
# needs the ASan runtime preloaded into /usr/bin/python3); cknn-bench and the examples: timing
# programs over the library code the tests cover, each compiled with every peer; and the install
# and Debian-package consumers, which test packaging (each builds a one-file consumer of its own).
# Both sanitizer presets compile at -O1 with line tables only (-g1): reports keep their file and
# line, and the builds take about half the time of -O2 -g. Together this keeps CI within its budget.
cmake --preset asan -DCKNN_BUILD_PYTHON=OFF -DCKNN_BUILD_BENCH=OFF -DCKNN_BUILD_EXAMPLES=OFF >/dev/null
cmake --build --preset asan -j "$jobs"
ASAN_OPTIONS="detect_leaks=1 halt_on_error=1" UBSAN_OPTIONS="print_stacktrace=1 halt_on_error=1" \
  CKNN_STRESS_SCALE=0.25 ctest --preset asan -j "$jobs" -E '^(install|package)_consumer$'

echo "== Operation fuzzer (libFuzzer + ASan + UBSan), 60 s"
CKNN_FUZZ_SECONDS=60 bash scripts/fuzz.sh
