#!/usr/bin/env bash
# Fuzzes the scene, OBJ and glTF loaders with libFuzzer (clang 14, AddressSanitizer and
# UndefinedBehaviorSanitizer), each for SECONDS (default 60), in build-fuzz/.
#   scripts/fuzz.sh [SECONDS]
# Seeds: fuzz/corpus/<target> and the examples; what the fuzzer learns stays in
# build-fuzz/corpus/<target>, crashes go to build-fuzz/artifacts/. Exits non-zero when a
# target finds a crash, a hang, a leak or a sanitizer report.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-60}
cxx=${CXX_FUZZ:-clang++-14}
if ! command -v "$cxx" >/dev/null; then
  echo "fuzz: $cxx not found (scripts/setup.sh installs clang-14 and libFuzzer)" >&2
  exit 1
fi
flags="-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer"
if [ ! -f build-fuzz/CMakeCache.txt ]; then
  CXX=$cxx cmake -S . -B build-fuzz -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DPBDEFORM_BUILD_FUZZERS=ON -DPBDEFORM_BUILD_TESTS=OFF -DPBDEFORM_BUILD_APPS=OFF -DPBDEFORM_BUILD_BENCH=OFF \
    -DCMAKE_CXX_FLAGS="$flags" -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined" >/dev/null
fi
jobs=${FUZZ_JOBS:-$(nproc 2>/dev/null || echo 2)}
cmake --build build-fuzz -j "$jobs" --target fuzz_scene fuzz_obj fuzz_gltf
mkdir -p build-fuzz/artifacts
declare -A seeds=([scene]="examples" [obj]="examples/meshes" [gltf]="")
status=0
for t in scene obj gltf; do
  mkdir -p "build-fuzz/corpus/$t"
  echo "fuzz: fuzz_$t for ${seconds}s" >&2
  # shellcheck disable=SC2086  # the seed list is meant to split
  if ! ASAN_OPTIONS=detect_leaks=1 build-fuzz/fuzz/fuzz_$t -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 \
       -max_len=8192 -print_final_stats=1 -artifact_prefix="build-fuzz/artifacts/$t-" \
       "build-fuzz/corpus/$t" "fuzz/corpus/$t" ${seeds[$t]} 2> "build-fuzz/fuzz_$t.log"; then
    echo "fuzz: fuzz_$t FAILED, see build-fuzz/fuzz_$t.log and build-fuzz/artifacts/" >&2
    status=1
  fi
  grep -E "^stat::number_of_executed_units|^stat::new_units_added|^#[0-9]+ +DONE" "build-fuzz/fuzz_$t.log" >&2 || true
done
exit $status
