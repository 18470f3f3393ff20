# A game project using pbdeform, in one of four ways (MODE), warnings as errors:
#   static      find_package(pbdeform) on the installed package, pbdeform::pbdeform
#   shared      the same, pbdeform::shared (libpbdeform.so), C++ and C
#   subproject  add_subdirectory(PBDEFORM_SOURCE): the library alone, the parent's build type kept
#   debug_stl   -D_GLIBCXX_DEBUG: the C API works; the C++ API is refused at compile time
cmake_minimum_required(VERSION 3.25)
project(pbdeform_consumer LANGUAGES C CXX)
set(warnings -Wall -Wextra -Wpedantic -Werror)

if(MODE STREQUAL "subproject")
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
  add_subdirectory(${PBDEFORM_SOURCE} pbdeform)
  if(NOT CMAKE_BUILD_TYPE STREQUAL "RelWithDebInfo")
    message(FATAL_ERROR "pbdeform changed the parent's build type to ${CMAKE_BUILD_TYPE}")
  endif()
  foreach(t pbdeform_tests pbdeform_cli bench_solver pbdeform_python)
    if(TARGET ${t})
      message(FATAL_ERROR "pbdeform as a subproject builds ${t}")
    endif()
  endforeach()
  add_executable(consumer main.cpp)
  target_link_libraries(consumer PRIVATE pbdeform::pbdeform)
else()
  # A range: any 0.1 up to (not including) 0.2.
  find_package(pbdeform 0.1...<0.2 REQUIRED)
  if(MODE STREQUAL "static")
    add_executable(consumer main.cpp)
    target_link_libraries(consumer PRIVATE pbdeform::pbdeform pbdeform::tbb)
    target_compile_definitions(consumer PRIVATE WITH_TBB)
  elseif(MODE STREQUAL "shared")
    add_executable(consumer main.cpp)
    target_link_libraries(consumer PRIVATE pbdeform::shared)
    add_executable(consumer_c main.c)
    set_target_properties(consumer_c PROPERTIES C_STANDARD 99 C_EXTENSIONS OFF)
    target_compile_options(consumer_c PRIVATE ${warnings})
    target_link_libraries(consumer_c PRIVATE pbdeform::shared)
  elseif(MODE STREQUAL "debug_stl")
    add_executable(consumer capi_debug.cpp)
    target_compile_definitions(consumer PRIVATE _GLIBCXX_DEBUG)
    target_link_libraries(consumer PRIVATE pbdeform::shared)
    # The C++ API under debug mode must not compile, and must say why.
    try_compile(cxx_api_compiles ${CMAKE_BINARY_DIR}/cxx_api_check SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/main.cpp
      COMPILE_DEFINITIONS -D_GLIBCXX_DEBUG CMAKE_FLAGS "-DINCLUDE_DIRECTORIES=${PBDEFORM_INCLUDE}"
      CXX_STANDARD 20 OUTPUT_VARIABLE why)
    if(cxx_api_compiles OR NOT why MATCHES "cannot be used with -D_GLIBCXX_DEBUG")
      message(FATAL_ERROR "the C++ API compiled under -D_GLIBCXX_DEBUG, or without the explanation:\n${why}")
    endif()
  else()
    message(FATAL_ERROR "MODE must be static, shared, subproject or debug_stl")
  endif()
endif()
target_compile_options(consumer PRIVATE ${warnings})
