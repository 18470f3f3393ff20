// Dynamic rigid bodies: bounces, friction, two-way momentum exchange with soft bodies,
// continuous collision, kinematic motion and spawning.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "pbdeform/world.h"
#include "test_util.h"

using namespace pbdeform;

namespace {

constexpr float kPi = 3.14159265f;

ColliderSettings ball(Vec3 c, float r, float mass, Vec3 v = {}, float restitution = 0) {
    ColliderSettings s;
    s.shape = Sphere{c, r};
    s.motion = Motion::dynamic;
    s.mass = mass;
    s.velocity = v;
    s.restitution = restitution;
    return s;
}

}  // namespace

TEST(Rigid, FreeFallMatchesAnalytic) {
    World w({.substeps = 10});
    auto id = w.add_collider(ball({0, 10, 0}, 0.1f, 1, {1, 0, 0}));
    for (int f = 0; f < 60; ++f) w.step(1.0f / 60);
    ColliderState s = w.collider_state(id);
    EXPECT_NEAR(s.position.y, 10 - 0.5 * 9.81, 0.01);
    EXPECT_NEAR(s.position.x, 1.0, 1e-4);
    EXPECT_NEAR(s.velocity.y, -9.81, 1e-3);
}

TEST(Rigid, BallBouncesToRestitutionSquaredHeight) {
    for (float e : {0.5f, 0.8f}) {
        World w({.substeps = 20});
        const float h0 = 1.0f, r = 0.1f;
        auto id = w.add_collider(ball({0, h0 + r, 0}, r, 1, {}, e));
        w.add_collider({Plane{{0, 1, 0}, 0}});
        bool bounced = false;
        float peak = 0;
        for (int f = 0; f < 150; ++f) {
            w.step(1.0f / 60);
            ColliderState s = w.collider_state(id);
            if (s.velocity.y > 0) bounced = true;
            if (bounced) peak = std::max(peak, s.position.y - r);
            if (bounced && s.velocity.y < 0) break;
        }
        EXPECT_TRUE(bounced);
        EXPECT_NEAR(peak, e * e * h0, 0.05f * e * e * h0) << "e = " << e;
    }
}

class RigidBoxSlope : public ::testing::TestWithParam<float> {};

TEST_P(RigidBoxSlope, ObeysFrictionAngle) {
    const float degrees = GetParam(), theta = degrees * kPi / 180, mu = 0.5f;
    World w({.substeps = 10});
    const Vec3 n{-std::sin(theta), std::cos(theta), 0};
    ColliderSettings box;
    const Vec3 half{0.2f, 0.1f, 0.2f};
    box.shape = Box{n * half.y, half, {std::cos(theta / 2), 0, 0, std::sin(theta / 2)}};
    box.motion = Motion::dynamic;
    box.mass = 2;
    box.friction = mu;
    auto id = w.add_collider(box);
    w.add_collider({Plane{n, 0}, mu});
    const Vec3 p0 = w.collider_state(id).position;
    for (int f = 0; f < 120; ++f) w.step(1.0f / 60);
    const float moved = length(w.collider_state(id).position - p0);
    if (std::tan(theta) < mu) {
        EXPECT_LT(moved, 0.01f) << degrees;
    } else {
        const float expect = 0.5f * 9.81f * (std::sin(theta) - mu * std::cos(theta)) * 4;
        EXPECT_NEAR(moved, expect, 0.1f * expect) << degrees;
    }
}

INSTANTIATE_TEST_SUITE_P(Angles, RigidBoxSlope, ::testing::Values(15.0f, 22.0f, 32.0f, 40.0f));

TEST(Rigid, SoftRigidCollisionConservesMomentum) {
    // Free space: a 2 kg ball at 6 m/s strikes a resting soft cube off-centre, with friction,
    // sets it tumbling and flies on spinning. Momenta are compared before the hit and just
    // after it ends (frame 6), at 20 substeps: 2.4e-4 of the angular momentum is lost there
    // (1.1e-3 at 10 substeps, where the 26-link lattice squashed by the hit converges less).
    // A tumbling lattice also drifts in angular momentum on its own, 0.7% a second at 10
    // substeps and 0.3% at 40, as distance projections do when a body spins; the whole
    // second is checked below at 1%.
    World w({.substeps = 20, .gravity = {0, 0, 0}});
    auto cube = w.add_body(test::lattice_cube(6, 0.1f, {0, 0, 0}, 1.0f, 1e-4f));
    auto b = w.add_collider(ball({-0.4f, 0.35f, 0.2f}, 0.15f, 2, {6, 0, 0}));
    const Vec3 about{0, 0, 0};
    auto total_p = [&] { return w.linear_momentum(cube) + w.collider_linear_momentum(b); };
    auto total_l = [&] { return w.angular_momentum(cube, about) + w.collider_angular_momentum(b, about); };
    const Vec3 p0 = total_p(), l0 = total_l();
    for (int f = 0; f < 6; ++f) w.step(1.0f / 60);
    const Vec3 p1 = total_p(), l1 = total_l();
    // The hit happened: the cube took a good share of the momentum and spins.
    EXPECT_GT(w.linear_momentum(cube).x, 0.2f * p0.x);
    EXPECT_GT(length(w.collider_state(b).angular_velocity), 1.0f);
    EXPECT_LT(length(p1 - p0), 1e-5f * length(p0));
    EXPECT_LT(length(l1 - l0), 1e-3f * length(l0));
    for (int f = 0; f < 54; ++f) w.step(1.0f / 60);
    EXPECT_LT(length(total_p() - p0), 1e-5f * length(p0));
    EXPECT_LT(length(total_l() - l0), 1e-2f * length(l0));
}

TEST(Rigid, ParticleDoesNotTunnelThroughThinPlate) {
    World w({.substeps = 10, .gravity = {0, 0, 0}});
    BodySettings p;
    p.name = "bullet";
    p.cage.positions = {{-1, 0, 0}};
    p.radius = 0.005f;
    p.velocity = {100, 0, 0};
    auto id = w.add_body(p);
    w.add_collider({Box{{0, 0, 0}, {0.005f, 0.5f, 0.5f}, {}}});  // a 1 cm plate
    for (int f = 0; f < 12; ++f) w.step(1.0f / 60);
    EXPECT_LT(w.position(id, 0).x, -0.005f);
}

TEST(Rigid, ProjectileDoesNotTunnelThroughThinPlate) {
    World w({.substeps = 10, .gravity = {0, 0, 0}});
    auto id = w.add_collider(ball({-1, 0, 0}, 0.05f, 0.1f, {300, 0, 0}));
    w.add_collider({Box{{0, 0, 0}, {0.005f, 0.5f, 0.5f}, {}}});
    for (int f = 0; f < 12; ++f) w.step(1.0f / 60);
    EXPECT_LT(w.collider_state(id).position.x, -0.05f);
}

class FastHit : public ::testing::TestWithParam<float> {};

TEST_P(FastHit, ProjectileCrossingASoftBodyInOneSubstepHitsIt) {
    // A 2 cm thick soft sheet; the ball travels 17 or 50 cm per substep.
    const float speed = GetParam();
    World w({.substeps = 10, .gravity = {0, 0, 0}});
    BodySettings sheet;
    sheet.name = "sheet";
    sheet.cage = cage::lattice({0, -0.2f, -0.2f}, {0.02f, 0.2f, 0.2f}, 0.02f, 26);
    sheet.mass = 0.5f;
    sheet.radius = 0.01f;
    sheet.link_compliance = 1e-5f;
    auto sid = w.add_body(sheet);
    auto bid = w.add_collider(ball({-0.6f, 0.0f, 0.0f}, 0.05f, 0.2f, {speed, 0, 0}));
    for (int f = 0; f < 6; ++f) w.step(1.0f / 60);
    // The ball went through or stopped; either way the sheet felt it.
    EXPECT_GT(w.linear_momentum(sid).x, 0.05f * 0.2f * speed) << "the sheet was not hit";
    EXPECT_LT(w.collider_state(bid).velocity.x, speed * 0.99f);
}

INSTANTIATE_TEST_SUITE_P(Speeds, FastHit, ::testing::Values(100.0f, 300.0f));

TEST(Rigid, KinematicColliderPushesAndIsNotPushed) {
    World w({.substeps = 10});
    auto cube = w.add_body(test::lattice_cube(4, 0.1f, {0, 0.05f, 0}, 1.0f, 1e-5f));
    w.add_collider({Plane{{0, 1, 0}, 0}});
    ColliderSettings pusher;
    pusher.shape = Box{{-0.3f, 0.2f, 0.15f}, {0.1f, 0.2f, 0.5f}, {}};
    pusher.motion = Motion::kinematic;
    pusher.velocity = {0.5f, 0, 0};
    auto k = w.add_collider(pusher);
    for (int f = 0; f < 120; ++f) w.step(1.0f / 60);
    EXPECT_NEAR(w.collider_state(k).position.x, -0.3f + 0.5f * 2.0f, 1e-3f);
    EXPECT_NEAR(w.collider_state(k).velocity.x, 0.5f, 1e-6f);
    EXPECT_GT(w.aabb(cube).min.x, w.collider_state(k).position.x + 0.1f - 0.01f);
}

TEST(Rigid, SpawnTimeKeepsItOutUntilThen) {
    World w({.substeps = 10});
    ColliderSettings s = ball({0, 1, 0}, 0.1f, 1, {1, 0, 0});
    s.spawn_time = 0.5f;
    auto id = w.add_collider(s);
    for (int f = 0; f < 15; ++f) w.step(1.0f / 60);
    EXPECT_FALSE(w.collider_state(id).active);
    EXPECT_EQ(w.collider_state(id).position.y, 1.0f);
    for (int f = 0; f < 30; ++f) w.step(1.0f / 60);
    EXPECT_TRUE(w.collider_state(id).active);
    // A quarter second of flight after spawning at 0.5 s.
    EXPECT_NEAR(w.collider_state(id).position.x, 0.25f, 0.005f);
    EXPECT_NEAR(w.collider_state(id).position.y, 1 - 0.5f * 9.81f * 0.0625f, 0.005f);
}

TEST(Rigid, StoppingPowerSlabHoldsAFastBall) {
    // A 1 kg, 5 cm ball at 50 m/s into a rim-pinned slab 10 cm thick with unbreakable links,
    // 10 substeps. Measured: one sweep per substep holds 20 m/s and leaks at 30; four hold
    // 70 m/s and leak at 100. The test runs 50 m/s at four iterations.
    World w({.substeps = 10, .iterations = 4});
    BodySettings b;
    b.name = "slab";
    b.cage = cage::lattice({-0.3f, -0.3f, 0}, {0.3f, 0.3f, 0.1f}, 0.025f, 26);
    b.mass = 20;
    b.radius = 0.0125f;
    b.link_compliance = 1e-5f;
    for (std::uint32_t i = 0; i < b.cage.positions.size(); ++i) {
        const Vec3 p = b.cage.positions[i];
        if (std::fabs(p.x) > 0.29f || std::fabs(p.y) > 0.29f) b.fixed.push_back(i);
    }
    auto slab = w.add_body(b);
    ColliderSettings s = ball({0, 0, -0.3f}, 0.05f, 1, {0, 0, 50});
    s.shape = Sphere{{0, 0, -0.3f}, 0.05f};
    auto id = w.add_collider(s);
    float deepest = -1;
    for (int f = 0; f < 60; ++f) {
        w.step(1.0f / 60);
        deepest = std::max(deepest, w.collider_state(id).position.z);
    }
    EXPECT_LT(deepest, 0.1f + 0.05f) << "the ball went through";
    EXPECT_LT(w.collider_state(id).position.z, 0.0f) << "the ball must end in front of the slab";
    EXPECT_LT(w.collider_state(id).velocity.z, 0.0f);
    EXPECT_LT(w.aabb(slab).max.z, 0.11f);
}
