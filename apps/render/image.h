// RGBA8 images in memory, PNG in and out, and a small software rasteriser (lines,
// rectangles, text in stb_easy_font's built-in bitmap font). No OpenGL: the plot command
// uses it in every build, the renderer for screenshots and frame strips.
#pragma once

#include <cstdint>
#include <filesystem>
#include <span>
#include <string_view>
#include <vector>

namespace pbdeform::image {

struct Rgba {
    std::uint8_t r = 0, g = 0, b = 0, a = 255;
};

// Rows top to bottom, 4 bytes per pixel.
struct Image {
    int width = 0, height = 0;
    std::vector<std::uint8_t> rgba;

    Image() = default;
    Image(int w, int h, Rgba fill = {255, 255, 255, 255});
    Rgba at(int x, int y) const;
    void set(int x, int y, Rgba c);  // ignores pixels outside
    // Alpha-blends c over the pixel (coverage in [0, 1] scales c.a).
    void blend(int x, int y, Rgba c, float coverage = 1.0f);
};

// Writes a PNG; false (and nothing half-written left behind) when the file cannot be written.
bool write_png(const std::filesystem::path& path, const Image& img);
// Reads any PNG (converted to RGBA); an empty image when it cannot.
Image read_png(const std::filesystem::path& path);

// OpenGL reads rows bottom to top.
void flip_rows(Image& img);

void fill_rect(Image& img, int x0, int y0, int x1, int y1, Rgba c);  // [x0, x1) x [y0, y1)
// Anti-aliased line of the given width (px), coordinates in pixels (centres at +0.5).
void draw_line(Image& img, float x0, float y0, float x1, float y1, Rgba c, float width = 1.0f);
// Text with its top-left corner at (x, y), each font pixel drawn as scale x scale pixels.
void draw_text(Image& img, int x, int y, std::string_view text, Rgba c, int scale = 2);
int text_width(std::string_view text, int scale = 2);
int text_height(int scale = 2);

// Box-filtered to 1/factor of the size in each direction.
Image downsample(const Image& img, int factor);

// Images side by side, top-aligned, separated by gap pixels of the background colour.
Image hconcat(std::span<const Image> images, int gap, Rgba background);

}  // namespace pbdeform::image
