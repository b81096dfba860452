#!/usr/bin/env bash
# SPDX-License-Identifier: BSD-3-Clause
# Installs every Debian 12 package cknn's build, tests, benchmarks, planner and plots need.
# Run as root (or with sudo available). Safe to run again: apt-get skips what is installed.
set -euo pipefail
packages=(
  build-essential cmake ninja-build clang clang-format libclang-rt-14-dev pkgconf
  libeigen3-dev libgtest-dev libgmock-dev libbenchmark-dev
  libompl-dev libfcl-dev libassimp-dev libnanoflann-dev libflann-dev libtbb-dev libboost-dev
  libcli11-dev nlohmann-json3-dev  # cknn-plan's command line and stats.json
  python3-matplotlib
  pybind11-dev python3-pybind11 python3-numpy python3-scipy python3-pytest  # the Python module and its tests
  python3-venv python3-build python3-wheel python3-setuptools python3-pip  # pip install . and the wheel
  python3-pykdtree python3-sklearn python3-faiss  # python/bench.py's other trees
)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} packages already installed"
  exit 0
fi
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
echo "install-deps: installing ${missing[*]}"
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
echo "install-deps: done"
