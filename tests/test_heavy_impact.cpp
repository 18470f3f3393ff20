// Heavy, fast rigid bodies against coarse, stiff soft bodies: a 1 kg ball thrown at a
// rim-pinned slab must stay in front of it whatever the cell size (a quarter to two ball
// radii), the ball-to-particle mass ratio (up to 500) and the slab's layers (2 to 5).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <string>
#include <utility>

#include "heavy_impact_util.h"
#include "pbdeform/executor.h"
#include "pbdeform/scene.h"

using namespace pbdeform;
using test::SlabHit;

namespace {

// Every edge of a closed surface has two triangles, once in each direction.
bool closed(const std::vector<Face>& faces) {
    std::map<std::pair<std::uint32_t, std::uint32_t>, int> directed;
    for (const Face& f : faces)
        for (int k = 0; k < 3; ++k) ++directed[{f[std::size_t(k)], f[std::size_t((k + 1) % 3)]}];
    for (const auto& [e, n] : directed)
        if (n != 1 || directed.count({e.second, e.first}) == 0) return false;
    return true;
}

}  // namespace

TEST(Surface, LatticeSurfaceIsClosedAndFacesOut) {
    const Cage c = cage::lattice({0, 0, 0}, {0.3f, 0.2f, 0.1f}, 0.1f, 26);
    // 4 x 3 x 2 points: 3 x 2 x 1 cells, 2 (3 x 2 + 3 x 1 + 2 x 1) = 22 quads.
    EXPECT_EQ(c.surface.size(), 44u);
    EXPECT_TRUE(closed(c.surface));
    const Vec3 mid{0.15f, 0.1f, 0.05f};
    for (const Face& f : c.surface) {
        const Vec3 a = c.positions[f[0]], b = c.positions[f[1]], d = c.positions[f[2]];
        EXPECT_GT(dot(cross(b - a, d - a), (a + b + d) * (1.0f / 3) - mid), 0) << "a face looks inward";
    }
    // One point thick: a sheet of quads, given once.
    const Cage sheet = cage::lattice({0, 0, 0}, {0.3f, 0.3f, 0}, 0.1f, 26);
    EXPECT_EQ(sheet.surface.size(), 18u);
    EXPECT_FALSE(closed(sheet.surface));
}

TEST(Surface, SceneParticlesTakeASurface) {
    const char* text = R"({ "format": "pbdeform/scene@1", "bodies": [ { "name": "tet",
        "particles": { "positions": [[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.1]],
                       "surface": [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]] },
        "links": { "pairs": [[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]] } } ] })";
    auto r = io::parse_scene(text, "scene.json");
    ASSERT_TRUE(r.ok()) << (r.errors.empty() ? "" : r.errors[0]);
    ASSERT_EQ(r.scene->bodies[0].cage.surface.size(), 4u);
    EXPECT_TRUE(closed(r.scene->bodies[0].cage.surface));
    const char* bad = R"({ "format": "pbdeform/scene@1", "bodies": [ { "name": "tet",
        "particles": { "positions": [[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0]], "surface": [[0, 1, 3], [0, 0, 1], [0, 1]] } } ] })";
    auto e = io::parse_scene(bad, "scene.json");
    ASSERT_EQ(e.errors.size(), 3u);
    EXPECT_NE(e.errors[0].find("/bodies/0/particles/surface/0/2"), std::string::npos) << e.errors[0];
    EXPECT_NE(e.errors[1].find("three different particles"), std::string::npos) << e.errors[1];
    EXPECT_NE(e.errors[2].find("a triangle [i, j, k]"), std::string::npos) << e.errors[2];
}

TEST(HeavyImpactSweep, PrintsTheSpeedsHeld) {
    // The sweep behind bench/results.md; long, so it runs only when asked:
    // PBDEFORM_SWEEP=1 ctest -R HeavyImpactSweep --verbose
    if (!std::getenv("PBDEFORM_SWEEP")) GTEST_SKIP() << "set PBDEFORM_SWEEP=1 to run the sweep";
    const float speeds[] = {10, 20, 30, 50, 70, 100, 150, 200};
    std::printf("iterations spacing_cm layers ratio | held_m_s energy_J deepest_cm | first_failed_m_s\n");
    for (int it : {1, 4})
        for (float s : {0.0125f, 0.025f, 0.05f, 0.1f})
            for (int layers : {2, 3, 5})
                for (float ratio : {100.0f, 265.0f, 500.0f}) {
                    float held = 0, energy = 0, deepest = 0, failed = 0;
                    for (float v : speeds) {
                        SlabHit c{.spacing = s, .layers = layers, .mass_ratio = ratio, .iterations = it, .speed = v,
                                  .width = std::clamp(40 * s, 0.5f, 1.0f)};
                        const test::SlabResult r = test::run_slab_hit(c);
                        if (!r.held) {
                            failed = v;
                            break;
                        }
                        held = v, energy = r.slab_energy, deepest = r.deepest;
                    }
                    std::printf("%d %.2f %d %.0f | %.0f %.1f %.1f | %.0f\n", it, s * 100, layers, ratio, held, energy, deepest * 100, failed);
                    std::fflush(stdout);
                }
}

namespace {

struct Case {
    float spacing;
    int layers;
    float ratio;
    float compliance = 1e-6f;
};

void expect_held(const SlabHit& c) {
    const test::SlabResult r = test::run_slab_hit(c);
    std::printf("%d iterations, %.2f cm cells, %d layers, mass ratio %.0f, compliance %.0e, %.0f m/s: %s, deepest %.1f cm, "
                "slab %.1f cm past its back, leaves at %.1f m/s, slab took %.0f J\n",
                c.iterations, double(c.spacing) * 100, c.layers, double(c.mass_ratio), double(c.compliance), double(c.speed),
                r.held ? "held" : "NOT held", double(r.deepest) * 100, double(r.slab_travel) * 100, double(-r.final_vz),
                double(r.slab_energy));
    EXPECT_FALSE(r.through) << "the ball passed the slab";
    EXPECT_TRUE(r.held) << "the ball must end in front of the slab, coming back or at rest";
}

SlabHit hit(const Case& k, int iterations, float speed) {
    return {.spacing = k.spacing, .layers = k.layers, .mass_ratio = k.ratio, .iterations = iterations, .speed = speed,
            .width = std::clamp(40 * k.spacing, 0.5f, 1.0f), .compliance = k.compliance};
}

// Cells from a quarter to two ball radii, 2 to 5 layers, mass ratios 100 to 500.
const Case kSlabs[] = {{0.0125f, 2, 500}, {0.0125f, 5, 500}, {0.025f, 2, 500}, {0.025f, 5, 500}, {0.05f, 2, 500},
                       {0.05f, 3, 265},   {0.05f, 3, 100},   {0.05f, 5, 500}, {0.1f, 2, 500},   {0.1f, 5, 500}};
// One and two layers, nearly inextensible and softer; one layer of cloth-like links (1e-3 to
// 1e-2), which stretch around the ball and snap back faster than its radius a substep.
const Case kShells[] = {{0.025f, 1, 265}, {0.05f, 1, 265},       {0.1f, 1, 265},        {0.025f, 2, 265},
                        {0.05f, 2, 265},  {0.1f, 2, 265},        {0.05f, 1, 265, 1e-4f}, {0.1f, 1, 265, 1e-4f},
                        {0.05f, 2, 265, 1e-4f}, {0.05f, 1, 265, 1e-3f}, {0.1f, 1, 265, 1e-3f}, {0.025f, 1, 265, 3e-3f},
                        {0.05f, 1, 265, 3e-3f}, {0.1f, 1, 265, 3e-3f}, {0.05f, 1, 265, 1e-2f}, {0.1f, 1, 265, 1e-2f}};

std::string name(const ::testing::TestParamInfo<Case>& i) {
    const Case& k = i.param;
    std::string soft;
    if (k.compliance > 1.5e-4f) {
        // 3e-3 -> "3em3": the compliance in a name gtest accepts.
        const int e = int(std::floor(std::log10(k.compliance) + 1e-3f));
        soft = "_compliance" + std::to_string(int(k.compliance / std::pow(10.0f, float(e)) + 0.5f)) + "em" + std::to_string(-e);
    } else if (k.compliance > 1e-6f) {
        soft = "_soft";
    }
    return std::to_string(int(k.spacing * 1000 + 0.5f)) + "mm_" + std::to_string(k.layers) + "layers_ratio" +
           std::to_string(int(k.ratio)) + soft;
}

}  // namespace

class StoppingPower : public ::testing::TestWithParam<Case> {};

TEST_P(StoppingPower, FourIterationsHoldFiftyMetresASecond) { expect_held(hit(GetParam(), 4, 50)); }
TEST_P(StoppingPower, OneIterationHoldsTwentyMetresASecond) { expect_held(hit(GetParam(), 1, 20)); }

INSTANTIATE_TEST_SUITE_P(Slabs, StoppingPower, ::testing::ValuesIn(kSlabs), name);

class ThinShell : public ::testing::TestWithParam<Case> {};

TEST_P(ThinShell, OneIterationHoldsTwentyMetresASecond) { expect_held(hit(GetParam(), 1, 20)); }

INSTANTIATE_TEST_SUITE_P(Shells, ThinShell, ::testing::ValuesIn(kShells), name);

TEST(HeavyImpact, BitIdenticalOnOneAndTwoThreadsAndAfterASnapshot) {
    // The stopping case on 1 and 2 workers, and continued from a snapshot taken mid-hit.
    const auto run = [](int threads, bool snapshot) {
        World w({.substeps = 10, .iterations = 2});
        BodySettings b;
        b.name = "slab";
        b.cage = cage::lattice({-0.5f, -0.5f, 0}, {0.5f, 0.5f, 0.1f}, 0.05f, 26);
        b.mass = 5;
        b.radius = 0.025f;
        b.link_compliance = 1e-6f;
        for (std::uint32_t i = 0; i < b.cage.positions.size(); ++i)
            if (std::fabs(b.cage.positions[i].x) > 0.49f || std::fabs(b.cage.positions[i].y) > 0.49f) b.fixed.push_back(i);
        auto slab = w.add_body(b);
        ColliderSettings s{.shape = Sphere{{0, 0, -0.1f}, 0.05f}, .motion = Motion::dynamic, .mass = 1, .velocity = {0, 0, 30}};
        auto ball = w.add_collider(s);
        w.add_collider({.shape = Box{{0.3f, 0, -0.2f}, {0.05f, 0.05f, 0.05f}}, .motion = Motion::dynamic, .mass = 0.5f,
                        .velocity = {-8, 0, 12}});
        auto exec = make_tbb_executor(threads);
        w.set_executor(exec.get());
        for (int f = 0; f < 4; ++f) w.step(1.0f / 60);
        if (snapshot) {
            const std::vector<std::byte> snap = w.save_snapshot();
            for (int f = 0; f < 3; ++f) w.step(1.0f / 60);
            w.restore_snapshot(snap);
        }
        for (int f = 0; f < 8; ++f) w.step(1.0f / 60);
        std::vector<Vec3> out = w.positions(slab);
        out.push_back(w.collider_state(ball).position);
        out.push_back(w.collider_state(ball).velocity);
        return out;
    };
    const std::vector<Vec3> one = run(1, false), two = run(2, false), restored = run(2, true);
    ASSERT_EQ(one.size(), two.size());
    EXPECT_EQ(std::memcmp(one.data(), two.data(), one.size() * sizeof(Vec3)), 0);
    EXPECT_EQ(std::memcmp(one.data(), restored.data(), one.size() * sizeof(Vec3)), 0);
}

TEST(Surface, FixedRodDoesNotSlipBetweenParticles) {
    // A coarse cube with small particles (6 cm gaps between their spheres) dropped across two
    // fixed 2 cm rods, each between two particle columns: its bottom face rests on them.
    for (bool with_surface : {true, false}) {
        World w({.substeps = 10});
        BodySettings b;
        b.name = "cube";
        b.cage = cage::lattice({-0.15f, 0.1f, -0.15f}, {0.15f, 0.4f, 0.15f}, 0.1f, 26);
        if (!with_surface) b.cage.surface.clear();
        b.mass = 1;
        b.radius = 0.02f;
        b.link_compliance = 1e-6f;
        auto cube = w.add_body(b);
        for (float x : {-0.1f, 0.1f}) w.add_collider({Capsule{{x, 0.05f, -1}, {x, 0.05f, 1}, 0.01f}});
        for (int f = 0; f < 90; ++f) w.step(1.0f / 60);
        const float bottom = w.aabb(cube).min.y;
        if (with_surface) {
            EXPECT_GT(bottom, 0.05f) << "the rods went into the cube";
        } else {
            EXPECT_LT(bottom, 0.05f) << "the particles alone were expected to let the rods in";
        }
    }
}

TEST(Surface, HeavyBallRestsOnALightSlab) {
    // A 5 kg ball set down on a free slab of 3.8 g particles lying on the ground: it stays on
    // the slab. Taken in one order every substep, the faces of its dent pushed it along until
    // it rolled off; with the particles as spheres only it sinks through.
    World w({.substeps = 10});
    BodySettings b;
    b.name = "slab";
    b.cage = cage::lattice({-0.5f, 0.025f, -0.5f}, {0.5f, 0.125f, 0.5f}, 0.05f, 26);
    b.mass = 0.0038f * float(b.cage.positions.size());
    b.radius = 0.025f;
    b.link_compliance = 1e-6f;
    w.add_body(b);
    w.add_collider({Plane{{0, 1, 0}, 0}});
    auto ball = w.add_collider({.shape = Sphere{{0.01f, 0.21f, 0.02f}, 0.05f}, .motion = Motion::dynamic, .mass = 5});
    for (int f = 0; f < 180; ++f) w.step(1.0f / 60);
    const ColliderState s = w.collider_state(ball);
    std::printf("after 3 s: height %.4f m, %.3f m from where it was set down, %.3f m/s\n", double(s.position.y),
                double(std::hypot(s.position.x - 0.01f, s.position.z - 0.02f)), double(length(s.velocity)));
    EXPECT_GT(s.position.y, 0.15f + 0.04f) << "the ball sank into the slab";
    EXPECT_LT(std::hypot(s.position.x - 0.01f, s.position.z - 0.02f), 0.25f) << "the ball rolled away";
    EXPECT_LT(length(s.velocity), 0.2f);
}
