#!/usr/bin/env bash
# Installs what is missing, builds with warnings as errors and runs every test via ctest;
# then builds the library, the command and the tests again under AddressSanitizer and
# UndefinedBehaviorSanitizer (leak checking on) in build-asan and runs the tests there.
# With clang 14 and libFuzzer that build also holds the fuzzers, whose ctests replay their
# corpora (skipped without them). Exits non-zero on any failure.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
scripts/build.sh
jobs=$(nproc 2>/dev/null || echo 2)
ctest --test-dir build --output-on-failure -j "$jobs"

# Sanitizers. The renderer and viewer stay out (no tests; the GL drivers are not ours) and
# the consumer projects too (they link without the sanitizer runtime).
asan_cxx=g++
asan_cc=gcc
sanitize="-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer"
if command -v clang++-14 >/dev/null; then
  asan_cxx=clang++-14
  asan_cc=clang-14
  sanitize="$sanitize -fsanitize=fuzzer-no-link"  # coverage for the fuzzers; harmless elsewhere
fi
# The Python and C# bindings stay out too (their interpreters would need the runtime preloaded);
# the C API and its C test are in.
# The C compiler must be the C++ one's kin: CMake links a target with C sources (the C API's
# test) with the C compiler's implicit libraries too, and gcc's would bring its own ASan runtime.
if [ -f build-asan/CMakeCache.txt ] && ! grep -q "^CMAKE_C_COMPILER:FILEPATH=.*$asan_cc\$" build-asan/CMakeCache.txt; then
  rm -rf build-asan  # configured before with another C compiler
fi
if [ ! -f build-asan/CMakeCache.txt ]; then
  CC=$asan_cc CXX=$asan_cxx cmake -S . -B build-asan -DCMAKE_BUILD_TYPE=RelWithDebInfo -DPBDEFORM_BUILD_BENCH=OFF \
    -DPBDEFORM_BUILD_VIEWER=OFF -DPBDEFORM_BUILD_FUZZERS=ON -DPBDEFORM_BUILD_BINDINGS=OFF \
    -DCMAKE_CXX_FLAGS="$sanitize" -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined" >/dev/null
elif ! grep -q '^PBDEFORM_BUILD_BINDINGS:BOOL=OFF' build-asan/CMakeCache.txt; then
  cmake -S . -B build-asan -DPBDEFORM_BUILD_BINDINGS=OFF >/dev/null  # a build dir from before the bindings
fi
cmake --build build-asan -j "$jobs"
# alloc_dealloc_mismatch=0: clang 14 with GCC 12's libstdc++ reports std::stable_sort's
# temporary buffer (operator new, freed by free) as a mismatch, a toolchain false positive.
# The slowest physics runs (0.5-2.5 minutes each under the sanitizers, the same code as
# shorter tests) are left to the Release run, to keep this script under 20 minutes.
slow='Tets\.StiffBlockStableInEverySweepOrder|Tets\.CantileverFollowsEulerBernoulli|Tets\.PlasticSlabKeepsADent'
slow="$slow|StiffLattice\.SweepOrderIsStableInFallAndRest|Material\.ModelsHoldTheirShapeAtTenSubsteps|Material\.CoarseAndLargeModelsHoldTheirShape"
slow="$slow|Material\.DentsDoNotFollowTheBudget"
# Tests that bound the command's address space or measure its memory growth: the sanitizers'
# shadow memory makes both meaningless (they run in the Release pass).
slow="$slow|CliRobustness\.ResourceLimitsAreBadInput|CliRobustness\.GltfIsStreamed"
ASAN_OPTIONS=detect_leaks=1:alloc_dealloc_mismatch=0:check_initialization_order=1:strict_init_order=1 \
UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
  ctest --test-dir build-asan --output-on-failure -j "$jobs" -E "^(install_consumer|consumer_.*)\$|$slow"
