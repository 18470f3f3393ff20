// Contacts against static colliders: resting without sinking, friction on a slope.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "pbdeform/world.h"
#include "test_util.h"

using namespace pbdeform;

namespace {

constexpr float kPi = 3.14159265f;

void settle(World& w, int frames) {
    for (int f = 0; f < frames; ++f) w.step(1.0f / 60);
}

}  // namespace

TEST(Contact, CubeRestsOnPlaneWithoutSinking) {
    World w({.substeps = 10});
    auto id = w.add_body(test::lattice_cube(5, 0.1f, {-0.2f, 0.6f, -0.2f}, 1.0f, 1e-5f));
    w.add_collider({Plane{{0, 1, 0}, 0}});
    settle(w, 180);
    EXPECT_LT(w.max_penetration(), 0.002f);
    EXPECT_NEAR(w.aabb(id).min.y, 0.05f, 0.002f);
    EXPECT_LT(w.kinetic_energy(), 1e-3);
    // The contacts of the last substep: the 25 bottom particles, pressed along +y.
    const auto contacts = w.contacts();
    EXPECT_EQ(contacts.size(), 25u);
    for (const auto& c : contacts) {
        EXPECT_NEAR(c.normal.y, 1.0f, 1e-6f);
        EXPECT_NEAR(c.position.y, 0.05f, 0.002f);
        EXPECT_GE(c.depth, 0.0f);
    }
}

TEST(Contact, CubeRestsOnBoxWithoutSinking) {
    World w({.substeps = 10});
    auto id = w.add_body(test::lattice_cube(5, 0.1f, {-0.2f, 1.0f, -0.2f}, 1.0f, 1e-5f));
    w.add_collider({Box{{0, 0.4f, 0}, {0.5f, 0.1f, 0.5f}, {}}});
    settle(w, 180);
    EXPECT_LT(w.max_penetration(), 0.002f);
    EXPECT_NEAR(w.aabb(id).min.y, 0.55f, 0.002f);  // box top 0.5 + particle radius
}

TEST(Contact, CubeRestsOnSphereWithoutSinking) {
    // A ball half sunk in the ground: the soft cube lands on it, drapes over, and rests on
    // the ball and the ground together. No frame may sink a particle into either.
    World w({.substeps = 10});
    BodySettings b = test::lattice_cube(5, 0.1f, {-0.15f, 0.6f, -0.25f}, 1.0f, 1e-4f);
    b.damping = 1.0f;
    auto id = w.add_body(b);
    w.add_collider({Sphere{{0, 0, 0}, 0.3f}, 0.8f});
    w.add_collider({Plane{{0, 1, 0}, 0}, 0.8f});
    float worst = 0;
    for (int f = 0; f < 240; ++f) {
        w.step(1.0f / 60);
        worst = std::max(worst, w.max_penetration());
    }
    EXPECT_LT(worst, 0.003f);
    EXPECT_LT(w.max_penetration(), 0.001f);
    EXPECT_LT(length(w.mean_velocity(id)), 2e-3f);
    EXPECT_GT(w.aabb(id).max.y, 0.35f);  // still up on the ball
}

TEST(Contact, CapsuleHoldsAParticle) {
    World w({.substeps = 10});
    BodySettings b;
    b.name = "p";
    b.cage.positions = {{0.3f, 1.0f, 0}};
    b.radius = 0.02f;
    auto id = w.add_body(b);
    w.add_collider({Capsule{{0, 0.5f, -1}, {0, 0.5f, 1}, 0.2f}, 1.0f});
    settle(w, 30);
    // Slides around the round capsule and falls past it, never through it.
    for (int f = 0; f < 120; ++f) {
        w.step(1.0f / 60);
        Vec3 p = w.position(id, 0);
        float d = std::sqrt(p.x * p.x + (p.y - 0.5f) * (p.y - 0.5f));
        ASSERT_GT(d, 0.2f + 0.02f - 0.002f);
    }
}

// (degrees, iterations). mu = 0.5 gives a friction angle of 26.6 degrees. Up to 22 degrees
// (tan / mu = 0.81) one sweep per substep holds the cube; at 25 (0.93) it creeps 8 mm/s at
// 1 sweep, 5 mm/s at 4, and holds at 8: the links pass the load to the ground unevenly and
// the least loaded bottom particles leave their friction cone.
class Slope : public ::testing::TestWithParam<std::tuple<float, int>> {};

TEST_P(Slope, StaysBelowFrictionAngleSlidesAbove) {
    const auto [degrees, iterations] = GetParam();
    const float theta = degrees * kPi / 180;
    const float mu = 0.5f;  // body and collider both 0.5: mixed sqrt(0.5 * 0.5) = 0.5, atan = 26.6 deg
    World w({.substeps = 10, .iterations = iterations});
    // The plane through the origin tilted about z; the cube sits on it, its axes aligned.
    Vec3 n{-std::sin(theta), std::cos(theta), 0};
    Vec3 t{std::cos(theta), std::sin(theta), 0};  // up the slope
    BodySettings b = test::lattice_cube(4, 0.1f, {0, 0, 0}, 1.0f, 1e-6f);
    b.friction = mu;
    for (auto& p : b.cage.positions) {
        Vec3 q = p - Vec3{0.15f, 0, 0.15f};
        p = t * q.x + n * (q.y + b.radius) + Vec3{0, 0, q.z};
    }
    auto id = w.add_body(b);
    w.add_collider({Plane{n, 0}, mu});
    const Vec3 c0 = w.center_of_mass(id);
    settle(w, 120);
    const float moved = length(w.center_of_mass(id) - c0);
    if (std::tan(theta) < mu) {
        EXPECT_LT(moved, 0.01f) << degrees << " degrees";
    } else {
        // Sliding: a = g (sin - mu cos) gives 0.5 a t^2 over 2 s (measured: 4% over at 30
        // degrees, 0.3% at 40).
        const float expect = 0.5f * 9.81f * (std::sin(theta) - mu * std::cos(theta)) * 4;
        EXPECT_NEAR(moved, expect, 0.1f * expect) << degrees << " degrees";
    }
}

INSTANTIATE_TEST_SUITE_P(Angles, Slope,
                         ::testing::Values(std::tuple{10.0f, 1}, std::tuple{20.0f, 1}, std::tuple{22.0f, 1}, std::tuple{25.0f, 8},
                                           std::tuple{30.0f, 1}, std::tuple{40.0f, 1}, std::tuple{30.0f, 4}));
