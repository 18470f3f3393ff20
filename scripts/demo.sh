#!/usr/bin/env bash
# Installs what is missing, builds Release and runs the showcase into out/showcase/: an
# aluminium crate (a 43k-triangle render mesh) struck by a ball keeps a dent, a soft rubber
# block squashes under another and springs back.
# Writes the run (summary.json, final.json, stats.csv, OBJ frames, a .glb), the chart
# (stats.png), and, where the renderer is built, the strip (strip.png: before, impact,
# after, end; close.png: the crate up close; wall.png: the breakable wall's mesh torn by a
# shot), a video (showcase.mp4, three times slower than real time) and every frame.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
scripts/build.sh --target pbdeform_cli
scene=examples/showcase.json
out=out/showcase
mkdir -p "$out"
build/pbdeform run "$scene" --out "$out" --obj-every 5 --gltf "$out/showcase.glb"
echo "demo: results in $out/ (summary.json, final.json, stats.csv, frames/*.obj, showcase.glb)"
build/pbdeform plot "$out"
echo "demo: chart of energy, strain and broken links: $out/stats.png"
# Pictures need the renderer (PBDEFORM_BUILD_VIEWER); without it render says so and exits 2.
rc=0
build/pbdeform render "$scene" --out "$out/render" --every 2 --strip "$out/strip.png" \
  --mp4 "$out/showcase.mp4" --slow 3 || rc=$?
if [ "$rc" -eq 0 ]; then
  # The struck crate up close, from the side the ball came from: the dent across the planks.
  build/pbdeform render "$scene" --out "$out/close" --every 1000 --view contact --strip "$out/close.png" --quiet
  echo "demo: before, impact, after and end: $out/strip.png (the crate up close: $out/close.png)"
  echo "demo: the video: $out/showcase.mp4 (every frame: $out/render/frames/)"
  # The breakable wall shot through, from the side the projectile leaves: its render mesh tears.
  build/pbdeform render examples/breakable_wall.json --out "$out/wall" --duration 0.7 --every 6 \
    --camera 0.9,0.8,1.4,0.1,0.42,0 --fov 40 --strip "$out/wall.png" --quiet
  echo "demo: the wall before and after the shot, its mesh torn: $out/wall.png (every 6th frame: $out/wall/frames/)"
elif [ "$rc" -ne 2 ]; then
  exit "$rc"
fi
