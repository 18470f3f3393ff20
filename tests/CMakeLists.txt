find_package(GTest REQUIRED)
add_subdirectory(models)
if(PBDEFORM_BUILD_SHARED)
  add_subdirectory(bindings)
endif()
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
include(GoogleTest)

file(GLOB PBDEFORM_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(pbdeform_tests ${PBDEFORM_TEST_SOURCES})
target_compile_options(pbdeform_tests PRIVATE ${PBDEFORM_WARNINGS} ${PBDEFORM_FP_FLAGS})
target_include_directories(pbdeform_tests PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(pbdeform_tests PRIVATE pbdeform pbdeform_tbb pbdeform_test_models GTest::gtest_main Eigen3::Eigen nlohmann_json::nlohmann_json)
target_compile_definitions(pbdeform_tests PRIVATE
  PBDEFORM_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  PBDEFORM_CLI="$<$<TARGET_EXISTS:pbdeform_cli>:$<TARGET_FILE:pbdeform_cli>>")
if(TARGET pbdeform_cli)
  add_dependencies(pbdeform_tests pbdeform_cli)
endif()
gtest_discover_tests(pbdeform_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)

# The scene-format contract, checked on the built command with the shared checker when
# this checkout sits beside ../shared.
set(PBDEFORM_CONTRACT ${PROJECT_SOURCE_DIR}/../shared/tools/check-contract)
if(TARGET pbdeform_cli AND EXISTS ${PBDEFORM_CONTRACT})
  find_program(PYTHON3 python3)
  if(PYTHON3)
    add_test(NAME contract COMMAND ${PYTHON3} ${PBDEFORM_CONTRACT} $<TARGET_FILE:pbdeform_cli>)
  endif()
endif()

# A game project built against pbdeform with -Wall -Wextra -Wpedantic -Werror: through the
# installed package (static, shared and C, a debug-mode standard library), and with the source
# as a subproject (install_consumer/CMakeLists.txt).
set(consumer_modes static subproject)
if(PBDEFORM_BUILD_SHARED)
  list(APPEND consumer_modes shared debug_stl)
endif()
foreach(mode IN LISTS consumer_modes)
  set(name install_consumer)
  if(NOT mode STREQUAL "static")
    set(name consumer_${mode})
  endif()
  add_test(NAME ${name}
    COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DBINARY_DIR=${PROJECT_BINARY_DIR} -DMODE=${mode}
            -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/consumer_${mode} -DCONFIG=$<CONFIG>
            -P ${CMAKE_CURRENT_SOURCE_DIR}/install_consumer/run.cmake)
  set_tests_properties(${name} PROPERTIES TIMEOUT 900)
endforeach()
# The subproject compiles the library again: alone, so it does not starve the other tests.
set_tests_properties(consumer_subproject PROPERTIES RUN_SERIAL TRUE)
