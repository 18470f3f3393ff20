cmake_minimum_required(VERSION 3.25)
project(pbdeform VERSION 0.1.0 DESCRIPTION "Real-time mesh deformation under impact with XPBD" LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(PBDEFORM_WERROR "Treat warnings as errors" OFF)
option(PBDEFORM_BUILD_APPS "Build the pbdeform command" ON)
option(PBDEFORM_BUILD_TESTS "Build the tests" ON)
option(PBDEFORM_BUILD_BENCH "Build the benchmarks" ON)
option(PBDEFORM_BUILD_FUZZERS "Build the libFuzzer targets in fuzz/ (clang; see scripts/fuzz.sh)" OFF)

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

file(GLOB_RECURSE PBDEFORM_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/*.cpp)
add_library(pbdeform STATIC ${PBDEFORM_SOURCES})
add_library(pbdeform::pbdeform ALIAS pbdeform)
target_include_directories(pbdeform
  PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_compile_options(pbdeform PRIVATE ${PBDEFORM_WARNINGS} ${PBDEFORM_FP_FLAGS})
target_link_libraries(pbdeform
  PRIVATE $<BUILD_INTERFACE:nlohmann_json::nlohmann_json> $<BUILD_INTERFACE:nanoflann::nanoflann>  # header-only
  PUBLIC TBB::tbb)
set_target_properties(pbdeform PROPERTIES POSITION_INDEPENDENT_CODE ON EXPORT_NAME pbdeform)
# The public headers are C++20: consumers get the standard with the target.
target_compile_features(pbdeform PUBLIC cxx_std_20)

if(PBDEFORM_BUILD_APPS)
  add_executable(pbdeform_cli apps/cli/main.cpp)
  set_target_properties(pbdeform_cli PROPERTIES OUTPUT_NAME pbdeform)
  target_compile_options(pbdeform_cli PRIVATE ${PBDEFORM_WARNINGS} ${PBDEFORM_FP_FLAGS})
  target_link_libraries(pbdeform_cli PRIVATE pbdeform nlohmann_json::nlohmann_json)
  install(TARGETS pbdeform_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  # `pbdeform plot` always; the OpenGL renderer, `pbdeform render` and pbdeform-viewer behind
  # PBDEFORM_BUILD_VIEWER (defined there: on when EGL, GLFW and imgui are found, else off).
  add_subdirectory(apps/render)
  if(PBDEFORM_BUILD_VIEWER)
    add_subdirectory(apps/viewer)
  endif()
endif()

# Install with an exported package so find_package(pbdeform) works.
install(TARGETS pbdeform EXPORT pbdeformTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/pbdeform DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(FILES LICENSE DESTINATION ${CMAKE_INSTALL_DATADIR}/doc/pbdeform)
install(EXPORT pbdeformTargets NAMESPACE pbdeform:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/pbdeform)
configure_package_config_file(cmake/pbdeformConfig.cmake.in ${PROJECT_BINARY_DIR}/pbdeformConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/pbdeform)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/pbdeformConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/pbdeformConfig.cmake ${PROJECT_BINARY_DIR}/pbdeformConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/pbdeform)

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
