#!/usr/bin/env bash
# Installs what is missing, builds Release and runs the default impact scene into out/impact/.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
scripts/build.sh --target pbdeform_cli
scene=examples/impact.json
out=out/impact
rm -rf "$out"
build/pbdeform run "$scene" --out "$out" --obj-every 5
echo "demo: results in $out/ (summary.json, final.json, stats.csv, frames/*.obj)"
