// pbdeform render: runs a scene and writes PNG frames drawn offscreen with the viewer's
// renderer, a strip of four moments and, with --mp4, a video. The run is surveyed first
// (stepped once without drawing), so the camera can keep every body in view over the whole
// run and the strip knows the frame of largest deformation before it is drawn. Compiled with
// the renderer only when PBDEFORM_HAVE_RENDER is defined (the viewer option), so the command
// never needs OpenGL to build.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "commands.h"
#include "options.h"

#ifdef PBDEFORM_HAVE_RENDER
#include <nlohmann/json.hpp>

#include "../render/image.h"
#include "../render/offscreen.h"
#include "../render/renderer.h"
#include "../render/scene_view.h"
#include "../render/strip.h"
#include "../render/survey.h"
#include "../render/video.h"
#endif

namespace pbdeform::cli {

const char* const kRenderUsage =
    "       pbdeform render SCENE.json --out DIR [--width W] [--height H] [--every K] [--duration S]\n"
    "                       [--mp4 [FILE.mp4]] [--slow F] [--strip FILE.png] [--camera EX,EY,EZ,TX,TY,TZ] [--fov DEG]\n"
    "                       [--follow BODY] [--view auto|contact|fixed] [--dots] [--colour auto|strain|plain] [--quiet]\n";

const char* const kRenderAbout = "run a scene and draw it offscreen: PNG frames, a strip of four moments, a video";

#ifndef PBDEFORM_HAVE_RENDER

int cmd_render(int, char**) {
    std::cerr << "pbdeform: render: this pbdeform was built without rendering (configure with "
                 "-DPBDEFORM_BUILD_VIEWER=ON; needs libegl-dev, libgl-dev, libglfw3-dev, libimgui-dev)\n";
    return 2;
}

#else

namespace fs = std::filesystem;

namespace {

int bad(const std::string& what) {
    std::cerr << "pbdeform: render: " << what << "\nusage:\n" << kRenderUsage;
    return 2;
}

fs::path frame_path(const fs::path& dir, long frame) {
    char name[32];
    std::snprintf(name, sizeof name, "%05ld.png", frame);
    return dir / name;
}

// A previous render's frames (NNNNN.png), so a rerun into the same folder leaves only its own.
void remove_old_frames(const fs::path& dir) {
    std::error_code ec;
    for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
        const std::string name = it->path().filename().string();
        if (name.size() > 4 && name.ends_with(".png") && name.find_first_not_of("0123456789") == name.size() - 4) {
            std::error_code rec;
            fs::remove(it->path(), rec);
        }
    }
}

}  // namespace

int cmd_render(int argc, char** argv) {
    std::string scene_file, out_text, strip, width_text, height_text, every_text, duration_text, mp4, camera_text, fov_text,
        follow, slow_text, view_text = "auto", colour_text = "auto";
    bool quiet = false, dots = false, debug_draw = false;
    // --mp4 takes a file only when the next word names one (ends in .mp4): `--mp4 SCENE` stays a flag.
    const std::string default_mp4 = "\x01render.mp4";
    std::vector<std::string> words(argv, argv + argc);
    for (std::size_t i = 2; i < words.size(); ++i)
        if (words[i] == "--mp4" && !(i + 1 < words.size() && words[i + 1].ends_with(".mp4"))) words[i] = "--mp4=" + default_mp4;
    std::vector<char*> args;
    for (auto& w : words) args.push_back(w.data());

    CLI::App app{kRenderAbout, "pbdeform render"};
    app.add_option("scene", scene_file, "the scene file (JSON)")->type_name("SCENE.json");
    app.add_option("--out", out_text, "output folder: frames/NNNNN.png, render.json (required)")->type_name("DIR");
    app.add_option("--width", width_text, "image width, 16 to 8192 (default 1280)")->type_name("W");
    app.add_option("--height", height_text, "image height, 16 to 8192 (default 720)")->type_name("H");
    app.add_option("--every", every_text, "draw every K-th frame (default 4), and the last")->type_name("K");
    app.add_option("--duration", duration_text, "simulated seconds, instead of the scene's duration")->type_name("S");
    app.add_option("--strip", strip, "also write four frames side by side: before the first contact, the largest "
                                     "deformation, 0.3 s after it, the end")->type_name("FILE.png");
    app.add_option("--mp4", mp4, "also write a video of the drawn frames with ffmpeg (default DIR/render.mp4)")
        ->type_name("[FILE.mp4]");
    app.add_option("--slow", slow_text, "the video plays F times slower than real time, 1 to 100 (default 1)")->type_name("F");
    app.add_option("--camera", camera_text, "eye and target, in metres (default: automatic framing)")
        ->type_name("EX,EY,EZ,TX,TY,TZ");
    app.add_option("--fov", fov_text, "vertical field of view in degrees, 1 to 170 (default 45)")->type_name("DEG");
    app.add_option("--follow", follow, "the camera's target follows this body's centre")->type_name("BODY");
    app.add_option("--view", view_text,
                   "auto: every body over the whole run in view, from the side of the first contact (default); "
                   "contact: the touched body, from the side it is touched; fixed: the whole run from +x +z")
        ->type_name("auto|contact|fixed");
    app.add_flag("--dots", dots, "bodies without a render mesh as particles and links, not their cage's surface");
    app.add_option("--colour", colour_text,
                   "auto: cage surfaces tinted by link strain (red stretched, blue compressed); strain: render "
                   "meshes too; plain: none")
        ->type_name("auto|strain|plain");
    app.add_flag("--debug-draw", debug_draw, "World::debug_draw over the scene: links by strain, contacts, collider outlines");
    app.add_flag("--quiet", quiet, "no progress lines");
    for (CLI::Option* o : app.get_options()) o->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
    const NeedsMessages needs = {{"--out", "--out needs a directory"},          {"--strip", "--strip needs a file name"},
                                 {"--width", "--width needs an integer in 16..8192"}, {"--height", "--height needs an integer in 16..8192"},
                                 {"--every", "--every needs an integer >= 1"},  {"--duration", "--duration needs a number of seconds >= 0"},
                                 {"--camera", "--camera needs EX,EY,EZ,TX,TY,TZ (eye and target, m)"},
                                 {"--fov", "--fov needs degrees in 1..170"},    {"--slow", "--slow needs a factor in 1..100"},    {"--follow", "--follow needs a body name"},
                                 {"--view", "--view needs auto, contact or fixed"},
                                 {"--colour", "--colour needs auto, strain or plain"}};
    Extras extras;
    if (auto rc = parse_command(app, int(args.size()), args.data(), needs, bad, extras)) return *rc;
    if (!extras.unknown_options.empty()) return bad("unknown option " + extras.unknown_options.front());
    if (!extras.positionals.empty()) return bad("more than one scene given: " + scene_file + " and " + extras.positionals.front());
    int width = 1280, height = 720, every = 4;
    std::optional<double> duration;
    if (!width_text.empty() && !(parse_number(width_text, width) && width >= 16 && width <= 8192)) return bad(needs.at("--width"));
    if (!height_text.empty() && !(parse_number(height_text, height) && height >= 16 && height <= 8192)) return bad(needs.at("--height"));
    if (!every_text.empty() && !(parse_number(every_text, every) && every >= 1 && every <= 1000000)) return bad(needs.at("--every"));
    if (!duration_text.empty()) {
        double d = 0;
        if (!parse_number(duration_text, d) || !(d >= 0) || !std::isfinite(d)) return bad(needs.at("--duration"));
        duration = d;
    }
    render::CameraRequest request;
    if (!camera_text.empty()) {
        Vec3 eye, target;
        if (!render::parse_eye_target(camera_text, eye, target)) return bad(needs.at("--camera"));
        request.eye = eye, request.target = target;
    }
    if (!fov_text.empty() && !(parse_number(fov_text, request.fov_deg) && request.fov_deg >= 1 && request.fov_deg <= 170))
        return bad(needs.at("--fov"));
    double slow = 1;
    if (!slow_text.empty() && !(parse_number(slow_text, slow) && slow >= 1 && slow <= 100)) return bad(needs.at("--slow"));
    if (view_text == "auto") request.view = render::CameraRequest::View::automatic;
    else if (view_text == "contact") request.view = render::CameraRequest::View::contact;
    else if (view_text == "fixed") request.view = render::CameraRequest::View::fixed;
    else return bad(needs.at("--view"));
    if (colour_text != "auto" && colour_text != "strain" && colour_text != "plain") return bad(needs.at("--colour"));
    if (scene_file.empty()) return bad("no scene given");
    if (out_text.empty()) return bad("render needs --out DIR");

    std::optional<render::SceneView> view;
    try {
        view.emplace(fs::path(scene_file));
    } catch (const std::exception& e) {
        std::cerr << e.what() << '\n';
        return 2;
    }
    World& world = view->world();
    if (!follow.empty()) {
        std::string names;
        for (std::size_t b = 0; b < world.body_count(); ++b) {
            const std::string& name = world.body_settings(world.body_at(b)).name;
            if (name == follow) request.follow = long(b);
            names += (b ? ", " : "") + name;
        }
        if (request.follow < 0) return bad("--follow: no body named '" + follow + "' (the bodies: " + names + ")");
    }
    const fs::path out = out_text, frames_dir = out / "frames";
    const fs::path mp4_file = mp4.empty() || mp4 == default_mp4 ? out / "render.mp4" : fs::path(mp4);
    const bool want_mp4 = app.count("--mp4") > 0;
    std::error_code ec;
    fs::create_directories(frames_dir, ec);
    if (ec) {
        std::cerr << "pbdeform: render: cannot create " << frames_dir.string() << ": " << ec.message() << '\n';
        return 1;
    }
    remove_old_frames(frames_dir);
    std::optional<render::Offscreen> target;
    try {
        target.emplace(width, height);
    } catch (const std::exception& e) {
        std::cerr << "pbdeform: render: " << e.what() << '\n';
        return 1;
    }
    if (!quiet) std::cerr << "pbdeform: render: " << target->description() << '\n';

    const float dt = view->scene().solver.dt;
    const double seconds = duration.value_or(view->scene().duration);
    ProgressLine progress(quiet);
    if (!quiet) std::cerr << "pbdeform: render: surveying the run (stepped once without drawing, to frame it)\n";
    const render::RunSurvey survey = render::survey_run(view->scene(), seconds);
    const long frames = survey.frames;
    const std::vector<render::StripPick> picks = render::pick_strip_frames(survey, dt);
    std::set<long> wanted;
    for (long f = 0; f <= frames; f += every) wanted.insert(f);
    wanted.insert(frames);
    if (!strip.empty())
        for (const auto& p : picks) wanted.insert(p.frame);

    render::VideoWriter video;
    const double fps = 1.0 / (double(dt) * every * slow);
    if (want_mp4) {
        if (auto ffmpeg = render::find_on_path("ffmpeg")) {
            if (!video.open(*ffmpeg, mp4_file, width, height, fps)) {
                std::cerr << "pbdeform: render: --mp4: " << video.error() << '\n';
                return 1;
            }
        } else {
            std::cerr << "pbdeform: render: --mp4: ffmpeg is not on PATH (apt-get install ffmpeg); the PNG frames are in "
                      << frames_dir.string() << "/\n";
        }
    }

    render::Renderer renderer;
    render::DrawOptions options;
    options.debug = debug_draw;
    if (dots) options.surface = false, options.particles = true, options.links = true;
    options.strain_colours = colour_text != "plain";
    options.skin_strain = colour_text == "strain";
    const float aspect = float(width) / float(height);
    std::vector<long> rendered;
    std::vector<double> times;
    for (long f = 0; f <= frames; ++f) {
        if (f > 0) view->step(dt);
        if (!wanted.count(f)) continue;
        const render::Camera camera = render::choose_camera(survey, request, aspect, f);
        target->bind();
        renderer.add_world(world, view->skins(), options);
        renderer.add_broken_links(world, view->broken(), options);
        renderer.add_debug(world, options);
        renderer.render(camera, width, height, options.background);
        const image::Image picture = target->read();
        if (!image::write_png(frame_path(frames_dir, f), picture)) {
            std::cerr << "pbdeform: render: cannot write " << frame_path(frames_dir, f).string() << '\n';
            return 1;
        }
        if (video.is_open() && (f % every == 0 || f == frames) && !video.add(picture)) {
            std::cerr << "pbdeform: render: --mp4: " << video.error() << '\n';
            return 1;
        }
        rendered.push_back(f);
        times.push_back(world.time());
        char line[96];
        std::snprintf(line, sizeof line, "frame %ld / %ld  t = %.2f s", f, frames, world.time());
        progress.show(frames > 0 ? double(f) / double(frames) : 1.0, line, f == frames);
        if (world.find_non_finite()) {
            std::cerr << "\n" << scene_file << ": the state stopped being finite at t = " << world.time() << " s\n";
            return 1;
        }
    }
    if (!quiet) std::cerr << "pbdeform: render: " << rendered.size() << " frames in " << frames_dir.string() << "/\n";

    nlohmann::ordered_json report;
    report["frames"] = rendered;
    report["peak_frame"] = survey.peak_frame();
    report["peak_deformation_m"] = survey.deformation.empty() ? 0.0 : double(survey.deformation[std::size_t(survey.peak_frame())]);
    report["first_contact_frame"] = survey.first_contact;
    const render::Camera first = render::choose_camera(survey, request, aspect, 0);
    const Vec3 eye = first.eye();
    report["camera"] = {{"eye", {eye.x, eye.y, eye.z}},
                        {"target", {first.target.x, first.target.y, first.target.z}},
                        {"fov_deg", double(first.fov_y) * 180.0 / 3.14159265358979},
                        {"follow", request.follow >= 0 ? nlohmann::ordered_json(follow) : nlohmann::ordered_json(nullptr)}};
    if (!strip.empty()) {
        std::vector<render::StripPanel> panels;
        nlohmann::ordered_json picked = nlohmann::ordered_json::array();
        for (const auto& p : picks) {
            char label[64];
            std::snprintf(label, sizeof label, "%s  t = %.2f s", p.label.c_str(), double(p.frame) * double(dt));
            panels.push_back({frame_path(frames_dir, p.frame), label});
            picked.push_back({{"label", p.label}, {"frame", p.frame}, {"t", double(p.frame) * double(dt)}});
        }
        if (!render::write_strip(strip, panels)) {
            std::cerr << "pbdeform: render: cannot write the strip " << strip << '\n';
            return 1;
        }
        report["strip"] = {{"file", strip}, {"panels", picked}};
        if (!quiet) std::cerr << "pbdeform: render: strip " << strip << '\n';
    }
    if (video.is_open()) {
        const std::size_t count = video.frames();
        if (!video.close()) {
            std::cerr << "pbdeform: render: --mp4: " << video.error() << '\n';
            return 1;
        }
        report["video"] = {{"file", mp4_file.string()}, {"frames", count}, {"fps", fps}};
        if (!quiet) std::cerr << "pbdeform: render: " << mp4_file.string() << " (" << count << " frames)\n";
    }
    std::ofstream(out / "render.json") << report.dump(2) << '\n';
    return 0;
}

#endif

}  // namespace pbdeform::cli
