#!/usr/bin/env bash
# Installs what is missing, builds Release and runs the default impact scene into out/impact/.
# Ends with a chart (stats.png) and, where the renderer is built, a strip of frames (impact.png).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
scripts/build.sh --target pbdeform_cli
scene=examples/impact.json
out=out/impact
rm -rf "$out"
build/pbdeform run "$scene" --out "$out" --obj-every 5
echo "demo: results in $out/ (summary.json, final.json, stats.csv, frames/*.obj)"
build/pbdeform plot "$out"
echo "demo: chart of energy, strain and broken links: $out/stats.png"
# Pictures need the renderer (PBDEFORM_BUILD_VIEWER); without it render says so and exits 2.
rc=0
build/pbdeform render "$scene" --out "$out/render" --every 2 --quiet --strip "$out/impact.png" || rc=$?
if [ "$rc" -eq 0 ]; then
  echo "demo: frames before, during and after the hit: $out/impact.png (every frame: $out/render/frames/)"
elif [ "$rc" -ne 2 ]; then
  exit "$rc"
fi
