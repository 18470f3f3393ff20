// Particle-particle contacts: between soft bodies and within one.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "pbdeform/cage.h"
#include "pbdeform/world.h"
#include "test_util.h"

using namespace pbdeform;

namespace {

// Smallest gap (distance minus both radii) between particles of two different bodies.
float min_gap_between_bodies(const World& w) {
    float gap = std::numeric_limits<float>::infinity();
    for (std::size_t a = 0; a < w.body_count(); ++a)
        for (std::size_t b = a + 1; b < w.body_count(); ++b) {
            auto pa = w.positions(w.body_at(a)), pb = w.positions(w.body_at(b));
            const float ra = w.body_settings(w.body_at(a)).radius, rb = w.body_settings(w.body_at(b)).radius;
            for (auto& p : pa)
                for (auto& q : pb) gap = std::min(gap, length(p - q) - ra - rb);
        }
    return gap;
}

}  // namespace

TEST(ParticleCollision, StackedCubesRestWithoutInterpenetrating) {
    World w({.substeps = 10});
    BodySettings bottom = test::lattice_cube(4, 0.1f, {-0.15f, 0.05f, -0.15f}, 2.0f, 1e-5f);
    BodySettings top = test::lattice_cube(4, 0.1f, {-0.1f, 0.55f, -0.12f}, 2.0f, 1e-5f);
    top.name = "top";
    bottom.damping = top.damping = 1.0f;
    auto b = w.add_body(bottom);
    auto t = w.add_body(top);
    w.add_collider({Plane{{0, 1, 0}, 0}});
    float worst = std::numeric_limits<float>::infinity();
    for (int f = 0; f < 180; ++f) {
        w.step(1.0f / 60);
        worst = std::min(worst, min_gap_between_bodies(w));
    }
    EXPECT_GT(worst, -0.005f) << "particles of the two cubes overlapped by " << -worst;
    EXPECT_GT(w.aabb(t).min.y, w.aabb(b).max.y + 0.05f);  // resting on top, a particle diameter up
    EXPECT_LT(length(w.mean_velocity(t)), 0.01f);
}

TEST(ParticleCollision, RopeCoiledOnItselfDoesNotPassThroughItself) {
    constexpr float rope_radius = 0.012f;
    auto drop = [](bool self, std::uint64_t seed) {
        World w({.substeps = 10, .seed = seed});
        BodySettings rope;
        rope.name = "rope";
        for (int i = 0; i < 60; ++i) rope.cage.positions.push_back({0.02f * std::cos(0.5f * float(i)), 0.2f + 0.03f * float(i), 0.02f * std::sin(0.5f * float(i))});
        for (std::uint32_t i = 0; i + 1 < 60; ++i) rope.cage.links.push_back({i, i + 1});
        rope.radius = rope_radius;
        rope.mass = 0.3f;
        rope.damping = 0.5f;
        rope.friction = 0.4f;
        rope.self_collision = self;
        auto id = w.add_body(rope);
        w.add_collider({Plane{{0, 1, 0}, 0}});
        // Deepest overlap of two unlinked particles while it lands, and once it lies still.
        float landing = std::numeric_limits<float>::infinity(), resting = landing;
        for (int f = 0; f < 150; ++f) {
            w.step(1.0f / 60);
            auto x = w.positions(id);
            for (std::size_t i = 0; i < x.size(); ++i)
                for (std::size_t j = i + 2; j < x.size(); ++j) {
                    const float gap = length(x[i] - x[j]) - 2 * rope.radius;
                    landing = std::min(landing, gap);
                    if (f >= 100) resting = std::min(resting, gap);
                }
        }
        return std::pair{landing, resting};
    };
    const auto [landing_free, resting_free] = drop(false, 0x5eed);
    EXPECT_LT(resting_free, -0.02f) << "the test must pile the rope onto itself";
    // Passing through would bring two centres within one radius (12 mm): the worst moment,
    // a coil landing at 5 m/s on one already down, reaches 3-7 mm over colour seeds (it
    // reached 9-17 mm, so 5 seeds in 8 failed, while the pair search's margin was capped at
    // 4 radii: the default seed had passed by chance); once it lies still the coils overlap
    // by about 1 mm.
    for (std::uint64_t seed : {std::uint64_t(0x5eed), std::uint64_t(1), std::uint64_t(7920), std::uint64_t(15839)}) {
        const auto [landing, resting] = drop(true, seed);
        EXPECT_GT(landing, -rope_radius) << "self-collision let the rope pass into itself by " << -landing << ", seed " << seed;
        EXPECT_GT(resting, -0.002f) << "resting coils overlap by " << -resting << ", seed " << seed;
    }
}

TEST(ParticleCollision, PileOfFiftyBodiesSettles) {
    // Two layers of 5 x 5 soft cubes, jittered, dropped into a walled pen: they land on each
    // other and the ground and come to rest without passing into each other or the walls.
    // (Towers 10 bodies high were tried too: they topple and keep sliding for ~8 s.)
    World w({.substeps = 10});
    for (int i = 0; i < 50; ++i) {
        const int ix = i % 5, iz = (i / 5) % 5, layer = i / 25;
        const Vec3 lo{-0.85f + 0.36f * float(ix) + 0.04f * float(layer), 0.1f + 0.5f * float(layer) + 0.02f * float(ix % 2),
                      -0.85f + 0.36f * float(iz) + 0.03f * float(layer)};
        BodySettings b = test::lattice_cube(3, 0.1f, lo, 0.5f, 1e-5f);
        b.name = "b" + std::to_string(i);
        b.damping = 1.0f;
        b.friction = 0.6f;
        w.add_body(b);
    }
    w.add_collider({Plane{{0, 1, 0}, 0}});
    for (float side : {-1.0f, 1.0f}) {
        w.add_collider({Box{{side * 1.05f, 0.5f, 0}, {0.05f, 0.5f, 1.1f}, {}}});
        w.add_collider({Box{{0, 0.5f, side * 1.05f}, {1.1f, 0.5f, 0.05f}, {}}});
    }
    for (int f = 0; f < 180; ++f) w.step(1.0f / 60);
    ASSERT_FALSE(w.find_non_finite().has_value());
    EXPECT_GT(min_gap_between_bodies(w), -0.01f);
    EXPECT_LT(w.max_penetration(), 0.005f);
    float worst_speed = 0;
    for (std::size_t b = 0; b < w.body_count(); ++b) worst_speed = std::max(worst_speed, length(w.mean_velocity(w.body_at(b))));
    EXPECT_LT(worst_speed, 0.05f);
    for (std::size_t b = 0; b < w.body_count(); ++b) {
        const Aabb box = w.aabb(w.body_at(b));
        EXPECT_GT(box.min.x, -1.0f);
        EXPECT_LT(box.max.x, 1.0f);
        EXPECT_GT(box.min.y, 0.04f);
    }
}
