#!/usr/bin/env bash
# SPDX-License-Identifier: BSD-3-Clause
# The fuzzers (tests/fuzz/): builds fuzz_ops and fuzz_load with clang (libFuzzer,
# AddressSanitizer, UndefinedBehaviorSanitizer) in CKNN_FUZZ_DIR (default build/fuzz), replays the
# seed corpora and every past crash (tests/fuzz/regressions/), then fuzzes the operations for
# CKNN_FUZZ_SECONDS (default 60) and cknn::load for CKNN_FUZZ_LOAD_SECONDS (default 30). New
# corpus entries go to $CKNN_FUZZ_DIR/corpus and load_corpus (not committed); a failing input is
# written as $CKNN_FUZZ_DIR/crash-<sha1> and fails the run: add it, with the fix, to
# tests/fuzz/regressions/ (fuzz_ops) or tests/fuzz/load_corpus/ (fuzz_load). CKNN_FUZZ_OPT
# (default -O0: the build is most of a short run) sets the optimisation level.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${CKNN_FUZZ_SECONDS:-60}"
opt="${CKNN_FUZZ_OPT:--O0}"
dir="${CKNN_FUZZ_DIR:-build/fuzz}"
start=$(date +%s)
cmake -S . -B "$dir" -DCMAKE_BUILD_TYPE=None -DCMAKE_CXX_COMPILER=clang++ \
  -DCMAKE_CXX_FLAGS="$opt -gline-tables-only -fno-omit-frame-pointer" -DCKNN_WERROR=ON \
  -DCKNN_BUILD_FUZZ=ON -DCKNN_BUILD_BENCH=OFF -DCKNN_BUILD_PLANNER=OFF -DCKNN_BUILD_PYTHON=OFF \
  -DCKNN_BUILD_EXAMPLES=OFF >/dev/null
cmake --build "$dir" -j "$(nproc)" --target fuzz_ops fuzz_load
echo "== fuzz_ops and fuzz_load built after $(( $(date +%s) - start )) s"
export ASAN_OPTIONS="detect_leaks=1:halt_on_error=1"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
"$dir/tests/fuzz_ops" -runs=0 -artifact_prefix="$dir/" tests/fuzz/corpus tests/fuzz/regressions  # replay only
mkdir -p "$dir/corpus"
"$dir/tests/fuzz_ops" -max_total_time="$seconds" -timeout=20 -rss_limit_mb=4096 -max_len=4096 \
  -print_final_stats=1 -artifact_prefix="$dir/" \
  "$dir/corpus" tests/fuzz/corpus tests/fuzz/regressions
mkdir -p "$dir/load_corpus"
"$dir/tests/fuzz_load" -max_total_time="${CKNN_FUZZ_LOAD_SECONDS:-30}" -timeout=20 -rss_limit_mb=4096 \
  -max_len=4096 -print_final_stats=1 -artifact_prefix="$dir/" "$dir/load_corpus" tests/fuzz/load_corpus
echo "== fuzzing done after $(( $(date +%s) - start )) s"
