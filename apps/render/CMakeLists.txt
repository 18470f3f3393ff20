# Pictures of a run. Always: pbdeform_image (PNG, software raster, bitmap font) and
# `pbdeform plot`. With PBDEFORM_BUILD_VIEWER: pbdeform_render (the OpenGL 3.3 renderer,
# offscreen through EGL), `pbdeform render` and, from apps/viewer, pbdeform-viewer.
# The pbdeform library itself never links OpenGL.

include(${PROJECT_SOURCE_DIR}/apps/cli/cli.cmake)

find_path(PBDEFORM_STB_INCLUDE_DIR stb/stb_image_write.h)
if(NOT PBDEFORM_STB_INCLUDE_DIR)
  message(FATAL_ERROR "stb headers (stb/stb_image_write.h) not found: install libstb-dev (scripts/setup.sh)")
endif()

# libglvnd's split libraries (libOpenGL + libEGL / libGLX) rather than the legacy libGL.
set(OpenGL_GL_PREFERENCE GLVND)
find_package(OpenGL QUIET COMPONENTS OpenGL EGL)
find_package(glfw3 3.3 QUIET CONFIG)
find_package(PkgConfig QUIET)
if(PkgConfig_FOUND)
  # Debian's libimgui-dev: a static library holding the GLFW and OpenGL3 back ends, no CMake config.
  pkg_check_modules(IMGUI QUIET IMPORTED_TARGET imgui)
endif()
set(_missing "")
if(NOT OpenGL_OpenGL_FOUND)
  list(APPEND _missing "OpenGL (libgl-dev)")
endif()
if(NOT OpenGL_EGL_FOUND)
  list(APPEND _missing "EGL (libegl-dev)")
endif()
if(NOT glfw3_FOUND)
  list(APPEND _missing "GLFW (libglfw3-dev)")
endif()
if(NOT IMGUI_FOUND)
  list(APPEND _missing "Dear ImGui (libimgui-dev, pkg-config imgui)")
endif()
if(_missing)
  set(_viewer_default OFF)
else()
  set(_viewer_default ON)
endif()
option(PBDEFORM_BUILD_VIEWER "Build the OpenGL renderer, `pbdeform render` and pbdeform-viewer" ${_viewer_default})
if(PBDEFORM_BUILD_VIEWER AND _missing)
  message(FATAL_ERROR "PBDEFORM_BUILD_VIEWER needs: ${_missing}")
endif()
if(NOT PBDEFORM_BUILD_VIEWER)
  message(STATUS "pbdeform: renderer and viewer off (missing: ${_missing}); `pbdeform plot` still builds")
endif()

add_library(pbdeform_image STATIC image.cpp)
target_include_directories(pbdeform_image SYSTEM PUBLIC ${PBDEFORM_STB_INCLUDE_DIR})
target_compile_options(pbdeform_image PRIVATE ${PBDEFORM_WARNINGS})

target_sources(pbdeform_cli PRIVATE ${PROJECT_SOURCE_DIR}/apps/cli/plot_cmd.cpp ${PROJECT_SOURCE_DIR}/apps/cli/render_cmd.cpp)
target_link_libraries(pbdeform_cli PRIVATE pbdeform_image)

if(PBDEFORM_BUILD_VIEWER)
  add_library(pbdeform_render STATIC cage_surface.cpp camera.cpp renderer.cpp offscreen.cpp scene_view.cpp survey.cpp strip.cpp video.cpp)
  target_include_directories(pbdeform_render PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_options(pbdeform_render PRIVATE ${PBDEFORM_WARNINGS})
  target_link_libraries(pbdeform_render
    PUBLIC pbdeform pbdeform_image OpenGL::OpenGL OpenGL::EGL
    PRIVATE nlohmann_json::nlohmann_json)
  target_link_libraries(pbdeform_cli PRIVATE pbdeform_render)
  target_compile_definitions(pbdeform_cli PRIVATE PBDEFORM_HAVE_RENDER=1)
endif()

if(PBDEFORM_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  add_executable(pbdeform_render_tests test_render.cpp)
  target_compile_options(pbdeform_render_tests PRIVATE ${PBDEFORM_WARNINGS})
  target_link_libraries(pbdeform_render_tests PRIVATE pbdeform pbdeform_image GTest::gtest_main nlohmann_json::nlohmann_json)
  target_compile_definitions(pbdeform_render_tests PRIVATE
    PBDEFORM_SOURCE_DIR="${PROJECT_SOURCE_DIR}" PBDEFORM_CLI="$<TARGET_FILE:pbdeform_cli>")
  if(PBDEFORM_BUILD_VIEWER)
    target_link_libraries(pbdeform_render_tests PRIVATE pbdeform_render)
    target_compile_definitions(pbdeform_render_tests PRIVATE PBDEFORM_HAVE_RENDER=1)
  endif()
  add_dependencies(pbdeform_render_tests pbdeform_cli)
  gtest_discover_tests(pbdeform_render_tests TEST_PREFIX "render." DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
endif()
