# The C API and the bindings, each checked bit for bit against the C++ run of the same
# scenes (pbdeform_reference writes it).
add_executable(pbdeform_reference reference.cpp)
target_compile_options(pbdeform_reference PRIVATE ${PBDEFORM_WARNINGS} ${PBDEFORM_FP_FLAGS})
target_link_libraries(pbdeform_reference PRIVATE pbdeform pbdeform_tbb)

set(PBDEFORM_BINDING_FRAMES 60)
set(PBDEFORM_BINDING_SCENES impact skinned_cube)
foreach(scene IN LISTS PBDEFORM_BINDING_SCENES)
  add_test(NAME reference_${scene}
    COMMAND pbdeform_reference ${PROJECT_SOURCE_DIR}/examples/${scene}.json ${PBDEFORM_BINDING_FRAMES}
            ${CMAKE_CURRENT_BINARY_DIR}/${scene}.ref)
  set_tests_properties(reference_${scene} PROPERTIES FIXTURES_SETUP reference_${scene})
endforeach()

# C99, strict, against libpbdeform.so.
add_executable(test_capi test_capi.c)
set_target_properties(test_capi PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF
  LINKER_LANGUAGE CXX)  # the C++ driver links, so the sanitizer builds' runtimes match
target_compile_options(test_capi PRIVATE -Wall -Wextra -pedantic $<$<BOOL:${PBDEFORM_WERROR}>:-Werror>)
if(CMAKE_CXX_FLAGS MATCHES "-fsanitize")
  # Under the sanitizers the C API is linked in statically: one copy of their runtime for the
  # program and the library (a shared library built with them meets a second one).
  add_library(pbdeform_capi_static STATIC ${PROJECT_SOURCE_DIR}/src/capi/pbdeform_c.cpp)
  target_include_directories(pbdeform_capi_static PRIVATE ${PROJECT_SOURCE_DIR}/src)
  target_link_libraries(pbdeform_capi_static PUBLIC pbdeform pbdeform_tbb)
  target_link_libraries(test_capi PRIVATE pbdeform_capi_static m)
else()
  target_link_libraries(test_capi PRIVATE pbdeform_shared m)
endif()
foreach(scene IN LISTS PBDEFORM_BINDING_SCENES)
  add_test(NAME capi_${scene}
    COMMAND test_capi ${PROJECT_SOURCE_DIR}/examples/${scene}.json ${PBDEFORM_BINDING_FRAMES}
            ${CMAKE_CURRENT_BINARY_DIR}/${scene}.ref)
  set_tests_properties(capi_${scene} PROPERTIES FIXTURES_REQUIRED reference_${scene})
endforeach()

find_program(PBDEFORM_NM NAMES nm)
find_program(PBDEFORM_CXXFILT NAMES c++filt)
if(PBDEFORM_NM AND PBDEFORM_CXXFILT)
  add_test(NAME shared_library_exports
    COMMAND ${CMAKE_COMMAND} -DLIB=$<TARGET_FILE:pbdeform_shared> -DNM=${PBDEFORM_NM} -DFILT=${PBDEFORM_CXXFILT}
            -P ${CMAKE_CURRENT_SOURCE_DIR}/check_symbols.cmake)
endif()

# Python: python3 -m unittest, with the module built in <build>/python.
if(TARGET pbdeform_python)
  add_test(NAME python_bindings COMMAND ${PBDEFORM_PYTHON} -m unittest -v test_python
    WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(python_bindings PROPERTIES
    ENVIRONMENT "PYTHONDONTWRITEBYTECODE=1;PYTHONPATH=${PROJECT_BINARY_DIR}/python;PBDEFORM_EXAMPLES=${PROJECT_SOURCE_DIR}/examples;PBDEFORM_REFERENCE_DIR=${CMAKE_CURRENT_BINARY_DIR};PBDEFORM_FRAMES=${PBDEFORM_BINDING_FRAMES};PBDEFORM_OUT=${CMAKE_CURRENT_BINARY_DIR}"
    FIXTURES_REQUIRED "reference_impact;reference_skinned_cube" TIMEOUT 300)
endif()

# C#: the test program under Mono, finding libpbdeform.so beside it.
if(TARGET pbdeform_csharp)
  add_test(NAME csharp_bindings COMMAND ${PBDEFORM_MONO} ${PROJECT_BINARY_DIR}/csharp/TestCsharp.exe
    ${PROJECT_SOURCE_DIR}/examples ${CMAKE_CURRENT_BINARY_DIR} ${PBDEFORM_BINDING_FRAMES})
  set_tests_properties(csharp_bindings PROPERTIES
    ENVIRONMENT "LD_LIBRARY_PATH=$<TARGET_FILE_DIR:pbdeform_shared>;MONO_PATH=${PROJECT_BINARY_DIR}/csharp"
    FIXTURES_REQUIRED "reference_impact;reference_skinned_cube" TIMEOUT 300)
endif()
