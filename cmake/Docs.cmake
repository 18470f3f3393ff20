# API documentation of include/pbdeform with Doxygen (docs/Doxyfile.in), when Doxygen is
# installed (scripts/setup.sh installs it):
#   pbdeform_docs  target: writes <build>/docs/html/index.html
#   doxygen        ctest test: builds pbdeform_docs; a Doxygen warning fails it (WARN_AS_ERROR)
find_package(Doxygen QUIET)
if(NOT DOXYGEN_FOUND)
  message(STATUS "pbdeform: Doxygen not found, no pbdeform_docs target (apt-get install doxygen)")
  return()
endif()

set(PBDEFORM_DOCS_DIR ${PROJECT_BINARY_DIR}/docs)
configure_file(${PROJECT_SOURCE_DIR}/docs/Doxyfile.in ${PBDEFORM_DOCS_DIR}/Doxyfile @ONLY)
file(GLOB PBDEFORM_PUBLIC_HEADERS CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/include/pbdeform/*.h)
add_custom_target(pbdeform_docs
  COMMAND ${DOXYGEN_EXECUTABLE} ${PBDEFORM_DOCS_DIR}/Doxyfile
  WORKING_DIRECTORY ${PBDEFORM_DOCS_DIR}
  DEPENDS ${PBDEFORM_DOCS_DIR}/Doxyfile ${PROJECT_SOURCE_DIR}/docs/doxygen-filter.awk ${PBDEFORM_PUBLIC_HEADERS}
  COMMENT "Doxygen: API documentation in ${PBDEFORM_DOCS_DIR}/html"
  VERBATIM)

if(PBDEFORM_BUILD_TESTS)
  add_test(NAME doxygen COMMAND ${CMAKE_COMMAND} --build ${CMAKE_BINARY_DIR} --target pbdeform_docs --config $<CONFIG>)
  set_tests_properties(doxygen PROPERTIES TIMEOUT 300)
endif()
