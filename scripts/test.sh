#!/usr/bin/env bash
# SPDX-License-Identifier: BSD-3-Clause
# The test command: installs the Debian packages, builds everything in Release with warnings as
# errors, and runs the whole ctest suite. Run from the repository root.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cmake --preset release >/dev/null
cmake --build --preset release -j "$(nproc)"
ctest --preset release -j "$(nproc)"
