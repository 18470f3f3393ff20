#!/usr/bin/env bash
# The viewer under Xvfb: 60 frames of a scene, a screenshot, exit status 0.
# usage: test_viewer.sh VIEWER SCENE OUT.png   (exit 77: skipped, no xvfb-run)
set -euo pipefail
viewer=$1 scene=$2 out=$3
if ! command -v xvfb-run >/dev/null 2>&1; then
  echo "SKIP: xvfb-run is not installed (apt-get install xvfb xauth)"
  exit 77
fi
rm -f "$out"
# Mesa's software rasteriser, whatever GPU driver the machine may have.
LIBGL_ALWAYS_SOFTWARE=1 xvfb-run -a -s "-screen 0 1280x800x24" \
  "$viewer" "$scene" --frames 60 --screenshot "$out"
[ -s "$out" ] || { echo "FAIL: no screenshot at $out"; exit 1; }
# A PNG: the 8-byte signature, then the IHDR chunk.
sig=$(head -c 16 "$out" | od -An -tx1 | tr -d ' \n')
[ "$sig" = "89504e470d0a1a0a0000000d49484452" ] || { echo "FAIL: $out is not a PNG ($sig)"; exit 1; }
echo "viewer screenshot: $out ($(stat -c %s "$out") bytes)"
