#!/usr/bin/env bash
# SPDX-License-Identifier: BSD-3-Clause
# The main job: installs the Debian packages, builds in Release, and plans with PRRT* (cknn-plan)
# on the built-in office scene for 30 s on all cores; prints where the outputs went (CSV, path,
# stats.json, PNG pictures). Run from anywhere inside the repository; extra arguments go to
# cknn-plan (e.g. --scene ../shared/scenarios/omplapp/Home.cfg --time 60).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cmake --preset release >/dev/null
cmake --build --preset release -j "$(nproc)" --target cknn-plan
./build/release/apps/plan/cknn-plan --scene builtin --time 30 --out out/plan "$@"
