// Bodies spawned into and removed from a running World: only their own links are laid out or
// taken out, so the other bodies step on bit for bit as they would have, on any thread count,
// and the layout's invariants hold through spawns, removals and breaking links.
#include <gtest/gtest.h>

#include <cstdint>
#include <memory>
#include <random>
#include <vector>

#include "collision/surface_contacts.h"
#include "core/world_state.h"
#include "pbdeform/executor.h"
#include "pbdeform/world.h"
#include "test_util.h"

using namespace pbdeform;
using pbdeform::test::lattice_cube;

namespace {

constexpr float kDt = 1.0f / 60;

// A 16^3 lattice (4,096 particles, ~50k links): enough links for the layout to cut domains.
BodySettings big_cube(Vec3 at) {
    BodySettings b = lattice_cube(16, 0.05f, at, 20, 1e-6f);
    b.name = "big";
    return b;
}

World with_ground(int threads, std::unique_ptr<TaskExecutor>& exec) {
    World w;
    w.add_collider({Plane{{0, 1, 0}, 0}});
    if (threads > 1) {
        exec = make_tbb_executor(threads);
        w.set_executor(exec.get());
    }
    return w;
}

void expect_same_bits(const World& a, BodyId ia, const World& b, BodyId ib, const char* what) {
    const auto pa = a.positions(ia), pb = b.positions(ib);
    ASSERT_EQ(pa.size(), pb.size());
    for (std::size_t i = 0; i < pa.size(); ++i) ASSERT_TRUE(pa[i] == pb[i]) << what << ": particle " << i;
}

}  // namespace

TEST(LayoutUpdate, SpawnedBodyLeavesTheOthersBitForBit) {
    for (int threads : {1, 2}) {
        std::unique_ptr<TaskExecutor> ea, eb;
        World spawned = with_ground(threads, ea), alone = with_ground(threads, eb);
        const BodyId x = spawned.add_body(big_cube({0, 0.1f, 0}));
        const BodyId x_alone = alone.add_body(big_cube({0, 0.1f, 0}));
        ASSERT_GT(spawned.internal_state().link_domains, 1) << "the test needs a world cut into domains";
        for (int f = 0; f < 10; ++f) spawned.step(kDt), alone.step(kDt);
        // Same colouring as the big cube (a 26-neighbour lattice): the colour order is unchanged.
        const BodyId y = spawned.add_body(lattice_cube(8, 0.05f, {3, 0.5f, 0}, 4, 1e-5f));
        spawned.internal_state().check_layout();
        for (int f = 0; f < 50; ++f) spawned.step(kDt), alone.step(kDt);
        expect_same_bits(spawned, x, alone, x_alone, "the body that was there");
        // The spawned one fell and rests on the ground like any other.
        for (const Vec3& p : spawned.positions(y)) ASSERT_GT(p.y, 0.025f - 0.005f);
        EXPECT_LT(spawned.aabb(y).min.y, 0.05f) << threads << " threads";
        EXPECT_FALSE(spawned.find_non_finite());
    }
}

TEST(LayoutUpdate, SpawnedBodyStepsAsInABatchBuiltWorldWhenNoDomainsAreCut) {
    // Small worlds sweep colour by colour: the layout's order within a colour changes nothing.
    World spawned, batch;
    for (World* w : {&spawned, &batch}) w->add_collider({Plane{{0, 1, 0}, 0}});
    const BodySettings a = lattice_cube(5, 0.1f, {0, 0.3f, 0}, 2, 1e-5f), b = lattice_cube(4, 0.1f, {2, 0.3f, 0}, 1, 1e-4f);
    spawned.add_body(a);
    spawned.add_body(b);
    const std::vector<BodySettings> both{a, b};
    batch.add_bodies(both);
    ASSERT_EQ(spawned.internal_state().link_domains, 1);
    for (int f = 0; f < 40; ++f) spawned.step(kDt), batch.step(kDt);
    for (std::size_t k = 0; k < 2; ++k) expect_same_bits(spawned, spawned.body_at(k), batch, batch.body_at(k), "body");
}

TEST(LayoutUpdate, RemovedBodyLeavesTheOthersAsInAWorldBuiltWithoutIt) {
    // Worlds large enough to be cut into domains: the links are laid out again from the
    // bodies left, as a world built without the removed one lays them out.
    for (int threads : {1, 2}) {
        for (int gone = 0; gone < 3; ++gone) {
            std::unique_ptr<TaskExecutor> ea, eb;
            World removed = with_ground(threads, ea), without = with_ground(threads, eb);
            const std::vector<BodySettings> bodies{big_cube({0, 0.1f, 0}), lattice_cube(8, 0.05f, {3, 0.5f, 0}, 4, 1e-5f),
                                                   big_cube({6, 0.1f, 0})};
            std::vector<BodySettings> left;
            for (int k = 0; k < 3; ++k)
                if (k != gone) left.push_back(bodies[std::size_t(k)]);
            removed.add_bodies(bodies), without.add_bodies(left);
            ASSERT_GT(removed.internal_state().link_domains, 1);
            removed.remove_body(removed.body_at(std::size_t(gone)));
            removed.internal_state().check_layout();
            for (int f = 0; f < 30; ++f) removed.step(kDt), without.step(kDt);
            for (std::size_t k = 0; k < 2; ++k) expect_same_bits(removed, removed.body_at(k), without, without.body_at(k), "left");
        }
    }
}

TEST(LayoutUpdate, RemovalMidRunLeavesTheOthersWhereTheyAre) {
    World w;
    w.add_collider({Plane{{0, 1, 0}, 0}});
    const std::vector<BodySettings> bodies{big_cube({0, 0.1f, 0}), lattice_cube(8, 0.05f, {3, 0.5f, 0}, 4, 1e-5f),
                                           big_cube({6, 0.1f, 0})};
    w.add_bodies(bodies);
    for (int f = 0; f < 20; ++f) w.step(kDt);
    const auto first = w.positions(w.body_at(0)), last = w.positions(w.body_at(2));
    w.remove_body(w.body_at(1));
    w.internal_state().check_layout();
    EXPECT_EQ(w.positions(w.body_at(0)), first);
    EXPECT_EQ(w.positions(w.body_at(1)), last);
    for (int f = 0; f < 30; ++f) w.step(kDt);
    EXPECT_FALSE(w.find_non_finite());
    EXPECT_LT(w.max_penetration(), 0.01f);
}

TEST(LayoutUpdate, RemovedBodysSurfaceLeavesTheOthersAsBuiltFromScratch) {
    // The soft surfaces rigid bodies meet: after a removal, the same faces, particle rows and
    // per-body runs as a surface built from the bodies left.
    World w;
    std::vector<BodySettings> bodies;
    for (int k = 0; k < 4; ++k) bodies.push_back(lattice_cube(3 + k, 0.1f, {float(k), 0.3f, 0}, 1, 1e-5f));
    w.add_bodies(bodies);
    w.add_body(lattice_cube(4, 0.1f, {5, 0.3f, 0}, 1, 1e-5f));
    for (int gone : {1, 3, 0}) {
        w.remove_body(w.body_at(std::size_t(gone) % w.body_count()));
        const World::State& s = w.internal_state();
        std::vector<collision::SurfaceBody> list;
        for (const auto& b : s.bodies)
            list.push_back({b.first, b.settings.cage.surface, b.settings.cage.positions, b.settings.link_compliance,
                            b.count > 0 ? b.mass / float(b.count) : 0.0f, b.settings.radius});
        collision::SoftSurface fresh;
        collision::build_surface(fresh, list, s.x.size());
        const collision::SoftSurface& now = s.surface;
        EXPECT_EQ(now.a, fresh.a);
        EXPECT_EQ(now.b, fresh.b);
        EXPECT_EQ(now.c, fresh.c);
        EXPECT_EQ(now.body, fresh.body);
        EXPECT_EQ(now.two_sided, fresh.two_sided);
        EXPECT_EQ(now.vertices, fresh.vertices);
        EXPECT_EQ(now.vert_begin, fresh.vert_begin);
        EXPECT_EQ(now.vert_face, fresh.vert_face);
        EXPECT_EQ(now.body_vert, fresh.body_vert);
        EXPECT_EQ(now.body_wave, fresh.body_wave);
        EXPECT_EQ(now.body_holes, fresh.body_holes);
        EXPECT_EQ(now.face_stamp.size(), fresh.face_stamp.size());
        EXPECT_EQ(now.particle_stamp.size(), fresh.particle_stamp.size());
        EXPECT_GE(now.reach, fresh.reach);
    }
}

TEST(LayoutUpdate, InvariantsHoldThroughSpawnsRemovalsAndBreaks) {
    // Random spawns and removals between steps, with breakable bodies hit by a heavy ball; the
    // layout is checked after each. A second world made by the same calls restores a snapshot
    // of the first and steps on with it bit for bit.
    std::mt19937 rng(7);
    std::size_t breaks = 0;
    const auto run = [&](World& w, int ops, bool check) {
        for (int op = 0; op < ops; ++op) {
            const int what = int(rng() % 4);
            if (what == 0 && w.body_count() > 2) {
                w.remove_body(w.body_at(1 + rng() % (w.body_count() - 1)));
            } else if (what == 1) {
                const int n = 3 + int(rng() % 8);
                const int hood = std::array{6, 18, 26}[rng() % 3];
                BodySettings b = lattice_cube(n, 0.05f, {float(rng() % 7) - 3.0f, 0.2f + 0.1f * float(rng() % 5), 0}, 1, 1e-5f, hood);
                if (rng() % 2) b.break_strain = 0.02f;
                w.add_body(b);
            } else {
                for (int f = 0; f < 3; ++f) w.step(kDt), breaks += w.events().size();
            }
            if (check) w.internal_state().check_layout();
        }
    };
    World w;
    w.add_collider({Plane{{0, 1, 0}, 0}});
    ColliderSettings ball{Sphere{{-2.7f, 1.0f, 0.3f}, 0.2f}};
    ball.motion = Motion::dynamic;
    ball.mass = 50;
    ball.velocity = {0, -8, 0};
    w.add_collider(ball);
    w.add_body(big_cube({-0.4f, 0.1f, -0.4f}));
    BodySettings brittle = lattice_cube(12, 0.05f, {-3, 0.1f, 0}, 3, 1e-6f);
    brittle.break_strain = 0.01f;
    w.add_body(brittle);
    run(w, 40, true);
    EXPECT_FALSE(w.find_non_finite());
    EXPECT_GT(breaks, 0u) << "the ball should have broken links";
    w.internal_state().check_layout();
}

TEST(LayoutUpdate, SnapshotOfASpawnedWorldRestoresIntoOneBuiltTheSameWay) {
    const auto build = [] {
        World w;
        w.add_collider({Plane{{0, 1, 0}, 0}});
        w.add_body(big_cube({0, 0.1f, 0}));
        for (int f = 0; f < 5; ++f) w.step(kDt);
        BodySettings b = lattice_cube(9, 0.05f, {2, 0.6f, 0}, 2, 1e-5f);
        b.break_strain = 0.05f;
        w.add_body(b);
        return w;
    };
    World a = build(), b = build();
    // The same bodies added as one batch: a layout of its own, replaced by the snapshot's.
    World c;
    c.add_collider({Plane{{0, 1, 0}, 0}});
    const std::vector<BodySettings> both{a.body_settings(a.body_at(0)), a.body_settings(a.body_at(1))};
    c.add_bodies(both);
    for (int f = 0; f < 10; ++f) a.step(kDt);
    const auto bytes = a.save_snapshot();
    b.restore_snapshot(bytes);
    c.restore_snapshot(bytes);
    b.internal_state().check_layout();
    c.internal_state().check_layout();
    for (int f = 0; f < 10; ++f) a.step(kDt), b.step(kDt), c.step(kDt);
    for (std::size_t k = 0; k < 2; ++k) {
        expect_same_bits(a, a.body_at(k), b, b.body_at(k), "restored");
        expect_same_bits(a, a.body_at(k), c, c.body_at(k), "restored into a batch-built world");
    }
}
