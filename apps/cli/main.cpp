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
#include <iterator>
#include <optional>
#include <span>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "pbdeform/export.h"
#include "pbdeform/scene.h"
#include "pbdeform/skin.h"
#include "pbdeform/version.h"
#include "pbdeform/world.h"

#include "commands.h"

namespace fs = std::filesystem;
using json = nlohmann::ordered_json;
using namespace pbdeform;

namespace {

constexpr int kBadInput = 2;
constexpr int kRunFailure = 1;

const char* kUsage =
    "usage: pbdeform run SCENE.json --out DIR [--duration S] [--threads N] [--obj-every K] [--gltf FILE] [--quiet]\n"
    "                    [--snapshot-at T FILE] [--restore FILE]\n"
    "         --obj-every K  every K-th frame DIR/frames/NNNNN.obj: skinned meshes, else particles and links\n"
    "         --gltf FILE    a .glb morph-target animation of the skinned meshes (every frame, or\n"
    "                        every K-th with --obj-every K)\n"
    "         --snapshot-at T FILE  saves the complete state at sim time T (to the nearest frame)\n"
    "         --restore FILE        starts from a saved state (the same scene): continuing gives\n"
    "                               the same results, bit for bit, as never having stopped\n"
    "       pbdeform validate SCENE.json\n"
    "       pbdeform render SCENE.json --out DIR [--width W] [--height H] [--every K] [--duration S] [--mp4] [--strip FILE]\n"
    "       pbdeform plot DIR [--out FILE]\n"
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
    std::string gltf;
    bool quiet = false;
    std::optional<double> snapshot_at;
    std::string snapshot_file, restore;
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
        } else if (k == "--gltf") {
            auto v = value("--gltf");
            if (!v || v->empty()) return usage_error("--gltf needs a file name");
            a.gltf = *v;
        } else if (k == "--snapshot-at") {
            auto t = value("--snapshot-at");
            auto f = value("--snapshot-at");
            double d;
            if (!t || !parse_value(*t, d) || !(d >= 0) || !std::isfinite(d) || !f || f->empty())
                return usage_error("--snapshot-at needs a sim time in seconds >= 0 and a file name");
            a.snapshot_at = d;
            a.snapshot_file = *f;
        } else if (k == "--restore") {
            auto v = value("--restore");
            if (!v || v->empty()) return usage_error("--restore needs a snapshot file");
            a.restore = *v;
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

// What cage::from_mesh made for each mesh_cage body.
void report_mesh_cages(const io::Scene& scene) {
    for (std::size_t b = 0; b < scene.bodies.size(); ++b) {
        if (b >= scene.mesh_cages.size() || !scene.mesh_cages[b]) continue;
        const auto& mc = *scene.mesh_cages[b];
        const auto& r = mc.report;
        std::cerr << "pbdeform: body '" << scene.bodies[b].name << "': mesh_cage of " << mc.mesh_file.string() << " at "
                  << mc.spacing << " m: " << r.particles << " particles, " << r.links << " links (" << r.particles
                  << " of " << r.grid_points << " grid points " << r.grid[0] << " x " << r.grid[1] << " x " << r.grid[2]
                  << "; " << r.flipped_faces << " flipped faces turned, " << r.open_edges << " open edges)\n";
    }
    for (std::size_t b = 0; b < scene.bodies.size() && b < scene.materials.size(); ++b)
        if (scene.materials[b]) std::cerr << "pbdeform: " << scene.materials[b]->summary(scene.bodies[b].name) << '\n';
}

// One Skin per body with "skin", bound to the body's rest particles; a mesh that cannot be
// bound is bad input, reported before anything is written.
std::optional<std::vector<std::optional<Skin>>> bind_skins(const io::Scene& scene, const World& world,
                                                           const std::string& path, TaskExecutor* exec) {
    std::vector<std::optional<Skin>> skins(world.body_count());
    for (std::size_t b = 0; b < world.body_count() && b < scene.skins.size(); ++b) {
        if (!scene.skins[b]) continue;
        try {
            skins[b].emplace(scene.skins[b]->mesh, world, world.body_at(b), scene.skins[b]->settings, exec);
        } catch (const std::invalid_argument& e) {
            std::cerr << path << ": /bodies/" << b << "/skin: " << e.what() << '\n';
            return std::nullopt;
        }
    }
    return skins;
}

int cmd_validate(int argc, char** argv) {
    if (argc != 3) return usage_error("validate takes one scene file");
    auto scene = load_or_report(argv[2]);
    if (!scene) return kBadInput;
    auto world = build(*scene, argv[2]);
    if (!world) return kBadInput;
    if (!bind_skins(*scene, *world, argv[2], nullptr)) return kBadInput;
    report_mesh_cages(*scene);
    for (const auto& w : world->material_warnings(scene->solver.dt)) std::cerr << argv[2] << ": warning: " << w << '\n';
    std::cerr << argv[2] << ": valid: " << world->body_count() << " bodies, " << world->particle_count()
              << " particles, " << world->link_count() << " links, " << world->tet_count() << " tets, "
              << world->collider_count() << " colliders\n";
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

// meshes[i]: body i's skinned mesh, or null for its particles and links.
bool write_frame_obj(const fs::path& dir, long frame, const World& world, const std::vector<const Mesh*>& meshes) {
    char name[32];
    std::snprintf(name, sizeof name, "%05ld.obj", frame);
    std::ofstream f(dir / name);
    io::write_frame_obj(f, world, meshes);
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
    // Skins bind to the rest state, so before a restore.
    auto bound = bind_skins(*scene, world, a.scene, exec.get());
    if (!bound) return kBadInput;
    if (!a.restore.empty()) {
        std::ifstream in(a.restore, std::ios::binary);
        std::vector<char> bytes{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
        if (!in && !in.eof()) {
            std::cerr << a.restore << ": cannot read the snapshot\n";
            return kBadInput;
        }
        try {
            world.restore_snapshot(std::as_bytes(std::span<const char>(bytes)));
        } catch (const std::invalid_argument& e) {
            std::cerr << a.restore << ": " << e.what() << " (for " << a.scene << ")\n";
            return kBadInput;
        }
    }
    // Frames are counted from t = 0, so a restored run picks up where the snapshot was taken.
    const long start_frame = std::lround(world.time() / double(dt));
    const long snapshot_frame = a.snapshot_at ? std::lround(*a.snapshot_at / double(dt)) : -1;
    if (a.snapshot_at && (snapshot_frame < start_frame || snapshot_frame > frames)) {
        std::cerr << "pbdeform: --snapshot-at " << *a.snapshot_at << ": expected a time within the run ("
                  << double(start_frame) * double(dt) << " to " << duration << " s)\n";
        return kBadInput;
    }
    auto write_snapshot = [&]() {
        const std::vector<std::byte> snap = world.save_snapshot();
        std::ofstream f(a.snapshot_file, std::ios::binary);
        f.write(reinterpret_cast<const char*>(snap.data()), std::streamsize(snap.size()));
        if (!f) std::cerr << "pbdeform: --snapshot-at: cannot write " << a.snapshot_file << '\n';
        return bool(f);
    };
    std::vector<std::optional<Skin>>& skins = *bound;
    std::vector<const Mesh*> skinned(world.body_count(), nullptr);  // for the OBJ frames
    Mesh gltf_rest;  // the skinned meshes as one, for --gltf
    for (std::size_t b = 0; b < skins.size(); ++b) {
        if (!skins[b]) continue;
        skinned[b] = &skins[b]->mesh();
        const Mesh& m = skins[b]->mesh();
        const auto base = std::uint32_t(gltf_rest.positions.size());
        gltf_rest.name += (gltf_rest.name.empty() ? "" : "+") + world.body_settings(world.body_at(b)).name;
        gltf_rest.positions.insert(gltf_rest.positions.end(), m.positions.begin(), m.positions.end());
        gltf_rest.normals.insert(gltf_rest.normals.end(), m.normals.begin(), m.normals.end());
        for (std::uint32_t i : m.indices) gltf_rest.indices.push_back(base + i);
    }
    // uvs only when every skinned mesh has them, else none (one per vertex or none).
    bool all_uvs = !gltf_rest.positions.empty();
    for (const auto& sk : skins)
        if (sk && sk->mesh().uvs.empty()) all_uvs = false;
    if (all_uvs)
        for (const auto& sk : skins)
            if (sk) gltf_rest.uvs.insert(gltf_rest.uvs.end(), sk->mesh().uvs.begin(), sk->mesh().uvs.end());
    if (!a.gltf.empty() && gltf_rest.positions.empty()) {
        std::cerr << a.scene << ": /bodies: --gltf needs a body with \"skin\", found none\n";
        return kBadInput;
    }
    if (!a.quiet) report_mesh_cages(*scene);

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
    // Frames go out every obj_every-th frame as OBJ, and to the glb every frame or every
    // obj_every-th; skins are updated only for a frame that goes out.
    const long gltf_every = a.obj_every > 0 ? a.obj_every : 1;
    std::vector<std::vector<Vec3>> gltf_frames;
    auto output_frame = [&](long f) {
        const bool obj = a.obj_every > 0 && f % a.obj_every == 0;
        const bool glb = !a.gltf.empty() && f % gltf_every == 0;
        if (!obj && !glb) return;
        for (std::size_t b = 0; b < skins.size(); ++b)
            if (skins[b]) skins[b]->update(world, world.body_at(b), exec.get());
        if (obj) write_frame_obj(frames_dir, f, world, skinned);
        if (glb) {
            std::vector<Vec3>& frame = gltf_frames.emplace_back();
            frame.reserve(gltf_rest.positions.size());
            for (const auto& sk : skins)
                if (sk) frame.insert(frame.end(), sk->positions().begin(), sk->positions().end());
        }
    };
    output_frame(start_frame);
    if (snapshot_frame == start_frame && !write_snapshot()) return kRunFailure;

    std::vector<double> wall_ms;
    wall_ms.reserve(std::size_t(std::max(frames, 0L)));
    Progress progress(a.quiet, duration);
    std::optional<NonFinite> bad;
    for (long f = start_frame + 1; f <= frames; ++f) {
        auto t0 = std::chrono::steady_clock::now();
        world.step(dt);
        double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
        wall_ms.push_back(ms);
        float max_strain = 0;
        for (std::size_t b = 0; b < world.body_count(); ++b)
            for (float s : world.link_strains(world.body_at(b))) max_strain = std::max(max_strain, std::fabs(s));
        stats << io::format_float(float(world.time())) << ',' << world.kinetic_energy() << ','
              << io::format_float(world.max_penetration()) << ',' << world.broken_link_count() << ','
              << io::format_float(max_strain) << ',' << ms << '\n';
        output_frame(f);
        progress.update(world.time());
        if ((bad = world.find_non_finite())) break;
        if (f == snapshot_frame && !write_snapshot()) return kRunFailure;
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
    summary["tets"] = std::int64_t(world.tet_count());
    summary["broken_links"] = std::int64_t(world.broken_link_count());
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
    for (std::size_t i = 0; i < scene->colliders.size(); ++i) {
        const auto& c = scene->colliders[i];
        json e = {{"type", c.type}};
        if (c.type != "plane") {
            ColliderState st = world.collider_state(world.collider_at(i));
            e["center"] = vec(st.position);
            e["velocity"] = vec(st.velocity);
            if (c.settings.motion != Motion::fixed) {
                e["motion"] = c.settings.motion == Motion::dynamic ? "dynamic" : "kinematic";
                e["angular_velocity"] = vec(st.angular_velocity);
                e["active"] = st.active;
            }
        }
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
    if (!a.gltf.empty()) {
        try {
            write_glb(a.gltf, gltf_rest, gltf_frames, float(1.0 / (double(dt) * double(gltf_every))));
        } catch (const MeshError& e) {
            std::cerr << "pbdeform: --gltf: " << e.what() << '\n';
            return kRunFailure;
        }
    }
    if (!a.quiet) {
        std::cerr << "pbdeform: " << wall_ms.size() << " frames, " << world.particle_count() << " particles, "
                  << world.link_count() << " links, median " << sorted[sorted.size() / 2] << " ms/frame; wrote "
                  << out.string() << "/{summary.json,final.json,stats.csv}" << (a.obj_every ? ", frames/" : "")
                  << (a.gltf.empty() ? "" : ", " + a.gltf) << '\n';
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
        if (cmd == "render") return cli::cmd_render(argc, argv);
        if (cmd == "plot") return cli::cmd_plot(argc, argv);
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
