// Static triangle-mesh colliders: closest points through the hierarchy, inside and front.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "collision/mesh_bvh.h"
#include "pbdeform/mesh.h"
#include "pbdeform/world.h"
#include "test_util.h"

using namespace pbdeform;

namespace {

TriangleMesh as_collider(const Mesh& m) { return {m.positions, m.indices}; }

// Unsigned distance to the nearest triangle by brute force (via a one-triangle hierarchy).
float brute_distance(const TriangleMesh& m, Vec3 p) {
    float best = std::numeric_limits<float>::max();
    for (std::size_t t = 0; t < m.indices.size(); t += 3) {
        TriangleMesh one{{m.positions[m.indices[t]], m.positions[m.indices[t + 1]], m.positions[m.indices[t + 2]]}, {0, 1, 2}};
        if (length(cross(one.positions[1] - one.positions[0], one.positions[2] - one.positions[0])) == 0) continue;
        best = std::min(best, std::fabs(collision::MeshBvh(one).closest(p).distance));
    }
    return best;
}

}  // namespace

TEST(MeshCollider, HierarchyMatchesBruteForceAndSignsTheInside) {
    const TriangleMesh box = as_collider(make_rounded_box({0.5f, 0.3f, 0.4f}, 0.1f, 3));
    collision::MeshBvh bvh(box);
    EXPECT_TRUE(bvh.closed());
    std::mt19937 rng(3);
    std::uniform_real_distribution<float> u(-0.8f, 0.8f);
    for (int i = 0; i < 300; ++i) {
        const Vec3 p{u(rng), u(rng), u(rng)};
        const auto hit = bvh.closest(p);
        EXPECT_NEAR(std::fabs(hit.distance), brute_distance(box, p), 1e-5f);
        // Well inside the inner box (minus the rounding) is inside, beyond the outer is outside.
        if (std::fabs(p.x) < 0.35f && std::fabs(p.y) < 0.15f && std::fabs(p.z) < 0.25f) {
            EXPECT_LT(hit.distance, 0) << i;
        }
        if (std::fabs(p.x) > 0.55f || std::fabs(p.y) > 0.35f || std::fabs(p.z) > 0.45f) {
            EXPECT_GT(hit.distance, 0) << i;
        }
        EXPECT_NEAR(length(hit.normal), 1.0f, 1e-4f);
    }
}

TEST(MeshCollider, CubeRestsOnAClosedMeshWithoutSinking) {
    World w({.substeps = 10});
    auto id = w.add_body(test::lattice_cube(4, 0.1f, {-0.15f, 0.5f, -0.15f}, 1.0f, 1e-5f));
    w.add_collider({as_collider(make_rounded_box({0.5f, 0.2f, 0.5f}, 0.05f, 4)), 0.6f});
    for (int f = 0; f < 120; ++f) w.step(1.0f / 60);
    EXPECT_LT(w.max_penetration(), 0.002f);
    EXPECT_NEAR(w.aabb(id).min.y, 0.2f + 0.05f, 0.003f);
    EXPECT_LT(length(w.mean_velocity(id)), 0.01f);
}

TEST(MeshCollider, OpenSheetHasAFrontSide) {
    // Two triangles facing +y: a ground sheet 2 m wide, open.
    TriangleMesh sheet{{{-1, 0, -1}, {1, 0, -1}, {1, 0, 1}, {-1, 0, 1}}, {0, 2, 1, 0, 3, 2}};
    collision::MeshBvh bvh(sheet);
    EXPECT_FALSE(bvh.closed());
    EXPECT_GT(bvh.closest({0, 0.3f, 0}).distance, 0);
    EXPECT_LT(bvh.closest({0, -0.3f, 0}).distance, 0);
    World w({.substeps = 10});
    BodySettings b;
    b.name = "pair";
    b.cage.positions = {{0, 0.5f, 0}, {0.5f, -3.0f, 0}};  // one above, one far below
    b.radius = 0.02f;
    auto id = w.add_body(b);
    w.add_collider({sheet});
    for (int f = 0; f < 60; ++f) w.step(1.0f / 60);
    EXPECT_NEAR(w.position(id, 0).y, 0.02f, 0.002f);  // landed on the front
    EXPECT_LT(w.position(id, 1).y, -3.0f);            // the one far behind just falls
}
