# The pbdeform command's own dependencies and sources beyond main.cpp (the target is made in
# the top-level CMakeLists.txt): CLI11 for its options (Debian's libcli11-dev, header-only).
find_package(CLI11 CONFIG QUIET)
if(TARGET CLI11::CLI11)
  target_link_libraries(pbdeform_cli PRIVATE CLI11::CLI11)
else()
  find_path(PBDEFORM_CLI11_INCLUDE_DIR CLI/CLI.hpp)
  if(NOT PBDEFORM_CLI11_INCLUDE_DIR)
    message(FATAL_ERROR "CLI11 (CLI/CLI.hpp) not found: install libcli11-dev (scripts/setup.sh)")
  endif()
  target_include_directories(pbdeform_cli SYSTEM PRIVATE ${PBDEFORM_CLI11_INCLUDE_DIR})
endif()
target_sources(pbdeform_cli PRIVATE ${CMAKE_CURRENT_LIST_DIR}/glb_export.cpp)
