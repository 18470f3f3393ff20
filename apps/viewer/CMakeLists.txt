# pbdeform-viewer: GLFW window, Dear ImGui panels, the shared renderer. apps/render has
# checked these are there; imported targets are per directory, so they are found again.
set(OpenGL_GL_PREFERENCE GLVND)
find_package(OpenGL REQUIRED COMPONENTS OpenGL GLX)
find_package(glfw3 3.3 REQUIRED CONFIG)
find_package(PkgConfig REQUIRED)
pkg_check_modules(IMGUI REQUIRED IMPORTED_TARGET imgui)
add_executable(pbdeform_viewer main.cpp)
set_target_properties(pbdeform_viewer PROPERTIES OUTPUT_NAME pbdeform-viewer)
target_compile_options(pbdeform_viewer PRIVATE ${PBDEFORM_WARNINGS})
target_compile_definitions(pbdeform_viewer PRIVATE PBDEFORM_EXAMPLES_DIR="${PROJECT_SOURCE_DIR}/examples")
# imgui's GLFW back end calls GLFW; its OpenGL3 back end loads GL itself at run time.
target_link_libraries(pbdeform_viewer PRIVATE pbdeform_render glfw PkgConfig::IMGUI OpenGL::GLX ${CMAKE_DL_LIBS})
install(TARGETS pbdeform_viewer RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

if(PBDEFORM_BUILD_TESTS)
  enable_testing()
  # Starts the viewer under a virtual X server for 60 frames and checks its screenshot;
  # exit 77 (skipped) where xvfb-run is not installed.
  add_test(NAME viewer_xvfb
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/test_viewer.sh $<TARGET_FILE:pbdeform_viewer>
            ${PROJECT_SOURCE_DIR}/examples/impact.json ${CMAKE_CURRENT_BINARY_DIR}/viewer_test.png)
  set_tests_properties(viewer_xvfb PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
  # Pause, step, reset and quit, pressed by --keys; --help lists them.
  add_test(NAME viewer_keys
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/test_viewer_keys.sh $<TARGET_FILE:pbdeform_viewer> ${PROJECT_SOURCE_DIR}/examples/impact.json)
  set_tests_properties(viewer_keys PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 120)
endif()
