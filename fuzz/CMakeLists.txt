# libFuzzer targets for the loaders (clang only), with a ctest per target that replays its
# corpus and fuzzes a moment. Configured from the top level with -DPBDEFORM_BUILD_FUZZERS=ON
# and CXX=clang++; the library must then be built with -fsanitize=fuzzer-no-link (plus the
# sanitizers) in CMAKE_CXX_FLAGS for coverage feedback, as scripts/fuzz.sh and
# scripts/test.sh do. Under another compiler the ctests are registered and skipped.
include(CheckCXXSourceCompiles)
set(CMAKE_REQUIRED_LINK_OPTIONS -fsanitize=fuzzer)
check_cxx_source_compiles([=[
#include <cstddef>
#include <cstdint>
extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t*, std::size_t) { return 0; }
]=] PBDEFORM_HAVE_LIBFUZZER)
unset(CMAKE_REQUIRED_LINK_OPTIONS)

# Seeds: the checked-in corpus plus the examples (libFuzzer reads folders recursively).
set(PBDEFORM_FUZZ_SEEDS_scene ${PROJECT_SOURCE_DIR}/examples)
set(PBDEFORM_FUZZ_SEEDS_obj ${PROJECT_SOURCE_DIR}/examples/meshes)
set(PBDEFORM_FUZZ_SEEDS_gltf)

set(PBDEFORM_FUZZERS fuzz_scene fuzz_obj fuzz_gltf)
foreach(f IN LISTS PBDEFORM_FUZZERS)
  string(REPLACE "fuzz_" "" corpus ${f})
  if(PBDEFORM_HAVE_LIBFUZZER)
    add_executable(${f} ${f}.cpp)
    target_compile_options(${f} PRIVATE ${PBDEFORM_WARNINGS})
    target_link_libraries(${f} PRIVATE pbdeform)
    target_link_options(${f} PRIVATE -fsanitize=fuzzer)
    # Replays the checked-in seeds, then mutates them for a few seconds; any crash, leak,
    # sanitizer report or broken invariant fails the test.
    # New inputs go to a folder in the build tree, never into the checked-in seeds.
    set(work ${CMAKE_CURRENT_BINARY_DIR}/corpus/${corpus})
    add_test(NAME ${f} COMMAND sh -c "mkdir -p '${work}' && exec '$<TARGET_FILE:${f}>' -runs=2000 -max_total_time=10 \
-timeout=10 -rss_limit_mb=2048 -max_len=8192 '${work}' '${CMAKE_CURRENT_SOURCE_DIR}/corpus/${corpus}' ${PBDEFORM_FUZZ_SEEDS_${corpus}}")
    set_tests_properties(${f} PROPERTIES LABELS fuzz TIMEOUT 120)
  else()
    add_test(NAME ${f} COMMAND ${CMAKE_COMMAND} -E echo "${f}: skipped, ${CMAKE_CXX_COMPILER_ID} has no libFuzzer (use clang-14)")
    set_tests_properties(${f} PROPERTIES LABELS fuzz SKIP_REGULAR_EXPRESSION "skipped")
  endif()
endforeach()
