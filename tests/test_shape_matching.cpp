// Shape matching (Müller et al. 2005) and its plasticity.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include "pbdeform/cage.h"
#include "pbdeform/scene.h"
#include "pbdeform/world.h"

using namespace pbdeform;

namespace {

BodySettings crate(Vec3 lo, Vec3 hi, float spacing, float mass) {
    BodySettings b;
    b.name = "crate";
    b.cage = cage::lattice(lo, hi, spacing, 0);
    b.mass = mass;
    b.radius = spacing / 2;
    b.shape_matching.enabled = true;
    return b;
}

// Largest change of any pairwise distance, relative to it.
float worst_distance_change(const std::vector<Vec3>& a, const std::vector<Vec3>& b) {
    float worst = 0;
    for (std::size_t i = 0; i < a.size(); i += 7)
        for (std::size_t j = i + 1; j < a.size(); j += 5) {
            const float d = length(a[i] - a[j]);
            if (d > 0) worst = std::max(worst, std::fabs(length(b[i] - b[j]) - d) / d);
        }
    return worst;
}

}  // namespace

// A rigid (stiffness 1) crate, one cluster, dropped onto the ground: contacts act after the
// match, so the landing squeezes it for a moment (measured 2.6% at 10 substeps); once
// down every pairwise distance is back within 0.1%.
TEST(ShapeMatching, StiffCrateKeepsItsShape) {
    World w({.substeps = 10});
    BodySettings b = crate({-0.2f, 0.6f, -0.2f}, {0.2f, 1.0f, 0.2f}, 0.1f, 20);
    b.velocity = {0.5f, 0, 0};
    auto id = w.add_body(b);
    w.add_collider({Plane{{0, 1, 0}, 0}});
    const auto rest = w.positions(id);
    float worst = 0;
    for (int f = 0; f < 120; ++f) {
        w.step(1.0f / 60);
        worst = std::max(worst, worst_distance_change(rest, w.positions(id)));
    }
    const float resting = worst_distance_change(rest, w.positions(id));
    std::printf("rigid crate: worst distance change %.3g%% landing, %.3g%% resting\n", worst * 100, resting * 100);
    EXPECT_LT(worst, 0.05f);
    EXPECT_LT(resting, 0.001f);
    EXPECT_NEAR(w.aabb(id).min.y, 0.05f, 0.01f) << "resting on the ground";
    EXPECT_FALSE(w.find_non_finite());
}

// Overlapping clusters average their goals with mass / count weights: momentum is kept.
TEST(ShapeMatching, OverlappingClustersConserveMomentum) {
    World w({.substeps = 10, .gravity = {0, 0, 0}});
    BodySettings b = crate({0, 0, 0}, {0.6f, 0.3f, 0.3f}, 0.05f, 10);
    b.shape_matching.stiffness = 0.5f;
    b.shape_matching.cluster_size = 0.1f;
    b.velocity = {1, 0, 0};
    auto id = w.add_body(b);
    for (std::uint32_t i = 0; i < w.particle_count(id); i += 3) {  // shake it up
        const Vec3 p = w.position(id, i);
        w.set_position(id, i, p + Vec3{0.01f * std::sin(float(i)), 0.01f * std::cos(float(i)), 0}, false);
    }
    const Vec3 p0 = w.linear_momentum(id);
    for (int f = 0; f < 60; ++f) w.step(1.0f / 60);
    EXPECT_LT(length(w.linear_momentum(id) - p0), 1e-4f * length(p0));
}

// A soft (stiffness < 1) crate sags under gravity by the same amount whatever the substep
// count: the pull is a spring of fixed frequency, not a fraction per substep.
TEST(ShapeMatching, SoftStiffnessDoesNotDependOnSubsteps) {
    auto sag = [](int substeps) {
        World w({.substeps = substeps});
        BodySettings b = crate({0, 0, 0}, {1.0f, 0.1f, 0.1f}, 0.05f, 5);
        b.shape_matching.stiffness = 0.9f;
        b.shape_matching.cluster_size = 0.1f;
        b.damping = 5;
        for (std::uint32_t i = 0; i < b.cage.positions.size(); ++i)
            if (b.cage.positions[i].x < 1e-4f) b.fixed.push_back(i);
        auto id = w.add_body(b);
        for (int f = 0; f < 120; ++f) w.step(1.0f / 60);
        return -w.aabb(id).min.y;
    };
    const float a = sag(10), b = sag(20);
    std::printf("soft shape-matched beam sag: %.2f mm at 10 substeps, %.2f mm at 20\n", a * 1e3, b * 1e3);
    EXPECT_GT(a, 0.005f);
    EXPECT_LT(std::fabs(a - b), 0.15f * a);
}

// A crate of overlapping plastic clusters, its bottom pinned, hit on top by a ball: a dent
// stays after the ball has gone; without plasticity it springs back.
float crate_dent(bool plastic) {
    World w({.substeps = 10, .gravity = {0, 0, 0}});
    BodySettings b = crate({-0.2f, 0, -0.2f}, {0.2f, 0.2f, 0.2f}, 0.05f, 20);
    b.shape_matching.stiffness = 0.9f;
    b.shape_matching.cluster_size = 0.1f;
    b.damping = 3;
    if (plastic) b.shape_matching.plastic = {.enabled = true, .yield = 0.02f, .max = 0.5f, .creep = 0};
    for (std::uint32_t i = 0; i < b.cage.positions.size(); ++i)
        if (b.cage.positions[i].y < 1e-4f) b.fixed.push_back(i);
    const auto [nx, ny, nz] = b.cage.lattice_dims;
    const auto centre = std::uint32_t(nx / 2 + nx * ((ny - 1) + ny * (nz / 2)));
    auto id = w.add_body(b);
    const float y0 = w.position(id, centre).y;
    ColliderSettings ball{.shape = Sphere{{0, 0.2f + 0.025f + 0.1f + 0.01f, 0}, 0.1f}, .motion = Motion::dynamic, .mass = 5,
                          .velocity = {0, -4, 0}};
    auto bid = w.add_collider(ball);
    for (int f = 0; f < 150; ++f) w.step(1.0f / 60);
    EXPECT_GT(w.collider_state(bid).velocity.y, 0.0f) << "the ball must have left";
    return y0 - w.position(id, centre).y;
}

TEST(ShapeMatching, PlasticityLeavesADent) {
    const float dent = crate_dent(true), elastic = crate_dent(false);
    std::printf("shape-matched crate dent: %.2f mm plastic, %.3f mm elastic\n", dent * 1e3, elastic * 1e3);
    EXPECT_GT(dent, 0.003f);
    EXPECT_LT(std::fabs(elastic), 0.001f);
}

TEST(ShapeMatching, SceneKey) {
    auto r = io::parse_scene(R"({ "format": "pbdeform/scene@1", "bodies": [ { "name": "c",
        "lattice": { "min": [0,0,0], "max": [0.4,0.4,0.4], "spacing": 0.1 },
        "shape_matching": { "stiffness": 0.8, "cluster_size": 0.2, "plastic": { "yield": 0.02, "max": 0.3, "creep": 2 } } } ] })",
                             "t.json");
    ASSERT_TRUE(r.ok()) << (r.errors.empty() ? "" : r.errors[0]);
    const auto& s = r.scene->bodies[0].shape_matching;
    EXPECT_TRUE(s.enabled);
    EXPECT_FLOAT_EQ(s.stiffness, 0.8f);
    EXPECT_FLOAT_EQ(s.cluster_size, 0.2f);
    EXPECT_TRUE(s.plastic.enabled);
    EXPECT_FLOAT_EQ(s.plastic.creep, 2.0f);
    auto bad = io::parse_scene(R"({ "bodies": [ { "lattice": { "min": [0,0,0], "max": [0.4,0.4,0.4], "spacing": 0.1 },
        "shape_matching": { "stiffness": 2 } } ] })", "t.json");
    ASSERT_FALSE(bad.ok());
    EXPECT_EQ(bad.errors[0].rfind("t.json: /bodies/0/shape_matching/stiffness: expected a stiffness in [0, 1]", 0), 0u) << bad.errors[0];
}
