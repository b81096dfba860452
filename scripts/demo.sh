#!/usr/bin/env bash
# The main job: installs the Debian packages, builds in Release, and runs the demo.
# Run from anywhere inside the repository; extra arguments go to the demo program.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cmake --preset release >/dev/null
cmake --build --preset release -j "$(nproc)" --target cknn-example
./build/release/examples/cknn-example "$@"
