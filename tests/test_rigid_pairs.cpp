// Moving rigid bodies against each other: bounces that keep momentum, restitution, every
// shape pair, a stack that stands, and a fast ball that does not jump a small box.
#include <gtest/gtest.h>

#include <cmath>

#include "pbdeform/world.h"

using namespace pbdeform;

namespace {

ColliderSettings body(Shape shape, float mass, Vec3 v = {}, float restitution = 0, float friction = 0.5f) {
    ColliderSettings s;
    s.shape = shape;
    s.motion = Motion::dynamic;
    s.mass = mass;
    s.velocity = v;
    s.restitution = restitution;
    s.friction = friction;
    return s;
}

}  // namespace

TEST(RigidPairs, BallsThrownAtEachOtherBounceWithMomentumKept) {
    // Head-on, 1 kg at 5 m/s against 2 kg at -3 m/s: one-dimensional collision with
    // restitution e gives v1' = (m1 v1 + m2 v2 - m2 e (v1 - v2)) / (m1 + m2), v2' likewise.
    for (float e : {0.0f, 0.5f, 1.0f}) {
        World w({.substeps = 10, .gravity = {0, 0, 0}});
        auto a = w.add_collider(body(Sphere{{-0.5f, 0, 0}, 0.1f}, 1, {5, 0, 0}, e));
        auto b = w.add_collider(body(Sphere{{0.5f, 0, 0}, 0.15f}, 2, {-3, 0, 0}, e));
        const Vec3 p0 = w.collider_linear_momentum(a) + w.collider_linear_momentum(b);
        for (int f = 0; f < 30; ++f) w.step(1.0f / 60);
        const Vec3 p1 = w.collider_linear_momentum(a) + w.collider_linear_momentum(b);
        EXPECT_LT(length(p1 - p0), 1e-3f * length(p0)) << "e = " << e;
        const float m1 = 1, m2 = 2, v1 = 5, v2 = -3;
        const float v1e = (m1 * v1 + m2 * v2 - m2 * e * (v1 - v2)) / (m1 + m2);
        const float v2e = (m1 * v1 + m2 * v2 + m1 * e * (v1 - v2)) / (m1 + m2);
        EXPECT_NEAR(w.collider_state(a).velocity.x, v1e, 0.05f * 8) << "e = " << e;
        EXPECT_NEAR(w.collider_state(b).velocity.x, v2e, 0.05f * 8) << "e = " << e;
        EXPECT_GT(w.collider_state(b).position.x - w.collider_state(a).position.x, 0.25f - 1e-3f) << "e = " << e;
    }
}

TEST(RigidPairs, FastBallDoesNotPassASmallBox) {
    // 100 m/s is 17 cm a substep against a 5 cm box resting in free space.
    World w({.substeps = 10, .gravity = {0, 0, 0}});
    auto ball = w.add_collider(body(Sphere{{-1, 0, 0}, 0.02f}, 0.1f, {100, 0, 0}));
    auto box = w.add_collider(body(Box{{0, 0, 0}, {0.025f, 0.025f, 0.025f}, {}}, 1));
    const Vec3 p0 = w.collider_linear_momentum(ball);
    for (int f = 0; f < 6; ++f) w.step(1.0f / 60);
    EXPECT_LT(w.collider_state(ball).position.x, w.collider_state(box).position.x) << "the ball passed the box";
    EXPECT_GT(w.collider_state(box).velocity.x, 1.0f) << "the box was not hit";
    const Vec3 p1 = w.collider_linear_momentum(ball) + w.collider_linear_momentum(box);
    EXPECT_LT(length(p1 - p0), 1e-3f * length(p0));
}

TEST(RigidPairs, StackOfFiveBoxesStands) {
    World w({.substeps = 10});
    w.add_collider({Plane{{0, 1, 0}, 0}});
    std::vector<ColliderId> boxes;
    const float h = 0.1f;
    for (int k = 0; k < 5; ++k) boxes.push_back(w.add_collider(body(Box{{0, h * (2 * float(k) + 1), 0}, {0.2f, h, 0.2f}, {}}, 2)));
    for (int f = 0; f < 180; ++f) w.step(1.0f / 60);
    for (int k = 0; k < 5; ++k) {
        const ColliderState s = w.collider_state(boxes[std::size_t(k)]);
        EXPECT_NEAR(s.position.y, h * (2 * float(k) + 1), 0.01f) << "box " << k;
        EXPECT_LT(std::hypot(s.position.x, s.position.z), 0.01f) << "box " << k;
        EXPECT_LT(length(s.velocity), 0.05f) << "box " << k;
    }
}

TEST(RigidPairs, EveryShapePairCollides) {
    // Each pair thrown head-on at 4 m/s each in free space: they must part, momentum kept.
    const Shape shapes[] = {Sphere{{0, 0, 0}, 0.1f}, Box{{0, 0, 0}, {0.1f, 0.1f, 0.1f}, {}},
                            Capsule{{0, -0.1f, 0}, {0, 0.1f, 0}, 0.1f}};
    const auto placed = [](Shape s, Vec3 at) {
        if (auto* p = std::get_if<Sphere>(&s)) p->center = at;
        if (auto* p = std::get_if<Box>(&s)) p->center = at;
        if (auto* p = std::get_if<Capsule>(&s)) p->a = p->a + at, p->b = p->b + at;
        return s;
    };
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) {
            World w({.substeps = 10, .gravity = {0, 0, 0}});
            auto a = w.add_collider(body(placed(shapes[i], {-0.5f, 0.01f, 0}), 1, {4, 0, 0}, 0.5f));
            auto b = w.add_collider(body(placed(shapes[j], {0.5f, 0, 0}), 1, {-4, 0, 0}, 0.5f));
            for (int f = 0; f < 30; ++f) w.step(1.0f / 60);
            const ColliderState sa = w.collider_state(a), sb = w.collider_state(b);
            EXPECT_LT(sa.velocity.x, -0.5f) << i << " against " << j;
            EXPECT_GT(sb.velocity.x, 0.5f) << i << " against " << j;
            EXPECT_LT(sa.position.x, sb.position.x) << i << " against " << j;
            const Vec3 p = w.collider_linear_momentum(a) + w.collider_linear_momentum(b);
            EXPECT_LT(length(p), 1e-3f * 4) << i << " against " << j;
        }
}

TEST(RigidPairs, FrictionStopsABoxSlidingOnABox) {
    // A box pushed along a box resting on the ground stops where friction says:
    // d = v^2 / (2 mu g), with the lower box held by the ground's friction.
    World w({.substeps = 10});
    w.add_collider({Plane{{0, 1, 0}, 0}, 1.0f});
    w.add_collider(body(Box{{0, 0.1f, 0}, {1, 0.1f, 1}, {}}, 20, {}, 0, 0.5f));
    const float mu = 0.5f, v = 2;
    auto top = w.add_collider(body(Box{{0, 0.3f, 0}, {0.1f, 0.1f, 0.1f}, {}}, 1, {v, 0, 0}, 0, mu));
    for (int f = 0; f < 120; ++f) w.step(1.0f / 60);
    const float expect = v * v / (2 * mu * 9.81f);
    EXPECT_NEAR(w.collider_state(top).position.x, expect, 0.15f * expect);
    EXPECT_LT(std::fabs(w.collider_state(top).velocity.x), 0.05f);
}
