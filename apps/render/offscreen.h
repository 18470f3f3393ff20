// A headless OpenGL 3.3 core context (EGL, Mesa's surfaceless platform, so no X server or
// GPU is needed: llvmpipe renders on the CPU) with a multisampled framebuffer to draw into.
#pragma once

#include <memory>
#include <string>

#include "image.h"

namespace pbdeform::render {

class Offscreen {
public:
    // Throws std::runtime_error saying which EGL/GL step failed.
    Offscreen(int width, int height, int samples = 4);
    ~Offscreen();
    Offscreen(const Offscreen&) = delete;
    Offscreen& operator=(const Offscreen&) = delete;

    int width() const { return width_; }
    int height() const { return height_; }
    // Binds the framebuffer to draw into (the context stays current for the object's life).
    void bind();
    // Resolves the multisampled picture and reads it back.
    image::Image read();
    // "OpenGL 4.5 (Core Profile) Mesa ..., llvmpipe ..." for logs.
    std::string description() const;

private:
    struct Egl;
    std::unique_ptr<Egl> egl_;
    int width_, height_, samples_;
    unsigned fbo_ = 0, colour_ = 0, depth_ = 0, resolve_fbo_ = 0, resolve_colour_ = 0;
};

}  // namespace pbdeform::render
