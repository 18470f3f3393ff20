// Issue 19: a run never crashes, never lies about its output, and never reads outside its
// scene. One test per class of the issue, each with several cases, all through the command
// (PBDEFORM_CLI) in a child process:
//   NoFrameRunsAndHostileMeshesDoNotCrash  crashes: runs with no frame, far skin vertices
//   NothingHangs                          hangs: many bodies, a huge polygon, plot at 1e17,
//                                         a snapshot at 1e300, a FIFO, /dev/zero, a folder
//   ResourceLimitsAreBadInput             blow-ups: exit 2, nothing written, a visible limit
//   GltfIsStreamed                        --gltf memory flat in the run's length
//   EveryWriteIsChecked                   silent data loss: disk full, unwritable paths
//   OutputsAreWholeOrAbsent               torn files: SIGTERM / SIGINT / SIGKILL
//   NothingIsReadOutsideTheScene          .., absolute paths, symlinks, --allow-outside
//   NonFiniteResultsAreReported           finite:false, exit 1; --duration 1e18 refused
//   NonsenseIsRefused                     writing onto inputs, duplicate keys, foreign
//                                         snapshots, newlines and bad UTF-8, 1e400's line
#include <gtest/gtest.h>

#include <fcntl.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

const fs::path kExamples = fs::path(PBDEFORM_SOURCE_DIR) / "examples";

std::string read(const fs::path& p) {
    std::ifstream f(p, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(f), {});
}
void write(const fs::path& p, const std::string& text) {
    std::ofstream f(p, std::ios::binary);
    f << text;
}

// A small lattice scene; `extra` goes inside the body, `rest` after "bodies".
std::string lattice_scene(double duration, const std::string& extra = "", const std::string& rest = "",
                          const std::string& solver = "") {
    std::ostringstream s;
    s << R"({ "format": "pbdeform/scene@1", "duration": )" << duration << (solver.empty() ? "" : ", \"solver\": " + solver)
      << R"(, "bodies": [ { "name": "cube", "lattice": { "min": [0, 0.05, 0], "max": [0.2, 0.25, 0.2], "spacing": 0.1 },
        "mass": 1, "links": { "neighbourhood": 6 })"
      << extra << " } ]" << rest << " }";
    return s.str();
}

// A run long enough to signal while it steps: 5832 particles for 1000 s.
std::string long_scene() {
    return R"({ "format": "pbdeform/scene@1", "duration": 1000, "bodies": [ { "name": "block",
        "lattice": { "min": [0, 0.05, 0], "max": [0.85, 0.9, 0.85], "spacing": 0.05 }, "mass": 10,
        "links": { "neighbourhood": 6, "compliance": 1e-5 } } ], "colliders": [ { "type": "plane" } ] })";
}

struct Result {
    int code = -1;    // exit status, or -signal
    std::string err;  // stderr
    double seconds = 0;
    long max_rss_kb = 0;
};

class CliRobustness : public ::testing::Test {
protected:
    void SetUp() override {
        if (std::string(PBDEFORM_CLI).empty()) GTEST_SKIP() << "built without the command";
        const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
        dir_ = fs::temp_directory_path() / ("pbdeform-robust-" + std::to_string(::getpid()) + "-" + info->name());
        fs::remove_all(dir_);
        fs::create_directories(dir_);
    }
    void TearDown() override {
        if (!dir_.empty()) fs::remove_all(dir_);
    }

    // Starts the command with `args` in dir_ (stderr to a file); `setup` runs in the child
    // before exec (rlimits, signal dispositions).
    pid_t spawn(const std::vector<std::string>& args, const std::function<void()>& setup = {}) {
        std::vector<std::string> all = {PBDEFORM_CLI};
        all.insert(all.end(), args.begin(), args.end());
        std::vector<char*> argv;
        for (auto& a : all) argv.push_back(a.data());
        argv.push_back(nullptr);
        const std::string err = (dir_ / "stderr.txt").string(), cwd = dir_.string();
        const pid_t pid = ::fork();
        if (pid == 0) {
            if (::chdir(cwd.c_str()) != 0) ::_exit(126);
            const int fd = ::open(err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
            const int null = ::open("/dev/null", O_WRONLY);
            ::dup2(fd, 2), ::dup2(null, 1);
            if (setup) setup();
            ::execv(argv[0], argv.data());
            ::_exit(127);
        }
        return pid;
    }
    Result wait(pid_t pid, std::chrono::steady_clock::time_point t0) {
        Result r;
        int status = 0;
        rusage use{};
        ::wait4(pid, &status, 0, &use);
        r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        r.code = WIFEXITED(status) ? WEXITSTATUS(status) : WIFSIGNALED(status) ? -WTERMSIG(status) : -1000;
        r.max_rss_kb = use.ru_maxrss;
        r.err = read(dir_ / "stderr.txt");
        return r;
    }
    // Runs to the end, killed (SIGKILL) after `limit_s`: a hang shows as -9, not as a stuck test.
    Result run(const std::vector<std::string>& args, double limit_s = 20, const std::function<void()>& setup = {}) {
        const auto t0 = std::chrono::steady_clock::now();
        const pid_t pid = spawn(args, setup);
        std::thread watchdog;
        std::atomic<bool> done{false};
        watchdog = std::thread([&] {
            while (!done && std::chrono::steady_clock::now() - t0 < std::chrono::duration<double>(limit_s))
                std::this_thread::sleep_for(std::chrono::milliseconds(5));
            if (!done) ::kill(pid, SIGKILL);
        });
        Result r = wait(pid, t0);
        done = true;
        watchdog.join();
        return r;
    }
    fs::path at(const std::string& name) const { return dir_ / name; }
    // Every line of stderr: exactly one, starting with `start`, holding `words`.
    static void one_line(const Result& r, const std::string& start, const std::string& words) {
        EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
        EXPECT_EQ(r.err.rfind(start, 0), 0u) << "wanted it to start with '" << start << "': " << r.err;
        EXPECT_NE(r.err.find(words), std::string::npos) << "wanted '" << words << "' in " << r.err;
    }
    fs::path dir_;
};

void ignore_sigxfsz_and_cap_files(rlim_t bytes) {
    ::signal(SIGXFSZ, SIG_IGN);
    rlimit lim{bytes, bytes};
    ::setrlimit(RLIMIT_FSIZE, &lim);
}

json parse_file(const fs::path& p) { return json::parse(read(p)); }

// ---------------------------------------------------------------------------------------------
// Crashes: a run that writes no frame printed the median of an empty list; a skin vertex far
// from every particle (or a glTF buffer that is some other file) indexed past a search result.
TEST_F(CliRobustness, NoFrameRunsAndHostileMeshesDoNotCrash) {
    write(at("zero.json"), lattice_scene(0));
    Result r = run({"run", "zero.json", "--out", "zero"});  // not --quiet: the closing line
    EXPECT_EQ(r.code, 0) << r.err;
    EXPECT_EQ(parse_file(at("zero/summary.json"))["frames"], 0);
    EXPECT_NE(r.err.find("0 frames"), std::string::npos) << r.err;

    write(at("short.json"), lattice_scene(2));
    r = run({"run", "short.json", "--out", "flag", "--duration", "0"});
    EXPECT_EQ(r.code, 0) << r.err;

    // dt longer than the run: no frame.
    write(at("huge_dt.json"), lattice_scene(1, "", "", R"({ "dt": 1e30 })"));
    r = run({"run", "huge_dt.json", "--out", "huge"});
    EXPECT_EQ(r.code, 0) << r.err;
    EXPECT_EQ(parse_file(at("huge/summary.json"))["frames"], 0);

    // A snapshot taken at the end, restored: nothing left to run.
    write(at("end.json"), lattice_scene(0.1));
    ASSERT_EQ(run({"run", "end.json", "--quiet", "--out", "first", "--snapshot-at", "0.1", "end.snap"}).code, 0);
    r = run({"run", "end.json", "--out", "again", "--restore", "end.snap"});
    EXPECT_EQ(r.code, 0) << r.err;
    EXPECT_EQ(parse_file(at("again/summary.json"))["frames"], 0);

    // A denormal dt asks for 1e40 frames: refused, not overflowed.
    write(at("denormal.json"), lattice_scene(1, "", "", R"({ "dt": 1e-40 })"));
    r = run({"run", "denormal.json", "--quiet", "--out", "denormal"});
    EXPECT_EQ(r.code, 2) << r.err;
    one_line(r, "denormal.json: /solver/dt: ", "at most");
    EXPECT_FALSE(fs::exists(at("denormal")));

    // Skin meshes with a vertex at 2e19 and 3e38 (squared distances overflow in float).
    for (const char* far : {"2e19", "3e38", "-1e30"}) {
        write(at("far.obj"), std::string("v 0 0.05 0\nv 0.2 0.05 0\nv 0 0.25 0\nv ") + far + " 0.1 0.1\nf 1 2 3\nf 1 2 4\n");
        write(at("far.json"), lattice_scene(0.1, R"(, "skin": { "mesh": "far.obj" })"));
        for (const char* verb : {"validate", "run"}) {
            r = std::string(verb) == "run" ? run({"run", "far.json", "--quiet", "--out", "far"}) : run({"validate", "far.json"});
            EXPECT_EQ(r.code, 2) << far << ": " << r.err;
            one_line(r, "far.json: /bodies/0/skin", "1e18");
        }
        EXPECT_FALSE(fs::exists(at("far")));
    }

    // glTF skins whose binary buffer is some other file of the right length: the scene
    // file's own bytes, random bytes, zeros. Whatever the floats, no crash.
    const std::string scene_text = lattice_scene(0.05, R"(, "skin": { "mesh": "other.gltf" })");
    std::string noise(48, '\0');
    std::uint32_t seed = 12345;
    for (char& c : noise) c = char((seed = seed * 1664525u + 1013904223u) >> 24);
    for (const std::string& bytes : {scene_text.substr(0, 48), noise, std::string(48, '\0'), std::string(48, '\x7f')}) {
        write(at("other.bin"), bytes);
        write(at("other.gltf"), R"({ "asset": { "version": "2.0" }, "buffers": [ { "uri": "other.bin", "byteLength": 48 } ],
            "bufferViews": [ { "buffer": 0, "byteOffset": 0, "byteLength": 36 }, { "buffer": 0, "byteOffset": 36, "byteLength": 12 } ],
            "accessors": [ { "bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3" },
                           { "bufferView": 1, "componentType": 5125, "count": 3, "type": "SCALAR" } ],
            "meshes": [ { "primitives": [ { "attributes": { "POSITION": 0 }, "indices": 1 } ] } ] })");
        write(at("other.json"), scene_text);
        r = run({"run", "other.json", "--quiet", "--out", "other", "--obj-every", "1", "--gltf", "other.glb"});
        EXPECT_TRUE(r.code == 0 || r.code == 2) << r.code << ": " << r.err;
    }
}

// ---------------------------------------------------------------------------------------------
// Hangs: each case ends well inside its limit.
TEST_F(CliRobustness, NothingHangs) {
    // 40000 one-particle bodies: loading was quadratic (9.5 s).
    {
        std::string s = R"({ "format": "pbdeform/scene@1", "duration": 0.02, "bodies": [)";
        for (int i = 0; i < 40000; ++i)
            s += (i ? "," : "") + std::string(R"({"particles":{"positions":[[)") + std::to_string(i) + R"(,0,0]]},"mass":1})";
        write(at("many.json"), s + "] }");
        const Result r = run({"run", "many.json", "--quiet", "--out", "many"}, 20);
        EXPECT_EQ(r.code, 0) << r.err;
        EXPECT_LT(r.seconds, 8.0);
    }
    // A polygon of 250k corners (ear clipping is quadratic: 90 s) is refused at its line; one
    // of 2000 is fine.
    for (int corners : {250000, 20000, 2000}) {
        std::string obj;
        for (int k = 0; k < corners; ++k) {
            const double a = 6.283185307179586 * k / corners;
            obj += "v " + std::to_string(0.1 + 0.1 * std::cos(a)) + " 0.15 " + std::to_string(0.1 + 0.1 * std::sin(a)) + "\n";
        }
        obj += "# the polygon\nf";
        for (int k = 1; k <= corners; ++k) obj += " " + std::to_string(k);
        write(at("poly.obj"), obj + "\n");
        write(at("poly.json"), lattice_scene(0, R"(, "skin": { "mesh": "poly.obj" })"));
        const Result r = run({"validate", "poly.json"}, 20);
        EXPECT_LT(r.seconds, 5.0) << corners;
        if (corners > 16384) {
            EXPECT_EQ(r.code, 2) << r.err;
            one_line(r, "poly.json: /bodies/0/skin/mesh: ", "line " + std::to_string(corners + 2) + ": a face of " +
                                                              std::to_string(corners) + " corners (at most 16384)");
        } else {
            EXPECT_EQ(r.code, 0) << r.err;
        }
    }
    // plot of a run whose t is 1e17, 1e300, inf: tick loops that added a step too small to
    // change t ran forever.
    for (const char* t : {"1e17", "1e300", "inf", "-1e17"}) {
        fs::create_directories(at("plotted"));
        write(at("plotted/stats.csv"), std::string("t,kinetic_energy,max_link_strain,broken_links\n") + t + ",1,0,0\n" + t +
                                           ",2,1e308,0\n");
        const Result r = run({"plot", "plotted"}, 10);
        EXPECT_EQ(r.code, 0) << t << ": " << r.err;
    }
    // A snapshot whose time is 1e300 (checksum made good): refused, not run from nonsense.
    {
        write(at("snap.json"), lattice_scene(1));
        ASSERT_EQ(run({"run", "snap.json", "--quiet", "--out", "s1", "--snapshot-at", "0.5", "half.snap"}).code, 0);
        std::string bytes = read(at("half.snap"));
        ASSERT_GT(bytes.size(), 32u);
        std::uint64_t payload;
        std::memcpy(&payload, bytes.data() + bytes.size() - 16, 8);
        ASSERT_LE(payload, bytes.size());
        bool patched = false;
        for (std::size_t off = 0; off + 8 <= payload - 8 && !patched; ++off) {
            double v;
            std::memcpy(&v, bytes.data() + off, 8);
            if (v > 0.49 && v < 0.51) {
                const double later = 1e300;
                std::memcpy(bytes.data() + off, &later, 8);
                patched = true;
            }
        }
        ASSERT_TRUE(patched);
        std::uint64_t h = 0xcbf29ce484222325ull;
        for (std::size_t i = 0; i + 8 < payload; ++i) h = (h ^ std::uint64_t(static_cast<unsigned char>(bytes[i]))) * 0x100000001b3ull;
        std::memcpy(bytes.data() + payload - 8, &h, 8);
        write(at("late.snap"), bytes);
        const Result r = run({"run", "snap.json", "--quiet", "--out", "late", "--restore", "late.snap"}, 10);
        EXPECT_EQ(r.code, 2) << r.err;
        one_line(r, "late.snap: ", "t = 1e+300 s, past the run's end");
        EXPECT_FALSE(fs::exists(at("late")));
    }
    // A FIFO as the scene (the open blocked), /dev/zero (4 GB read first), a folder, a FIFO
    // as the snapshot to restore.
    ASSERT_EQ(::mkfifo(at("fifo.json").c_str(), 0644), 0);
    fs::create_directories(at("folder.json"));
    for (const std::string scene : {"fifo.json", "/dev/zero", "folder.json"})
        for (const char* verb : {"validate", "run"}) {
            const Result r = std::string(verb) == "run" ? run({"run", scene, "--quiet", "--out", "never"}, 10) : run({"validate", scene}, 10);
            EXPECT_EQ(r.code, 2) << scene << ": " << r.err;
            one_line(r, scene + ": cannot open the file", "expected");
            EXPECT_FALSE(fs::exists(at("never")));
        }
    ASSERT_EQ(::mkfifo(at("fifo.snap").c_str(), 0644), 0);
    const Result r = run({"run", "snap.json", "--quiet", "--out", "never", "--restore", "fifo.snap"}, 10);
    EXPECT_EQ(r.code, 2) << r.err;
    one_line(r, "fifo.snap: cannot read the snapshot", "FIFO");
}

// ---------------------------------------------------------------------------------------------
// Resource blow-ups: bad input (exit 2, nothing written) with the limit in the message.
TEST_F(CliRobustness, ResourceLimitsAreBadInput) {
    struct Case {
        const char* name;
        std::string scene;
        std::string start, words;
    };
    const Case cases[] = {
        {"tiny_dt", lattice_scene(10, "", "", R"({ "dt": 1e-12 })"), "tiny_dt.json: /solver/dt: ", "at most 100000000 frames"},
        {"sweeps", lattice_scene(1, "", "", R"({ "substeps": 10000, "iterations": 1000 })"), "sweeps.json: /solver: ",
         "substeps x iterations of at most 100000"},
        {"sweeps2", lattice_scene(1, "", "", R"({ "substeps": 1000, "iterations": 101 })"), "sweeps2.json: /solver: ", "101000"},
    };
    for (const Case& c : cases) {
        write(at(std::string(c.name) + ".json"), c.scene);
        for (const char* verb : {"validate", "run"}) {
            const Result r = std::string(verb) == "run" ? run({"run", std::string(c.name) + ".json", "--quiet", "--out", "out"})
                                                        : run({"validate", std::string(c.name) + ".json"});
            if (std::string(c.name) == "tiny_dt" && std::string(verb) == "validate") continue;  // a run's frame count
            EXPECT_EQ(r.code, 2) << c.name << " " << verb << ": " << r.err;
            one_line(r, c.start, c.words);
        }
        EXPECT_FALSE(fs::exists(at("out"))) << c.name;
    }

    // A glTF declaring a 20 GB buffer, a sparse file of that size: refused before it is read.
    {
        std::error_code ec;
        { std::ofstream(at("huge.bin")); }
        fs::resize_file(at("huge.bin"), std::uintmax_t(20) << 30, ec);
        if (!ec) {
            write(at("huge.gltf"), R"({ "asset": { "version": "2.0" }, "buffers": [ { "uri": "huge.bin", "byteLength": 21474836480 } ],
                "bufferViews": [ { "buffer": 0, "byteLength": 36 } ], "accessors": [ { "bufferView": 0, "componentType": 5126,
                "count": 3, "type": "VEC3" } ], "meshes": [ { "primitives": [ { "attributes": { "POSITION": 0 } } ] } ] })");
            write(at("huge.json"), lattice_scene(0.1, R"(, "skin": { "mesh": "huge.gltf" })"));
            Result r = run({"run", "huge.json", "--quiet", "--out", "out"}, 10);
            EXPECT_EQ(r.code, 2) << r.err;
            one_line(r, "huge.json: /bodies/0/skin/mesh: cannot load 'huge.gltf'", "file too large: 21474836480 bytes (at most");
            // The same size as the scene's mesh itself.
            fs::rename(at("huge.bin"), at("huge.obj"));
            write(at("huge2.json"), lattice_scene(0.1, R"(, "skin": { "mesh": "huge.obj" })"));
            r = run({"validate", "huge2.json"}, 10);
            EXPECT_EQ(r.code, 2) << r.err;
            one_line(r, "huge2.json: /bodies/0/skin/mesh: ", "file too large");
            // And as the scene.
            fs::rename(at("huge.obj"), at("huge3.json"));
            r = run({"validate", "huge3.json"}, 10);
            EXPECT_EQ(r.code, 2) << r.err;
            one_line(r, "huge3.json: expected a scene file of at most", "21474836480");
            fs::remove(at("huge3.json"));
        }
        EXPECT_FALSE(fs::exists(at("out")));
    }

    // A lattice the machine cannot hold: here a machine of 250 MB (address space), for a world
    // of 262144 particles and 3.3 million links. Exit 2 before anything is written, whether the
    // estimate or the allocation finds it.
    write(at("big.json"), R"({ "format": "pbdeform/scene@1", "duration": 0.02, "bodies": [ { "name": "big",
        "lattice": { "min": [0, 0, 0], "max": [6.3, 6.3, 6.3], "spacing": 0.1 }, "mass": 1, "links": { "neighbourhood": 26 } } ] })");
    for (rlim_t mb : {120, 200, 300}) {
        const Result r = run({"run", "big.json", "--quiet", "--out", "out"}, 20, [mb] {
            rlimit lim{mb << 20, mb << 20};
            ::setrlimit(RLIMIT_AS, &lim);
        });
        EXPECT_EQ(r.code, 2) << mb << " MB: " << r.err;
        one_line(r, "big.json: /bodies: ", "this machine");
        EXPECT_FALSE(fs::exists(at("out"))) << mb;
    }

    // 2 x 20000 coincident particles (a 320 KB scene): the contact pairs were quadratic
    // (gigabytes); now at most 256 a particle, in 600 MB of address space.
    {
        std::string pts;
        for (int i = 0; i < 20000; ++i) pts += i ? ",[0,0,0]" : "[0,0,0]";
        write(at("pile.json"), R"({ "format": "pbdeform/scene@1", "duration": 0.0166667, "bodies": [
            { "name": "a", "particles": { "positions": [)" + pts + R"(] }, "mass": 1, "collide_with_bodies": true },
            { "name": "b", "particles": { "positions": [)" + pts + R"(] }, "mass": 1, "collide_with_bodies": true } ] })");
        const Result r = run({"run", "pile.json", "--quiet", "--out", "pile"}, 30, [] {
            rlimit lim{rlim_t(600) << 20, rlim_t(600) << 20};
            ::setrlimit(RLIMIT_AS, &lim);
        });
        EXPECT_EQ(r.code, 0) << r.err;
        EXPECT_LT(r.max_rss_kb, 400 * 1024);
    }

    // --gltf of more frames than one .glb holds (morph targets with 32-bit sparse keys).
    fs::create_directories(at("meshes"));
    fs::copy_file(kExamples / "meshes/rounded_box.obj", at("meshes/rounded_box.obj"));
    fs::copy_file(kExamples / "skinned_cube.json", at("skinned.json"));
    const Result r = run({"run", "skinned.json", "--quiet", "--out", "out", "--duration", "2000", "--gltf", "a.glb"});
    EXPECT_EQ(r.code, 2) << r.err;
    one_line(r, "pbdeform: --gltf: ", "at most 65535 frames");
    EXPECT_FALSE(fs::exists(at("out")));
    EXPECT_FALSE(fs::exists(at("a.glb")));
}

// ---------------------------------------------------------------------------------------------
// The .glb is streamed: memory does not grow with the frames (the whole file was kept: 6.5 GB
// for 300 s), and the file is a valid animation of every frame.
TEST_F(CliRobustness, GltfIsStreamed) {
    fs::create_directories(at("meshes"));
    fs::copy_file(kExamples / "meshes/rounded_box.obj", at("meshes/rounded_box.obj"));
    fs::copy_file(kExamples / "skinned_cube.json", at("skinned.json"));
    long rss[2] = {0, 0};
    const char* durations[2] = {"0.5", "8"};
    for (int k = 0; k < 2; ++k) {
        const Result r = run({"run", "skinned.json", "--quiet", "--out", "out", "--duration", durations[k], "--gltf", "a.glb"}, 30);
        ASSERT_EQ(r.code, 0) << r.err;
        rss[k] = r.max_rss_kb;
    }
    // 480 frames of 3750 vertices: 43 MB of morph targets, none of it held.
    EXPECT_LT(rss[1] - rss[0], 12 * 1024) << rss[0] << " KB then " << rss[1] << " KB";
    const std::string file = read(at("a.glb"));
    ASSERT_GE(file.size(), 28u);
    ASSERT_EQ(file.substr(0, 4), "glTF");
    std::uint32_t total, json_len, bin_len;
    std::memcpy(&total, file.data() + 8, 4);
    std::memcpy(&json_len, file.data() + 12, 4);
    EXPECT_EQ(total, file.size());
    const json j = json::parse(file.substr(20, json_len));
    std::memcpy(&bin_len, file.data() + 20 + json_len, 4);
    EXPECT_EQ(28 + json_len + bin_len, file.size());
    EXPECT_EQ(j["buffers"][0]["byteLength"], bin_len);
    const std::size_t frames = 481;  // 0 .. 480
    EXPECT_EQ(j["meshes"][0]["primitives"][0]["targets"].size(), frames);
    const auto& weights = j["accessors"][j["animations"][0]["samplers"][0]["output"].get<std::size_t>()];
    EXPECT_EQ(weights["count"], frames * frames);
    EXPECT_EQ(weights["sparse"]["count"], frames);
    for (const auto& view : j["bufferViews"])
        EXPECT_LE(view["byteOffset"].get<std::size_t>() + view["byteLength"].get<std::size_t>(), bin_len);
    // No scratch file left behind.
    for (const auto& e : fs::directory_iterator(dir_)) EXPECT_EQ(e.path().filename().string().find(".bin-"), std::string::npos);
}

// ---------------------------------------------------------------------------------------------
// Silent data loss: every write checked, exit 1 naming the file, and no summary.json.
TEST_F(CliRobustness, EveryWriteIsChecked) {
    write(at("scene.json"), lattice_scene(0.5, "", R"(, "colliders": [ { "type": "plane" } ])"));
    fs::create_directories(at("meshes"));
    fs::copy_file(kExamples / "meshes/rounded_box.obj", at("meshes/rounded_box.obj"));
    fs::copy_file(kExamples / "skinned_cube.json", at("skinned.json"));
    const auto no_summary = [&](const fs::path& out) { EXPECT_FALSE(fs::exists(out / "summary.json")) << out; };

    // A full disk, as a file size limit: OBJ frames, stats.csv, final.json each hit it.
    struct Full {
        rlim_t bytes;
        std::vector<std::string> extra;
        std::string file;
    };
    for (const Full& c : {Full{500, {"--obj-every", "1"}, "frames/00000.obj"}, Full{4000, {"--duration", "5"}, "stats.csv"},
                          Full{400, {"--duration", "0.05"}, "final.json"}}) {
        fs::remove_all(at("full"));
        std::vector<std::string> args = {"run", "scene.json", "--quiet", "--out", "full"};
        args.insert(args.end(), c.extra.begin(), c.extra.end());
        const Result r = run(args, 20, [b = c.bytes] { ignore_sigxfsz_and_cap_files(b); });
        EXPECT_EQ(r.code, 1) << c.file << ": " << r.err;
        one_line(r, "pbdeform: cannot write full/" + c.file, "File too large");
        no_summary(at("full"));
        EXPECT_FALSE(fs::exists(at("full") / c.file)) << c.file;
    }
    // /dev/full as the --gltf and as the snapshot: ENOSPC.
    Result r = run({"run", "skinned.json", "--quiet", "--out", "g", "--duration", "0.1", "--gltf", "/dev/full"});
    EXPECT_EQ(r.code, 1) << r.err;
    one_line(r, "pbdeform: --gltf: /dev/full: ", "No space left on device");
    no_summary(at("g"));
    r = run({"run", "scene.json", "--quiet", "--out", "s", "--snapshot-at", "0.2", "/dev/full"});
    EXPECT_EQ(r.code, 1) << r.err;
    one_line(r, "pbdeform: cannot write /dev/full: ", "No space left on device");
    no_summary(at("s"));
    // A FIFO nobody reads, as the --gltf and as the snapshot: refused, not blocked on.
    ASSERT_EQ(::mkfifo(at("pipe").c_str(), 0644), 0);
    r = run({"run", "skinned.json", "--quiet", "--out", "p", "--duration", "0.1", "--gltf", "pipe"}, 10);
    EXPECT_EQ(r.code, 1) << r.err;
    one_line(r, "pbdeform: cannot write pipe: ", "FIFO");
    r = run({"run", "scene.json", "--quiet", "--out", "p", "--snapshot-at", "0.2", "pipe"}, 10);
    EXPECT_EQ(r.code, 1) << r.err;
    one_line(r, "pbdeform: cannot write pipe: ", "No such device or address");
    no_summary(at("p"));
    // /dev/null takes everything: a run that discards its glb is fine.
    r = run({"run", "skinned.json", "--quiet", "--out", "n", "--duration", "0.1", "--gltf", "/dev/null"});
    EXPECT_EQ(r.code, 0) << r.err;

    // Paths that cannot be written, found before the run: --out under a file or in /proc,
    // frames that is a file, stats.csv that is a directory, a --gltf in a missing folder.
    write(at("plain_file"), "x");
    fs::create_directories(at("framesfile"));
    write(at("framesfile/frames"), "x");
    fs::create_directories(at("statsdir/stats.csv"));
    struct Bad {
        std::vector<std::string> args;
        std::string start, words;
    };
    for (const Bad& c : {Bad{{"--out", "plain_file/out"}, "pbdeform: cannot write plain_file/out", "directory"},
                         Bad{{"--out", "/proc/pbdeform-no"}, "pbdeform: cannot write /proc/pbdeform-no", ""},
                         Bad{{"--out", "framesfile", "--obj-every", "2"}, "pbdeform: cannot write framesfile/frames", ""},
                         Bad{{"--out", "statsdir"}, "pbdeform: cannot write statsdir/stats.csv", "directory"}}) {
        std::vector<std::string> args = {"run", "scene.json", "--quiet"};
        args.insert(args.end(), c.args.begin(), c.args.end());
        r = run(args);
        EXPECT_EQ(r.code, 1) << c.start << ": " << r.err;
        one_line(r, c.start, c.words);
    }
    no_summary(at("framesfile"));
    no_summary(at("statsdir"));
    r = run({"run", "skinned.json", "--quiet", "--out", "m", "--duration", "0.1", "--gltf", "missing/a.glb"});
    EXPECT_EQ(r.code, 1) << r.err;
    one_line(r, "pbdeform: --gltf: missing/a.glb: cannot write", "No such file");

    // A failed run leaves the previous run's complete files as they were.
    ASSERT_EQ(run({"run", "scene.json", "--quiet", "--out", "prev"}).code, 0);
    const std::string final_before = read(at("prev/final.json")), stats_before = read(at("prev/stats.csv"));
    r = run({"run", "scene.json", "--quiet", "--out", "prev", "--duration", "0.4"}, 20, [] { ignore_sigxfsz_and_cap_files(600); });
    EXPECT_EQ(r.code, 1) << r.err;
    EXPECT_EQ(read(at("prev/final.json")), final_before);
    EXPECT_EQ(read(at("prev/stats.csv")), stats_before);
    no_summary(at("prev"));
}

// ---------------------------------------------------------------------------------------------
// Torn files: every output under its own name is complete or absent, whenever the run is
// stopped; SIGINT / SIGTERM finish the frame and write the outputs of the frames done.

// Checks `out`: stats.csv rows whole, summary.json and final.json valid JSON, every OBJ frame
// holding all `particles` vertices. Returns the number of stats rows (-1: no stats.csv).
long check_outputs(const fs::path& out, std::size_t particles) {
    long rows = -1;
    if (fs::exists(out / "stats.csv")) {
        std::istringstream in(read(out / "stats.csv"));
        std::string line;
        std::getline(in, line);
        EXPECT_EQ(line, "t,kinetic_energy,max_penetration,broken_links,max_link_strain,wall_ms");
        rows = 0;
        while (std::getline(in, line)) {
            EXPECT_EQ(std::count(line.begin(), line.end(), ','), 5) << line;
            ++rows;
        }
        EXPECT_TRUE(read(out / "stats.csv").back() == '\n');
    }
    for (const char* f : {"summary.json", "final.json"})
        if (fs::exists(out / f)) {
            EXPECT_TRUE(json::accept(read(out / f))) << f;
        }
    if (fs::exists(out / "final.json")) {
        EXPECT_EQ(parse_file(out / "final.json")["bodies"][0]["positions"].size(), particles);
    }
    if (fs::exists(out / "summary.json")) {
        EXPECT_TRUE(fs::exists(out / "final.json"));
        EXPECT_TRUE(fs::exists(out / "stats.csv"));
        EXPECT_EQ(parse_file(out / "summary.json")["frames"].get<long>(), rows);
    }
    if (fs::exists(out / "frames"))
        for (const auto& e : fs::directory_iterator(out / "frames")) {
            const std::string name = e.path().filename().string();
            if (name[0] == '.') continue;  // a temporary file, never an output
            const std::string text = read(e.path());
            EXPECT_EQ(std::size_t(std::count(text.begin(), text.end(), 'v')), particles) << name;
            EXPECT_TRUE(!text.empty() && text.back() == '\n') << name;
        }
    return rows;
}

TEST_F(CliRobustness, OutputsAreWholeOrAbsent) {
    write(at("long.json"), long_scene());
    const std::size_t particles = 18 * 18 * 18;
    // SIGTERM and SIGINT: stop at the end of the frame, outputs whole, "interrupted", 143 / 130.
    for (int sig : {SIGTERM, SIGINT}) {
        const fs::path out = at(sig == SIGTERM ? "term" : "int");
        const auto t0 = std::chrono::steady_clock::now();
        const pid_t pid = spawn({"run", "long.json", "--quiet", "--out", out.filename().string(), "--obj-every", "7"});
        std::this_thread::sleep_for(std::chrono::milliseconds(700));
        ::kill(pid, sig);
        const Result r = wait(pid, t0);
        EXPECT_EQ(r.code, 128 + sig) << r.err;
        const json summary = parse_file(out / "summary.json");
        EXPECT_EQ(summary["interrupted"], true);
        EXPECT_EQ(summary["finite"], true);
        EXPECT_GT(summary["frames"].get<long>(), 0);
        EXPECT_LT(summary["frames"].get<long>(), 60000);
        EXPECT_EQ(check_outputs(out, particles), summary["frames"].get<long>());
        EXPECT_NE(r.err.find(sig == SIGTERM ? "SIGTERM" : "SIGINT"), std::string::npos) << r.err;
    }
    // A complete run not stopped: "interrupted": false.
    write(at("short.json"), lattice_scene(0.3));
    ASSERT_EQ(run({"run", "short.json", "--quiet", "--out", "whole"}).code, 0);
    EXPECT_EQ(parse_file(at("whole/summary.json"))["interrupted"], false);

    // SIGKILL at chosen points of a run of about 0.4 s (stepping, writing frames, the end):
    // what is there is whole. The previous run's files stay until replaced by complete ones.
    std::string medium = long_scene();
    medium.replace(medium.find("\"duration\": 1000"), 16, "\"duration\": 4");
    write(at("medium.json"), medium);
    const auto t0 = std::chrono::steady_clock::now();
    ASSERT_EQ(wait(spawn({"run", "medium.json", "--quiet", "--out", "base", "--obj-every", "20"}), t0).code, 0);
    const double full = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const std::string prev_final = read(at("base/final.json"));
    for (double fraction : {0.05, 0.3, 0.6, 0.9, 0.97, 1.0, 1.05}) {
        const fs::path out = at("kill" + std::to_string(int(fraction * 100)));
        fs::copy(at("base"), out, fs::copy_options::recursive);
        const auto start = std::chrono::steady_clock::now();
        const pid_t pid = spawn({"run", "medium.json", "--quiet", "--out", out.filename().string(), "--obj-every", "20"});
        std::this_thread::sleep_for(std::chrono::duration<double>(fraction * full));
        ::kill(pid, SIGKILL);
        const Result r = wait(pid, start);
        EXPECT_TRUE(r.code == -SIGKILL || r.code == 0) << r.code;
        check_outputs(out, particles);
        // final.json: the previous run's or the new one's, never torn; summary.json only
        // with the new, complete, outputs.
        const std::string now = read(out / "final.json");
        if (!fs::exists(out / "summary.json")) EXPECT_TRUE(now == prev_final || json::accept(now)) << fraction;
        else EXPECT_EQ(parse_file(out / "summary.json")["interrupted"], false);
    }
    // A later run removes the temporary files a killed one left behind.
    ASSERT_EQ(run({"run", "short.json", "--quiet", "--out", "kill30"}).code, 0);
    for (const auto& e : fs::directory_iterator(at("kill30")))
        EXPECT_EQ(e.path().filename().string().find(".tmp-"), std::string::npos) << e.path();
}

// ---------------------------------------------------------------------------------------------
// Reading outside the scene: glTF buffers and images and the scene's meshes resolve inside
// its folder unless --allow-outside; data: URIs are fine.
TEST_F(CliRobustness, NothingIsReadOutsideTheScene) {
    const fs::path scene = at("scene"), outside = at("outside");
    fs::create_directories(scene / "sub");
    fs::create_directories(outside);
    // A triangle over the lattice as a binary buffer: 3 positions then 3 indices.
    std::string bin(48, '\0');
    const float pos[9] = {0, 0.05f, 0, 0.2f, 0.05f, 0, 0, 0.25f, 0};
    const std::uint32_t idx[3] = {0, 1, 2};
    std::memcpy(bin.data(), pos, 36);
    std::memcpy(bin.data() + 36, idx, 12);
    write(outside / "tri.bin", bin);
    write(scene / "tri.bin", bin);
    write(outside / "secret.txt", std::string(48, 'S'));
    const auto gltf = [](const std::string& uri, const std::string& images = "") {
        return R"({ "asset": { "version": "2.0" }, "buffers": [ { "uri": ")" + uri + R"(", "byteLength": 48 } ],
            "bufferViews": [ { "buffer": 0, "byteOffset": 0, "byteLength": 36 }, { "buffer": 0, "byteOffset": 36, "byteLength": 12 } ],
            "accessors": [ { "bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3" },
                           { "bufferView": 1, "componentType": 5125, "count": 3, "type": "SCALAR" } ],
            "meshes": [ { "primitives": [ { "attributes": { "POSITION": 0 }, "indices": 1 } ] } ])" +
               images + " }";
    };
    static const char kB64[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    std::string b64;
    for (std::size_t i = 0; i < bin.size(); i += 3) {
        const std::uint32_t v = std::uint32_t(static_cast<unsigned char>(bin[i])) << 16 |
                                std::uint32_t(static_cast<unsigned char>(bin[i + 1])) << 8 | static_cast<unsigned char>(bin[i + 2]);
        for (int k = 3; k >= 0; --k) b64 += kB64[(v >> (6 * k)) & 63];
    }
    write(scene / "ok.gltf", gltf("tri.bin"));
    write(scene / "sub/ok.gltf", gltf("../tri.bin"));  // up, but still inside the scene's folder
    write(scene / "data.gltf", gltf("data:application/octet-stream;base64," + b64));
    write(scene / "dotdot.gltf", gltf("../outside/tri.bin"));
    write(scene / "passwd.gltf", gltf("../../../../../../../../etc/passwd"));
    write(scene / "absolute.gltf", gltf((outside / "secret.txt").string()));
    write(scene / "encoded.gltf", gltf("%2e%2e/outside/tri.bin"));
    write(scene / "image.gltf", gltf("tri.bin", R"(, "images": [ { "uri": "../outside/texture.png" } ])"));
    write(scene / "shell.gltf", gltf("$(touch pwned)tri.bin"));
    fs::create_symlink(outside / "tri.bin", scene / "link.bin");
    write(scene / "symlink.gltf", gltf("link.bin"));
    fs::create_directory_symlink(outside, scene / "linkdir");
    write(outside / "x.gltf", gltf("tri.bin"));
    fs::copy_file(kExamples / "meshes/rounded_box.obj", outside / "box.obj");

    struct Case {
        std::string mesh;
        bool inside;
    };
    const Case cases[] = {{"ok.gltf", true},
                          {"sub/ok.gltf", true},
                          {"data.gltf", true},
                          {"dotdot.gltf", false},
                          {"passwd.gltf", false},
                          {"absolute.gltf", false},
                          {"encoded.gltf", false},
                          {"image.gltf", false},
                          {"symlink.gltf", false},
                          {"../outside/x.gltf", false},
                          {(outside / "x.gltf").string(), false},
                          {"linkdir/x.gltf", false},
                          {"sub/../../outside/box.obj", false}};
    for (const Case& c : cases) {
        write(scene / "s.json", lattice_scene(0.05, R"(, "skin": { "mesh": ")" + c.mesh + R"(" })"));
        // From the scene's folder too, where a glTF's folder is "" and an absolute URI was read as is.
        for (const bool from_inside : {false, true}) {
            const std::string file = from_inside ? "s.json" : "scene/s.json";
            std::vector<std::string> args = {"run", file, "--quiet", "--out", (dir_ / "out").string(), "--obj-every", "1"};
            const fs::path cwd = dir_;
            if (from_inside) dir_ = scene;
            Result r = run(args);
            dir_ = cwd;
            if (c.inside) {
                EXPECT_EQ(r.code, 0) << c.mesh << ": " << r.err;
            } else {
                EXPECT_EQ(r.code, 2) << c.mesh << ": " << r.err;
                one_line(r, file + ": /bodies/0/skin/mesh: cannot load", "outside the folders this scene may read");
                EXPECT_NE(r.err.find("--allow-outside"), std::string::npos) << r.err;
                EXPECT_EQ(r.err.find("SSSS"), std::string::npos) << r.err;  // the secret's bytes are not echoed
                EXPECT_FALSE(fs::exists(at("out"))) << c.mesh;
            }
            fs::remove_all(at("out"));
        }
    }
    // A URI that a shell would expand is only a (missing) file name: nothing runs.
    write(scene / "s.json", lattice_scene(0.05, R"(, "skin": { "mesh": "shell.gltf" })"));
    for (const bool from_inside : {false, true}) {
        const fs::path cwd = dir_;
        if (from_inside) dir_ = scene;
        const Result r = run({"validate", from_inside ? "s.json" : "scene/s.json"});
        dir_ = cwd;
        EXPECT_EQ(r.code, 2) << r.err;
        EXPECT_NE(r.err.find("File not found"), std::string::npos) << r.err;
    }
    EXPECT_FALSE(fs::exists(scene / "pwned"));
    EXPECT_FALSE(fs::exists(at("pwned")));
    // --allow-outside opens the outside folder (and only it).
    for (const std::string& mesh :
         std::vector<std::string>{"dotdot.gltf", "symlink.gltf", "../outside/x.gltf", "linkdir/x.gltf", (outside / "x.gltf").string()}) {
        write(scene / "s.json", lattice_scene(0.05, R"(, "skin": { "mesh": ")" + mesh + R"(" })"));
        Result r = run({"validate", "scene/s.json", "--allow-outside", outside.string()});
        EXPECT_EQ(r.code, 0) << mesh << ": " << r.err;
        r = run({"run", "scene/s.json", "--quiet", "--out", "out", "--allow-outside", "outside"});
        EXPECT_EQ(r.code, 0) << mesh << ": " << r.err;
    }
    write(scene / "s.json", lattice_scene(0.05, R"(, "skin": { "mesh": "passwd.gltf" })"));
    Result r = run({"validate", "scene/s.json", "--allow-outside", outside.string()});
    EXPECT_EQ(r.code, 2) << r.err;
    // A mesh collider and a mesh cage are confined the same way.
    write(scene / "c.json", lattice_scene(0.05, "", R"(, "colliders": [ { "type": "mesh", "mesh": "../outside/box.obj" } ])"));
    r = run({"validate", "scene/c.json"});
    EXPECT_EQ(r.code, 2) << r.err;
    one_line(r, "scene/c.json: /colliders/0/mesh: ", "outside");
    write(scene / "m.json", R"({ "bodies": [ { "mesh_cage": { "mesh": ")" + (outside / "box.obj").string() +
                                R"(", "spacing": 0.2 }, "mass": 1 } ] })");
    r = run({"validate", "scene/m.json"});
    EXPECT_EQ(r.code, 2) << r.err;
    one_line(r, "scene/m.json: /bodies/0/mesh_cage/mesh: ", "outside");
    r = run({"validate", "scene/m.json", "--allow-outside", (outside / "box.obj").string()});
    EXPECT_EQ(r.code, 0) << r.err;
}

// ---------------------------------------------------------------------------------------------
// Non-finite results: finite:false, exit 1 naming the body or collider and the time.
TEST_F(CliRobustness, NonFiniteResultsAreReported) {
    // A kinematic box at 3e38 m/s: its centre overflows after 1.1 s.
    write(at("box.json"), lattice_scene(2, "", R"(, "colliders": [ { "type": "box", "center": [5, 0, 0],
        "half_extents": [0.1, 0.1, 0.1], "kinematic": { "velocity": [3e38, 0, 0] } } ])"));
    Result r = run({"run", "box.json", "--quiet", "--out", "box"});
    EXPECT_EQ(r.code, 1) << r.err;
    one_line(r, "box.json: the state stopped being finite: collider 0 (box), at t = ", " s");
    json summary = parse_file(at("box/summary.json"));
    EXPECT_EQ(summary["finite"], false);
    EXPECT_TRUE(summary["colliders"][0]["center"][0].is_null());
    EXPECT_EQ(summary["non_finite"]["where"], "collider 0 (box)");

    // Particles at 1e30 m/s: positions finite, the kinetic energy is not.
    write(at("fast.json"), R"({ "format": "pbdeform/scene@1", "duration": 0.5, "bodies": [ { "name": "fast",
        "particles": { "positions": [[0, 0, 0], [1, 0, 0]] }, "mass": 1, "velocity": [1e30, 0, 0] } ] })");
    r = run({"run", "fast.json", "--quiet", "--out", "fast"});
    EXPECT_EQ(r.code, 1) << r.err;
    one_line(r, "fast.json: the state stopped being finite: body 'fast', particle 0", "kinetic energy");
    summary = parse_file(at("fast/summary.json"));
    EXPECT_EQ(summary["finite"], false);
    EXPECT_EQ(summary["frames"], 1);
    EXPECT_NE(read(at("fast/stats.csv")).find(",inf,"), std::string::npos);

    // A dynamic ball at 2e19 m/s: its kinetic energy overflows.
    write(at("ball.json"), lattice_scene(0.5, "", R"(, "colliders": [ { "type": "sphere", "center": [5, 5, 5], "radius": 0.1,
        "mass": 1, "velocity": [2e19, 0, 0] } ])"));
    r = run({"run", "ball.json", "--quiet", "--out", "ball"});
    EXPECT_EQ(r.code, 1) << r.err;
    EXPECT_NE(r.err.find("collider 0 (sphere"), std::string::npos) << r.err;
    EXPECT_EQ(parse_file(at("ball/summary.json"))["finite"], false);

    // Finite scenes stay finite:true.
    write(at("calm.json"), lattice_scene(0.2));
    ASSERT_EQ(run({"run", "calm.json", "--quiet", "--out", "calm"}).code, 0);
    EXPECT_EQ(parse_file(at("calm/summary.json"))["finite"], true);

    // --duration 1e18 ran 0 frames and exited 0: refused, as are inf, nan and 2e6.
    for (const char* d : {"1e18", "inf", "nan", "2e6", "-1"}) {
        r = run({"run", "calm.json", "--quiet", "--out", "d", "--duration", d});
        EXPECT_EQ(r.code, 2) << d << ": " << r.err;
        EXPECT_EQ(r.err.rfind("pbdeform: --duration needs a number of seconds in [0, 1e6]", 0), 0u) << r.err;
        EXPECT_FALSE(fs::exists(at("d")));
    }
}

// ---------------------------------------------------------------------------------------------
// Accepted nonsense, now refused or made harmless.
TEST_F(CliRobustness, NonsenseIsRefused) {
    const std::string scene_text = lattice_scene(0.5, "", R"(, "colliders": [ { "type": "plane" } ])");
    write(at("scene.json"), scene_text);
    fs::create_directories(at("meshes"));
    fs::copy_file(kExamples / "meshes/rounded_box.obj", at("meshes/rounded_box.obj"));
    fs::copy_file(kExamples / "skinned_cube.json", at("skinned.json"));

    // Outputs onto inputs: the scene, the snapshot restored, a mesh the scene reads; two
    // outputs onto one file.
    ASSERT_EQ(run({"run", "scene.json", "--quiet", "--out", "o", "--snapshot-at", "0.2", "a.snap"}).code, 0);
    const std::string snap = read(at("a.snap"));
    struct Onto {
        std::vector<std::string> args;
        std::string words;
    };
    for (const Onto& c : {Onto{{"run", "scene.json", "--snapshot-at", "0.3", "scene.json"}, "it is the scene"},
                          Onto{{"run", "scene.json", "--snapshot-at", "0.3", "./scene.json"}, "it is the scene"},
                          Onto{{"run", "scene.json", "--restore", "a.snap", "--snapshot-at", "0.3", "a.snap"}, "it is the snapshot"},
                          Onto{{"run", "skinned.json", "--gltf", "meshes/rounded_box.obj"}, "a mesh the scene reads"},
                          Onto{{"run", "skinned.json", "--gltf", "skinned.json"}, "it is the scene"},
                          Onto{{"run", "scene.json", "--snapshot-at", "0.3", "x/stats.csv", "--out", "x"}, "name one file"}}) {
        std::vector<std::string> args = c.args;
        if (std::find(args.begin(), args.end(), "--out") == args.end()) args.insert(args.end(), {"--out", "onto"});
        args.push_back("--quiet");
        const Result r = run(args);
        EXPECT_EQ(r.code, 2) << c.words << ": " << r.err;
        EXPECT_NE(r.err.find(c.words), std::string::npos) << r.err;
        EXPECT_FALSE(fs::exists(at("onto")));
    }
    EXPECT_EQ(read(at("scene.json")), scene_text);
    EXPECT_EQ(read(at("a.snap")), snap);
    // The scene as the out folder's stats.csv.
    fs::create_directories(at("here"));
    write(at("here/stats.csv"), scene_text);
    Result r = run({"run", "here/stats.csv", "--quiet", "--out", "here"});
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_EQ(read(at("here/stats.csv")), scene_text);

    // Duplicate keys, at their pointer, wherever they are.
    struct Dup {
        std::string text, pointer;
    };
    for (const Dup& c : {Dup{R"({ "duration": 1, "duration": 2 })", "/duration"},
                         Dup{R"({ "solver": { "substeps": 10, "dt": 0.01, "substeps": 20 } })", "/solver/substeps"},
                         Dup{lattice_scene(1, R"(, "mass": 2)"), "/bodies/0/mass"},
                         Dup{R"({ "bodies": [ { "name": "a", "particles": { "positions": [[0,0,0]], "positions": [[1,1,1]] } } ] })",
                             "/bodies/0/particles/positions"},
                         Dup{R"({ "a/b": 1, "a/b": 2 })", "/a~1b"}}) {
        write(at("dup.json"), c.text);
        r = run({"validate", "dup.json"});
        EXPECT_EQ(r.code, 2) << c.pointer << ": " << r.err;
        one_line(r, "dup.json: " + c.pointer + ": ", "duplicate key");
    }

    // Snapshots: from another scene with the same particle count (another mass), without the
    // scene hash (the World's own bytes, junk); the same scene with another duration and
    // thread count is the same scene.
    write(at("heavier.json"), lattice_scene(0.5, R"(, "damping": 0.5)", R"(, "colliders": [ { "type": "plane" } ])"));
    r = run({"run", "heavier.json", "--quiet", "--out", "h", "--restore", "a.snap"});
    EXPECT_EQ(r.code, 2) << r.err;
    one_line(r, "a.snap: a snapshot of another scene", "settings hash");
    EXPECT_FALSE(fs::exists(at("h")));
    write(at("raw.snap"), snap.substr(0, snap.size() - 24));
    r = run({"run", "scene.json", "--quiet", "--out", "h", "--restore", "raw.snap"});
    EXPECT_EQ(r.code, 2) << r.err;
    one_line(r, "raw.snap: expected a snapshot written by `pbdeform run --snapshot-at`", "scene hash");
    write(at("longer.json"), lattice_scene(0.8, "", R"(, "colliders": [ { "type": "plane" } ])", R"({ "threads": 2 })"));
    r = run({"run", "longer.json", "--quiet", "--out", "longer", "--restore", "a.snap"});
    EXPECT_EQ(r.code, 0) << r.err;
    // --restore of a folder is bad input (it was exit 1).
    fs::create_directories(at("snapdir"));
    r = run({"run", "scene.json", "--quiet", "--out", "h", "--restore", "snapdir"});
    EXPECT_EQ(r.code, 2) << r.err;
    one_line(r, "snapdir: cannot read the snapshot", "a directory");

    // A body name with newlines: OBJ frames keep one object line per body and every vertex.
    write(at("names.json"), R"({ "format": "pbdeform/scene@1", "duration": 0.05, "bodies": [
        { "name": "evil\nv 9 9 9\nf 1 2 3", "particles": { "positions": [[0, 1, 0], [1, 1, 0]] }, "mass": 1 },
        { "name": "back\\slash\r\tend", "particles": { "positions": [[3, 1, 0]] }, "mass": 1 } ] })");
    r = run({"run", "names.json", "--quiet", "--out", "names", "--obj-every", "1"});
    ASSERT_EQ(r.code, 0) << r.err;
    {
        std::istringstream in(read(at("names/frames/00003.obj")));
        int objects = 0, vertices = 0;
        for (std::string line; std::getline(in, line);) {
            const std::string tag = line.substr(0, line.find(' '));
            EXPECT_TRUE(tag == "o" || tag == "v" || tag == "l") << line;
            objects += tag == "o", vertices += tag == "v";
        }
        EXPECT_EQ(objects, 2);
        EXPECT_EQ(vertices, 3);
        EXPECT_EQ(parse_file(at("names/summary.json"))["bodies"][0]["name"], "evil\nv 9 9 9\nf 1 2 3");
    }
    // A name with a newline in a message stays one line.
    write(at("names_bad.json"), R"({ "bodies": [ { "name": "two\nlines", "particles": { "positions": [[0, 1, 0], [0, 1, 0]] },
        "links": { "pairs": [[0, 1]], "break": 0.1 } } ] })");
    r = run({"validate", "names_bad.json"});
    EXPECT_EQ(r.code, 2);
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;

    // A file name with a newline, and one with bytes that are not UTF-8: one line, escaped.
    const std::string odd = std::string("new\nline\xff\xfe.json");
    write(at(odd), R"({ "unknown": 1 })");
    r = run({"validate", odd});
    EXPECT_EQ(r.code, 2);
    one_line(r, "new\\nline\\xff\\xfe.json: /unknown: ", "unknown key");
    r = run({"run", odd, "--quiet", "--out", "odd"});
    EXPECT_EQ(r.code, 2);
    one_line(r, "new\\nline\\xff\\xfe.json: /unknown: ", "unknown key");
    // Invalid UTF-8 inside the scene: the parser's "last read" is escaped, not echoed.
    for (const std::string& bad : {std::string("{ \"dura\xfftion\": 1 }"), std::string("{ \"name\": \"\xc0\xaf\" }"),
                                  std::string("{ \"x\": \"\xed\xa0\x80\" }")}) {
        write(at("utf.json"), bad);
        r = run({"validate", "utf.json"});
        EXPECT_EQ(r.code, 2);
        EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
        for (unsigned char ch : r.err) EXPECT_LT(ch, 0x80) << r.err;  // these messages hold no other UTF-8
        EXPECT_NE(r.err.find("\\x"), std::string::npos) << r.err;
    }
    // Valid UTF-8 passes through as it is.
    write(at("caf\xc3\xa9.json"), R"({ "unknown": 1 })");
    r = run({"validate", "caf\xc3\xa9.json"});
    one_line(r, "caf\xc3\xa9.json: /unknown", "unknown key");

    // 1e400 at its own line (it was reported at line 1), and other overflows.
    for (const auto& [text, line] : std::vector<std::pair<std::string, std::string>>{
             {"{\n  \"format\": \"pbdeform/scene@1\",\n  \"duration\":\n    1e400\n}", "line 4"},
             {"{\n\n\n\n\n  \"solver\": { \"dt\": -1e999 } }", "line 6"},
             {"{ \"duration\": 1e400 }", "line 1"}}) {
        write(at("overflow.json"), text);
        r = run({"validate", "overflow.json"});
        EXPECT_EQ(r.code, 2);
        one_line(r, "overflow.json: " + line + ", column ", "number overflow");
    }
}

}  // namespace
