#!/usr/bin/env bash
# Configures (once) and builds pbdeform in Release with warnings as errors, in build/.
# Used by demo.sh and test.sh; quick when nothing changed.
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=$(nproc 2>/dev/null || echo 2)
if [ ! -f build/CMakeCache.txt ]; then
  cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DPBDEFORM_WERROR=ON >/dev/null
fi
cmake --build build -j "$jobs" "$@"
