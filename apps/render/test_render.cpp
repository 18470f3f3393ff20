// Pictures: the chart of `pbdeform plot` is a valid PNG; the offscreen renderer draws a
// body, and a dent changes the picture; `pbdeform render` writes frames and a strip.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "image.h"
#include "pbdeform/cage.h"
#include "pbdeform/mesh.h"
#include "pbdeform/world.h"

#ifdef PBDEFORM_HAVE_RENDER
#include "offscreen.h"
#include "renderer.h"
#include "scene_view.h"
#endif

namespace fs = std::filesystem;
using namespace pbdeform;

namespace {

fs::path temp_dir(const std::string& name) {
    fs::path d = fs::temp_directory_path() / ("pbdeform_render_test_" + name);
    fs::remove_all(d);
    fs::create_directories(d);
    return d;
}

int run(const std::string& cmd) {
    int rc = std::system(cmd.c_str());
    return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

// Checks the PNG signature and reads the size from the IHDR chunk that must follow it.
bool png_size(const fs::path& file, std::uint32_t& w, std::uint32_t& h) {
    std::ifstream in(file, std::ios::binary);
    std::array<unsigned char, 24> b{};
    if (!in.read(reinterpret_cast<char*>(b.data()), b.size())) return false;
    const unsigned char sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    for (int i = 0; i < 8; ++i)
        if (b[std::size_t(i)] != sig[i]) return false;
    if (std::string(reinterpret_cast<const char*>(&b[12]), 4) != "IHDR") return false;
    auto be = [&](std::size_t o) {
        return std::uint32_t(b[o]) << 24 | std::uint32_t(b[o + 1]) << 16 | std::uint32_t(b[o + 2]) << 8 | b[o + 3];
    };
    w = be(16);
    h = be(20);
    return true;
}

TEST(Plot, WritesAValidPng) {
    fs::path dir = temp_dir("plot");
    {
        std::ofstream csv(dir / "stats.csv");
        csv << "t,kinetic_energy,max_penetration,broken_links,max_link_strain,wall_ms\n";
        for (int i = 1; i <= 120; ++i) {
            double t = i / 60.0;
            csv << t << ',' << 5.0 * t * t << ",0," << (i > 60 ? 3 : 0) << ',' << 0.01 * i << ",0.5\n";
        }
    }
    ASSERT_EQ(run(std::string(PBDEFORM_CLI) + " plot " + dir.string() + " 2>/dev/null"), 0);
    std::uint32_t w = 0, h = 0;
    ASSERT_TRUE(png_size(dir / "stats.png", w, h));
    EXPECT_EQ(w, 1200u);
    EXPECT_GT(h, 600u);
    EXPECT_GT(fs::file_size(dir / "stats.png"), 5000u);
    // The chart has ink: dark axis and text pixels and coloured curves.
    image::Image img = image::read_png(dir / "stats.png");
    ASSERT_EQ(img.width, 1200);
    int dark = 0;
    for (int y = 0; y < img.height; ++y)
        for (int x = 0; x < img.width; ++x) dark += img.at(x, y).r < 100;
    EXPECT_GT(dark, 2000);
}

TEST(Plot, BadInputIsExitTwo) {
    fs::path dir = temp_dir("plot_bad");
    EXPECT_EQ(run(std::string(PBDEFORM_CLI) + " plot " + (dir / "missing").string() + " 2>/dev/null"), 2);
    std::ofstream(dir / "stats.csv") << "t,kinetic_energy\n0.1,abc\n";
    EXPECT_EQ(run(std::string(PBDEFORM_CLI) + " plot " + dir.string() + " 2>/dev/null"), 2);
    EXPECT_FALSE(fs::exists(dir / "stats.png"));
}

TEST(Image, TextAndLinesDraw) {
    image::Image img(200, 50);
    image::draw_text(img, 5, 5, "t = 1.25 s", {0, 0, 0, 255});
    image::draw_line(img, 0, 40, 199, 40, {255, 0, 0, 255}, 2);
    int ink = 0;
    for (int y = 0; y < 30; ++y)
        for (int x = 0; x < 200; ++x) ink += img.at(x, y).r < 128;
    EXPECT_GT(ink, 50);
    EXPECT_LT(img.at(100, 40).g, 128);
    EXPECT_EQ(image::hconcat(std::vector<image::Image>{img, img}, 4, {}).width, 404);

    // Every glyph whole, the last one too (a short vertex buffer used to cut "500").
    image::Image label(100, 30);
    image::draw_text(label, 0, 0, "500", {0, 0, 0, 255}, 1);
    int right = -1;
    for (int y = 0; y < 30; ++y)
        for (int x = 0; x < 100; ++x)
            if (label.at(x, y).r < 128) right = std::max(right, x);
    EXPECT_GE(right, image::text_width("500", 1) - 3);
}

#ifdef PBDEFORM_HAVE_RENDER

constexpr int kW = 320, kH = 240;

// Fraction of pixels that differ from the background colour by more than a little.
double ink_fraction(const image::Image& img, render::Rgba bg) {
    long n = 0;
    for (int y = 0; y < img.height; ++y)
        for (int x = 0; x < img.width; ++x) {
            render::Rgba c = img.at(x, y);
            n += std::abs(c.r - bg.r) + std::abs(c.g - bg.g) + std::abs(c.b - bg.b) > 24;
        }
    return double(n) / (double(img.width) * img.height);
}

double diff_fraction(const image::Image& a, const image::Image& b) {
    long n = 0;
    for (int y = 0; y < a.height; ++y)
        for (int x = 0; x < a.width; ++x) {
            render::Rgba p = a.at(x, y), q = b.at(x, y);
            n += std::abs(p.r - q.r) + std::abs(p.g - q.g) + std::abs(p.b - q.b) > 24;
        }
    return double(n) / (double(a.width) * a.height);
}

World lattice_world() {
    World world;
    BodySettings b;
    b.name = "cube";
    b.cage = cage::lattice({-0.3f, 0, -0.3f}, {0.3f, 0.6f, 0.3f}, 0.1f);
    b.radius = 0.05f;
    world.add_body(b);
    world.add_collider({Plane{{0, 1, 0}, 0}});
    return world;
}

image::Image draw(render::Offscreen& target, render::Renderer& r, const World& world, const render::Camera& cam,
                  const render::DrawOptions& o, std::span<const Skin* const> skins = {}) {
    target.bind();
    r.add_world(world, skins, o);
    r.render(cam, target.width(), target.height(), o.background);
    return target.read();
}

TEST(Offscreen, DrawsTheBodyAndADentChangesThePicture) {
    render::Offscreen target(kW, kH);
    render::Renderer r;
    World world = lattice_world();
    render::Camera cam;
    cam.frame(render::scene_bounds(world), float(kW) / kH);
    render::DrawOptions o;
    o.grid = false;  // the body alone, so the fraction measures it
    image::Image before = draw(target, r, world, cam, o);
    const double ink = ink_fraction(before, o.background);
    EXPECT_GT(ink, 0.05) << "the body should cover a visible part of the view";
    EXPECT_LT(ink, 0.8) << "the body should not fill the whole view";

    // A dent: the top layer's middle particles pushed down 15 cm.
    const BodyId body = world.body_at(0);
    const std::vector<Vec3> x = world.positions(body);
    int moved = 0;
    for (std::uint32_t i = 0; i < x.size(); ++i)
        if (x[i].y > 0.55f && std::abs(x[i].x) < 0.15f && std::abs(x[i].z) < 0.15f) {
            world.set_position(body, i, x[i] - Vec3{0, 0.15f, 0});
            ++moved;
        }
    ASSERT_GT(moved, 0);
    image::Image after = draw(target, r, world, cam, o);
    EXPECT_GT(diff_fraction(before, after), 0.002) << "a dent must change the picture";
    // Same state, same picture: the renderer is deterministic.
    EXPECT_EQ(diff_fraction(after, draw(target, r, world, cam, o)), 0.0);

    // The ground grid and collider draw too.
    o.grid = true;
    EXPECT_GT(ink_fraction(draw(target, r, world, cam, o), o.background), ink);
}

TEST(Offscreen, StrainColoursLinks) {
    EXPECT_GT(render::strain_colour(0.1f, 0.05f).r, 200);
    EXPECT_GT(render::strain_colour(-0.1f, 0.05f).b, 200);
    render::Rgba rest = render::strain_colour(0, 0.05f);
    EXPECT_EQ(rest.r, rest.b);
}

TEST(Offscreen, SkinnedMeshDrawsAndFollowsTheParticles) {
    render::Offscreen target(kW, kH);
    render::Renderer r;
    World world;
    BodySettings b;
    b.cage = cage::lattice({-0.5f, -0.5f, -0.5f}, {0.5f, 0.5f, 0.5f}, 0.25f);
    b.radius = 0.1f;
    const BodyId body = world.add_body(b);
    Mesh mesh = make_rounded_box({0.5f, 0.5f, 0.5f}, 0.1f, 4);
    Skin skin(mesh, b.cage.positions, world.links(body));
    skin.update(world.positions(body));
    const Skin* skins[] = {&skin};
    render::Camera cam;
    cam.frame(render::scene_bounds(world), float(kW) / kH);
    render::DrawOptions o;
    o.grid = false;
    image::Image before = draw(target, r, world, cam, o, skins);
    EXPECT_GT(ink_fraction(before, o.background), 0.05);
    // The skin replaces particles and links: only the mesh's triangles are queued.
    r.add_world(world, skins, o);
    EXPECT_EQ(r.queued_triangles(), mesh.indices.size() / 3);
    r.render(cam, kW, kH, o.background);

    const std::vector<Vec3> x = world.positions(body);
    for (std::uint32_t i = 0; i < x.size(); ++i)
        if (x[i].y > 0.4f) world.set_position(body, i, x[i] + Vec3{0.3f, 0, 0});
    skin.update(world.positions(body));
    EXPECT_GT(diff_fraction(before, draw(target, r, world, cam, o, skins)), 0.01);
}

TEST(RenderCommand, WritesFramesAndAStrip) {
    fs::path dir = temp_dir("cmd");
    const std::string cmd = std::string(PBDEFORM_CLI) + " render " PBDEFORM_SOURCE_DIR "/examples/impact.json --out " +
                            dir.string() + " --width 160 --height 96 --every 10 --duration 0.5 --quiet --strip " +
                            (dir / "strip.png").string();
    ASSERT_EQ(run(cmd), 0);
    std::uint32_t w = 0, h = 0;
    ASSERT_TRUE(png_size(dir / "frames" / "00000.png", w, h));
    EXPECT_EQ(w, 160u);
    EXPECT_EQ(h, 96u);
    EXPECT_TRUE(fs::exists(dir / "frames" / "00030.png"));
    ASSERT_TRUE(png_size(dir / "strip.png", w, h));
    EXPECT_GT(w, 160u * 2);
    EXPECT_EQ(run(std::string(PBDEFORM_CLI) + " render 2>/dev/null"), 2);
}

#else

TEST(RenderCommand, SaysItWasBuiltWithoutRendering) {
    EXPECT_EQ(run(std::string(PBDEFORM_CLI) + " render " PBDEFORM_SOURCE_DIR "/examples/impact.json --out /tmp/x 2>/dev/null"), 2);
}

#endif

}  // namespace
