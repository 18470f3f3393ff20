// The flagship scene, examples/impact.json: the cube deforms during the hit and, being
// elastic, recovers its shape afterwards. And issue 8's cube-24 hit (examples/cube24.json),
// the benchmark scene: the cube survives it on the parallel path.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <variant>
#include <vector>

#include "pbdeform/executor.h"
#include "pbdeform/scene.h"
#include "test_util.h"

using namespace pbdeform;

namespace {

// Largest distance of a particle from the rest shape moved rigidly onto the current one
// (Kabsch best fit): the deformation, free of the body's motion.
float shape_error(const std::vector<Vec3>& rest, const std::vector<Vec3>& now) {
    const auto n = static_cast<Eigen::Index>(rest.size());
    Eigen::Matrix3Xd a(3, n), b(3, n);
    for (Eigen::Index i = 0; i < n; ++i) {
        a.col(i) << rest[std::size_t(i)].x, rest[std::size_t(i)].y, rest[std::size_t(i)].z;
        b.col(i) << now[std::size_t(i)].x, now[std::size_t(i)].y, now[std::size_t(i)].z;
    }
    Eigen::Vector3d ca = a.rowwise().mean(), cb = b.rowwise().mean();
    a.colwise() -= ca;
    b.colwise() -= cb;
    Eigen::JacobiSVD<Eigen::Matrix3d> svd(b * a.transpose(), Eigen::ComputeFullU | Eigen::ComputeFullV);
    Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
    d(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1 : 1;
    Eigen::Matrix3d r = svd.matrixU() * d * svd.matrixV().transpose();
    return float(((r * a) - b).colwise().norm().maxCoeff());
}

}  // namespace

TEST(ImpactScene, CubeDentsDuringTheHitAndRecovers) {
    auto loaded = io::load_scene(PBDEFORM_SOURCE_DIR "/examples/impact.json");
    ASSERT_TRUE(loaded.ok());
    const io::Scene& scene = *loaded.scene;
    World w = io::make_world(scene);
    BodyId cube = w.body_at(0);
    ColliderId ball = w.collider_at(1);
    const std::vector<Vec3> rest = scene.bodies[0].cage.positions;
    const long frames = std::lround(scene.duration / double(scene.solver.dt));
    float before = 0, during = 0, after = 0;
    for (long f = 1; f <= frames; ++f) {
        w.step(scene.solver.dt);
        const float e = shape_error(rest, w.positions(cube));
        if (w.time() < 0.5) before = std::max(before, e);
        else if (w.time() < 0.9) during = std::max(during, e);
        if (f == frames) after = e;
    }
    EXPECT_LT(before, 0.005f) << "resting under its own weight";
    EXPECT_GT(during, 0.01f) << "the hit must dent the cube";
    EXPECT_LT(after, 0.002f) << "elastic: the dent must spring back";
    EXPECT_LT(w.max_penetration(), 0.005f);
    // The hit went both ways: the ball was thrown back, the cube shoved forward.
    EXPECT_LT(w.collider_state(ball).velocity.x, 0.0f);
    EXPECT_GT(w.center_of_mass(cube).x, 0.05f);
    std::printf("impact: shape error %.2f mm resting, %.1f mm during the hit, %.2f mm at the end\n", before * 1e3,
                during * 1e3, after * 1e3);
}

// Issue 8's survival criterion, on the scene the speed figures are measured on (10 substeps
// x 1 iteration, two threads): the 10 kg ball at 10 m/s dents the 24^3 lattice but never
// gets inside it (no particle sinks more than 5 mm into the ball; measured: 0) or through it
// (the ball's centre stays on the -x side of the cube's centre of mass), and once the cube
// has settled no lattice cell is inside out (issue 8 saw Jolt and Bullet lose cells here).
TEST(ImpactScene, Cube24SurvivesTheHitOnTwoThreads) {
    auto loaded = io::load_scene(PBDEFORM_SOURCE_DIR "/examples/cube24.json");
    ASSERT_TRUE(loaded.ok());
    const io::Scene& scene = *loaded.scene;
    World w = io::make_world(scene);
    auto tbb2 = make_tbb_executor(2);
    w.set_executor(tbb2.get());
    const BodyId cube = w.body_at(0);
    const ColliderId ball = w.collider_at(1);
    const float ball_radius = std::get<Sphere>(scene.colliders[1].settings.shape).radius;
    const float particle_radius = scene.bodies[0].radius;
    const long frames = std::lround(scene.duration / double(scene.solver.dt));
    float deepest = -1;  // deepest a particle centre got inside the ball's surface (m; < 0: outside)
    bool through = false, touched = false;
    for (long f = 1; f <= frames; ++f) {
        w.step(scene.solver.dt);
        const ColliderState b = w.collider_state(ball);
        if (!b.active) continue;
        for (const Vec3& p : w.positions(cube)) {
            const float depth = ball_radius - length(p - b.position);
            deepest = std::max(deepest, depth);
            touched = touched || depth > -particle_radius - 0.01f;
        }
        through = through || b.position.x > w.center_of_mass(cube).x;
    }
    ASSERT_FALSE(w.find_non_finite().has_value());
    EXPECT_TRUE(touched) << "the ball must reach the cube";
    EXPECT_LT(deepest, 0.005f - particle_radius) << "a particle sank more than 5 mm into the ball";
    EXPECT_FALSE(through);
    EXPECT_EQ(test::inverted_cells(w.positions(cube), scene.bodies[0].cage.lattice_dims), 0);
    EXPECT_LT(w.max_penetration(), 0.005f);
    std::printf("cube-24 hit: the particle centres came within %.1f mm of the ball's surface (contact at %.0f mm)\n",
                -deepest * 1e3, particle_radius * 1e3);
}
