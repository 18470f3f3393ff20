// OpenGL 3.3 core entry points. Called directly: libglvnd's libOpenGL exports every core
// function and dispatches to whichever context is current (EGL offscreen, GLX in the
// viewer), so no loader is needed.
#pragma once

#ifndef GL_GLEXT_PROTOTYPES
#define GL_GLEXT_PROTOTYPES 1
#endif
#include <GL/glcorearb.h>
