// The pbdeform command: run and validate scene files (docs/scene-format.md); render and plot live beside it.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <iterator>
#include <limits>
#include <optional>
#include <span>
#include <sstream>
#include <string>
#include <vector>

#include <sys/resource.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include "pbdeform/export.h"
#include "pbdeform/scene.h"
#include "pbdeform/skin.h"
#include "pbdeform/version.h"
#include "pbdeform/world.h"

#include "commands.h"
#include "glb_export.h"
#include "options.h"
#include "run_output.h"

namespace fs = std::filesystem;
using json = nlohmann::ordered_json;
using namespace pbdeform;

namespace {

constexpr int kBadInput = 2;
constexpr int kRunFailure = 1;

// The short form after a bad-usage line; `pbdeform --help` and `pbdeform COMMAND --help` say more.
const char* kUsage =
    "usage: pbdeform run SCENE.json --out DIR [--duration S] [--threads N] [--obj-every K] [--gltf FILE] [--quiet]\n"
    "                    [--snapshot-at T FILE] [--restore FILE] [--allow-outside PATH]...\n"
    "       pbdeform validate SCENE.json [--allow-outside PATH]...\n"
    "       pbdeform render SCENE.json --out DIR [--width W] [--height H] [--every K] [--duration S] [--mp4 [FILE.mp4]]\n"
    "                       [--strip FILE.png] [--camera EX,EY,EZ,TX,TY,TZ] [--fov DEG] [--follow BODY] [--view V] [--dots]\n"
    "       pbdeform plot DIR [--out FILE]\n"
    "       pbdeform --version | --help | COMMAND --help\n";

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
    std::vector<std::string> allow_outside;
};

// The longest run, as the scene's own "duration" (scene-format.md), and the most frames.
constexpr double kMaxDuration = 1e6;
constexpr double kMaxFrames = 1e8;

const char* const kRunAbout = "simulate a scene and write summary.json, final.json, stats.csv (and frames, a .glb, a snapshot)";
const char* const kValidateAbout = "check a scene without running it: load it, build the world, bind the skins, report coverage";

std::optional<int> parse_run_args(int argc, char** argv, RunArgs& a) {
    std::string duration, threads, obj_every;
    std::vector<std::string> snapshot;
    CLI::App app{kRunAbout, "pbdeform run"};
    app.add_option("scene", a.scene, "the scene file (JSON)")->type_name("SCENE.json");
    app.add_option("--out", a.out, "the output folder (required); a rerun into it replaces the previous run's files and frames")
        ->type_name("DIR");
    app.add_option("--duration", duration, "the simulated end time in s, 0 to 1e6, instead of the scene's")->type_name("S");
    app.add_option("--threads", threads, "worker threads (0: all cores), instead of solver.threads; results are the same for any")
        ->type_name("N");
    app.add_option("--obj-every", obj_every, "every K-th frame as DIR/frames/NNNNN.obj: skinned meshes, else particles and links")
        ->type_name("K");
    app.add_option("--gltf", a.gltf, "a .glb morph-target animation of the skinned meshes (every frame, or every K-th with "
                                     "--obj-every K), quantised and sparse")
        ->type_name("FILE");
    app.add_option("--snapshot-at", snapshot, "save the complete state at sim time T (to the nearest frame)")
        ->type_name("T FILE")
        ->expected(2);
    app.add_option("--restore", a.restore, "start from a saved state of the same scene: continuing gives the same results, "
                                           "bit for bit, as never having stopped")
        ->type_name("FILE");
    app.add_option("--allow-outside", a.allow_outside, "mesh files (and their glTF buffers) may come from PATH too, not only "
                                                       "from the scene file's folder and below; may be repeated")
        ->type_name("PATH");
    app.add_flag("--quiet", a.quiet, "no progress and no report lines");
    app.footer("Outputs appear whole or not at all (written to temporary names, then renamed; summary.json last).\n"
               "SIGINT / SIGTERM stop at the end of a frame: the outputs of the frames done are written,\n"
               "summary \"interrupted\": true, exit 130 / 143. Progress is a bar on a terminal, plain lines otherwise.\n"
               "Exit status: 0 done, 1 a failure while running, 2 bad input (nothing written).");
    for (CLI::Option* o : app.get_options())
        if (o->get_name() != "--allow-outside" && o->get_name() != "--snapshot-at")
            o->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
    const cli::NeedsMessages needs = {{"--out", "--out needs a directory"},
                                      {"--duration", "--duration needs a number of seconds in [0, 1e6]"},
                                      {"--threads", "--threads needs an integer >= 0 (0: all cores)"},
                                      {"--obj-every", "--obj-every needs an integer >= 1"},
                                      {"--gltf", "--gltf needs a file name"},
                                      {"--snapshot-at", "--snapshot-at needs a sim time in seconds >= 0 and a file name"},
                                      {"--restore", "--restore needs a snapshot file"},
                                      {"--allow-outside", "--allow-outside needs a folder or file"}};
    cli::Extras extras;
    if (auto rc = cli::parse_command(app, argc, argv, needs, usage_error, extras)) return rc;
    if (!extras.unknown_options.empty()) return usage_error("unknown option " + cli::printable(extras.unknown_options.front()));
    if (!extras.positionals.empty())
        return usage_error("more than one scene given: " + cli::printable(a.scene) + " and " + cli::printable(extras.positionals.front()));
    if (app.count("--duration")) {
        double d;
        if (!cli::parse_number(duration, d) || !(d >= 0) || !(d <= kMaxDuration)) return usage_error(needs.at("--duration"));
        a.duration = d;
    }
    if (app.count("--threads")) {
        int n;
        if (!cli::parse_number(threads, n) || n < 0) return usage_error(needs.at("--threads"));
        a.threads = n;
    }
    if (app.count("--obj-every") && !(cli::parse_number(obj_every, a.obj_every) && a.obj_every >= 1)) return usage_error(needs.at("--obj-every"));
    if (app.count("--gltf") && a.gltf.empty()) return usage_error(needs.at("--gltf"));
    if (app.count("--snapshot-at")) {
        // Given more than once, the last pair counts.
        double d;
        if (snapshot.size() < 2) return usage_error(needs.at("--snapshot-at"));
        const std::string& t = snapshot[snapshot.size() - 2];
        const std::string& f = snapshot.back();
        if (!cli::parse_number(t, d) || !(d >= 0) || !std::isfinite(d) || f.empty()) return usage_error(needs.at("--snapshot-at"));
        a.snapshot_at = d;
        a.snapshot_file = f;
    }
    if (app.count("--restore") && a.restore.empty()) return usage_error(needs.at("--restore"));
    for (const auto& p : a.allow_outside)
        if (p.empty()) return usage_error(needs.at("--allow-outside"));
    if (a.scene.empty()) return usage_error("no scene given");
    if (a.out.empty()) return usage_error("run needs --out DIR");
    return std::nullopt;
}

// Mesh files, and the buffers and images of a glTF among them, are read only from the
// scene file's folder and below, and from the --allow-outside paths.
std::optional<io::Scene> load_or_report(const std::string& path, const std::vector<std::string>& allow_outside) {
    io::SceneLimits limits;
    const fs::path dir = fs::path(path).parent_path();
    limits.read_roots.push_back(dir.empty() ? fs::path(".") : dir);
    for (const auto& p : allow_outside) limits.read_roots.emplace_back(p);
    limits.outside_hint = "; pass --allow-outside PATH to allow it";
    try {
        io::SceneResult r = io::load_scene(path, limits);
        for (const auto& e : r.errors) std::cerr << e << '\n';
        if (!r.ok()) return std::nullopt;
        return std::move(*r.scene);
    } catch (const std::bad_alloc&) {
        std::cerr << cli::printable(path) << ": /: the scene needs more memory than this machine can give (out of memory while loading it)\n";
        return std::nullopt;
    }
}


// Memory the process may still take (bytes): the least of what the system has available,
// the cgroup's limit and the address-space limit; nullopt when none is known.
std::optional<double> memory_available() {
    std::optional<double> best;
    const auto take = [&](double v) { best = best ? std::min(*best, v) : v; };
    if (std::ifstream in("/proc/meminfo"); in)
        for (std::string key; in >> key;) {
            double kb = 0;
            in >> kb;
            if (key == "MemAvailable:") take(kb * 1024);
            in.ignore(std::numeric_limits<std::streamsize>::max(), '\n');
        }
    double max = 0, current = 0;
    if (std::ifstream m("/sys/fs/cgroup/memory.max"), c("/sys/fs/cgroup/memory.current"); m >> max && c >> current)
        take(std::max(0.0, max - current));
    rlimit as{};
    if (getrlimit(RLIMIT_AS, &as) == 0 && as.rlim_cur != RLIM_INFINITY) {
        double pages = 0;
        std::ifstream("/proc/self/statm") >> pages;
        take(std::max(0.0, double(as.rlim_cur) - pages * double(sysconf(_SC_PAGESIZE))));
    }
    return best;
}

// Bad input when the World would not fit: what the scene and its World take together
// (measured: about 140 bytes a particle, 100 a link and 260 a tet) less what the process
// holds already (the scene), checked against what the machine can still give, before the
// World is built and before anything is written.
bool fits_in_memory(const io::Scene& scene, const std::string& path) {
    double particles = 0, links = 0, tets = 0;
    for (const auto& b : scene.bodies)
        particles += double(b.cage.positions.size()), links += double(b.cage.links.size()), tets += double(b.cage.tets.size());
    const double total = 140 * particles + 100 * links + 260 * tets;
    double resident = 0, pages = 0;
    if (std::ifstream statm("/proc/self/statm"); statm >> pages >> resident) resident *= double(sysconf(_SC_PAGESIZE));
    const double need = total - resident;
    const auto have = memory_available();
    if (!have || need <= *have) return true;
    char line[256];
    std::snprintf(line, sizeof line,
                  ": /bodies: expected a scene this machine can hold, found one that needs about %.3g GB more (%.0f particles, "
                  "%.0f links, %.0f tets) with %.3g GB available",
                  need / 1e9, particles, links, tets, *have / 1e9);
    std::cerr << cli::printable(path) << line << '\n';
    return false;
}

// Builds the world; a setting the loader let through but the World refuses is still bad
// input, and so is a world larger than the machine can hold.
std::optional<World> build(const io::Scene& scene, const std::string& path) {
    if (!fits_in_memory(scene, path)) return std::nullopt;
    try {
        return io::make_world(scene);
    } catch (const std::bad_alloc&) {
        std::cerr << cli::printable(path) << ": /bodies: the scene needs more memory than this machine can give (out of memory building it)\n";
        return std::nullopt;
    } catch (const std::exception& e) {
        std::cerr << cli::printable(path) << ": /: " << cli::printable(e.what()) << '\n';
        return std::nullopt;
    }
}

// What cage::from_mesh made for each mesh_cage body.
void report_mesh_cages(const io::Scene& scene) {
    for (std::size_t b = 0; b < scene.bodies.size(); ++b) {
        if (b >= scene.mesh_cages.size() || !scene.mesh_cages[b]) continue;
        const auto& mc = *scene.mesh_cages[b];
        const auto& r = mc.report;
        std::cerr << "pbdeform: body '" << cli::printable(scene.bodies[b].name) << "': mesh_cage of " << cli::printable(mc.mesh_file) << " at "
                  << mc.spacing << " m: " << r.particles << " particles, " << r.links << " links (" << r.particles
                  << " of " << r.grid_points << " grid points " << r.grid[0] << " x " << r.grid[1] << " x " << r.grid[2]
                  << "; " << r.flipped_faces << " flipped faces turned, " << r.open_edges << " open edges)\n";
    }
    for (std::size_t b = 0; b < scene.bodies.size() && b < scene.materials.size(); ++b)
        if (scene.materials[b]) std::cerr << "pbdeform: " << cli::printable(scene.materials[b]->summary(scene.bodies[b].name)) << '\n';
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
            std::cerr << cli::printable(path) << ": /bodies/" << b << "/skin: " << cli::printable(e.what()) << '\n';
            return std::nullopt;
        } catch (const std::bad_alloc&) {
            std::cerr << cli::printable(path) << ": /bodies/" << b << "/skin: out of memory binding the mesh\n";
            return std::nullopt;
        }
    }
    return skins;
}

int cmd_validate(int argc, char** argv) {
    std::string file;
    std::vector<std::string> allow;
    CLI::App app{kValidateAbout, "pbdeform validate"};
    app.add_option("scene", file, "the scene file (JSON)")->type_name("SCENE.json");
    app.add_option("--allow-outside", allow, "mesh files may also come from PATH; may be repeated")->type_name("PATH");
    app.footer("Exit status: 0 valid, 2 not (one line per problem: FILE: /json/pointer: what was expected, what was found).");
    cli::Extras extras;
    if (auto rc = cli::parse_command(app, argc, argv, {{"--allow-outside", "--allow-outside needs a folder or file"}}, usage_error, extras))
        return *rc;
    for (const auto& p : allow)
        if (p.empty()) return usage_error("--allow-outside needs a folder or file");
    if (!extras.unknown_options.empty() || !extras.positionals.empty() || file.empty()) return usage_error("validate takes one scene file");
    auto scene = load_or_report(file, allow);
    if (!scene) return kBadInput;
    auto world = build(*scene, file);
    if (!world) return kBadInput;
    const auto skins = bind_skins(*scene, *world, file, nullptr);
    if (!skins) return kBadInput;
    report_mesh_cages(*scene);
    std::vector<const Skin*> skin_of;
    for (const auto& k : *skins) skin_of.push_back(k ? &*k : nullptr);
    for (const auto& line : io::coverage_report(*scene, *world, skin_of))
        std::cerr << (line.rfind("warning: ", 0) == 0 ? cli::printable(file) + ": " : std::string("pbdeform: ")) << cli::printable(line) << '\n';
    const std::string shown = cli::printable(file);
    for (const auto& w : world->material_warnings(scene->solver.dt)) std::cerr << shown << ": warning: " << cli::printable(w) << '\n';
    std::cerr << shown << ": valid: " << world->body_count() << " bodies, " << world->particle_count()
              << " particles, " << world->link_count() << " links, " << world->tet_count() << " tets, "
              << world->collider_count() << " colliders\n";
    return 0;
}

// The run's progress: a bar on a terminal, a plain line every tenth of the run otherwise.
class Progress {
public:
    Progress(bool quiet, double duration) : line_(quiet), duration_(duration) {}
    void update(double sim_t, bool last = false) {
        auto now = std::chrono::steady_clock::now();
        if (!last && line_.tty() && now - shown_ < std::chrono::milliseconds(200)) return;
        shown_ = now;
        const double wall = std::chrono::duration<double>(now - start_).count();
        const double frac = duration_ > 0 ? std::min(1.0, sim_t / duration_) : 1.0;
        char text[96];
        std::snprintf(text, sizeof text, "t = %.2f / %.2f s  %.2fx real time", sim_t, duration_, wall > 0 ? sim_t / wall : 0.0);
        line_.show(frac, text, last);
    }

private:
    cli::ProgressLine line_;
    double duration_;
    std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now();
    std::chrono::steady_clock::time_point shown_{};
};

// ---- Snapshots: the World's bytes, then the scene's settings hash ----

// The trailer `run --snapshot-at` puts after World::save_snapshot's bytes: the scene's
// settings hash (io::Scene::settings_hash), the payload's size, and a magic, so a snapshot
// of another scene is refused even when its counts fit.
constexpr char kSnapshotMagic[8] = {'P', 'B', 'D', 'S', 'C', 'N', 'H', '1'};
constexpr std::size_t kTrailerBytes = 24;

std::string hex(std::uint64_t v) {
    char buf[24];
    std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(v));
    return buf;
}

// Where the results first stopped being finite, in words (which body and particle, or
// collider, or quantity); empty while they are finite.
std::string non_finite_where(const World& world, const io::Scene& scene, double kinetic_energy, float penetration) {
    if (auto bad = world.find_non_finite())
        return "body '" + cli::printable(world.body_settings(bad->body).name) + "', particle " + std::to_string(bad->particle);
    for (std::size_t i = 0; i < world.collider_count() && i < scene.colliders.size(); ++i) {
        const ColliderState st = world.collider_state(world.collider_at(i));
        if (!is_finite(st.position) || !is_finite(st.velocity) || !is_finite(st.angular_velocity))
            return "collider " + std::to_string(i) + " (" + scene.colliders[i].type + ")";
    }
    if (!std::isfinite(kinetic_energy)) {
        for (std::size_t b = 0; b < world.body_count(); ++b) {
            const std::vector<Vec3> v = world.velocities(world.body_at(b));
            for (std::size_t i = 0; i < v.size(); ++i)
                if (!std::isfinite(length2(v[i])))
                    return "body '" + cli::printable(world.body_settings(world.body_at(b)).name) + "', particle " +
                           std::to_string(i) + " (its kinetic energy overflows)";
        }
        for (std::size_t i = 0; i < world.collider_count() && i < scene.colliders.size(); ++i)
            if (scene.colliders[i].settings.motion == Motion::dynamic) {
                const ColliderState st = world.collider_state(world.collider_at(i));
                if (!std::isfinite(length2(st.velocity)) || !std::isfinite(length2(st.angular_velocity)))
                    return "collider " + std::to_string(i) + " (" + scene.colliders[i].type + ", its kinetic energy overflows)";
            }
        return "the kinetic energy";
    }
    if (!std::isfinite(penetration)) return "the penetration depth";
    return {};
}

// Frame times: exact for the first kExact frames, then from a histogram of 1% bins, so a
// long run keeps constant memory.
class FrameTimes {
public:
    void add(double ms) {
        ++count_;
        max_ = std::max(max_, ms);
        if (exact_.size() < kExact) exact_.push_back(ms);
        ++bins_[bin(ms)];
    }
    std::size_t count() const { return count_; }
    double max() const { return max_; }
    double median() const {
        if (count_ == 0) return 0;
        if (count_ <= kExact) {
            std::vector<double> sorted = exact_;
            std::nth_element(sorted.begin(), sorted.begin() + std::ptrdiff_t(sorted.size() / 2), sorted.end());
            return sorted[sorted.size() / 2];
        }
        std::size_t seen = 0;
        for (std::size_t k = 0; k < bins_.size(); ++k)
            if ((seen += bins_[k]) > count_ / 2) return std::pow(10.0, kLow + (double(k) + 0.5) / kPerDecade);
        return max_;
    }

private:
    static constexpr std::size_t kExact = 1 << 16;
    static constexpr double kLow = -4, kPerDecade = 230;  // 1e-4 ms .. 1e8 ms
    static std::size_t bin(double ms) {
        const double k = (std::log10(std::max(ms, 1e-4)) - kLow) * kPerDecade;
        return std::size_t(std::clamp(k, 0.0, double(kBins - 1)));
    }
    static constexpr std::size_t kBins = 12 * 230;
    std::vector<double> exact_;
    std::vector<std::uint64_t> bins_ = std::vector<std::uint64_t>(kBins, 0);
    std::size_t count_ = 0;
    double max_ = 0;
};

// (device, inode) of a file that exists.
std::optional<std::pair<dev_t, ino_t>> file_id(const fs::path& p) {
    struct stat st {};
    if (::stat(p.c_str(), &st) != 0) return std::nullopt;
    return std::make_pair(st.st_dev, st.st_ino);
}

int cmd_run(int argc, char** argv) {
    RunArgs a;
    if (auto rc = parse_run_args(argc, argv, a)) return *rc;
    const std::string scene_name = cli::printable(a.scene);
    auto scene = load_or_report(a.scene, a.allow_outside);
    if (!scene) return kBadInput;
    auto built = build(*scene, a.scene);
    if (!built) return kBadInput;
    World& world = *built;

    const double duration = a.duration.value_or(scene->duration);
    const float dt = scene->solver.dt;
    // Counted in double before any conversion: a denormal dt asked for 1e40 frames, which
    // lround turned into nonsense (and the times list into std::bad_alloc).
    const double frame_count = std::round(duration / double(dt));
    if (!(frame_count <= kMaxFrames)) {
        char line[200];
        std::snprintf(line, sizeof line,
                      ": /solver/dt: expected at most %.0f frames (duration / dt), found %.3g (duration %g s, dt %g s)",
                      kMaxFrames, frame_count, duration, double(dt));
        std::cerr << scene_name << line << '\n';
        return kBadInput;
    }
    const long frames = long(frame_count);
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
        const std::string shown = cli::printable(a.restore);
        std::error_code ec;
        const auto st = fs::status(a.restore, ec);
        if (ec || !fs::exists(st)) {
            std::cerr << shown << ": cannot read the snapshot: no such file\n";
            return kBadInput;
        }
        if (!fs::is_regular_file(st)) {
            std::cerr << shown << ": cannot read the snapshot: expected a file, found "
                      << (fs::is_directory(st) ? "a directory" : "a FIFO, socket or device") << '\n';
            return kBadInput;
        }
        // No snapshot of this world is much larger than one of it now.
        const std::uintmax_t size = fs::file_size(a.restore, ec);
        const std::uintmax_t most = 4 * std::uintmax_t(world.save_snapshot().size()) + (std::uintmax_t(16) << 20);
        if (ec || size > most) {
            std::cerr << shown << ": expected a snapshot of at most " << most << " bytes for this scene, found " << size << '\n';
            return kBadInput;
        }
        std::vector<char> bytes(static_cast<std::size_t>(size));
        std::ifstream in(a.restore, std::ios::binary);
        if (!in.read(bytes.data(), std::streamsize(bytes.size()))) {
            std::cerr << shown << ": cannot read the snapshot\n";
            return kBadInput;
        }
        std::uint64_t hash = 0, payload = 0;
        if (bytes.size() >= kTrailerBytes) {
            std::memcpy(&hash, bytes.data() + bytes.size() - 24, 8);
            std::memcpy(&payload, bytes.data() + bytes.size() - 16, 8);
        }
        // The World's own reason, when it has one, says the most (the run stops either way).
        const auto world_refuses = [&](std::size_t n) -> std::optional<std::string> {
            try {
                world.restore_snapshot(std::as_bytes(std::span<const char>(bytes.data(), n)));
            } catch (const std::invalid_argument& e) {
                return cli::printable(e.what());
            }
            return std::nullopt;
        };
        if (bytes.size() < kTrailerBytes || std::memcmp(bytes.data() + bytes.size() - 8, kSnapshotMagic, 8) != 0 ||
            payload != bytes.size() - kTrailerBytes) {
            if (auto why = world_refuses(bytes.size())) std::cerr << shown << ": " << *why << " (for " << scene_name << ")\n";
            else std::cerr << shown << ": expected a snapshot written by `pbdeform run --snapshot-at`, found one without its scene hash\n";
            return kBadInput;
        }
        if (hash != scene->settings_hash) {
            std::cerr << shown << ": a snapshot of another scene";
            if (auto why = world_refuses(std::size_t(payload))) std::cerr << ": " << *why << '\n';
            else
                std::cerr << " (its settings hash " << hex(hash) << ", " << scene_name << "'s " << hex(scene->settings_hash)
                          << "): restore it with the scene it was taken from\n";
            return kBadInput;
        }
        try {
            world.restore_snapshot(std::as_bytes(std::span<const char>(bytes.data(), std::size_t(payload))));
        } catch (const std::invalid_argument& e) {
            std::cerr << shown << ": " << cli::printable(e.what()) << " (for " << scene_name << ")\n";
            return kBadInput;
        }
        // A snapshot at t = 1e300 made the frame loop count from nonsense (and run forever).
        if (!(world.time() <= (double(frames) + 0.5) * double(dt))) {
            std::cerr << shown << ": the snapshot is at t = " << world.time() << " s, past the run's end at " << duration
                      << " s (pass a longer --duration)\n";
            return kBadInput;
        }
    }
    // Frames are counted from t = 0, so a restored run picks up where the snapshot was taken.
    const long start_frame = std::lround(world.time() / double(dt));
    const long snapshot_frame = a.snapshot_at ? long(std::round(std::min(*a.snapshot_at, 2 * kMaxDuration) / double(dt))) : -1;
    if (a.snapshot_at && (snapshot_frame < start_frame || snapshot_frame > frames)) {
        std::cerr << "pbdeform: --snapshot-at " << *a.snapshot_at << ": expected a time within the run ("
                  << double(start_frame) * double(dt) << " to " << duration << " s)\n";
        return kBadInput;
    }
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
        std::cerr << scene_name << ": /bodies: --gltf needs a body with \"skin\", found none\n";
        return kBadInput;
    }
    // Morph targets move a fixed mesh; a tearing skin's triangles change as it tears.
    for (std::size_t b = 0; b < skins.size() && !a.gltf.empty(); ++b)
        if (skins[b] && skins[b]->settings().tear) {
            std::cerr << scene_name << ": /bodies/" << b << "/skin/tear: --gltf cannot carry a tearing skin (its triangles "
                      << "change as it tears); write OBJ frames with --obj-every K, each with that frame's triangles\n";
            return kBadInput;
        }
    const long gltf_every = a.obj_every > 0 ? a.obj_every : 1;
    if (!a.gltf.empty()) {
        const long glb_frames = (frames - start_frame) / gltf_every + 1;
        if (glb_frames > long(cli::QuantisedGlbWriter::kMaxFrames)) {
            std::cerr << "pbdeform: --gltf: expected at most " << cli::QuantisedGlbWriter::kMaxFrames << " frames in one .glb, this run gives "
                      << glb_frames << " (keep every K-th with --obj-every K)\n";
            return kBadInput;
        }
    }

    // Nothing is written onto an input (`--snapshot-at 1 scene.json` overwrote the scene),
    // and no file is two outputs.
    const fs::path out = a.out;
    const fs::path frames_dir = out / "frames";
    std::vector<std::pair<std::pair<dev_t, ino_t>, std::string>> inputs;
    const auto add_input = [&](const fs::path& p, const std::string& what) {
        if (auto id = file_id(p)) inputs.push_back({*id, what});
    };
    add_input(a.scene, "the scene");
    if (!a.restore.empty()) add_input(a.restore, "the snapshot restored");
    for (std::size_t b = 0; b < scene->bodies.size(); ++b) {
        if (b < scene->skins.size() && scene->skins[b]) add_input(scene->skins[b]->mesh_file, "a mesh the scene reads");
        if (b < scene->mesh_cages.size() && scene->mesh_cages[b]) add_input(scene->mesh_cages[b]->mesh_file, "a mesh the scene reads");
    }
    std::vector<std::pair<fs::path, std::string>> targets = {
        {out / "summary.json", "summary"}, {out / "final.json", "final state"}, {out / "stats.csv", "stats"}};
    if (!a.gltf.empty()) targets.push_back({a.gltf, "--gltf"});
    if (a.snapshot_at) targets.push_back({a.snapshot_file, "--snapshot-at"});
    for (std::size_t i = 0; i < targets.size(); ++i) {
        const fs::path& t = targets[i].first;
        if (auto id = file_id(t))
            for (const auto& [input, what] : inputs)
                if (input == *id) {
                    std::cerr << "pbdeform: " << targets[i].second << ": refusing to write " << cli::printable(t) << ": it is "
                              << what << '\n';
                    return kBadInput;
                }
        for (std::size_t j = 0; j < i; ++j) {
            std::error_code ec1, ec2;
            const fs::path p1 = fs::weakly_canonical(fs::absolute(t), ec1), p2 = fs::weakly_canonical(fs::absolute(targets[j].first), ec2);
            const bool same = (!ec1 && !ec2 && p1 == p2) || (file_id(t) && file_id(t) == file_id(targets[j].first));
            if (same) {
                std::cerr << "pbdeform: " << targets[i].second << " and " << targets[j].second << " name one file, "
                          << cli::printable(t) << '\n';
                return kBadInput;
            }
        }
    }
    if (a.obj_every > 0) {
        // A frame NNNNN.obj must not replace a mesh the scene reads.
        std::error_code ec;
        for (std::size_t b = 0; b < scene->bodies.size(); ++b)
            for (const fs::path* mesh : {b < scene->skins.size() && scene->skins[b] ? &scene->skins[b]->mesh_file : nullptr,
                                         b < scene->mesh_cages.size() && scene->mesh_cages[b] ? &scene->mesh_cages[b]->mesh_file : nullptr})
                if (mesh && mesh->extension() == ".obj" && mesh->stem().string().find_first_not_of("0123456789") == std::string::npos &&
                    fs::equivalent(mesh->parent_path().empty() ? fs::path(".") : mesh->parent_path(), frames_dir, ec)) {
                    std::cerr << "pbdeform: --obj-every: refusing to write frames into " << cli::printable(frames_dir)
                              << ": it holds " << cli::printable(*mesh) << ", a mesh the scene reads\n";
                    return kBadInput;
                }
    }
    if (!a.quiet) report_mesh_cages(*scene);

    // From here on the outputs are written: a failure is the run's (exit 1, naming the file).
    // what: "FILE: why" (an AtomicFile's error); a MeshError names its file itself.
    const auto failed = [&](const std::string& what) {
        std::cerr << "pbdeform: cannot write " << what << '\n';
        return kRunFailure;
    };
    const auto failed_glb = [&](const MeshError& e) {
        std::cerr << "pbdeform: --gltf: " << cli::printable(e.what()) << '\n';
        return kRunFailure;
    };
    std::error_code ec;
    fs::create_directories(out, ec);
    if (ec || !fs::is_directory(out)) return failed(cli::printable(out) + ": " + (ec ? ec.message() : "not a directory"));
    // A previous run's frames go, so the folder holds this run's only; never a file the scene reads.
    for (fs::directory_iterator it(frames_dir, ec), end; !ec && it != end; it.increment(ec)) {
        const std::string name = it->path().filename().string();
        if (!(name.size() > 4 && name.ends_with(".obj") && name.find_first_not_of("0123456789") == name.size() - 4)) continue;
        const auto id = file_id(it->path());
        if (std::any_of(inputs.begin(), inputs.end(), [&](const auto& in) { return id && in.first == *id; })) continue;
        std::error_code rec;
        fs::remove(it->path(), rec);
    }
    ec.clear();
    if (a.obj_every > 0) {
        fs::create_directories(frames_dir, ec);
        if (ec || !fs::is_directory(frames_dir))
            return failed(cli::printable(frames_dir) + ": " + (ec ? ec.message() : "not a directory"));
        cli::remove_stale_temps(frames_dir);
    }
    cli::remove_stale_temps(out);
    cli::AtomicFile stats;
    if (!stats.open(out / "stats.csv")) return failed(stats.error());
    for (const fs::path& p : {out / "final.json", out / "summary.json"})
        if (fs::is_directory(p)) return failed(cli::printable(p) + ": it is a directory");
    // The glb: frames streamed into a scratch file beside it, the file built at the end.
    std::optional<cli::QuantisedGlbWriter> glb;
    fs::path glb_temp;
    bool glb_direct = false;
    if (!a.gltf.empty()) {
        const fs::path target = a.gltf;
        const auto st = fs::status(target, ec);
        if (fs::is_directory(st)) return failed(cli::printable(target) + ": it is a directory");
        if (fs::is_fifo(st) || fs::is_socket(st)) return failed(cli::printable(target) + ": it is a FIFO or socket");
        glb_direct = fs::exists(st) && !fs::is_regular_file(st);  // /dev/null, /dev/full
        glb_temp = glb_direct ? target : cli::AtomicFile::temp_name(target);
        const fs::path scratch = glb_direct ? out / (".gltf.bin-" + std::to_string(::getpid()))
                                            : target.parent_path() / ("." + target.filename().string() + ".bin-" + std::to_string(::getpid()));
        try {
            glb.emplace(target, scratch, gltf_rest, float(1.0 / (double(dt) * double(gltf_every))));
        } catch (const MeshError& e) {
            return failed_glb(e);
        }
    }
    if (a.snapshot_at) {
        const auto st = fs::status(a.snapshot_file, ec);
        if (fs::is_directory(st)) return failed(cli::printable(a.snapshot_file) + ": it is a directory");
    }
    // summary.json's presence means a complete run: the previous one's goes now, this run's
    // comes last.
    fs::remove(out / "summary.json", ec);
    if (fs::exists(out / "summary.json")) return failed(cli::printable(out / "summary.json") + ": cannot remove the previous one");

    std::string failure;  // the first output that could not be written
    auto write_snapshot = [&]() {
        const std::vector<std::byte> snap = world.save_snapshot();
        cli::AtomicFile f;
        const std::uint64_t payload = snap.size();
        if (f.open(a.snapshot_file) && f.write(snap.data(), snap.size()) && f.write(&scene->settings_hash, 8) &&
            f.write(&payload, 8) && f.write(kSnapshotMagic, 8) && f.commit())
            return true;
        failure = f.error();
        return false;
    };
    std::vector<Vec3> glb_frame;
    auto output_frame = [&](long f) {
        const bool obj = a.obj_every > 0 && f % a.obj_every == 0;
        const bool to_glb = glb && f % gltf_every == 0;
        if (!obj && !to_glb) return true;
        for (std::size_t b = 0; b < skins.size(); ++b)
            if (skins[b]) skins[b]->update(world, world.body_at(b), exec.get());
        if (obj) {
            char name[32];
            std::snprintf(name, sizeof name, "%05ld.obj", f);
            std::ostringstream text;
            io::write_frame_obj(text, world, skinned);
            cli::AtomicFile file;
            if (!(file.open(frames_dir / name) && file.write(text.view()) && file.commit(false))) {
                failure = file.error();
                return false;
            }
        }
        if (to_glb) {
            glb_frame.clear();
            for (const auto& sk : skins)
                if (sk) glb_frame.insert(glb_frame.end(), sk->positions().begin(), sk->positions().end());
            try {
                glb->add_frame(glb_frame);
            } catch (const MeshError& e) {
                failure = "--gltf frames: " + cli::printable(e.what());
                return false;
            }
        }
        return true;
    };

    // SIGINT and SIGTERM from here on end the run at the end of its frame, outputs whole.
    cli::stop_at_end_of_frame_on_signals();
    if (!stats.write("t,kinetic_energy,max_penetration,broken_links,max_link_strain,wall_ms\n")) failure = stats.error();
    if (failure.empty()) output_frame(start_frame);
    if (failure.empty() && snapshot_frame == start_frame) write_snapshot();

    FrameTimes times;
    Progress progress(a.quiet, duration);
    std::string bad;  // where the results stopped being finite
    try {
        for (long f = start_frame + 1; f <= frames && failure.empty() && !cli::g_stop_signal; ++f) {
            auto t0 = std::chrono::steady_clock::now();
            world.step(dt);
            double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
            times.add(ms);
            float max_strain = 0;
            for (std::size_t b = 0; b < world.body_count(); ++b)
                for (float s : world.link_strains(world.body_at(b))) max_strain = std::max(max_strain, std::fabs(s));
            const double energy = world.kinetic_energy();
            const float penetration = world.max_penetration();
            std::ostringstream row;
            row << io::format_float(float(world.time())) << ',' << energy << ',' << io::format_float(penetration) << ','
                << world.broken_link_count() << ',' << io::format_float(max_strain) << ',' << ms << '\n';
            if (!stats.write(row.view())) {
                failure = stats.error();
                break;
            }
            if (!output_frame(f)) break;
            progress.update(world.time());
            if (!(bad = non_finite_where(world, *scene, energy, penetration)).empty()) break;
            if (f == snapshot_frame && !write_snapshot()) break;
        }
    } catch (const std::bad_alloc&) {
        failure = "the outputs: out of memory at t = " + std::to_string(world.time()) + " s";
    }
    progress.update(world.time(), true);
    if (!failure.empty()) return failed(failure);

    json summary;
    summary["frames"] = std::int64_t(times.count());
    summary["sim_time"] = world.time();
    summary["wall_ms_per_frame"] = {{"median", times.median()}, {"max", times.max()}};
    summary["particles"] = std::int64_t(world.particle_count());
    summary["links"] = std::int64_t(world.link_count());
    summary["tets"] = std::int64_t(world.tet_count());
    summary["broken_links"] = std::int64_t(world.broken_link_count());
    summary["finite"] = bad.empty();
    if (!bad.empty()) summary["non_finite"] = {{"where", bad}, {"t", world.time()}};
    summary["interrupted"] = cli::g_stop_signal != 0;
    summary["substeps"] = world.settings().substeps;
    summary["iterations"] = world.settings().iterations;
    summary["threads"] = exec ? exec->workers() : 1;
    json bodies = json::array();
    for (std::size_t b = 0; b < world.body_count(); ++b) {
        BodyId id = world.body_at(b);
        Aabb box = world.aabb(id);
        bodies.push_back({{"name", world.body_settings(id).name},
                          {"particles", std::int64_t(world.particle_count(id))},
                          {"center_of_mass", vec(world.center_of_mass(id))},
                          {"velocity", vec(world.mean_velocity(id))},
                          {"aabb", {{"min", vec(box.min)}, {"max", vec(box.max)}}}});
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

    // Every output written whole under its temporary name first, then all renamed into
    // place, summary.json last: its presence means the rest is complete.
    if (!stats.finish()) return failed(stats.error());
    if (glb) {
        try {
            glb->finish(glb_temp);
        } catch (const MeshError& e) {
            if (!glb_direct) fs::remove(glb_temp, ec);
            return failed_glb(e);
        }
    }
    const auto drop_glb_temp = [&] {
        if (glb && !glb_direct) fs::remove(glb_temp, ec);
    };
    cli::AtomicFile final_file;
    {
        // The same text as one dump of {"bodies": [{"name", "positions"}...]}, a number at a
        // time: no document of every position in memory (whose destruction, short of
        // memory, allocated and ended the process).
        bool good = final_file.open(out / "final.json") && final_file.write("{\"bodies\":[");
        std::string text;
        for (std::size_t b = 0; b < world.body_count() && good; ++b) {
            BodyId id = world.body_at(b);
            text = b == 0 ? "{\"name\":" : ",{\"name\":";
            text += json(world.body_settings(id).name).dump(-1, ' ', false, json::error_handler_t::replace);
            text += ",\"positions\":[";
            good = final_file.write(text);
            const std::vector<Vec3> positions = world.positions(id);
            for (std::size_t i = 0; i < positions.size() && good; ++i) {
                text = i == 0 ? "[" : ",[";
                for (int c = 0; c < 3; ++c) text += (c ? "," : "") + num(positions[i][c]).dump();
                text += ']';
                good = final_file.write(text);
            }
            good = good && final_file.write("]}");
        }
        if (!(good && final_file.write("]}\n") && final_file.finish())) {
            drop_glb_temp();
            return failed(final_file.error());
        }
    }
    cli::AtomicFile summary_file;
    if (!(summary_file.open(out / "summary.json") &&
          summary_file.write(summary.dump(2, ' ', false, json::error_handler_t::replace) + "\n") && summary_file.finish())) {
        drop_glb_temp();
        return failed(summary_file.error());
    }
    if (!stats.publish()) return drop_glb_temp(), failed(stats.error());
    if (glb && !glb_direct && ::rename(glb_temp.c_str(), a.gltf.c_str()) != 0) {
        const std::string why = std::strerror(errno);
        drop_glb_temp();
        return failed(cli::printable(a.gltf) + ": " + why);
    }
    if (!final_file.publish()) return failed(final_file.error());
    if (!summary_file.publish()) return failed(summary_file.error());

    if (!bad.empty()) {
        std::cerr << scene_name << ": the state stopped being finite: " << bad << ", at t = " << world.time() << " s\n";
        return kRunFailure;
    }
    if (!a.quiet) {
        std::cerr << "pbdeform: " << times.count() << " frames, " << world.particle_count() << " particles, "
                  << world.link_count() << " links, median " << times.median() << " ms/frame; wrote "
                  << cli::printable(out) << "/{summary.json,final.json,stats.csv}" << (a.obj_every ? ", frames/" : "")
                  << (a.gltf.empty() ? "" : ", " + cli::printable(a.gltf)) << '\n';
    }
    if (cli::g_stop_signal) {
        std::cerr << "pbdeform: stopped by " << (cli::g_stop_signal == SIGINT ? "SIGINT" : "SIGTERM") << " at t = "
                  << world.time() << " s; the outputs hold the frames done\n";
        return 128 + int(cli::g_stop_signal);
    }
    return 0;
}

// `pbdeform --help`: the commands, each with its line; COMMAND --help gives its options.
int print_help() {
    CLI::App app{"pbdeform: soft bodies that dent, squash and spring back (XPBD). Scene files: docs/scene-format.md.", "pbdeform"};
    app.add_subcommand("run", kRunAbout);
    app.add_subcommand("validate", kValidateAbout);
    app.add_subcommand("render", cli::kRenderAbout);
    app.add_subcommand("plot", cli::kPlotAbout);
    app.set_version_flag("--version", std::string("pbdeform ") + PBDEFORM_VERSION);
    app.footer("pbdeform COMMAND --help lists a command's options. Exit status: 0 done, 1 a failure while running, "
               "2 bad input.");
    std::cout << app.help();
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
        if (cmd == "--help" || cmd == "-h" || cmd == "help") return print_help();
    } catch (const std::bad_alloc&) {
        std::cerr << "pbdeform: out of memory\n";
        return kRunFailure;
    } catch (const std::exception& e) {
        std::cerr << "pbdeform: " << cli::printable(e.what()) << '\n';
        return kRunFailure;
    }
    return usage_error("unknown command " + cli::printable(cmd));
}
