#!/usr/bin/env bash
# The viewer's keys under Xvfb, scripted with --keys (one press a frame): P pauses, N steps
# once, R resets, Q quits; --help lists the keys and exits 0.
# usage: test_viewer_keys.sh VIEWER SCENE   (exit 77: skipped, no xvfb-run)
set -euo pipefail
viewer=$1 scene=$2
help=$("$viewer" --help)
for word in pause step reset quit; do
  grep -qi "$word" <<<"$help" || { echo "FAIL: --help does not mention $word"; exit 1; }
done
if ! command -v xvfb-run >/dev/null 2>&1; then
  echo "SKIP: xvfb-run is not installed (apt-get install xvfb xauth)"
  exit 77
fi
# The last line: "pbdeform-viewer: stopped at frame F, t = T s".
stopped() {
  LIBGL_ALWAYS_SOFTWARE=1 xvfb-run -a -s "-screen 0 640x480x24" \
    "$viewer" "$scene" --frames 20 --width 320 --height 200 --keys "$1" 2>&1 | tail -1
}
expect() {
  local keys=$1 want=$2 got
  got=$(stopped "$keys")
  [[ "$got" == *"$want"* ]] || { echo "FAIL: --keys '$keys': wanted '$want', got '$got'"; exit 1; }
  echo "ok: --keys '$keys': $got"
}
expect "P" "frame 20, t = 0 s"                # paused at once: no step taken
expect "PN" "frame 20, t = 0.0166667 s"       # one step while paused
expect "P.NN" "frame 20, t = 0.03333"
expect "..........R" "frame 20, t = 0.1666"   # reset at frame 11, ten steps after
expect "..Q" "stopped at frame 3,"             # quit on the third frame
# Camera options: given eye and target, field of view, a followed body; a bad --camera is exit 2.
got=$(LIBGL_ALWAYS_SOFTWARE=1 xvfb-run -a -s "-screen 0 640x480x24" "$viewer" "$scene" --frames 5 --width 320 --height 200 \
  --camera 2,1,3,0,0.4,0 --fov 30 --follow cube 2>&1 | tail -1)
[[ "$got" == *"stopped at frame 5,"* ]] || { echo "FAIL: --camera --fov --follow: $got"; exit 1; }
rc=0
"$viewer" "$scene" --camera 1,2 >/dev/null 2>&1 || rc=$?
[ "$rc" -eq 2 ] || { echo "FAIL: --camera 1,2 exited $rc, wanted 2"; exit 1; }
echo "ok: camera options"
