// Contact events: one per soft body and collider in touch, with the impulse the collider gave
// the body over the step. Checked against the momentum the body takes (a resting cube carries
// its weight; a drop's impulses add up to its momentum change) and against the impulse the
// moving collider received (equal and opposite), with began / persisted / ended in order.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "alloc_counter.h"
#include "pbdeform/world.h"
#include "test_util.h"

using namespace pbdeform;
using pbdeform::test::lattice_cube;

namespace {

constexpr float kDt = 1.0f / 60, kG = 9.81f;

std::vector<ContactEvent> of_pair(const World& w, ColliderId c, BodyId b) {
    std::vector<ContactEvent> out;
    for (const ContactEvent& e : w.contact_events())
        if (e.collider == c && e.body == b) out.push_back(e);
    return out;
}

}  // namespace

TEST(ContactEvents, RestingCubeCarriesItsWeight) {
    for (float mass : {0.5f, 8.0f}) {
        World w;
        const ColliderId ground = w.add_collider({Plane{{0, 1, 0}, 0}});
        const BodyId cube = w.add_body(lattice_cube(5, 0.1f, {0, 0.05f, 0}, mass, 1e-6f));
        for (int f = 0; f < 120; ++f) w.step(kDt);
        const Vec3 p0 = w.linear_momentum(cube);
        w.step(kDt);
        const auto events = of_pair(w, ground, cube);
        ASSERT_EQ(events.size(), 1u);
        const ContactEvent& e = events[0];
        EXPECT_EQ(e.kind, ContactEvent::Kind::persisted);
        const float weight = mass * kG * kDt;
        EXPECT_NEAR(e.impulse.y, weight, 0.03 * weight) << mass << " kg";
        // The ground is all that pushes it: the impulse is its momentum change less gravity's.
        const Vec3 dp = w.linear_momentum(cube) - p0 - Vec3{0, -weight, 0};
        EXPECT_NEAR(e.impulse.x, dp.x, 1e-3 * weight);
        EXPECT_NEAR(e.impulse.y, dp.y, 1e-3 * weight);
        EXPECT_NEAR(e.impulse.z, dp.z, 1e-3 * weight);
        // Under the cube's middle, at its particles' centres on the ground.
        EXPECT_NEAR(e.point.x, 0.2f, 0.01f);
        EXPECT_NEAR(e.point.z, 0.2f, 0.01f);
        EXPECT_NEAR(e.point.y, 0.05f, 0.01f);
        EXPECT_LT(e.approach_speed, 0.1f);
    }
}

TEST(ContactEvents, ADropsImpulsesAreItsMomentumChange) {
    // Dropped from 1 m at several masses: the first touching step says `began` with the speed
    // it arrived at; every step's impulse is the body's momentum change less gravity's.
    for (float mass : {0.2f, 2.0f, 40.0f}) {
        World w;
        const ColliderId ground = w.add_collider({Plane{{0, 1, 0}, 0}});
        const BodyId cube = w.add_body(lattice_cube(5, 0.1f, {0, 1.05f, 0}, mass, 1e-6f));
        const float weight = mass * kG * kDt;
        bool touched = false;
        double total = 0;
        for (int f = 0; f < 240; ++f) {
            const float speed_before = -w.mean_velocity(cube).y;
            const Vec3 p0 = w.linear_momentum(cube);
            w.step(kDt);
            const Vec3 dp = w.linear_momentum(cube) - p0 - Vec3{0, -weight, 0};
            const auto events = of_pair(w, ground, cube);
            ASSERT_LE(events.size(), 1u);
            const Vec3 j = events.empty() ? Vec3{} : events[0].impulse;
            const float scale = std::max(length(dp), weight);
            ASSERT_NEAR(j.x, dp.x, 2e-3f * scale) << mass << " kg, frame " << f;
            ASSERT_NEAR(j.y, dp.y, 2e-3f * scale) << mass << " kg, frame " << f;
            ASSERT_NEAR(j.z, dp.z, 2e-3f * scale) << mass << " kg, frame " << f;
            total += j.y;
            if (!touched && !events.empty()) {
                touched = true;
                EXPECT_EQ(events[0].kind, ContactEvent::Kind::began);
                EXPECT_NEAR(events[0].approach_speed, speed_before + kG * kDt, 0.1f * speed_before);
            }
        }
        EXPECT_TRUE(touched);
        EXPECT_GT(total, mass * std::sqrt(2 * kG * 1.0));  // at least the arrival momentum
        EXPECT_LT(std::fabs(w.mean_velocity(cube).y), 0.05f);
    }
}

TEST(ContactEvents, AThrownBallGivesTheBodyWhatItTakes) {
    // A dynamic ball thrown across a floating (unpinned, gravity off) cube: the body's event
    // impulse is minus the ball's, step by step, and the pair ends once they part.
    WorldSettings ws;
    ws.gravity = {0, 0, 0};
    World w(ws);
    const BodyId cube = w.add_body(lattice_cube(6, 0.05f, {0, 0, 0}, 3, 1e-5f));
    ColliderSettings ball{Sphere{{-0.5f, 0.12f, 0.12f}, 0.06f}};
    ball.motion = Motion::dynamic;
    ball.mass = 1;
    ball.velocity = {12, 0, 0};
    ball.restitution = 0.3f;
    const ColliderId id = w.add_collider(ball);
    int began = 0, ended = 0, touching = 0;
    for (int f = 0; f < 60; ++f) {
        w.step(kDt);
        const auto events = of_pair(w, id, cube);
        ASSERT_LE(events.size(), 1u);
        if (events.empty()) continue;
        const ContactEvent& e = events[0];
        if (e.kind == ContactEvent::Kind::ended) {
            ++ended;
            EXPECT_EQ(e.impulse, Vec3{});
            continue;
        }
        began += e.kind == ContactEvent::Kind::began;
        ++touching;
        const Vec3 on_ball = w.collider_impulse(id).linear;
        const float scale = std::max(length(on_ball), 1e-3f);
        EXPECT_NEAR(e.impulse.x, -on_ball.x, 1e-3f * scale + 1e-5f) << "frame " << f;
        EXPECT_NEAR(e.impulse.y, -on_ball.y, 1e-3f * scale + 1e-5f);
        EXPECT_NEAR(e.impulse.z, -on_ball.z, 1e-3f * scale + 1e-5f);
        if (e.kind == ContactEvent::Kind::began) {
            EXPECT_GT(e.approach_speed, 10.0f);
        }
        EXPECT_GT(e.point.x, -0.1f);
        EXPECT_LT(e.point.x, 0.4f);
    }
    EXPECT_EQ(began, 1);
    EXPECT_GE(touching, 1);
    EXPECT_EQ(ended, 1);
}

TEST(ContactEvents, RemovedThingsLeaveNoEventsAndSteppingAllocatesNothing) {
    World w;
    const ColliderId ground = w.add_collider({Plane{{0, 1, 0}, 0}});
    const ColliderId box = w.add_collider({Box{{1, 0.2f, 0}, {0.2f, 0.2f, 0.2f}}});
    const BodyId a = w.add_body(lattice_cube(4, 0.1f, {0, 0.05f, 0}, 1, 1e-5f));
    const BodyId b = w.add_body(lattice_cube(4, 0.1f, {0.85f, 0.5f, -0.15f}, 1, 1e-5f));
    for (int f = 0; f < 30; ++f) w.step(kDt);
    EXPECT_EQ(of_pair(w, ground, a).size(), 1u);
    EXPECT_EQ(of_pair(w, box, b).size(), 1u) << "b rests on the box";
    const long before = pbdeform_test::g_allocations.load();
    for (int f = 0; f < 10; ++f) w.step(kDt);
    EXPECT_EQ(pbdeform_test::g_allocations.load(), before);
    w.remove_collider(box);
    w.remove_body(a);
    for (const ContactEvent& e : w.contact_events()) EXPECT_TRUE(e.collider != box && e.body != a);
    for (int f = 0; f < 5; ++f) {
        w.step(kDt);
        for (const ContactEvent& e : w.contact_events()) {
            EXPECT_TRUE(e.collider != box && e.body != a);
            EXPECT_NE(e.kind, ContactEvent::Kind::ended) << "no end for what was removed";
        }
    }
}

TEST(ContactEvents, SnapshotRestoresThem) {
    const auto make = [] {
        World w;
        w.add_collider({Plane{{0, 1, 0}, 0}});
        w.add_body(lattice_cube(4, 0.1f, {0, 0.3f, 0}, 1, 1e-5f));
        return w;
    };
    World a = make(), b = make();
    for (int f = 0; f < 12; ++f) a.step(kDt);
    b.restore_snapshot(a.save_snapshot());
    ASSERT_EQ(a.contact_events().size(), b.contact_events().size());
    for (int f = 0; f < 20; ++f) {
        a.step(kDt), b.step(kDt);
        ASSERT_EQ(a.contact_events().size(), b.contact_events().size());
        for (std::size_t k = 0; k < a.contact_events().size(); ++k) {
            EXPECT_EQ(a.contact_events()[k].kind, b.contact_events()[k].kind);
            EXPECT_TRUE(a.contact_events()[k].impulse == b.contact_events()[k].impulse);
        }
    }
}
