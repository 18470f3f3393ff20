# Bindings over libpbdeform.so, each built when its tools are installed (scripts/setup.sh
# installs them): the Python module `pbdeform` (pybind11, NumPy) in <build>/python, and the
# C# source compiled with Mono's mcs into <build>/csharp (the test program; Unity takes the
# .cs files as they are).
set(PYBIND11_FINDPYTHON ON)
find_package(pybind11 CONFIG QUIET)
if(pybind11_FOUND)
  pybind11_add_module(pbdeform_python NO_EXTRAS python/module.cpp)  # no LTO: one object
  set_target_properties(pbdeform_python PROPERTIES OUTPUT_NAME pbdeform LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/python)
  target_compile_options(pbdeform_python PRIVATE ${PBDEFORM_WARNINGS})
  target_link_libraries(pbdeform_python PRIVATE pbdeform_shared)
  set(PBDEFORM_PYTHON ${Python_EXECUTABLE} CACHE INTERNAL "the interpreter the module is built for")
else()
  message(STATUS "pbdeform: pybind11 not found, no Python module (apt-get install pybind11-dev python3-dev)")
endif()

find_program(PBDEFORM_MCS NAMES mcs)
find_program(PBDEFORM_MONO NAMES mono)
if(PBDEFORM_MCS AND PBDEFORM_MONO)
  set(cs_sources ${CMAKE_CURRENT_SOURCE_DIR}/csharp/Pbdeform.cs)
  set(cs_test ${PROJECT_SOURCE_DIR}/tests/bindings/TestCsharp.cs)
  set(cs_out ${PROJECT_BINARY_DIR}/csharp)
  add_custom_command(OUTPUT ${cs_out}/Pbdeform.dll ${cs_out}/TestCsharp.exe
    COMMAND ${CMAKE_COMMAND} -E make_directory ${cs_out}
    COMMAND ${PBDEFORM_MCS} -nologo -warnaserror -target:library -out:${cs_out}/Pbdeform.dll ${cs_sources}
    COMMAND ${PBDEFORM_MCS} -nologo -warnaserror -r:${cs_out}/Pbdeform.dll -out:${cs_out}/TestCsharp.exe ${cs_test}
    DEPENDS ${cs_sources} ${cs_test}
    COMMENT "mcs: the C# binding and its test"
    VERBATIM)
  add_custom_target(pbdeform_csharp ALL DEPENDS ${cs_out}/Pbdeform.dll ${cs_out}/TestCsharp.exe pbdeform_shared)
else()
  message(STATUS "pbdeform: Mono's mcs not found, no C# binding (apt-get install mono-mcs mono-runtime)")
endif()
