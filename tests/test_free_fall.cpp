#include <gtest/gtest.h>

#include <cmath>

#include "pbdeform/world.h"

using namespace pbdeform;

namespace {

BodySettings single_particle(Vec3 x0, Vec3 v0) {
    BodySettings b;
    b.name = "p";
    b.cage.positions = {x0};
    b.mass = 2.0f;
    b.velocity = v0;
    return b;
}

// Error of one particle's position after 1 s against x0 + v0 t + g t^2 / 2.
double free_fall_error(int substeps) {
    World w({.substeps = substeps});
    const Vec3 x0{0.5f, 10, -1}, v0{1, 2, 3};
    auto id = w.add_body(single_particle(x0, v0));
    for (int f = 0; f < 60; ++f) w.step(1.0f / 60);
    const double t = w.time();
    const Vec3 g = w.settings().gravity;
    Vec3 p = w.position(id, 0);
    double ex = p.x - (x0.x + v0.x * t), ey = p.y - (x0.y + v0.y * t + 0.5 * g.y * t * t), ez = p.z - (x0.z + v0.z * t);
    return std::sqrt(ex * ex + ey * ey + ez * ez);
}

}  // namespace

TEST(FreeFall, MatchesAnalyticAndErrorFallsWithSubsteps) {
    // Symplectic Euler's (position Verlet's) error is g t h / 2: 8.2 mm at 10 substeps of a
    // 60 Hz frame, 1.6 mm at 50.
    double e1 = free_fall_error(1), e10 = free_fall_error(10), e50 = free_fall_error(50);
    EXPECT_LT(e10, 0.0085);
    EXPECT_LT(e50, 0.0018);
    EXPECT_LT(e10, e1 * 0.2);
    EXPECT_LT(e50, e10 * 0.3);
    // The error is first order in h: g t h / 2 with h = 1 / (60 n).
    EXPECT_NEAR(e10, 9.81 * 1.0 / 600 / 2, 0.0003);
    EXPECT_NEAR(e50, 9.81 * 1.0 / 3000 / 2, 0.0001);
}

TEST(FreeFall, VelocityMatchesAnalytic) {
    World w({.substeps = 10});
    auto id = w.add_body(single_particle({0, 0, 0}, {0, 5, 0}));
    for (int f = 0; f < 60; ++f) w.step(1.0f / 60);
    EXPECT_NEAR(w.velocities(id)[0].y, 5 - 9.81, 1e-4);
}
