// The pbdeform command: run and validate scene files (../shared/scene-format.md).
#include <algorithm>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "pbdeform/export.h"
#include "pbdeform/scene.h"
#include "pbdeform/version.h"
#include "pbdeform/world.h"

namespace fs = std::filesystem;
using json = nlohmann::ordered_json;
using namespace pbdeform;

namespace {

constexpr int kBadInput = 2;
constexpr int kRunFailure = 1;

const char* kUsage =
    "usage: pbdeform run SCENE.json --out DIR [--duration S] [--threads N] [--obj-every K] [--quiet]\n"
    "       pbdeform validate SCENE.json\n"
    "       pbdeform --version\n";

int usage_error(const std::string& what) {
    std::cerr << "pbdeform: " << what << "\n" << kUsage;
    return kBadInput;
}

// A float as a JSON number that prints as its shortest round-tripping decimal.
json num(float v) {
    if (!std::isfinite(v)) return nullptr;
    return std::strtod(io::format_float(v).c_str(), nullptr);
}
json vec(Vec3 v) { return json::array({num(v.x), num(v.y), num(v.z)}); }

struct RunArgs {
    std::string scene;
    std::string out;
    std::optional<double> duration;
    std::optional<int> threads;
    int obj_every = 0;
    bool quiet = false;
};

template <class T>
bool parse_value(const std::string& s, T& out) {
    auto r = std::from_chars(s.data(), s.data() + s.size(), out);
    return r.ec == std::errc() && r.ptr == s.data() + s.size();
}

std::optional<int> parse_run_args(int argc, char** argv, RunArgs& a) {
    for (int i = 2; i < argc; ++i) {
        std::string k = argv[i];
        auto value = [&](const char* name) -> std::optional<std::string> {
            if (i + 1 >= argc) return std::nullopt;
            (void)name;
            return std::string(argv[++i]);
        };
        if (k == "--out") {
            auto v = value("--out");
            if (!v) return usage_error("--out needs a directory");
            a.out = *v;
        } else if (k == "--duration") {
            auto v = value("--duration");
            double d;
            if (!v || !parse_value(*v, d) || !(d >= 0) || !std::isfinite(d)) return usage_error("--duration needs a number of seconds >= 0");
            a.duration = d;
        } else if (k == "--threads") {
            auto v = value("--threads");
            int n;
            if (!v || !parse_value(*v, n) || n < 0) return usage_error("--threads needs an integer >= 0 (0: all cores)");
            a.threads = n;
        } else if (k == "--obj-every") {
            auto v = value("--obj-every");
            int n;
            if (!v || !parse_value(*v, n) || n < 1) return usage_error("--obj-every needs an integer >= 1");
            a.obj_every = n;
        } else if (k == "--quiet") {
            a.quiet = true;
        } else if (!k.empty() && k[0] == '-') {
            return usage_error("unknown option " + k);
        } else if (a.scene.empty()) {
            a.scene = k;
        } else {
            return usage_error("more than one scene given: " + a.scene + " and " + k);
        }
    }
    if (a.scene.empty()) return usage_error("no scene given");
    if (a.out.empty()) return usage_error("run needs --out DIR");
    return std::nullopt;
}

std::optional<io::Scene> load_or_report(const std::string& path) {
    io::SceneResult r = io::load_scene(path);
    for (const auto& e : r.errors) std::cerr << e << '\n';
    if (!r.ok()) return std::nullopt;
    return std::move(*r.scene);
}

// Builds the world; a setting the loader let through but the World refuses is still bad input.
std::optional<World> build(const io::Scene& scene, const std::string& path) {
    try {
        return io::make_world(scene);
    } catch (const std::exception& e) {
        std::cerr << path << ": /: " << e.what() << '\n';
        return std::nullopt;
    }
}

int cmd_validate(int argc, char** argv) {
    if (argc != 3) return usage_error("validate takes one scene file");
    auto scene = load_or_report(argv[2]);
    if (!scene) return kBadInput;
    auto world = build(*scene, argv[2]);
    if (!world) return kBadInput;
    std::cerr << argv[2] << ": valid: " << world->body_count() << " bodies, " << world->particle_count()
              << " particles, " << world->link_count() << " links, " << world->collider_count() << " colliders\n";
    return 0;
}

class Progress {
public:
    Progress(bool quiet, double duration) : quiet_(quiet), duration_(duration) {}
    void update(double sim_t, bool last = false) {
        if (quiet_) return;
        auto now = std::chrono::steady_clock::now();
        if (!last && now - shown_ < std::chrono::milliseconds(200)) return;
        shown_ = now;
        double wall = std::chrono::duration<double>(now - start_).count();
        double frac = duration_ > 0 ? std::min(1.0, sim_t / duration_) : 1.0;
        int bar = int(frac * 30);
        char line[160];
        std::snprintf(line, sizeof line, "\rpbdeform: [%-30s] %3d%%  t = %.2f / %.2f s  %.2fx real time",
                      std::string(std::size_t(bar), '#').c_str(), int(frac * 100), sim_t, duration_,
                      wall > 0 ? sim_t / wall : 0.0);
        std::cerr << line << (last ? "\n" : "") << std::flush;
    }

private:
    bool quiet_;
    double duration_;
    std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now();
    std::chrono::steady_clock::time_point shown_{};
};

bool write_frame_obj(const fs::path& dir, long frame, const World& world) {
    char name[32];
    std::snprintf(name, sizeof name, "%05ld.obj", frame);
    std::ofstream f(dir / name);
    io::write_particles_obj(f, world);
    return bool(f);
}

int cmd_run(int argc, char** argv) {
    RunArgs a;
    if (auto rc = parse_run_args(argc, argv, a)) return *rc;
    auto scene = load_or_report(a.scene);
    if (!scene) return kBadInput;
    auto built = build(*scene, a.scene);
    if (!built) return kBadInput;
    World& world = *built;

    const double duration = a.duration.value_or(scene->duration);
    const float dt = scene->solver.dt;
    const long frames = std::lround(duration / double(dt));
    const int threads = a.threads.value_or(scene->solver.threads);
    std::unique_ptr<TaskExecutor> exec;
    if (threads != 1) {
        exec = make_tbb_executor(threads);
        world.set_executor(exec.get());
    }

    const fs::path out = a.out;
    std::error_code ec;
    fs::create_directories(out, ec);
    if (ec) {
        std::cerr << "pbdeform: cannot create " << out.string() << ": " << ec.message() << '\n';
        return kRunFailure;
    }
    const fs::path frames_dir = out / "frames";
    if (a.obj_every > 0) fs::create_directories(frames_dir, ec);

    std::ofstream stats(out / "stats.csv");
    stats << "t,kinetic_energy,max_penetration,broken_links,max_link_strain,wall_ms\n";
    if (a.obj_every > 0) write_frame_obj(frames_dir, 0, world);

    std::vector<double> wall_ms;
    wall_ms.reserve(std::size_t(std::max(frames, 0L)));
    Progress progress(a.quiet, duration);
    std::optional<NonFinite> bad;
    for (long f = 1; f <= frames; ++f) {
        auto t0 = std::chrono::steady_clock::now();
        world.step(dt);
        double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
        wall_ms.push_back(ms);
        float max_strain = 0;
        for (std::size_t b = 0; b < world.body_count(); ++b)
            for (float s : world.link_strains(world.body_at(b))) max_strain = std::max(max_strain, std::fabs(s));
        stats << io::format_float(float(world.time())) << ',' << world.kinetic_energy() << ','
              << io::format_float(world.max_penetration()) << ",0," << io::format_float(max_strain) << ',' << ms << '\n';
        if (a.obj_every > 0 && f % a.obj_every == 0) write_frame_obj(frames_dir, f, world);
        progress.update(world.time());
        if ((bad = world.find_non_finite())) break;
    }
    progress.update(world.time(), true);

    json summary;
    summary["frames"] = std::int64_t(wall_ms.size());
    summary["sim_time"] = world.time();
    std::vector<double> sorted = wall_ms;
    std::sort(sorted.begin(), sorted.end());
    summary["wall_ms_per_frame"] = {{"median", sorted.empty() ? 0.0 : sorted[sorted.size() / 2]},
                                    {"max", sorted.empty() ? 0.0 : sorted.back()}};
    summary["particles"] = std::int64_t(world.particle_count());
    summary["links"] = std::int64_t(world.link_count());
    summary["tets"] = 0;
    summary["broken_links"] = 0;
    summary["finite"] = !bad.has_value();
    summary["substeps"] = world.settings().substeps;
    summary["iterations"] = world.settings().iterations;
    summary["threads"] = exec ? exec->workers() : 1;
    json bodies = json::array();
    json final_bodies = json::array();
    for (std::size_t b = 0; b < world.body_count(); ++b) {
        BodyId id = world.body_at(b);
        Aabb box = world.aabb(id);
        bodies.push_back({{"name", world.body_settings(id).name},
                          {"particles", std::int64_t(world.particle_count(id))},
                          {"center_of_mass", vec(world.center_of_mass(id))},
                          {"velocity", vec(world.mean_velocity(id))},
                          {"aabb", {{"min", vec(box.min)}, {"max", vec(box.max)}}}});
        json ps = json::array();
        for (Vec3 p : world.positions(id)) ps.push_back(vec(p));
        final_bodies.push_back({{"name", world.body_settings(id).name}, {"positions", std::move(ps)}});
    }
    summary["bodies"] = std::move(bodies);
    json colliders = json::array();
    for (const auto& c : scene->colliders) {
        json e = {{"type", c.type}};
        if (auto* s = std::get_if<Sphere>(&c.settings.shape)) e["center"] = vec(s->center);
        if (auto* bx = std::get_if<Box>(&c.settings.shape)) e["center"] = vec(bx->center);
        if (auto* cp = std::get_if<Capsule>(&c.settings.shape)) e["center"] = vec((cp->a + cp->b) * 0.5f);
        if (c.type != "plane") e["velocity"] = vec({0, 0, 0});
        colliders.push_back(std::move(e));
    }
    summary["colliders"] = std::move(colliders);
    std::ofstream(out / "summary.json") << summary.dump(2) << '\n';
    std::ofstream(out / "final.json") << json{{"bodies", std::move(final_bodies)}}.dump() << '\n';

    if (bad) {
        std::cerr << a.scene << ": the state stopped being finite: body '" << world.body_settings(bad->body).name
                  << "', particle " << bad->particle << ", at t = " << world.time() << " s\n";
        return kRunFailure;
    }
    if (!a.quiet) {
        std::cerr << "pbdeform: " << wall_ms.size() << " frames, " << world.particle_count() << " particles, "
                  << world.link_count() << " links, median " << sorted[sorted.size() / 2] << " ms/frame; wrote "
                  << out.string() << "/{summary.json,final.json,stats.csv}" << (a.obj_every ? ", frames/" : "") << '\n';
    }
    return 0;
}

}  // namespace

int main(int argc, char** argv) {
    if (argc < 2) return usage_error("no command given");
    std::string cmd = argv[1];
    try {
        if (cmd == "run") return cmd_run(argc, argv);
        if (cmd == "validate") return cmd_validate(argc, argv);
        if (cmd == "--version") {
            std::cout << "pbdeform " << PBDEFORM_VERSION << '\n';
            return 0;
        }
        if (cmd == "--help" || cmd == "-h" || cmd == "help") {
            std::cout << kUsage;
            return 0;
        }
    } catch (const std::exception& e) {
        std::cerr << "pbdeform: " << e.what() << '\n';
        return kRunFailure;
    }
    return usage_error("unknown command " + cmd);
}
