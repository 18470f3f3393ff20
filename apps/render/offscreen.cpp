#include "offscreen.h"

#include <EGL/egl.h>
#include <EGL/eglext.h>

#include <algorithm>
#include <cstdio>
#include <stdexcept>

#include "gl.h"
#include "renderer.h"

namespace pbdeform::render {

struct Offscreen::Egl {
    EGLDisplay display = EGL_NO_DISPLAY;
    EGLContext context = EGL_NO_CONTEXT;
    EGLSurface surface = EGL_NO_SURFACE;
};

namespace {

[[noreturn]] void fail(const std::string& what) {
    throw std::runtime_error("offscreen rendering: " + what + " (EGL error 0x" + [] {
        char buf[16];
        std::snprintf(buf, sizeof buf, "%x", unsigned(eglGetError()));
        return std::string(buf);
    }() + ")");
}

// Surfaceless first (no window system at all); the default display with a pbuffer where
// an EGL lacks that platform.
EGLDisplay open_display(bool& surfaceless) {
    auto get_platform_display =
        reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(eglGetProcAddress("eglGetPlatformDisplayEXT"));
    const char* client = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
    if (get_platform_display && client && std::string(client).find("EGL_MESA_platform_surfaceless") != std::string::npos) {
        EGLDisplay d = get_platform_display(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
        EGLint major = 0, minor = 0;
        if (d != EGL_NO_DISPLAY && eglInitialize(d, &major, &minor)) {
            surfaceless = true;
            return d;
        }
    }
    surfaceless = false;
    EGLDisplay d = eglGetDisplay(EGL_DEFAULT_DISPLAY);
    EGLint major = 0, minor = 0;
    if (d == EGL_NO_DISPLAY || !eglInitialize(d, &major, &minor))
        fail("no EGL display (install libegl-mesa0 and libgl1-mesa-dri)");
    return d;
}

}  // namespace

Offscreen::Offscreen(int width, int height, int samples)
    : egl_(std::make_unique<Egl>()), width_(width), height_(height), samples_(samples) {
    if (width <= 0 || height <= 0 || width > 16384 || height > 16384)
        throw std::runtime_error("offscreen rendering: size must be 1..16384 pixels");
    bool surfaceless = false;
    egl_->display = open_display(surfaceless);
    const EGLint config_attribs[] = {EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_SURFACE_TYPE, EGL_PBUFFER_BIT,
                                     EGL_RED_SIZE, 8, EGL_GREEN_SIZE, 8, EGL_BLUE_SIZE, 8, EGL_NONE};
    EGLConfig config = nullptr;
    EGLint count = 0;
    if (!eglChooseConfig(egl_->display, config_attribs, &config, 1, &count) || count == 0)
        fail("no EGL config for desktop OpenGL");
    if (!eglBindAPI(EGL_OPENGL_API)) fail("EGL cannot bind desktop OpenGL");
    const EGLint context_attribs[] = {EGL_CONTEXT_MAJOR_VERSION, 3, EGL_CONTEXT_MINOR_VERSION, 3,
                                      EGL_CONTEXT_OPENGL_PROFILE_MASK, EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT, EGL_NONE};
    egl_->context = eglCreateContext(egl_->display, config, EGL_NO_CONTEXT, context_attribs);
    if (egl_->context == EGL_NO_CONTEXT) fail("cannot create an OpenGL 3.3 core context");
    if (!surfaceless) {
        const EGLint pbuffer_attribs[] = {EGL_WIDTH, 1, EGL_HEIGHT, 1, EGL_NONE};
        egl_->surface = eglCreatePbufferSurface(egl_->display, config, pbuffer_attribs);
        if (egl_->surface == EGL_NO_SURFACE) fail("cannot create a pbuffer");
    }
    if (!eglMakeCurrent(egl_->display, egl_->surface, egl_->surface, egl_->context)) fail("cannot make the context current");

    GLint max_samples = 0;
    glGetIntegerv(GL_MAX_SAMPLES, &max_samples);
    samples_ = std::clamp(samples_, 0, int(max_samples));
    glGenFramebuffers(1, &fbo_);
    glGenRenderbuffers(1, &colour_);
    glGenRenderbuffers(1, &depth_);
    glBindFramebuffer(GL_FRAMEBUFFER, fbo_);
    glBindRenderbuffer(GL_RENDERBUFFER, colour_);
    glRenderbufferStorageMultisample(GL_RENDERBUFFER, samples_, GL_RGBA8, width, height);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, colour_);
    glBindRenderbuffer(GL_RENDERBUFFER, depth_);
    glRenderbufferStorageMultisample(GL_RENDERBUFFER, samples_, GL_DEPTH_COMPONENT24, width, height);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, depth_);
    if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE)
        throw std::runtime_error("offscreen rendering: the framebuffer is incomplete");
    // Multisampled pixels cannot be read directly: they are resolved into this one first.
    glGenFramebuffers(1, &resolve_fbo_);
    glGenRenderbuffers(1, &resolve_colour_);
    glBindFramebuffer(GL_FRAMEBUFFER, resolve_fbo_);
    glBindRenderbuffer(GL_RENDERBUFFER, resolve_colour_);
    glRenderbufferStorage(GL_RENDERBUFFER, GL_RGBA8, width, height);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, resolve_colour_);
    if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE)
        throw std::runtime_error("offscreen rendering: the resolve framebuffer is incomplete");
    bind();
}

Offscreen::~Offscreen() {
    glDeleteFramebuffers(1, &fbo_);
    glDeleteFramebuffers(1, &resolve_fbo_);
    glDeleteRenderbuffers(1, &colour_);
    glDeleteRenderbuffers(1, &depth_);
    glDeleteRenderbuffers(1, &resolve_colour_);
    eglMakeCurrent(egl_->display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    if (egl_->surface != EGL_NO_SURFACE) eglDestroySurface(egl_->display, egl_->surface);
    eglDestroyContext(egl_->display, egl_->context);
    eglTerminate(egl_->display);
}

void Offscreen::bind() {
    glBindFramebuffer(GL_FRAMEBUFFER, fbo_);
    glViewport(0, 0, width_, height_);
}

image::Image Offscreen::read() {
    glBindFramebuffer(GL_READ_FRAMEBUFFER, fbo_);
    glBindFramebuffer(GL_DRAW_FRAMEBUFFER, resolve_fbo_);
    glBlitFramebuffer(0, 0, width_, height_, 0, 0, width_, height_, GL_COLOR_BUFFER_BIT, GL_NEAREST);
    glBindFramebuffer(GL_READ_FRAMEBUFFER, resolve_fbo_);
    image::Image img = read_pixels(width_, height_);
    bind();
    return img;
}

std::string Offscreen::description() const {
    auto s = [](GLenum e) {
        const GLubyte* v = glGetString(e);
        return v ? std::string(reinterpret_cast<const char*>(v)) : std::string("?");
    };
    return "OpenGL " + s(GL_VERSION) + ", " + s(GL_RENDERER) + ", " + std::to_string(samples_) + "x MSAA";
}

}  // namespace pbdeform::render
