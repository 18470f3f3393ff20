// Determinism and snapshots: the same scene gives the same bits on every run and thread
// count, and save / restore / continue gives the bits of never having stopped.
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "pbdeform/scene.h"
#include "pbdeform/world.h"

namespace fs = std::filesystem;
using namespace pbdeform;

namespace {

// A plastic, breakable lattice on the ground, hit by a dynamic ball that spawns mid-run and
// by a Neo-Hookean tet block, beside a kinematic box: every kind of state a snapshot carries.
std::string scene_json(const char* sweep = "shuffled", int iterations = 1, double duration = 0.5) {
    std::ostringstream s;
    s << R"({ "format": "pbdeform/scene@1", "duration": )" << duration << R"(,
      "solver": { "dt": 0.0166667, "substeps": 8, "iterations": )" << iterations << R"(, "sweep": ")" << sweep << R"(", "seed": 7 },
      "bodies": [ { "name": "block", "lattice": { "min": [-0.25, 0.0, -0.25], "max": [0.25, 0.5, 0.25], "spacing": 0.05 },
                    "mass": 2.0, "friction": 0.6, "damping": 0.2,
                    "links": { "neighbourhood": 26, "compliance": 1e-5, "plastic": { "yield": 0.01, "max": 0.2, "creep": 5 }, "break": 0.08 } },
                  { "name": "jelly", "lattice": { "min": [0.4, 0.0, -0.1], "max": [0.6, 0.2, 0.1], "spacing": 0.1 }, "mass": 1.0,
                    "velocity": [-2, 0, 0], "tets": { "model": "neo_hookean", "youngs_modulus": 2e5, "poisson": 0.3 } } ],
      "colliders": [ { "type": "plane", "normal": [0, 1, 0], "offset": 0 },
                     { "type": "sphere", "center": [-1.0, 0.3, 0], "radius": 0.12, "mass": 5, "velocity": [25, 0, 0], "spawn_time": 0.1 },
                     { "type": "box", "center": [0.8, 0.1, 0], "half_extents": [0.1, 0.1, 0.3], "kinematic": { "velocity": [-1, 0, 0] } } ] })";
    return s.str();
}

World make(const std::string& json) {
    auto r = io::parse_scene(json, "snapshot.json");
    if (!r.ok()) throw std::runtime_error(r.errors.front());
    return io::make_world(*r.scene);
}

// Everything observable, as raw bits, so "equal" means bit for bit.
std::vector<std::byte> observe(const World& w) {
    std::vector<std::byte> out;
    auto put = [&](const void* p, std::size_t n) {
        const auto* b = static_cast<const std::byte*>(p);
        out.insert(out.end(), b, b + n);
    };
    const double t = w.time(), ke = w.kinetic_energy();
    put(&t, sizeof t), put(&ke, sizeof ke);
    for (std::size_t b = 0; b < w.body_count(); ++b) {
        const BodyId id = w.body_at(b);
        const auto p = w.positions(id), v = w.velocities(id);
        const auto rest = w.link_rest_lengths(id);
        put(p.data(), p.size() * sizeof(Vec3)), put(v.data(), v.size() * sizeof(Vec3));
        put(rest.data(), rest.size() * sizeof(float));
        const std::size_t broken = w.broken_link_count(id);
        put(&broken, sizeof broken);
    }
    for (std::size_t c = 0; c < w.collider_count(); ++c) {
        const ColliderState st = w.collider_state(w.collider_at(c));
        put(&st.position, sizeof st.position), put(&st.rotation, sizeof st.rotation);
        put(&st.velocity, sizeof st.velocity), put(&st.angular_velocity, sizeof st.angular_velocity);
    }
    return out;
}

void run(World& w, int frames) {
    for (int f = 0; f < frames; ++f) w.step(0.0166667f);
}

struct Variant {
    const char* sweep;
    int iterations;
};

class SnapshotContinue : public ::testing::TestWithParam<Variant> {};

TEST_P(SnapshotContinue, RestoreAndContinueIsBitIdentical) {
    const std::string json = scene_json(GetParam().sweep, GetParam().iterations);
    World straight = make(json);
    run(straight, 30);

    World first = make(json);
    run(first, 12);  // past the ball's spawn: contacts, plastic flow and moving colliders live
    const std::vector<std::byte> snap = first.save_snapshot();
    World resumed = make(json);
    resumed.restore_snapshot(snap);
    EXPECT_EQ(observe(resumed), observe(first));
    run(resumed, 18);
    EXPECT_EQ(observe(resumed), observe(straight));
    EXPECT_GT(straight.kinetic_energy(), 0.0);

    // Rewinding a world that went on is the same as restoring a fresh one.
    run(first, 5);
    first.restore_snapshot(snap);
    run(first, 18);
    EXPECT_EQ(observe(first), observe(straight));
}

INSTANTIATE_TEST_SUITE_P(Sweeps, SnapshotContinue,
                         ::testing::Values(Variant{"shuffled", 1}, Variant{"symmetric", 1}, Variant{"shuffled", 3}),
                         [](const auto& test_info) {
                             return std::string(test_info.param.sweep) + "_" + std::to_string(test_info.param.iterations);
                         });

TEST(Snapshot, SameBitsOnEveryThreadCount) {
    const std::string json = scene_json();
    World serial = make(json);
    run(serial, 20);
    const auto expected = observe(serial);
    for (int threads : {1, 2, 4}) {
        World w = make(json);
        auto exec = make_tbb_executor(threads);
        w.set_executor(exec.get());
        run(w, 20);
        EXPECT_EQ(observe(w), expected) << threads << " threads";
    }
}

TEST(Snapshot, RefusesWhatDoesNotFitAndLeavesTheWorldAlone) {
    World w = make(scene_json());
    run(w, 3);
    const std::vector<std::byte> good = w.save_snapshot();
    run(w, 2);
    const auto before = observe(w);

    auto refused = [&](std::vector<std::byte> bytes, const char* words) {
        try {
            w.restore_snapshot(bytes);
            ADD_FAILURE() << "accepted: " << words;
        } catch (const std::invalid_argument& e) {
            EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
        }
        EXPECT_EQ(observe(w), before) << words;
    };
    refused({}, "not a pbdeform snapshot");
    refused(std::vector<std::byte>(good.begin(), good.begin() + 100), "checksum");
    auto flipped = good;
    flipped[flipped.size() / 2] ^= std::byte{1};
    refused(flipped, "checksum");
    auto magic = good;
    magic[0] = std::byte{'X'};
    refused(magic, "not a pbdeform snapshot");
    auto version = good;
    version[8] = std::byte{99};
    refused(version, "version");

    // A snapshot of another world: other particle count, other colliders.
    World other = make(R"({ "bodies": [ { "particles": { "positions": [[0,1,0],[0,2,0]] } } ] })");
    refused(other.save_snapshot(), "particles");
    std::string fewer = scene_json();
    fewer.replace(fewer.rfind(',', fewer.find(R"({ "type": "box")")), std::string::npos, " ] }");
    refused(make(fewer).save_snapshot(), "colliders");

    // The world still steps exactly as before the refusals.
    World twin = make(scene_json());
    run(twin, 5);
    run(w, 4), run(twin, 4);
    EXPECT_EQ(observe(w), observe(twin));
}

// ---- the command ----

int run_cli(const std::string& args, std::string* err = nullptr) {
    const fs::path log = fs::temp_directory_path() / ("pbdeform-snap-cli-" + std::to_string(::getpid()) + ".log");
    const std::string cmd = std::string(PBDEFORM_CLI) + " " + args + " 2>" + log.string();
    const int rc = std::system(cmd.c_str());
    if (err) {
        std::ifstream f(log);
        *err = std::string(std::istreambuf_iterator<char>(f), {});
    }
    fs::remove(log);
    return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

std::string slurp(const fs::path& p) {
    std::ifstream f(p, std::ios::binary);
    return {std::istreambuf_iterator<char>(f), {}};
}

class SnapshotCli : public ::testing::Test {
protected:
    void SetUp() override {
        if (std::string(PBDEFORM_CLI).empty()) GTEST_SKIP() << "built without the command";
        dir_ = fs::temp_directory_path() / ("pbdeform-snapshot-cli-" + std::to_string(::getpid()));
        fs::remove_all(dir_);
        fs::create_directories(dir_);
        scene_ = (dir_ / "scene.json").string();
        std::ofstream(scene_) << scene_json("shuffled", 1, 0.5);
    }
    void TearDown() override {
        if (!dir_.empty()) fs::remove_all(dir_);
    }
    std::string out(const char* name) const { return (dir_ / name).string(); }
    fs::path dir_;
    std::string scene_;
};

TEST_F(SnapshotCli, FinalJsonIsBitIdenticalAcrossRunsAndThreads) {
    ASSERT_EQ(run_cli("run " + scene_ + " --quiet --threads 1 --out " + out("t1")), 0);
    const std::string expected = slurp(dir_ / "t1" / "final.json");
    ASSERT_GT(expected.size(), 100u);
    for (const char* t : {"1", "2", "4"}) {
        const std::string name = std::string("again") + t;
        ASSERT_EQ(run_cli("run " + scene_ + " --quiet --threads " + t + " --out " + out(name.c_str())), 0);
        EXPECT_EQ(slurp(dir_ / name / "final.json"), expected) << t << " threads";
    }
}

TEST_F(SnapshotCli, SnapshotRestoreContinueMatchesTheStraightRun) {
    ASSERT_EQ(run_cli("run " + scene_ + " --quiet --out " + out("straight")), 0);
    ASSERT_EQ(run_cli("run " + scene_ + " --quiet --threads 2 --snapshot-at 0.25 " + out("snap.bin") + " --out " + out("first")), 0);
    ASSERT_TRUE(fs::exists(dir_ / "snap.bin"));
    EXPECT_EQ(slurp(dir_ / "first" / "final.json"), slurp(dir_ / "straight" / "final.json"));
    ASSERT_EQ(run_cli("run " + scene_ + " --quiet --restore " + out("snap.bin") + " --out " + out("resumed")), 0);
    EXPECT_EQ(slurp(dir_ / "resumed" / "final.json"), slurp(dir_ / "straight" / "final.json"));
    // The resumed run did only the second half.
    const std::string stats = slurp(dir_ / "resumed" / "stats.csv");
    EXPECT_EQ(std::count(stats.begin(), stats.end(), '\n'), 1 + 15);
}

TEST_F(SnapshotCli, BadSnapshotIsBadInputAndWritesNothing) {
    std::ofstream(dir_ / "junk.bin") << "not a snapshot";
    std::string err;
    EXPECT_EQ(run_cli("run " + scene_ + " --quiet --restore " + out("junk.bin") + " --out " + out("o1"), &err), 2);
    EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
    EXPECT_NE(err.find("junk.bin: restore_snapshot: not a pbdeform snapshot"), std::string::npos) << err;
    EXPECT_FALSE(fs::exists(dir_ / "o1"));
    EXPECT_EQ(run_cli("run " + scene_ + " --quiet --restore " + out("missing.bin") + " --out " + out("o2"), &err), 2);
    EXPECT_FALSE(fs::exists(dir_ / "o2"));

    // A snapshot of another scene does not fit.
    const std::string other = out("other.json");
    std::ofstream(other) << R"({ "duration": 0.1, "bodies": [ { "particles": { "positions": [[0,1,0]] } } ] })";
    ASSERT_EQ(run_cli("run " + other + " --quiet --snapshot-at 0.05 " + out("other.bin") + " --out " + out("o3")), 0);
    EXPECT_EQ(run_cli("run " + scene_ + " --quiet --restore " + out("other.bin") + " --out " + out("o4"), &err), 2);
    EXPECT_NE(err.find("particles"), std::string::npos) << err;
    EXPECT_FALSE(fs::exists(dir_ / "o4"));

    // A snapshot time past the run is refused before anything is written.
    EXPECT_EQ(run_cli("run " + scene_ + " --quiet --snapshot-at 5 " + out("late.bin") + " --out " + out("o5")), 2);
    EXPECT_FALSE(fs::exists(dir_ / "o5"));
    EXPECT_FALSE(fs::exists(dir_ / "late.bin"));
}

}  // namespace
