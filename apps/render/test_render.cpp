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
#include <nlohmann/json.hpp>

#include "cage_surface.h"
#include "offscreen.h"
#include "renderer.h"
#include "scene_view.h"
#include "strip.h"
#include "survey.h"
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

// The whole output of a command (stdout and stderr), and its exit status (used by the tests
// that need the renderer).
[[maybe_unused]] std::string output_of(const std::string& cmd, int& status) {
    std::string out;
    FILE* p = popen((cmd + " 2>&1").c_str(), "r");
    if (!p) return out;
    char buf[4096];
    for (std::size_t n; (n = fread(buf, 1, sizeof buf, p)) > 0;) out.append(buf, n);
    const int rc = pclose(p);
    status = WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
    return out;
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


// ---- Cage surfaces ----

TEST(CageSurface, ALatticeGivesItsBoundaryRefinedAndPushedOutByTheRadius) {
    const Cage cage = cage::lattice({0, 0, 0}, {0.4f, 0.2f, 0.3f}, 0.1f);
    const auto surface = render::CageSurface::build(cage, 0.05f);
    ASSERT_TRUE(surface);
    // Boundary faces of a 4 x 2 x 3 block of cells, each refined into four.
    EXPECT_EQ(surface->quad_count(), std::size_t(2 * (4 * 2 + 2 * 3 + 4 * 3)));
    auto s = *surface;
    s.update(cage.positions, {}, {});
    EXPECT_EQ(s.indices().size(), surface->quad_count() * 4 * 6);
    Vec3 lo{1e9f, 1e9f, 1e9f}, hi{-1e9f, -1e9f, -1e9f};
    for (Vec3 p : s.positions()) lo = vmin(lo, p), hi = vmax(hi, p);
    // The faces' middles sit a radius outside the particles; the corners are rounded in.
    EXPECT_NEAR(hi.x, 0.45f, 0.01f);
    EXPECT_NEAR(lo.y, -0.05f, 0.01f);
    for (Vec3 p : s.positions()) EXPECT_LE(length(p - Vec3{0.2f, 0.1f, 0.15f}), length(Vec3{0.25f, 0.15f, 0.2f}) + 1e-3f);
    // Normals point out of the block.
    for (std::size_t i = 0; i < s.positions().size(); ++i)
        EXPECT_GT(dot(s.normals()[i], s.positions()[i] - Vec3{0.2f, 0.1f, 0.15f}), 0.0f);
}

TEST(CageSurface, SheetsChainsAndTears) {
    // A flat sheet (cloth) gives its squares; a chain has no cell and is drawn as dots.
    const Cage sheet = cage::lattice({0, 1, 0}, {0.5f, 1, 0.5f}, 0.1f, 18);
    const auto s = render::CageSurface::build(sheet, 0.05f);
    ASSERT_TRUE(s);
    EXPECT_EQ(s->quad_count(), 25u);
    Cage chain;
    for (int i = 0; i < 5; ++i) chain.positions.push_back({0.1f * float(i), 1, 0});
    for (std::uint32_t i = 0; i + 1 < 5; ++i) chain.links.push_back({i, i + 1});
    EXPECT_FALSE(render::CageSurface::build(chain, 0.01f));
    // A broken link hides the faces along it and uncovers nothing else.
    const Cage cube = cage::lattice({0, 0, 0}, {0.1f, 0.1f, 0.1f}, 0.1f);
    auto one = render::CageSurface::build(cube, 0.0f);
    ASSERT_TRUE(one);
    std::vector<bool> intact(cube.links.size(), true);
    one->update(cube.positions, {}, intact);
    const std::size_t whole = one->indices().size();
    for (std::size_t l = 0; l < cube.links.size(); ++l)
        if (cube.links[l] == Link{0, 1} || cube.links[l] == Link{1, 0}) intact[l] = false;
    one->update(cube.positions, {}, intact);
    EXPECT_EQ(one->indices().size(), whole - 2 * 4 * 6);  // the two faces along that edge
}

TEST(Offscreen, ABodyWithoutSkinIsItsSurfaceTintedByStrain) {
    render::Offscreen target(kW, kH);
    render::Renderer r;
    World world = lattice_world();
    render::DrawOptions o;
    r.add_world(world, {}, o);
    const std::size_t surface_triangles = r.queued_triangles();
    EXPECT_GT(surface_triangles, 1000u);
    r.render(render::Camera{}, kW, kH, o.background);
    // Dots and links instead: no surface triangles (the ground grid's are few).
    o.surface = false, o.particles = o.links = true;
    r.add_world(world, {}, o);
    EXPECT_LT(r.queued_triangles(), 10u);
    r.render(render::Camera{}, kW, kH, o.background);
    // A stretched body is redder than one at rest.
    render::Camera cam;
    cam.frame(render::scene_bounds(world), float(kW) / kH);
    o = {};
    o.grid = false;
    auto redness = [](const image::Image& im) {
        double s = 0;
        for (int y = 0; y < im.height; ++y)
            for (int x = 0; x < im.width; ++x) s += double(im.at(x, y).r) - double(im.at(x, y).b);
        return s;
    };
    const double rest = redness(draw(target, r, world, cam, o));
    const BodyId body = world.body_at(0);
    const std::vector<Vec3> x = world.positions(body);
    for (std::uint32_t i = 0; i < x.size(); ++i) world.set_position(body, i, Vec3{x[i].x * 1.1f, x[i].y * 1.1f, x[i].z * 1.1f});
    EXPECT_GT(redness(draw(target, r, world, cam, o)), rest * 1.05);
}

// ---- The survey, the camera and the strip ----

io::Scene load_example(const std::string& name) {
    io::SceneResult r = io::load_scene(fs::path(PBDEFORM_SOURCE_DIR) / "examples" / name);
    EXPECT_TRUE(r.ok()) << (r.errors.empty() ? "" : r.errors.front());
    return std::move(*r.scene);
}

TEST(Survey, TheImpactPanelIsTheFrameOfLargestDeformation) {
    const io::Scene scene = load_example("impact.json");
    const render::RunSurvey s = render::survey_run(scene, 1.2);
    ASSERT_EQ(s.deformation.size(), std::size_t(s.frames + 1));
    // The ball spawns at 0.5 s and first touches the cube soon after.
    const long spawn = std::lround(0.5 / double(scene.solver.dt));
    EXPECT_GE(s.first_contact, spawn);
    EXPECT_LE(s.first_contact, spawn + 10);
    const long peak = s.peak_frame();
    EXPECT_EQ(s.deformation[std::size_t(peak)], *std::max_element(s.deformation.begin(), s.deformation.end()));
    EXPECT_GE(peak, s.first_contact) << "the largest deformation comes with the hit";
    EXPECT_GT(s.deformation[std::size_t(peak)], 5 * s.deformation[std::size_t(spawn - 5)]);
    const auto picks = render::pick_strip_frames(s, scene.solver.dt);
    ASSERT_EQ(picks.size(), 4u);
    EXPECT_EQ(picks[0].label, "before");
    EXPECT_LT(picks[0].frame, s.first_contact);
    EXPECT_EQ(picks[1].label, "impact");
    EXPECT_EQ(picks[1].frame, peak);
    EXPECT_EQ(picks[3].frame, s.frames);
    // A rigid motion is no deformation; a stretch is.
    const std::vector<Vec3> x0 = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
    const Quat turn = quat_from_axis_angle({0, 1, 0}, 0.7f);
    std::vector<Vec3> x;
    for (Vec3 p : x0) x.push_back(rotate(turn, p) + Vec3{3, 1, 2});
    Quat q;
    EXPECT_LT(render::rigid_fit_residual(x0, x, q), 1e-4f);
    x[1] = x[1] + rotate(turn, Vec3{0.2f, 0, 0});
    EXPECT_GT(render::rigid_fit_residual(x0, x, q), 0.05f);
}

TEST(Survey, TheAutomaticCameraKeepsEveryBodyInViewAllRun) {
    // The slope's slippery block slides off the ramp; the showcase's bodies are shoved.
    for (const char* name : {"slope.json", "showcase.json"}) {
        const io::Scene scene = load_example(name);
        const render::RunSurvey s = render::survey_run(scene, scene.duration);
        for (float aspect : {16.0f / 9.0f, 0.75f})
            for (auto view : {render::CameraRequest::View::automatic, render::CameraRequest::View::fixed}) {
                render::CameraRequest req;
                req.view = view;
                for (long f = 0; f <= s.frames; f += 5) {
                    const render::Camera cam = render::choose_camera(s, req, aspect, f);
                    for (const Aabb& b : s.body_box[std::size_t(f)])
                        for (int k = 0; k < 8; ++k) {
                            const Vec3 c{k & 1 ? b.max.x : b.min.x, k & 2 ? b.max.y : b.min.y, k & 4 ? b.max.z : b.min.z};
                            ASSERT_TRUE(cam.sees(c, aspect)) << name << " frame " << f << " corner " << k;
                        }
                }
            }
        // Following a body keeps it in view and centred.
        render::CameraRequest follow;
        follow.follow = 0;
        for (long f = 0; f <= s.frames; f += 10) {
            const render::Camera cam = render::choose_camera(s, follow, 1.5f, f);
            const Aabb& b = s.body_box[std::size_t(f)][0];
            EXPECT_LT(length(cam.target - (b.min + b.max) * 0.5f), 1e-4f);
            EXPECT_TRUE(cam.sees(b.min, 1.5f) && cam.sees(b.max, 1.5f));
        }
    }
    // The showcase's first contact is on the crate's +z face: the camera looks from +z.
    const render::RunSurvey s = render::survey_run(load_example("showcase.json"), 0.6);
    ASSERT_GE(s.first_contact, 0);
    EXPECT_EQ(s.contact_body, 0u);
    EXPECT_GT(render::choose_camera(s, {}, 1.5f, 0).eye().z, 1.0f);
    // --camera places the eye and the target as given.
    render::CameraRequest given;
    given.eye = Vec3{2, 1, 3}, given.target = Vec3{0, 0.3f, 0}, given.fov_deg = 30;
    const render::Camera cam = render::choose_camera(s, given, 1.5f, 0);
    EXPECT_LT(length(cam.eye() - *given.eye), 1e-4f);
    EXPECT_NEAR(cam.fov_y, 30 * 3.14159265f / 180, 1e-5f);
}

bool have(const char* tool) { return run(std::string("command -v ") + tool + " >/dev/null 2>&1") == 0; }

TEST(RenderCommand, Mp4HoldsEveryDrawnFrame) {
    if (!have("ffmpeg") || !have("ffprobe")) GTEST_SKIP() << "ffmpeg / ffprobe not installed (apt-get install ffmpeg)";
    fs::path dir = temp_dir("mp4");
    // 0.5 s at 60 Hz, every 5th frame and the last: frames 0, 5, ..., 30.
    ASSERT_EQ(run(std::string(PBDEFORM_CLI) + " render " PBDEFORM_SOURCE_DIR "/examples/impact.json --out " + dir.string() +
                  " --width 96 --height 64 --every 5 --duration 0.5 --quiet --mp4 " + (dir / "a.mp4").string()),
              0);
    ASSERT_TRUE(fs::exists(dir / "a.mp4"));
    int status = 0;
    const std::string count = output_of("ffprobe -v error -select_streams v:0 -count_frames -show_entries stream=nb_read_frames "
                                        "-of csv=p=0 " + (dir / "a.mp4").string(), status);
    ASSERT_EQ(status, 0) << count;
    EXPECT_EQ(std::stoi(count), 7) << count;
    const auto report = nlohmann::json::parse(std::ifstream(dir / "render.json"));
    EXPECT_EQ(report["video"]["frames"], 7);
    // --mp4 alone, before the scene: the default file, and the scene is still the scene.
    ASSERT_EQ(run(std::string(PBDEFORM_CLI) + " render --mp4 " PBDEFORM_SOURCE_DIR "/examples/impact.json --out " + dir.string() +
                  " --width 96 --height 64 --every 10 --duration 0.2 --quiet"),
              0);
    EXPECT_TRUE(fs::exists(dir / "render.mp4"));
}

TEST(RenderCommand, StripImpactRerunProgressAndHelp) {
    fs::path dir = temp_dir("strip");
    fs::create_directories(dir / "frames");
    std::ofstream(dir / "frames" / "99999.png") << "stale";
    int status = 0;
    // Not a terminal: plain progress lines, no carriage returns.
    const std::string log = output_of(std::string(PBDEFORM_CLI) + " render " PBDEFORM_SOURCE_DIR "/examples/impact.json --out " +
                                          dir.string() + " --width 128 --height 72 --every 20 --duration 1 --strip " +
                                          (dir / "strip.png").string(), status);
    ASSERT_EQ(status, 0) << log;
    EXPECT_EQ(log.find('\r'), std::string::npos);
    EXPECT_NE(log.find("100%"), std::string::npos) << log;
    EXPECT_FALSE(fs::exists(dir / "frames" / "99999.png")) << "a rerun leaves only its own frames";
    const auto report = nlohmann::json::parse(std::ifstream(dir / "render.json"));
    const auto& panels = report["strip"]["panels"];
    ASSERT_EQ(panels.size(), 4u);
    EXPECT_EQ(panels[1]["label"], "impact");
    EXPECT_EQ(panels[1]["frame"], report["peak_frame"]);
    EXPECT_GE(panels[1]["t"].get<double>(), 0.5) << "the impact is not before the ball arrives";
    // The panel's frame is drawn though it is off the --every grid.
    EXPECT_TRUE(fs::exists(dir / "frames" / fs::path(std::string(5 - std::to_string(panels[1]["frame"].get<long>()).size(), '0') +
                                                     std::to_string(panels[1]["frame"].get<long>()) + ".png")));
    const std::string help = output_of(std::string(PBDEFORM_CLI) + " render --help", status);
    EXPECT_EQ(status, 0);
    for (const char* option : {"--camera", "--fov", "--follow", "--view", "--mp4", "--strip", "--dots"})
        EXPECT_NE(help.find(option), std::string::npos) << option;
    EXPECT_EQ(run(std::string(PBDEFORM_CLI) + " render " PBDEFORM_SOURCE_DIR "/examples/impact.json --out " + dir.string() +
                  " --follow nobody 2>/dev/null"),
              2);
    EXPECT_EQ(run(std::string(PBDEFORM_CLI) + " render " PBDEFORM_SOURCE_DIR "/examples/impact.json --out " + dir.string() +
                  " --camera 1,2,3 2>/dev/null"),
              2);
}

// The showcase's dent shows: between the first and the last frame, seen from the struck
// side, the crate's struck face changes, the scene around it does not.
TEST(RenderCommand, TheShowcaseDentIsVisible) {
    fs::path dir = temp_dir("dent");
    // The crate's +z face (x in [-0.7, -0.2], y in [0, 0.5] at z = 0.25), seen head-on.
    ASSERT_EQ(run(std::string(PBDEFORM_CLI) + " render " PBDEFORM_SOURCE_DIR "/examples/showcase.json --out " + dir.string() +
                  " --width 160 --height 160 --every 1000 --duration 2.5 --quiet --camera -0.45,0.26,1.6,-0.45,0.26,0 --fov 30"
                  " --strip " + (dir / "strip.png").string() + (have("ffmpeg") ? " --mp4" : "")),
              0);
    // What the demo writes: the strip of four panels and the video.
    std::uint32_t w = 0, h = 0;
    ASSERT_TRUE(png_size(dir / "strip.png", w, h));
    EXPECT_EQ(w, 4 * 160u + 3 * 6u);
    if (have("ffmpeg")) {
        EXPECT_GT(fs::file_size(dir / "render.mp4"), 1000u);
    }
    const image::Image first = image::read_png(dir / "frames" / "00000.png"), last = image::read_png(dir / "frames" / "00150.png");
    ASSERT_EQ(first.width, 160);
    ASSERT_EQ(last.width, 160);
    // The face spans about x, y in [-0.25, 0.25] m around the target at 1.6 m: half the view
    // is 1.6 tan 15 deg = 0.43 m, so the face is the middle 58% of the picture.
    auto changed = [&](int x0, int y0, int x1, int y1) {
        long n = 0, all = 0;
        for (int y = y0; y < y1; ++y)
            for (int x = x0; x < x1; ++x, ++all) {
                const image::Rgba p = first.at(x, y), q = last.at(x, y);
                n += std::abs(p.r - q.r) + std::abs(p.g - q.g) + std::abs(p.b - q.b) > 30;
            }
        return double(n) / double(all);
    };
    const double face = changed(45, 45, 115, 115), top_band = changed(0, 0, 160, 20);
    EXPECT_GT(face, 0.05) << "the dent changes the struck face";
    EXPECT_LT(top_band, 0.01) << "the background above the crate stays as it was";
}

#else

TEST(RenderCommand, SaysItWasBuiltWithoutRendering) {
    EXPECT_EQ(run(std::string(PBDEFORM_CLI) + " render " PBDEFORM_SOURCE_DIR "/examples/impact.json --out /tmp/x 2>/dev/null"), 2);
}

#endif

}  // namespace
