#!/usr/bin/env bash
# SPDX-License-Identifier: BSD-3-Clause
# Fails if any tracked C++ file differs from what clang-format makes of it (the root .clang-format).
# Run from anywhere; `scripts/check-format.sh --fix` rewrites the files instead.
set -euo pipefail
cd "$(dirname "$0")/.."
format="$(command -v clang-format-14 || command -v clang-format)"
mapfile -t files < <(git ls-files '*.cpp' '*.hpp')
if [ "${1:-}" = "--fix" ]; then
  "$format" -i "${files[@]}"
  exit 0
fi
"$format" --dry-run -Werror "${files[@]}"
echo "check-format: ${#files[@]} files formatted"
