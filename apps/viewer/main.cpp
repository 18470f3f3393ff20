// pbdeform-viewer: a scene, live. Left-drag on a body grabs its nearest particle and
// drags it; left-drag elsewhere orbits, right- or middle-drag pans, the wheel zooms;
// space shoots a ball from the camera toward the cursor; keys pause, step, reset and quit
// (the --help text lists them). The panel plays, pauses, steps,
// resets, slows time, toggles what is drawn, sets substeps and picks another scene.
// GL comes from gl.h (core profile prototypes), not the legacy header GLFW would include.
#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>
#include <imgui.h>
#include <backends/imgui_impl_glfw.h>
#include <backends/imgui_impl_opengl3.h>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "gl.h"
#include "image.h"
#include "renderer.h"
#include "scene_view.h"

namespace fs = std::filesystem;
using namespace pbdeform;

namespace {

const char* kUsage =
    "usage: pbdeform-viewer SCENE.json [--frames N --screenshot FILE.png] [--width W --height H] [--dots] [--keys KEYS]\n"
    "                      [--camera EX,EY,EZ,TX,TY,TZ] [--fov DEG] [--follow BODY]\n"
    "  Opens the scene in a window and plays it.\n"
    "  --frames N            run N frames, then exit (with --screenshot: save the last one first)\n"
    "  --screenshot FILE.png the window's picture after --frames N\n"
    "  --width W, --height H the window's size (default 1280 x 720, at least 64)\n"
    "  --dots                bodies without a render mesh as particles and links, not their cage's surface\n"
    "  --keys KEYS           press these keys, one a frame from the first ('.': none), as if typed\n"
    "  --camera EX,EY,EZ,TX,TY,TZ  the eye and the target, m (default: the scene framed)\n"
    "  --fov DEG             the vertical field of view, 1 to 170 (default 45)\n"
    "  --follow BODY         the camera's target follows this body\n"
    "  -h, --help            this text\n"
    "keys:  P pause / play   N one step (pauses)   R reset   Q or Esc quit   F frame the scene\n"
    "       D surface / dots and links   C strain colours on render meshes too   space shoot a ball\n"
    "mouse: left-drag a body to grab it, elsewhere to orbit; right- or middle-drag pans; the wheel zooms\n";

struct Args {
    std::string scene, screenshot;
    long frames = -1;  // run this many frames, then exit (with --screenshot: save it first)
    int width = 1280, height = 720;
    bool dots = false;
    std::string keys;  // scripted key presses, one a frame
    std::optional<Vec3> eye, target;
    float fov_deg = 45;
    std::string follow;
};

template <class T>
bool parse(const char* s, T& v) {
    const char* end = s + std::char_traits<char>::length(s);
    auto r = std::from_chars(s, end, v);
    return r.ec == std::errc() && r.ptr == end;
}

std::optional<Args> parse_args(int argc, char** argv) {
    Args a;
    for (int i = 1; i < argc; ++i) {
        const std::string k = argv[i];
        const bool more = i + 1 < argc;
        if (k == "--frames" && more && parse(argv[i + 1], a.frames) && a.frames >= 1) {
            ++i;
        } else if (k == "--screenshot" && more) {
            a.screenshot = argv[++i];
        } else if (k == "--width" && more && parse(argv[i + 1], a.width) && a.width >= 64) {
            ++i;
        } else if (k == "--height" && more && parse(argv[i + 1], a.height) && a.height >= 64) {
            ++i;
        } else if (k == "--dots") {
            a.dots = true;
        } else if (k == "--keys" && more) {
            a.keys = argv[++i];
        } else if (k == "--camera" && more) {
            Vec3 eye, target;
            if (!render::parse_eye_target(argv[++i], eye, target)) {
                std::cerr << "pbdeform-viewer: --camera needs EX,EY,EZ,TX,TY,TZ (eye and target, m)\n" << kUsage;
                return std::nullopt;
            }
            a.eye = eye, a.target = target;
        } else if (k == "--fov" && more && parse(argv[i + 1], a.fov_deg) && a.fov_deg >= 1 && a.fov_deg <= 170) {
            ++i;
        } else if (k == "--follow" && more) {
            a.follow = argv[++i];
        } else if (k == "-h" || k == "--help") {
            std::cout << kUsage;
            std::exit(0);
        } else if (!k.empty() && k[0] != '-' && a.scene.empty()) {
            a.scene = k;
        } else {
            std::cerr << "pbdeform-viewer: bad argument " << k << '\n' << kUsage;
            return std::nullopt;
        }
    }
    if (a.scene.empty()) {
        std::cerr << "pbdeform-viewer: no scene given\n" << kUsage;
        return std::nullopt;
    }
    if (!a.screenshot.empty() && a.frames < 0) {
        std::cerr << "pbdeform-viewer: --screenshot needs --frames N\n" << kUsage;
        return std::nullopt;
    }
    return a;
}

// Scene files for the picker: the examples next to the current scene and in the source tree.
std::vector<fs::path> list_scenes(const fs::path& current) {
    std::set<fs::path> found;
    for (const fs::path& dir : {current.parent_path(), fs::path(PBDEFORM_EXAMPLES_DIR)}) {
        std::error_code ec;
        for (const auto& e : fs::directory_iterator(dir.empty() ? fs::path(".") : dir, ec))
            if (e.path().extension() == ".json") found.insert(fs::weakly_canonical(e.path(), ec));
    }
    found.insert(fs::weakly_canonical(current));
    return {found.begin(), found.end()};
}

struct Grab {
    BodyId body;
    std::uint32_t particle = 0;
    float depth = 0;  // along the pick ray, kept while dragging
    Vec3 target;
};

// The particle nearest the ray within a few radii of it, front-most among near ties.
std::optional<Grab> pick(const World& world, const render::Ray& ray) {
    std::optional<Grab> best;
    float best_score = 1e30f;
    for (std::size_t b = 0; b < world.body_count(); ++b) {
        const BodyId id = world.body_at(b);
        const float reach = std::max(3.0f * world.body_settings(id).radius, 0.02f);
        const std::vector<Vec3> x = world.positions(id);
        for (std::uint32_t i = 0; i < x.size(); ++i) {
            const float t = dot(x[i] - ray.origin, ray.dir);
            if (t <= 0) continue;
            const float d = length(x[i] - (ray.origin + ray.dir * t));
            if (d > reach) continue;
            const float score = t + 4.0f * d;  // prefer the front surface over the exact ray
            if (score < best_score) best_score = score, best = Grab{id, i, t, x[i]};
        }
    }
    return best;
}

struct Viewer {
    Args args;
    fs::path scene_file;
    std::unique_ptr<render::SceneView> view;
    std::string load_error;
    std::vector<fs::path> scenes;
    int scene_index = 0;
    render::Camera camera;
    render::DrawOptions options;
    bool playing = true, step_once = false;
    float speed = 1.0f;  // slow motion: simulated seconds per displayed frame / dt
    int substeps = 10, iterations = 1;
    float compliance = 1e-5f, yield = 0;  // the material sliders, applied when moved
    float ball_speed = 12.0f, ball_radius = 0.12f, ball_mass = 3.0f;
    int balls = 0;
    std::optional<Grab> grab;
    bool orbiting = false;
    double step_ms = 0;
    StepTimings timings;
    bool shoot_requested = false;  // set by the key callback, so a short tap is not missed
    long follow = -1;              // the body the camera tracks

    // --camera and --fov when given, else the scene framed; --follow names the body to track.
    void place_camera(float aspect) {
        camera.fov_y = args.fov_deg * 3.14159265f / 180.0f;
        if (args.eye) camera.look_at(*args.eye, *args.target);
        else camera.frame(render::scene_bounds(view->world()), aspect);
        follow = -1;
        for (std::size_t b = 0; b < view->world().body_count(); ++b)
            if (!args.follow.empty() && view->world().body_settings(view->world().body_at(b)).name == args.follow) follow = long(b);
        if (!args.follow.empty() && follow < 0) std::cerr << "pbdeform-viewer: --follow: no body named '" << args.follow << "'\n";
    }

    // The camera's target on the followed body's centre, the view direction and distance kept.
    void track() {
        if (follow >= 0 && std::size_t(follow) < view->world().body_count()) {
            const Aabb b = view->world().aabb(view->world().body_at(std::size_t(follow)));
            camera.target = (b.min + b.max) * 0.5f;
        }
    }

    void reset() {
        view->reset();
        view->world().set_substeps(substeps);
        view->world().set_iterations(iterations);
        grab.reset();
        balls = 0;
    }

    // The keys, as the help text lists them.
    void key(GLFWwindow* window, int k, float aspect) {
        switch (k) {
            case GLFW_KEY_P: playing = !playing; break;
            case GLFW_KEY_N: step_once = true, playing = false; break;
            case GLFW_KEY_R: reset(); break;
            case GLFW_KEY_Q:
            case GLFW_KEY_ESCAPE: glfwSetWindowShouldClose(window, GLFW_TRUE); break;
            case GLFW_KEY_F: camera.frame(render::scene_bounds(view->world()), aspect); break;
            case GLFW_KEY_D:
                options.surface = !options.surface;
                options.particles = options.links = !options.surface;
                break;
            case GLFW_KEY_C: options.skin_strain = !options.skin_strain; break;
            case GLFW_KEY_SPACE: shoot_requested = true; break;
            default: break;
        }
    }

    bool load(const fs::path& file, float aspect) {
        try {
            auto v = std::make_unique<render::SceneView>(file);
            view = std::move(v);
            scene_file = file;
            load_error.clear();
        } catch (const std::exception& e) {
            load_error = e.what();
            return false;
        }
        substeps = view->world().settings().substeps;
        iterations = view->world().settings().iterations;
        place_camera(aspect);
        grab.reset();
        balls = 0;
        scenes = list_scenes(file);
        std::error_code ec;
        const fs::path canon = fs::weakly_canonical(file, ec);
        for (std::size_t i = 0; i < scenes.size(); ++i)
            if (scenes[i] == canon) scene_index = int(i);
        return true;
    }

    void shoot(const render::Ray& ray) {
        ColliderSettings ball;
        ball.shape = Sphere{ray.origin + ray.dir * (2.0f * ball_radius), ball_radius};
        ball.motion = Motion::dynamic;
        ball.mass = ball_mass;
        ball.velocity = ray.dir * ball_speed;
        ball.friction = 0.5f;
        ball.restitution = 0.2f;
        view->world().add_collider(ball);
        ++balls;
    }

    void input(int win_w, int win_h) {
        ImGuiIO& io = ImGui::GetIO();
        const float mx = io.MousePos.x, my = io.MousePos.y;
        const render::Ray ray = camera.ray(mx, my, win_w, win_h);
        if (!io.WantCaptureMouse) {
            if (ImGui::IsMouseClicked(ImGuiMouseButton_Left)) {
                grab = pick(view->world(), ray);
                orbiting = !grab;
            }
            if (io.MouseWheel != 0) camera.zoom(std::pow(0.9f, io.MouseWheel));
            if (ImGui::IsMouseDown(ImGuiMouseButton_Right) || ImGui::IsMouseDown(ImGuiMouseButton_Middle))
                camera.pan(-io.MouseDelta.x / float(win_h), io.MouseDelta.y / float(win_h));
        }
        if (!ImGui::IsMouseDown(ImGuiMouseButton_Left)) {
            grab.reset();
            orbiting = false;
        }
        if (orbiting) camera.orbit(-io.MouseDelta.x * 0.01f, io.MouseDelta.y * 0.01f);
        if (grab) grab->target = ray.origin + ray.dir * grab->depth;

        if (shoot_requested) shoot(ray);
        shoot_requested = false;
    }

    void advance() {
        if (!view || !(playing || step_once)) return;
        step_once = false;
        World& world = view->world();
        const float dt = view->scene().solver.dt * speed;
        const auto t0 = std::chrono::steady_clock::now();
        // Dragging: an attachment constraint (compliance 1e-4 m/N) pulls the grabbed particle
        // toward the cursor inside every substep; the body follows through its links.
        world.clear_attachments();
        if (grab) world.set_attachment(grab->body, grab->particle, grab->target, 1e-4f);
        view->step(dt);
        timings = world.last_step_timings();
        step_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    }

    void panel(float aspect) {
        ImGui::SetNextWindowPos({10, 10}, ImGuiCond_FirstUseEver);
        ImGui::SetNextWindowSize({430, 0}, ImGuiCond_FirstUseEver);
        ImGui::Begin("pbdeform");
        if (!scenes.empty()) {
            std::string current = scenes[std::size_t(scene_index)].filename().string();
            if (ImGui::BeginCombo("scene", current.c_str())) {
                for (std::size_t i = 0; i < scenes.size(); ++i) {
                    const bool selected = int(i) == scene_index;
                    if (ImGui::Selectable(scenes[i].filename().string().c_str(), selected) && !selected)
                        load(scenes[i], aspect);
                }
                ImGui::EndCombo();
            }
        }
        if (!load_error.empty()) ImGui::TextWrapped("cannot load: %s", load_error.c_str());
        if (ImGui::Button(playing ? "pause" : "play")) playing = !playing;
        ImGui::SameLine();
        if (ImGui::Button("step")) step_once = true, playing = false;
        ImGui::SameLine();
        if (ImGui::Button("reset")) reset();
        ImGui::SameLine();
        if (ImGui::Button("frame")) camera.frame(render::scene_bounds(view->world()), aspect);
        ImGui::SliderFloat("speed", &speed, 0.05f, 1.0f, "%.2fx");
        if (ImGui::SliderInt("substeps", &substeps, 1, 100)) view->world().set_substeps(substeps);
        if (ImGui::SliderInt("iterations", &iterations, 1, 10)) view->world().set_iterations(iterations);
        if (ImGui::CollapsingHeader("material (all bodies)")) {
            // Applied to every body's links from now on; reset restores the scene's values.
            if (ImGui::SliderFloat("link compliance", &compliance, 1e-8f, 1e-2f, "%.1e", ImGuiSliderFlags_Logarithmic))
                for (std::size_t b = 0; b < view->world().body_count(); ++b)
                    view->world().set_link_compliance(view->world().body_at(b), compliance);
            if (ImGui::SliderFloat("link yield (0: elastic)", &yield, 0.0f, 0.2f, "%.3f"))
                for (std::size_t b = 0; b < view->world().body_count(); ++b)
                    view->world().set_link_yield(view->world().body_at(b), yield);
        }

        if (ImGui::CollapsingHeader("draw", ImGuiTreeNodeFlags_DefaultOpen)) {
            ImGui::Checkbox("skins", &options.skins);
            ImGui::SameLine();
            ImGui::Checkbox("surface", &options.surface);
            ImGui::SameLine();
            ImGui::Checkbox("particles", &options.particles);
            ImGui::SameLine();
            ImGui::Checkbox("links", &options.links);
            ImGui::Checkbox("links by strain", &options.strain_colours);
            ImGui::SameLine();
            ImGui::Checkbox("links over skin", &options.links_over_skin);
            ImGui::Checkbox("strain on skins", &options.skin_strain);
            ImGui::Checkbox("broken links", &options.broken_links);
            ImGui::SameLine();
            ImGui::Checkbox("contacts", &options.contacts);
            ImGui::Checkbox("debug draw (World::debug_draw)", &options.debug);
            ImGui::SameLine();
            ImGui::Checkbox("colliders", &options.colliders);
            ImGui::SameLine();
            ImGui::Checkbox("grid", &options.grid);
            ImGui::SliderFloat("full-colour strain", &options.strain_full, 0.005f, 0.5f, "%.3f",
                               ImGuiSliderFlags_Logarithmic);
            ImGui::SliderFloat("particle size", &options.particle_scale, 0.1f, 1.0f);
        }
        if (ImGui::CollapsingHeader("ball (space)", ImGuiTreeNodeFlags_DefaultOpen)) {
            ImGui::SliderFloat("speed m/s", &ball_speed, 1.0f, 50.0f);
            ImGui::SliderFloat("radius m", &ball_radius, 0.02f, 0.5f);
            ImGui::SliderFloat("mass kg", &ball_mass, 0.1f, 50.0f, "%.1f", ImGuiSliderFlags_Logarithmic);
            ImGui::Text("%d shot (reset removes them)", balls);
        }
        if (ImGui::CollapsingHeader("stats", ImGuiTreeNodeFlags_DefaultOpen)) {
            const World& w = view->world();
            const StepTimings& t = timings;
            float strain = 0;
            for (std::size_t b = 0; b < w.body_count(); ++b)
                for (float s : w.link_strains(w.body_at(b))) strain = std::max(strain, std::fabs(s));
            ImGui::Text("%.0f fps   step %.2f ms", double(ImGui::GetIO().Framerate), step_ms);
            ImGui::Text("solver: constraints %.2f  collision %.2f  integrate %.2f ms", t.constraints_ms,
                        t.collision_ms, t.integrate_ms);
            ImGui::Text("t = %.3f s", w.time());
            ImGui::Text("%zu bodies  %zu particles  %zu links  %zu colliders", w.body_count(), w.particle_count(),
                        w.link_count(), w.collider_count());
            ImGui::Text("kinetic %.4g J  max strain %.4f  penetration %.4f m", w.kinetic_energy(), double(strain),
                        double(w.max_penetration()));
            if (grab) ImGui::Text("dragging particle %u", grab->particle);
        }
        ImGui::TextDisabled("left: grab / orbit  right: pan  wheel: zoom");
        ImGui::TextDisabled("P pause  N step  R reset  Q quit  F frame  D dots  C strain  space ball");
        ImGui::End();
    }
};

}  // namespace

int main(int argc, char** argv) {
    auto parsed = parse_args(argc, argv);
    if (!parsed) return 2;
    Viewer v;
    v.args = *parsed;
    if (v.args.dots) v.options.surface = false, v.options.particles = v.options.links = true;

    glfwSetErrorCallback([](int code, const char* what) { std::cerr << "pbdeform-viewer: GLFW " << code << ": " << what << '\n'; });
    if (!glfwInit()) {
        std::cerr << "pbdeform-viewer: cannot start GLFW (no display? try xvfb-run -a)\n";
        return 1;
    }
    glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 3);
    glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 3);
    glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
    glfwWindowHint(GLFW_OPENGL_FORWARD_COMPAT, GLFW_TRUE);
    glfwWindowHint(GLFW_SAMPLES, 4);
    GLFWwindow* window = glfwCreateWindow(v.args.width, v.args.height, "pbdeform", nullptr, nullptr);
    if (!window) {
        // Some X servers (Xvfb among them) offer no multisampled visuals.
        glfwWindowHint(GLFW_SAMPLES, 0);
        window = glfwCreateWindow(v.args.width, v.args.height, "pbdeform", nullptr, nullptr);
    }
    if (!window) {
        std::cerr << "pbdeform-viewer: cannot open an OpenGL 3.3 core window\n";
        glfwTerminate();
        return 1;
    }
    glfwMakeContextCurrent(window);
    // A timed run goes as fast as it can; interactive use follows the display.
    glfwSwapInterval(v.args.frames > 0 ? 0 : 1);

    // Installed before imgui's, which chains to it.
    glfwSetWindowUserPointer(window, &v);
    glfwSetKeyCallback(window, [](GLFWwindow* w, int key, int, int action, int) {
        auto* viewer = static_cast<Viewer*>(glfwGetWindowUserPointer(w));
        if (action != GLFW_PRESS || ImGui::GetIO().WantCaptureKeyboard || !viewer->view) return;
        int ww = 0, wh = 0;
        glfwGetWindowSize(w, &ww, &wh);
        viewer->key(w, key, float(ww) / float(std::max(wh, 1)));
    });

    IMGUI_CHECKVERSION();
    ImGui::CreateContext();
    ImGui::GetIO().IniFilename = nullptr;  // no imgui.ini dropped into the working directory
    ImGui::StyleColorsDark();
    ImGui_ImplGlfw_InitForOpenGL(window, true);
    ImGui_ImplOpenGL3_Init("#version 330 core");

    int rc = 0;
    {
        render::Renderer renderer;
        int win_w = 0, win_h = 0;
        glfwGetWindowSize(window, &win_w, &win_h);
        if (!v.load(v.args.scene, float(win_w) / float(std::max(win_h, 1)))) {
            std::cerr << v.load_error << '\n';
            rc = 2;
        }
        long frame = 1;
        for (; rc == 0 && !glfwWindowShouldClose(window); ++frame) {
            glfwPollEvents();
            glfwGetWindowSize(window, &win_w, &win_h);
            // --keys: one scripted key press a frame ('.' none), as if typed.
            if (std::size_t(frame - 1) < v.args.keys.size() && v.args.keys[std::size_t(frame - 1)] != '.') {
                const char c = v.args.keys[std::size_t(frame - 1)];
                v.key(window, c == ' ' ? GLFW_KEY_SPACE : int(std::toupper(static_cast<unsigned char>(c))), float(win_w) / float(std::max(win_h, 1)));
                if (glfwWindowShouldClose(window)) break;
            }
            int fb_w = 0, fb_h = 0;
            glfwGetFramebufferSize(window, &fb_w, &fb_h);
            const float aspect = float(win_w) / float(std::max(win_h, 1));
            ImGui_ImplOpenGL3_NewFrame();
            ImGui_ImplGlfw_NewFrame();
            ImGui::NewFrame();
            v.input(win_w, win_h);
            v.advance();
            v.track();
            v.panel(aspect);

            renderer.add_world(v.view->world(), v.view->skins(), v.options);
            renderer.add_broken_links(v.view->world(), v.view->broken(), v.options);
            renderer.add_contacts(v.view->world(), v.options);
            renderer.add_debug(v.view->world(), v.options);
            if (v.grab) {
                const Vec3 p = v.view->world().position(v.grab->body, v.grab->particle);
                renderer.line(p, v.grab->target, render::Rgba{250, 200, 0, 255});
                renderer.point(v.grab->target, 0.5f * v.view->world().body_settings(v.grab->body).radius, render::Rgba{250, 200, 0, 255});
            }
            glBindFramebuffer(GL_FRAMEBUFFER, 0);
            renderer.render(v.camera, fb_w, fb_h, v.options.background);
            ImGui::Render();
            ImGui_ImplOpenGL3_RenderDrawData(ImGui::GetDrawData());

            if (v.args.frames > 0 && frame >= v.args.frames) {
                if (!v.args.screenshot.empty()) {
                    glReadBuffer(GL_BACK);
                    if (!image::write_png(v.args.screenshot, render::read_pixels(fb_w, fb_h))) {
                        std::cerr << "pbdeform-viewer: cannot write " << v.args.screenshot << '\n';
                        rc = 1;
                    } else {
                        std::cerr << "pbdeform-viewer: " << frame << " frames, screenshot " << v.args.screenshot << '\n';
                    }
                }
                break;
            }
            glfwSwapBuffers(window);
        }
        if (v.view && rc == 0) std::cerr << "pbdeform-viewer: stopped at frame " << frame << ", t = " << v.view->world().time() << " s\n";
    }
    ImGui_ImplOpenGL3_Shutdown();
    ImGui_ImplGlfw_Shutdown();
    ImGui::DestroyContext();
    glfwDestroyWindow(window);
    glfwTerminate();
    return rc;
}
