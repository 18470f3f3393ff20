#include "image.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <system_error>

// Header-only libraries, compiled here with internal linkage so they cannot clash with
// another copy (libimgui links Debian's libstb, which exports the same names).
#define STB_IMAGE_WRITE_IMPLEMENTATION
#define STB_IMAGE_WRITE_STATIC
#include <stb/stb_image_write.h>
#define STB_IMAGE_IMPLEMENTATION
#define STB_IMAGE_STATIC
#define STBI_ONLY_PNG
#include <stb/stb_image.h>
#include <stb/stb_easy_font.h>

namespace pbdeform::image {

Image::Image(int w, int h, Rgba fill) : width(w), height(h), rgba(std::size_t(w) * std::size_t(h) * 4) {
    for (std::size_t i = 0; i < rgba.size(); i += 4) {
        rgba[i] = fill.r;
        rgba[i + 1] = fill.g;
        rgba[i + 2] = fill.b;
        rgba[i + 3] = fill.a;
    }
}

Rgba Image::at(int x, int y) const {
    std::size_t i = (std::size_t(y) * std::size_t(width) + std::size_t(x)) * 4;
    return {rgba[i], rgba[i + 1], rgba[i + 2], rgba[i + 3]};
}

void Image::set(int x, int y, Rgba c) {
    if (x < 0 || y < 0 || x >= width || y >= height) return;
    std::size_t i = (std::size_t(y) * std::size_t(width) + std::size_t(x)) * 4;
    rgba[i] = c.r;
    rgba[i + 1] = c.g;
    rgba[i + 2] = c.b;
    rgba[i + 3] = c.a;
}

void Image::blend(int x, int y, Rgba c, float coverage) {
    if (x < 0 || y < 0 || x >= width || y >= height) return;
    float a = std::clamp(coverage, 0.0f, 1.0f) * float(c.a) / 255.0f;
    std::size_t i = (std::size_t(y) * std::size_t(width) + std::size_t(x)) * 4;
    auto mix = [a](std::uint8_t dst, std::uint8_t src) {
        return std::uint8_t(std::lround(float(dst) + (float(src) - float(dst)) * a));
    };
    rgba[i] = mix(rgba[i], c.r);
    rgba[i + 1] = mix(rgba[i + 1], c.g);
    rgba[i + 2] = mix(rgba[i + 2], c.b);
    rgba[i + 3] = std::max(rgba[i + 3], std::uint8_t(std::lround(a * 255.0f)));
}

bool write_png(const std::filesystem::path& path, const Image& img) {
    if (img.width <= 0 || img.height <= 0) return false;
    // Written beside the target and renamed, so a reader never sees half a file.
    std::filesystem::path tmp = path;
    tmp += ".tmp";
    int ok = stbi_write_png(tmp.string().c_str(), img.width, img.height, 4, img.rgba.data(), img.width * 4);
    std::error_code ec;
    if (!ok) {
        std::filesystem::remove(tmp, ec);
        return false;
    }
    std::filesystem::rename(tmp, path, ec);
    if (ec) std::filesystem::remove(tmp, ec);
    return !ec;
}

Image read_png(const std::filesystem::path& path) {
    int w = 0, h = 0, n = 0;
    unsigned char* data = stbi_load(path.string().c_str(), &w, &h, &n, 4);
    if (!data) return {};
    Image img;
    img.width = w;
    img.height = h;
    img.rgba.assign(data, data + std::size_t(w) * std::size_t(h) * 4);
    stbi_image_free(data);
    return img;
}

void flip_rows(Image& img) {
    const std::size_t row = std::size_t(img.width) * 4;
    for (int y = 0; y < img.height / 2; ++y) {
        auto a = img.rgba.begin() + std::ptrdiff_t(std::size_t(y) * row);
        auto b = img.rgba.begin() + std::ptrdiff_t(std::size_t(img.height - 1 - y) * row);
        std::swap_ranges(a, a + std::ptrdiff_t(row), b);
    }
}

void fill_rect(Image& img, int x0, int y0, int x1, int y1, Rgba c) {
    x0 = std::max(x0, 0);
    y0 = std::max(y0, 0);
    x1 = std::min(x1, img.width);
    y1 = std::min(y1, img.height);
    for (int y = y0; y < y1; ++y)
        for (int x = x0; x < x1; ++x) img.blend(x, y, c);
}

// Coverage from the distance of each pixel centre to the segment: cheap and smooth
// enough for chart lines.
void draw_line(Image& img, float x0, float y0, float x1, float y1, Rgba c, float width) {
    const float half = 0.5f * width;
    const int bx0 = int(std::floor(std::min(x0, x1) - half - 1));
    const int bx1 = int(std::ceil(std::max(x0, x1) + half + 1));
    const int by0 = int(std::floor(std::min(y0, y1) - half - 1));
    const int by1 = int(std::ceil(std::max(y0, y1) + half + 1));
    const float dx = x1 - x0, dy = y1 - y0;
    const float len2 = dx * dx + dy * dy;
    for (int y = std::max(by0, 0); y <= std::min(by1, img.height - 1); ++y) {
        for (int x = std::max(bx0, 0); x <= std::min(bx1, img.width - 1); ++x) {
            const float px = float(x) + 0.5f, py = float(y) + 0.5f;
            float t = len2 > 0 ? ((px - x0) * dx + (py - y0) * dy) / len2 : 0.0f;
            t = std::clamp(t, 0.0f, 1.0f);
            const float ex = px - (x0 + t * dx), ey = py - (y0 + t * dy);
            const float d = std::sqrt(ex * ex + ey * ey);
            const float cover = std::clamp(half + 0.5f - d, 0.0f, 1.0f);
            if (cover > 0) img.blend(x, y, c, cover);
        }
    }
}

namespace {
// stb_easy_font takes a mutable C string.
std::string c_text(std::string_view text) { return std::string(text); }
}  // namespace

void draw_text(Image& img, int x, int y, std::string_view text, Rgba c, int scale) {
    std::string s = c_text(text);
    // 64 bytes per quad; no glyph has more than 16 segments (the documented ~270 bytes per
    // character is an average and truncates strings of heavy glyphs such as "500").
    std::vector<char> buffer(s.size() * 64 * 16 + 64);
    const int quads = stb_easy_font_print(0, 0, s.data(), nullptr, buffer.data(), int(buffer.size()));
    struct Vertex {
        float x, y, z;
        unsigned char colour[4];
    };
    const auto* v = reinterpret_cast<const Vertex*>(buffer.data());
    for (int q = 0; q < quads; ++q) {
        const Vertex* quad = v + 4 * q;
        float qx0 = quad[0].x, qy0 = quad[0].y, qx1 = quad[0].x, qy1 = quad[0].y;
        for (int k = 1; k < 4; ++k) {
            qx0 = std::min(qx0, quad[k].x);
            qy0 = std::min(qy0, quad[k].y);
            qx1 = std::max(qx1, quad[k].x);
            qy1 = std::max(qy1, quad[k].y);
        }
        fill_rect(img, x + int(std::lround(qx0 * float(scale))), y + int(std::lround(qy0 * float(scale))),
                  x + int(std::lround(qx1 * float(scale))), y + int(std::lround(qy1 * float(scale))), c);
    }
}

int text_width(std::string_view text, int scale) {
    std::string s = c_text(text);
    return stb_easy_font_width(s.data()) * scale;
}

// Cap height plus descender of stb_easy_font, without the line gap.
int text_height(int scale) { return 9 * scale; }

Image downsample(const Image& img, int factor) {
    if (factor <= 1) return img;
    const int w = img.width / factor, h = img.height / factor;
    Image out(w, h);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            int sum[4] = {0, 0, 0, 0};
            for (int dy = 0; dy < factor; ++dy)
                for (int dx = 0; dx < factor; ++dx) {
                    Rgba c = img.at(x * factor + dx, y * factor + dy);
                    sum[0] += c.r, sum[1] += c.g, sum[2] += c.b, sum[3] += c.a;
                }
            const int n = factor * factor;
            out.set(x, y, {std::uint8_t(sum[0] / n), std::uint8_t(sum[1] / n), std::uint8_t(sum[2] / n),
                           std::uint8_t(sum[3] / n)});
        }
    return out;
}

Image hconcat(std::span<const Image> images, int gap, Rgba background) {
    int w = 0, h = 0;
    for (const Image& im : images) {
        w += im.width;
        h = std::max(h, im.height);
    }
    if (!images.empty()) w += gap * int(images.size() - 1);
    Image out(w, h, background);
    int x0 = 0;
    for (const Image& im : images) {
        for (int y = 0; y < im.height; ++y)
            std::copy_n(im.rgba.begin() + std::ptrdiff_t(std::size_t(y) * std::size_t(im.width) * 4),
                        std::size_t(im.width) * 4,
                        out.rgba.begin() + std::ptrdiff_t((std::size_t(y) * std::size_t(w) + std::size_t(x0)) * 4));
        x0 += im.width + gap;
    }
    return out;
}

}  // namespace pbdeform::image
