// pbdeform render: runs a scene and writes PNG frames drawn offscreen with the viewer's
// renderer. Compiled with the renderer only when PBDEFORM_HAVE_RENDER is defined (the
// viewer option), so the command never needs OpenGL to build.
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include "commands.h"

#ifdef PBDEFORM_HAVE_RENDER
#include <unistd.h>

#include "../render/image.h"
#include "../render/offscreen.h"
#include "../render/renderer.h"
#include "../render/scene_view.h"
#endif

namespace pbdeform::cli {

const char* const kRenderUsage =
    "       pbdeform render SCENE.json --out DIR [--width W] [--height H] [--every K] [--duration S]\n"
    "                       [--mp4] [--strip FILE.png] [--quiet]\n";

#ifndef PBDEFORM_HAVE_RENDER

int cmd_render(int, char**) {
    std::cerr << "pbdeform: render: this pbdeform was built without rendering (configure with "
                 "-DPBDEFORM_BUILD_VIEWER=ON; needs libegl-dev, libgl-dev, libglfw3-dev, libimgui-dev)\n";
    return 2;
}

#else

namespace fs = std::filesystem;

namespace {

struct Args {
    std::string scene, out, strip;
    int width = 1280, height = 720, every = 4;
    std::optional<double> duration;
    bool mp4 = false, quiet = false;
};

template <class T>
bool parse(const char* s, T& v) {
    const char* end = s + std::char_traits<char>::length(s);
    auto r = std::from_chars(s, end, v);
    return r.ec == std::errc() && r.ptr == end;
}

int bad(const std::string& what) {
    std::cerr << "pbdeform: render: " << what << "\nusage:\n" << kRenderUsage;
    return 2;
}

std::optional<int> parse_args(int argc, char** argv, Args& a) {
    for (int i = 2; i < argc; ++i) {
        const std::string k = argv[i];
        const bool has_value = i + 1 < argc;
        auto int_opt = [&](int& v, int lo, int hi) -> bool {
            return has_value && parse(argv[++i], v) && v >= lo && v <= hi;
        };
        if (k == "--out") {
            if (!has_value) return bad("--out needs a directory");
            a.out = argv[++i];
        } else if (k == "--strip") {
            if (!has_value) return bad("--strip needs a file name");
            a.strip = argv[++i];
        } else if (k == "--width") {
            if (!int_opt(a.width, 16, 8192)) return bad("--width needs an integer in 16..8192");
        } else if (k == "--height") {
            if (!int_opt(a.height, 16, 8192)) return bad("--height needs an integer in 16..8192");
        } else if (k == "--every") {
            if (!int_opt(a.every, 1, 1000000)) return bad("--every needs an integer >= 1");
        } else if (k == "--duration") {
            double d = 0;
            if (!has_value || !parse(argv[++i], d) || !(d >= 0) || !std::isfinite(d))
                return bad("--duration needs a number of seconds >= 0");
            a.duration = d;
        } else if (k == "--mp4") {
            a.mp4 = true;
        } else if (k == "--quiet") {
            a.quiet = true;
        } else if (!k.empty() && k[0] == '-') {
            return bad("unknown option " + k);
        } else if (a.scene.empty()) {
            a.scene = k;
        } else {
            return bad("more than one scene given: " + a.scene + " and " + k);
        }
    }
    if (a.scene.empty()) return bad("no scene given");
    if (a.out.empty()) return bad("render needs --out DIR");
    return std::nullopt;
}

std::optional<fs::path> find_on_path(const std::string& name) {
    const char* path = std::getenv("PATH");
    if (!path) return std::nullopt;
    std::string p = path;
    std::size_t start = 0;
    while (start <= p.size()) {
        std::size_t end = p.find(':', start);
        if (end == std::string::npos) end = p.size();
        fs::path candidate = fs::path(p.substr(start, end - start)) / name;
        if (end > start && access(candidate.c_str(), X_OK) == 0) return candidate;
        start = end + 1;
    }
    return std::nullopt;
}

std::string shell_quote(const std::string& s) {
    std::string q = "'";
    for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
    return q + "'";
}

fs::path frame_path(const fs::path& dir, long frame) {
    char name[32];
    std::snprintf(name, sizeof name, "%05ld.png", frame);
    return dir / name;
}

// Four rendered frames around the hit: the frame of the largest link strain is "impact";
// one a quarter second before, and two after (0.3 s later and the last), side by side.
bool write_strip(const fs::path& file, const fs::path& frames_dir, const std::vector<long>& rendered,
                 const std::vector<double>& times, long peak, float dt) {
    if (rendered.empty()) return false;
    auto nearest = [&](double frame) {
        long best = rendered.front();
        for (long r : rendered)
            if (std::fabs(double(r) - frame) < std::fabs(double(best) - frame)) best = r;
        return best;
    };
    const double per_s = 1.0 / double(dt);
    struct Pick {
        long frame;
        const char* label;
    };
    std::vector<Pick> picks = {{nearest(double(peak) - 0.25 * per_s), "before"},
                               {nearest(double(peak)), "impact"},
                               {nearest(double(peak) + 0.3 * per_s), "after"},
                               {rendered.back(), "end"}};
    std::vector<image::Image> panels;
    long last = -1;
    for (const Pick& p : picks) {
        if (p.frame <= last) continue;  // a short run may map two picks to one frame
        last = p.frame;
        image::Image full = image::read_png(frame_path(frames_dir, p.frame));
        if (full.width == 0) return false;
        image::Image im = image::downsample(full, full.width >= 960 ? 2 : 1);
        char label[64];
        const std::size_t k = std::size_t(std::find(rendered.begin(), rendered.end(), p.frame) - rendered.begin());
        std::snprintf(label, sizeof label, "%s  t = %.2f s", p.label, k < times.size() ? times[k] : 0.0);
        image::fill_rect(im, 0, 0, image::text_width(label) + 20, image::text_height() + 16, {255, 255, 255, 200});
        image::draw_text(im, 10, 8, label, {20, 20, 20, 255});
        panels.push_back(std::move(im));
    }
    return image::write_png(file, image::hconcat(panels, 6, {40, 40, 40, 255}));
}

}  // namespace

int cmd_render(int argc, char** argv) {
    Args a;
    if (auto rc = parse_args(argc, argv, a)) return *rc;
    std::optional<render::SceneView> view;
    try {
        view.emplace(fs::path(a.scene));
    } catch (const std::exception& e) {
        std::cerr << e.what() << '\n';
        return 2;
    }
    const fs::path out = a.out, frames_dir = out / "frames";
    std::error_code ec;
    fs::create_directories(frames_dir, ec);
    if (ec) {
        std::cerr << "pbdeform: render: cannot create " << frames_dir.string() << ": " << ec.message() << '\n';
        return 1;
    }
    std::optional<render::Offscreen> target;
    try {
        target.emplace(a.width, a.height);
    } catch (const std::exception& e) {
        std::cerr << "pbdeform: render: " << e.what() << '\n';
        return 1;
    }
    render::Renderer renderer;
    World& world = view->world();
    render::Camera camera;
    const float aspect = float(a.width) / float(a.height);
    camera.frame(render::scene_bounds(world), aspect);
    const render::DrawOptions options;

    const float dt = view->scene().solver.dt;
    const double duration = a.duration.value_or(view->scene().duration);
    const long frames = std::lround(duration / double(dt));
    if (!a.quiet) std::cerr << "pbdeform: render: " << target->description() << '\n';

    std::vector<long> rendered;
    std::vector<double> times;
    long peak_frame = 0;
    float peak_strain = -1;
    for (long f = 0; f <= frames; ++f) {
        if (f > 0) view->step(dt);
        float strain = 0;
        for (std::size_t b = 0; b < world.body_count(); ++b)
            for (float s : world.link_strains(world.body_at(b))) strain = std::max(strain, std::fabs(s));
        if (strain > peak_strain) peak_strain = strain, peak_frame = f;
        if (f % a.every != 0 && f != frames) continue;
        target->bind();
        renderer.add_world(world, view->skins(), options);
        renderer.add_broken_links(world, view->broken(), options);
        renderer.render(camera, a.width, a.height, options.background);
        if (!image::write_png(frame_path(frames_dir, f), target->read())) {
            std::cerr << "pbdeform: render: cannot write " << frame_path(frames_dir, f).string() << '\n';
            return 1;
        }
        rendered.push_back(f);
        times.push_back(world.time());
        if (!a.quiet) std::cerr << "\rpbdeform: render: frame " << f << " / " << frames << std::flush;
        if (auto nf = world.find_non_finite()) {
            std::cerr << "\n" << a.scene << ": the state stopped being finite at t = " << world.time() << " s\n";
            return 1;
        }
    }
    if (!a.quiet)
        std::cerr << "\npbdeform: render: " << rendered.size() << " frames in " << frames_dir.string() << "/\n";

    if (!a.strip.empty()) {
        if (!write_strip(a.strip, frames_dir, rendered, times, peak_frame, dt)) {
            std::cerr << "pbdeform: render: cannot write the strip " << a.strip << '\n';
            return 1;
        }
        if (!a.quiet) std::cerr << "pbdeform: render: strip " << a.strip << '\n';
    }
    if (a.mp4) {
        auto ffmpeg = find_on_path("ffmpeg");
        if (!ffmpeg) {
            std::cerr << "pbdeform: render: --mp4: ffmpeg is not on PATH (apt-get install ffmpeg); the PNG frames are in "
                      << frames_dir.string() << "/\n";
        } else {
            const double fps = 1.0 / (double(dt) * a.every);
            const fs::path mp4 = out / "render.mp4";
            // Frame files are named by simulation frame (gaps of K), hence the glob; the
            // pad keeps yuv420p's even sizes.
            const std::string cmd = shell_quote(ffmpeg->string()) + " -y -loglevel error -framerate " +
                                    std::to_string(fps) + " -pattern_type glob -i " +
                                    shell_quote((frames_dir / "*.png").string()) +
                                    " -vf " + shell_quote("pad=ceil(iw/2)*2:ceil(ih/2)*2") + " -pix_fmt yuv420p " + shell_quote(mp4.string());
            if (std::system(cmd.c_str()) != 0) {
                std::cerr << "pbdeform: render: ffmpeg failed: " << cmd << '\n';
                return 1;
            }
            if (!a.quiet) std::cerr << "pbdeform: render: " << mp4.string() << '\n';
        }
    }
    return 0;
}

#endif

}  // namespace pbdeform::cli
