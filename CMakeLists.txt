cmake_minimum_required(VERSION 3.25)
project(pbdeform VERSION 0.1.0 DESCRIPTION "Real-time mesh deformation under impact with XPBD" LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
# A subproject (add_subdirectory) keeps its parent's build type and builds the library only.
if(PROJECT_IS_TOP_LEVEL AND NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(PBDEFORM_WERROR "Treat warnings as errors" OFF)
option(PBDEFORM_BUILD_APPS "Build the pbdeform command" ${PROJECT_IS_TOP_LEVEL})
option(PBDEFORM_BUILD_TESTS "Build the tests" ${PROJECT_IS_TOP_LEVEL})
option(PBDEFORM_BUILD_BENCH "Build the benchmarks" ${PROJECT_IS_TOP_LEVEL})
option(PBDEFORM_BUILD_SHARED "Build libpbdeform.so: the C API and the C++ API, internals hidden" ON)
option(PBDEFORM_BUILD_BINDINGS "Build the Python and C# bindings over the shared library (when their tools are found)" ${PROJECT_IS_TOP_LEVEL})
option(PBDEFORM_BUILD_FUZZERS "Build the libFuzzer targets in fuzz/ (clang; see scripts/fuzz.sh)" OFF)

# The numeric version macros must say what the project says.
file(STRINGS ${PROJECT_SOURCE_DIR}/include/pbdeform/version.h version_lines REGEX "define PBDEFORM_VERSION_(MAJOR|MINOR|PATCH) ")
foreach(part MAJOR MINOR PATCH)
  string(REGEX MATCH "PBDEFORM_VERSION_${part} ([0-9]+)" found "${version_lines}")
  if(NOT CMAKE_MATCH_1 STREQUAL PROJECT_VERSION_${part})
    message(FATAL_ERROR "include/pbdeform/version.h: PBDEFORM_VERSION_${part} is '${CMAKE_MATCH_1}', the project's version ${PROJECT_VERSION}")
  endif()
endforeach()

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

find_package(nlohmann_json 3.10 REQUIRED)
find_package(TBB REQUIRED)
find_package(nanoflann REQUIRED)

# Warnings everywhere; determinism: no fused multiply-add contraction, so a result does
# not depend on which loop the compiler happened to fuse. -fno-math-errno lets GCC
# vectorise loops that call sqrt.
set(PBDEFORM_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion)
# GCC 12 reports false -Wrestrict hits inside std::string (GCC bug 105651).
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  list(APPEND PBDEFORM_WARNINGS -Wno-restrict)
endif()
if(PBDEFORM_WERROR)
  list(APPEND PBDEFORM_WARNINGS -Werror)
endif()
set(PBDEFORM_FP_FLAGS -ffp-contract=off -fno-math-errno)

# The solver, loaders and skinning, compiled once for both libraries. The oneTBB executor
# and the C API are apart: a consumer with its own job system need not link TBB.
file(GLOB_RECURSE PBDEFORM_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/*.cpp)
list(FILTER PBDEFORM_SOURCES EXCLUDE REGEX "/src/(capi/|core/tbb_executor\\.cpp)")
add_library(pbdeform_objects OBJECT ${PBDEFORM_SOURCES})
target_include_directories(pbdeform_objects PUBLIC ${PROJECT_SOURCE_DIR}/include PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_compile_options(pbdeform_objects PRIVATE ${PBDEFORM_WARNINGS} ${PBDEFORM_FP_FLAGS})
target_compile_features(pbdeform_objects PUBLIC cxx_std_20)
target_link_libraries(pbdeform_objects PRIVATE nlohmann_json::nlohmann_json nanoflann::nanoflann)
set_target_properties(pbdeform_objects PROPERTIES POSITION_INDEPENDENT_CODE ON)

add_library(pbdeform STATIC $<TARGET_OBJECTS:pbdeform_objects>)
add_library(pbdeform::pbdeform ALIAS pbdeform)
target_include_directories(pbdeform PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
# The public headers are C++20: consumers get the standard with the target.
target_compile_features(pbdeform PUBLIC cxx_std_20)
set_target_properties(pbdeform PROPERTIES POSITION_INDEPENDENT_CODE ON EXPORT_NAME pbdeform)
# tinyobjloader's and tinygltf's implementations are compiled into io/mesh.cpp, and used only
# there: made local to it, so a game that links those libraries itself gets no duplicates.
find_program(PBDEFORM_OBJCOPY NAMES objcopy ${CMAKE_OBJCOPY})
if(PBDEFORM_OBJCOPY)
  add_custom_command(TARGET pbdeform POST_BUILD
    COMMAND ${PBDEFORM_OBJCOPY} --wildcard --localize-symbol=*7tinyobj* --localize-symbol=*8tinygltf* $<TARGET_FILE:pbdeform>
    VERBATIM)
endif()

# make_tbb_executor, for consumers that want oneTBB's threads.
add_library(pbdeform_tbb STATIC src/core/tbb_executor.cpp)
add_library(pbdeform::tbb ALIAS pbdeform_tbb)
target_compile_options(pbdeform_tbb PRIVATE ${PBDEFORM_WARNINGS} ${PBDEFORM_FP_FLAGS})
target_link_libraries(pbdeform_tbb PUBLIC pbdeform TBB::tbb)
set_target_properties(pbdeform_tbb PROPERTIES POSITION_INDEPENDENT_CODE ON EXPORT_NAME tbb OUTPUT_NAME pbdeform_tbb)
set(PBDEFORM_INSTALL_TARGETS pbdeform pbdeform_tbb)

# libpbdeform.so.MAJOR: everything above plus the C API (include/pbdeform/pbdeform.h); only
# the public API is exported (cmake/pbdeform.map), TBB linked privately.
if(PBDEFORM_BUILD_SHARED)
  add_library(pbdeform_shared SHARED $<TARGET_OBJECTS:pbdeform_objects> src/core/tbb_executor.cpp src/capi/pbdeform_c.cpp)
  add_library(pbdeform::shared ALIAS pbdeform_shared)
  target_include_directories(pbdeform_shared
    PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
    PRIVATE ${PROJECT_SOURCE_DIR}/src)
  target_compile_options(pbdeform_shared PRIVATE ${PBDEFORM_WARNINGS} ${PBDEFORM_FP_FLAGS})
  target_compile_definitions(pbdeform_shared PRIVATE PBDEFORM_BUILDING)
  target_compile_features(pbdeform_shared PUBLIC cxx_std_20)
  target_link_libraries(pbdeform_shared PRIVATE TBB::tbb)
  target_link_options(pbdeform_shared PRIVATE "LINKER:--version-script=${PROJECT_SOURCE_DIR}/cmake/pbdeform.map")
  # Every symbol resolved at link time, except under the sanitizers (the program brings their runtime).
  if(NOT CMAKE_CXX_FLAGS MATCHES "-fsanitize")
    target_link_options(pbdeform_shared PRIVATE "LINKER:--no-undefined")
  endif()
  set_target_properties(pbdeform_shared PROPERTIES OUTPUT_NAME pbdeform EXPORT_NAME shared
    VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}
    LINK_DEPENDS ${PROJECT_SOURCE_DIR}/cmake/pbdeform.map)
  list(APPEND PBDEFORM_INSTALL_TARGETS pbdeform_shared)
endif()

if(PBDEFORM_BUILD_APPS)
  add_executable(pbdeform_cli apps/cli/main.cpp)
  set_target_properties(pbdeform_cli PROPERTIES OUTPUT_NAME pbdeform)
  target_compile_options(pbdeform_cli PRIVATE ${PBDEFORM_WARNINGS} ${PBDEFORM_FP_FLAGS})
  target_link_libraries(pbdeform_cli PRIVATE pbdeform pbdeform_tbb nlohmann_json::nlohmann_json)
  install(TARGETS pbdeform_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  # `pbdeform plot` always; the OpenGL renderer, `pbdeform render` and pbdeform-viewer behind
  # PBDEFORM_BUILD_VIEWER (defined there: on when EGL, GLFW and imgui are found, else off).
  add_subdirectory(apps/render)
  if(PBDEFORM_BUILD_VIEWER)
    add_subdirectory(apps/viewer)
  endif()
endif()

# Install with an exported package so find_package(pbdeform) works: pbdeform::pbdeform (static),
# pbdeform::tbb (its oneTBB executor), pbdeform::shared (libpbdeform.so); and a pkg-config file.
install(TARGETS ${PBDEFORM_INSTALL_TARGETS} EXPORT pbdeformTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/pbdeform DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(FILES LICENSE NOTICE README.md DESTINATION ${CMAKE_INSTALL_DOCDIR})
install(EXPORT pbdeformTargets NAMESPACE pbdeform:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/pbdeform)
configure_package_config_file(cmake/pbdeformConfig.cmake.in ${PROJECT_BINARY_DIR}/pbdeformConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/pbdeform)
# SameMinorVersion while the major version is 0; ranges (find_package(pbdeform 0.1...0.3)) accepted.
write_basic_package_version_file(${PROJECT_BINARY_DIR}/pbdeformConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/pbdeformConfig.cmake ${PROJECT_BINARY_DIR}/pbdeformConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/pbdeform)
configure_file(cmake/pbdeform.pc.in ${PROJECT_BINARY_DIR}/pbdeform.pc @ONLY)
install(FILES ${PROJECT_BINARY_DIR}/pbdeform.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)

if(PBDEFORM_BUILD_SHARED AND PBDEFORM_BUILD_BINDINGS)
  add_subdirectory(bindings)
endif()
if(PBDEFORM_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(PBDEFORM_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(PBDEFORM_BUILD_FUZZERS)
  enable_testing()
  add_subdirectory(fuzz)
endif()
include(cmake/Docs.cmake)
