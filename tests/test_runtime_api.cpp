// The API a host engine drives every frame: removal, kinematic targets, collider impulses, ray
// casts, spawn poses, user data, ids of another World, reads into caller buffers.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "alloc_counter.h"
#include "pbdeform/asset.h"
#include "pbdeform/cage.h"
#include "pbdeform/mesh.h"
#include "pbdeform/scene.h"
#include "pbdeform/skin.h"
#include "pbdeform/world.h"
#include "test_util.h"

using namespace pbdeform;
using pbdeform::test::lattice_cube;

namespace {

// Three bodies side by side over a ground: plastic links, a rubber material (shape matching),
// Neo-Hookean tets; each may be left out.
std::string three_bodies(bool first, bool second, bool third) {
    std::string bodies;
    const auto add = [&](const std::string& b) { bodies += (bodies.empty() ? "" : ",") + b; };
    if (first)
        add(R"({"name": "plastic", "lattice": {"min": [-1.2, 0.3, 0], "max": [-0.8, 0.7, 0.4], "spacing": 0.1}, "mass": 2,
               "radius": 0.05, "velocity": [0, -2, 0], "links": {"compliance": 1e-5, "plastic": {"yield": 0.01, "max": 0.3}}})");
    if (second)
        add(R"({"name": "rubber", "lattice": {"min": [-0.2, 0.3, 0], "max": [0.2, 0.7, 0.4], "spacing": 0.1},
               "radius": 0.05, "velocity": [0, -3, 0], "material": {"preset": "rubber"}})");
    if (third)
        add(R"({"name": "tets", "lattice": {"min": [0.8, 0.3, 0], "max": [1.2, 0.7, 0.4], "spacing": 0.1}, "mass": 3,
               "radius": 0.05, "velocity": [0, -2, 0],
               "tets": {"model": "neo_hookean", "youngs_modulus": 2e5, "poisson": 0.3}})");
    return R"({"format": "pbdeform/scene@1", "solver": {"dt": 0.0166667, "substeps": 10},
               "bodies": [)" + bodies + R"(], "colliders": [{"type": "plane", "normal": [0, 1, 0], "offset": 0}]})";
}

World world_of(const std::string& json) {
    auto r = io::parse_scene(json, "three.json");
    if (!r.ok()) throw std::runtime_error(r.errors.front());
    return io::make_world(*r.scene);
}

}  // namespace

TEST(RuntimeApi, RemovedBodyLeavesTheOthersAsIfItNeverWas) {
    // Each of the three taken out of the full world; the two left must step bit for bit as in
    // a world built without it. Taking the first out moves every later particle index.
    for (int gone = 0; gone < 3; ++gone) {
        World full = world_of(three_bodies(true, true, true));
        World without = world_of(three_bodies(gone != 0, gone != 1, gone != 2));
        const BodyId removed = full.body_at(std::size_t(gone));
        full.remove_body(removed);
        ASSERT_EQ(full.body_count(), 2u);
        ASSERT_EQ(full.particle_count(), without.particle_count());
        EXPECT_THROW((void)full.positions(removed), std::invalid_argument);
        for (int f = 0; f < 40; ++f) full.step(1.0f / 60), without.step(1.0f / 60);
        for (std::size_t b = 0; b < 2; ++b) {
            const auto a = full.positions(full.body_at(b)), e = without.positions(without.body_at(b));
            ASSERT_EQ(a.size(), e.size());
            for (std::size_t i = 0; i < a.size(); ++i)
                ASSERT_TRUE(a[i] == e[i]) << "body " << b << " particle " << i << " after removing body " << gone;
        }
    }
}

TEST(RuntimeApi, RemovalMidRunKeepsTheOthersWhereTheyAre) {
    World w = world_of(three_bodies(true, true, true));
    for (int f = 0; f < 20; ++f) w.step(1.0f / 60);
    const BodyId keep = w.body_at(2);
    const auto before = w.positions(keep);
    w.remove_body(w.body_at(1));
    EXPECT_EQ(w.positions(keep), before);
    EXPECT_EQ(w.body_settings(keep).name, "tets");
    for (int f = 0; f < 60; ++f) w.step(1.0f / 60);
    EXPECT_FALSE(w.find_non_finite());
    EXPECT_LT(w.max_penetration(), 0.02f);
    // A body added after a removal takes a new slot; the stale id stays stale.
    const BodyId added = w.add_body(lattice_cube(3, 0.1f, {0, 2, 0}, 1, 1e-5f));
    EXPECT_EQ(w.body_count(), 3u);
    EXPECT_EQ(w.body_at(2), added);
    w.step(1.0f / 60);
    EXPECT_FALSE(w.find_non_finite());
}

TEST(RuntimeApi, RemovedColliderIsGoneAndItsIdStale) {
    WorldSettings ws;
    World w(ws);
    const BodyId cube = w.add_body(lattice_cube(3, 0.1f, {0, 0.5f, 0}, 1, 1e-5f));
    ColliderSettings ground;
    const ColliderId g = w.add_collider(ground);
    ColliderSettings ball;
    ball.shape = Sphere{{3, 1, 0}, 0.2f};
    ball.motion = Motion::kinematic;
    const ColliderId k = w.add_collider(ball);
    w.remove_collider(g);
    EXPECT_EQ(w.collider_count(), 1u);
    EXPECT_EQ(w.collider_at(0), k);
    EXPECT_THROW((void)w.collider_state(g), std::invalid_argument);
    EXPECT_NO_THROW(w.set_kinematic_target(k, {3, 1.5f, 0}, {}, 1.0f / 60));
    w.step(1.0f / 60);
    EXPECT_EQ(w.collider_state(k).position.y, 1.5f);
    // Undriven, a kinematic collider keeps the velocity its last target gave it; driven to
    // where it is, it stays.
    for (int f = 0; f < 60; ++f) {
        w.set_kinematic_target(k, {3, 1.5f, 0}, {}, 1.0f / 60);
        w.step(1.0f / 60);
    }
    EXPECT_EQ(w.collider_state(k).position.y, 1.5f);
    EXPECT_EQ(length(w.collider_state(k).velocity), 0.0f);
    EXPECT_LT(w.center_of_mass(cube).y, -0.5f);  // falls through where the ground was
}

TEST(RuntimeApi, IdsOfAnotherWorldAreRefused) {
    World a, b;
    const BodyId ia = a.add_body(lattice_cube(2, 0.1f, {}, 1, 0));
    const BodyId ib = b.add_body(lattice_cube(2, 0.1f, {}, 1, 0));
    ASSERT_EQ(ia.index, ib.index);
    try {
        (void)a.positions(ib);
        FAIL() << "a foreign id was accepted";
    } catch (const std::invalid_argument& e) {
        EXPECT_NE(std::string(e.what()).find("another World"), std::string::npos) << e.what();
    }
    ColliderSettings c;
    const ColliderId cb = b.add_collider(c);
    a.add_collider(c);
    EXPECT_THROW((void)a.collider_state(cb), std::invalid_argument);
    EXPECT_NO_THROW((void)a.positions(ia));
}

namespace {
// A kinematic sphere sweeping through a free lattice, moved by its velocity or by targets.
struct KinematicSweep {
    World w{[] {
        WorldSettings s;
        s.gravity = {0, 0, 0};
        return s;
    }()};
    BodyId cube;
    ColliderId ball;
    KinematicSweep(bool targets, Vec3 v) {
        cube = w.add_body(lattice_cube(4, 0.1f, {0, 0, 0}, 2, 1e-6f));
        ColliderSettings c;
        c.shape = Sphere{{-0.3f, 0.15f, 0.15f}, 0.1f};
        c.motion = Motion::kinematic;
        c.velocity = targets ? Vec3{} : v;
        ball = w.add_collider(c);
    }
};
}  // namespace

TEST(RuntimeApi, KinematicTargetsPushLikeTheSameVelocity) {
    const Vec3 v{0.9f, 0.05f, 0};
    KinematicSweep by_velocity(false, v), by_target(true, v);
    const Vec3 start{-0.3f, 0.15f, 0.15f};
    for (int f = 1; f <= 40; ++f) {
        by_target.w.set_kinematic_target(by_target.ball, start + v * (float(f) / 60), {}, 1.0f / 60);
        by_target.w.step(1.0f / 60);
        by_velocity.w.step(1.0f / 60);
        const Vec3 p = by_target.w.collider_state(by_target.ball).position;
        EXPECT_EQ(p, start + v * (float(f) / 60));  // on the target exactly
        EXPECT_NEAR(length(by_target.w.collider_state(by_target.ball).velocity - v), 0, 1e-4f);
    }
    const auto a = by_target.w.positions(by_target.cube), b = by_velocity.w.positions(by_velocity.cube);
    float worst = 0;
    for (std::size_t i = 0; i < a.size(); ++i) worst = std::max(worst, length(a[i] - b[i]));
    EXPECT_LT(worst, 1e-4f);
    EXPECT_GT(by_target.w.center_of_mass(by_target.cube).x, 0.16f);  // it was pushed

    // A turn: a kinematic box driven to a rotation ends there.
    World w;
    ColliderSettings box;
    box.shape = Box{{0, 0, 0}, {0.2f, 0.1f, 0.1f}, {}};
    box.motion = Motion::kinematic;
    const ColliderId k = w.add_collider(box);
    const Quat q = normalize(Quat{0.9f, 0.1f, 0.4f, 0.0f});
    w.set_kinematic_target(k, {0, 1, 0}, q, 0.1f);
    w.step(0.1f);
    const ColliderState st = w.collider_state(k);
    EXPECT_EQ(st.position, (Vec3{0, 1, 0}));
    EXPECT_NEAR(std::fabs(st.rotation.w * q.w + st.rotation.x * q.x + st.rotation.y * q.y + st.rotation.z * q.z), 1.0f, 1e-6f);
    EXPECT_GT(length(st.angular_velocity), 1.0f);
}

TEST(RuntimeApi, KinematicTargetRefusesWhatItCannotDrive) {
    KinematicSweep s(true, {});
    ColliderSettings fixed;
    const ColliderId g = s.w.add_collider(fixed);
    EXPECT_THROW(s.w.set_kinematic_target(g, {}, {}, 0.1f), std::invalid_argument);
    EXPECT_THROW(s.w.set_kinematic_target(s.ball, {NAN, 0, 0}, {}, 0.1f), std::invalid_argument);
    EXPECT_THROW(s.w.set_kinematic_target(s.ball, {}, {0, 0, 0, 0}, 0.1f), std::invalid_argument);
    EXPECT_THROW(s.w.set_kinematic_target(s.ball, {}, {}, 0), std::invalid_argument);
    EXPECT_THROW(s.w.set_kinematic_target(s.ball, {}, {}, -1), std::invalid_argument);
    EXPECT_EQ(s.w.collider_state(s.ball).position, (Vec3{-0.3f, 0.15f, 0.15f}));
}

TEST(RuntimeApi, ColliderImpulseIsTheSoftBodysMomentumChange) {
    // No gravity, no damping, no ground: every change of the cube's momentum comes from the
    // kinematic ball, and the ball is told the opposite.
    const Vec3 v{1.5f, 0.2f, -0.1f};
    KinematicSweep s(false, v);
    double worst = 0, total = 0;
    for (int f = 0; f < 40; ++f) {
        const Vec3 p0 = s.w.linear_momentum(s.cube);
        s.w.step(1.0f / 60);
        const Vec3 dp = s.w.linear_momentum(s.cube) - p0;
        const Vec3 j = s.w.collider_impulse(s.ball).linear;
        worst = std::max(worst, double(length(dp + j)));
        total = std::max(total, double(length(dp)));
    }
    ASSERT_GT(total, 0.05);  // the ball did push
    EXPECT_LT(worst, 1e-3 * total) << "largest frame momentum change " << total;

    // A dynamic ball: what it is told is its own momentum change (no gravity, nothing else).
    KinematicSweep d(false, {});
    ColliderSettings ball;
    ball.shape = Sphere{{0.15f, 0.9f, 0.15f}, 0.1f};
    ball.motion = Motion::dynamic;
    ball.mass = 1;
    ball.velocity = {0, -4, 0};
    const ColliderId b = d.w.add_collider(ball);
    double worst_ball = 0, most = 0;
    for (int f = 0; f < 30; ++f) {
        const Vec3 p0 = d.w.collider_linear_momentum(b);
        d.w.step(1.0f / 60);
        const Vec3 dp = d.w.collider_linear_momentum(b) - p0;
        worst_ball = std::max(worst_ball, double(length(dp - d.w.collider_impulse(b).linear)));
        most = std::max(most, double(length(dp)));
    }
    ASSERT_GT(most, 0.5);
    EXPECT_LT(worst_ball, 1e-3 * most);
}

TEST(RuntimeApi, RayCastsFindTheParticleOfAMovedDeformedBody) {
    WorldSettings ws;
    ws.gravity = {0, 0, 0};
    World w(ws);
    BodySettings b = lattice_cube(5, 0.1f, {0, 0, 0}, 2, 1e-6f);
    b.velocity = {1, 0, 0};
    const BodyId id = w.add_body(b);
    for (int f = 0; f < 30; ++f) w.step(1.0f / 60);
    // The top face's middle particle (x = y... grid index (2, 4, 2)) pulled up into a bump.
    const std::uint32_t top = 2 + 5 * (4 + 5 * 2);
    const Vec3 p = w.position(id, top) + Vec3{0, 0.08f, 0};
    w.set_position(id, top, p, false);
    const auto hit = w.ray_cast(p + Vec3{0.001f, 5, 0.001f}, {0, -1, 0}, 100);
    ASSERT_TRUE(hit);
    EXPECT_EQ(hit->body, id);
    EXPECT_EQ(hit->particle, top);
    EXPECT_NEAR(hit->point.y, p.y + (w.body_settings(id).cage.surface.empty() ? 0.05f : 0.0f), 0.01f);
    EXPECT_GT(hit->normal.y, 0.3f);
    EXPECT_FALSE(w.ray_cast(p + Vec3{0, 5, 0}, {0, 1, 0}, 100));        // away from it
    EXPECT_FALSE(w.ray_cast(p + Vec3{0, 5, 0}, {0, -1, 0}, 4.5f));      // too short
    EXPECT_THROW((void)w.ray_cast(p, {0, 0, 0}, 1), std::invalid_argument);
    // A bullet's push at the hit.
    const Vec3 v0 = w.velocities(id)[top];
    w.apply_impulse(id, hit->particle, {0, -0.01f, 0});
    EXPECT_LT(w.velocities(id)[top].y, v0.y - 0.1f);
}

TEST(RuntimeApi, SpawnPoseAndUserData) {
    World w;
    BodySettings b = lattice_cube(3, 0.1f, {0, 0, 0}, 1, 1e-5f);
    b.velocity = {1, 0, 0};
    b.user_data = 42;
    Transform pose;
    pose.rotation = quat_from_axis_angle({0, 1, 0}, 1.5707964f);
    pose.translation = {5, 1, 0};
    const BodyId placed = w.add_body(b, pose);
    const auto x = w.positions(placed);
    for (std::size_t i = 0; i < x.size(); ++i) EXPECT_NEAR(length(x[i] - pose.apply(b.cage.positions[i])), 0, 1e-6f);
    EXPECT_NEAR(w.velocities(placed)[0].z, -1, 1e-6f);  // +x turned a quarter about y
    EXPECT_EQ(w.user_data(placed), 42u);
    w.set_user_data(placed, 7);
    EXPECT_EQ(w.user_data(placed), 7u);
    ColliderSettings c;
    c.user_data = 9;
    const ColliderId g = w.add_collider(c);
    EXPECT_EQ(w.user_data(g), 9u);
    Transform bad;
    bad.scale = {0, 1, 1};
    EXPECT_THROW(w.add_body(b, bad), std::invalid_argument);
    EXPECT_EQ(w.body_count(), 1u);
}

TEST(RuntimeApi, PerFrameReadsAllocateNothing) {
    World w = world_of(three_bodies(true, true, true));
    const BodyId id = w.body_at(0);
    Mesh m = make_rounded_box({0.2f, 0.2f, 0.2f}, 0.05f, 4);
    transform_mesh(m, Transform{{1, 1, 1}, {}, {-1, 0.5f, 0.2f}});
    Skin skin(m, w, id);
    std::vector<Vec3> x(w.particle_count(id)), v(w.particle_count(id));
    std::vector<ContactPoint> contacts(4096);
    w.step(1.0f / 60);
    skin.update(w, id);
    for (int f = 0; f < 30; ++f) w.step(1.0f / 60);
    const long before = pbdeform_test::g_allocations.load();
    w.positions(id, x);
    w.velocities(id, v);
    const std::size_t n = w.contacts(std::span<ContactPoint>(contacts));
    skin.update(w, id);
    (void)w.collider_state(w.collider_at(0));
    (void)w.collider_impulse(w.collider_at(0));
    (void)w.ray_cast({-1, 5, 0.2f}, {0, -1, 0}, 100);
    EXPECT_EQ(pbdeform_test::g_allocations.load(), before);
    EXPECT_EQ(n, std::min(w.contact_count(), contacts.size()));
    EXPECT_GT(n, 0u);
    std::vector<Vec3> short_buffer(3);
    EXPECT_THROW(w.positions(id, short_buffer), std::invalid_argument);
}

namespace {
struct CountingRenderer final : DebugRenderer {
    long lines = 0, points = 0, triangles = 0;
    float reddest = 0, bluest = 0;
    void line(Vec3, Vec3, DebugColour c) override {
        ++lines;
        reddest = std::max(reddest, c.r - c.b), bluest = std::max(bluest, c.b - c.r);
    }
    void point(Vec3, float, DebugColour) override { ++points; }
    void triangle(Vec3, Vec3, Vec3, DebugColour) override { ++triangles; }
};
}  // namespace

TEST(RuntimeApi, DebugDrawShowsLinksByStrainAndEveryCollider) {
    WorldSettings ws;
    ws.gravity = {0, 0, 0};
    World w(ws);
    const BodyId id = w.add_body(lattice_cube(3, 0.1f, {0, 0, 0}, 1, 1e-3f));
    ColliderSettings ground;
    w.add_collider(ground);
    ColliderSettings ball;
    ball.shape = Sphere{{2, 0, 0}, 0.2f};
    w.add_collider(ball);
    CountingRenderer at_rest;
    DebugDrawSettings only_links;
    only_links.contacts = only_links.colliders = only_links.surfaces = false;
    w.debug_draw(at_rest, only_links);
    EXPECT_EQ(at_rest.lines, long(w.link_count()));
    EXPECT_LT(at_rest.reddest, 0.01f);
    EXPECT_LT(at_rest.bluest, 0.01f);
    // One corner pulled out: its links stretch (red), and some of its neighbours' squeeze.
    w.set_position(id, 0, {-0.05f, -0.05f, -0.05f});
    CountingRenderer pulled;
    w.debug_draw(pulled, only_links);
    EXPECT_GT(pulled.reddest, 0.3f);
    DebugDrawSettings all;
    all.particles = true;
    CountingRenderer everything;
    const long before = pbdeform_test::g_allocations.load();
    w.debug_draw(everything, all);
    EXPECT_EQ(pbdeform_test::g_allocations.load(), before);
    EXPECT_EQ(everything.points, long(w.particle_count()));
    EXPECT_EQ(everything.triangles, long(w.body_settings(id).cage.surface.size()));
    EXPECT_EQ(everything.lines, long(w.link_count()) + 4 + 3 * 24);  // links, the plane's square, the sphere's circles
}

TEST(RuntimeApi, OneAssetSkinsEveryPlacedInstance) {
    Mesh mesh = make_rounded_box({0.2f, 0.15f, 0.1f}, 0.04f, 6);
    BodySettings body;
    body.name = "crate";
    body.cage = cage::from_mesh(mesh, 0.05f, 26, false, true).cage;
    body.mass = 4;
    body.radius = 0.025f;
    body.link_compliance = 1e-5f;
    const BodyAsset asset = make_body_asset(body, &mesh);
    ASSERT_TRUE(asset.skin);
    ASSERT_EQ(asset.body.cage.link_colours.size(), asset.body.cage.links.size());
    World w;
    ColliderSettings ground;
    w.add_collider(ground);
    std::vector<Transform> poses(3);
    poses[0].translation = {0, 0.5f, 0};
    poses[1].translation = {1, 0.5f, 0}, poses[1].rotation = quat_from_axis_angle({0, 0, 1}, 1.5707964f);
    poses[2].translation = {-1, 0.6f, 0.5f}, poses[2].rotation = quat_from_axis_angle(normalize(Vec3{1, 1, 0}), 2.0f);
    const std::vector<BodyId> ids = w.add_instances(asset.body, poses);
    ASSERT_EQ(ids.size(), 3u);
    std::vector<Skin> skins(3, *asset.skin);
    for (std::size_t k = 0; k < 3; ++k) {
        skins[k].reset_rotations(poses[k].rotation);
        skins[k].update(w, ids[k]);
        float worst = 0;
        for (std::size_t v = 0; v < mesh.positions.size(); ++v)
            worst = std::max(worst, length(skins[k].positions()[v] - poses[k].apply(mesh.positions[v])));
        EXPECT_LT(worst, 1e-4f) << "instance " << k;  // at rest, each skin is the mesh at its pose
    }
    for (int f = 0; f < 60; ++f) w.step(1.0f / 60);
    for (std::size_t k = 0; k < 3; ++k) {
        skins[k].update(w, ids[k]);
        Vec3 lo, hi;
        Mesh now = skins[k].mesh();
        mesh_bounds(now, lo, hi);
        EXPECT_TRUE(is_finite(lo) && is_finite(hi));
        EXPECT_GT(lo.y, -0.03f) << "instance " << k << " sank through the ground";
        // The box keeps its size (its bounds' diagonal; a turned box's bounds are larger).
        Vec3 mlo, mhi;
        mesh_bounds(mesh, mlo, mhi);
        EXPECT_NEAR(length(hi - lo) / length(mhi - mlo), 1.0f, 0.35f);  // a turned box's bounds differ
    }
}

TEST(RuntimeApi, SkinCopiesShareTheBindingUntilOneTears) {
    // An asset's instances: copies of one bound Skin read the same binding arrays; one that
    // tears takes its own, and the others (and the asset) are left as they were.
    const Cage c = cage::lattice({-0.4f, 0, 0}, {0.4f, 0.2f, 0.2f}, 0.05f);
    const Mesh mesh = make_rounded_box({0.4f, 0.1f, 0.1f}, 0.02f, 6);
    Mesh placed = mesh;
    for (Vec3& p : placed.positions) p += Vec3{0, 0.1f, 0.1f};
    const Skin asset(placed, c.positions, c.links, {.tear = true});
    Skin torn = asset, kept = asset;
    EXPECT_EQ(torn.influence_particles().data(), asset.influence_particles().data());
    EXPECT_EQ(kept.influence_offsets().data(), asset.influence_offsets().data());
    std::vector<std::uint32_t> cut;
    for (std::uint32_t l = 0; l < c.links.size(); ++l)
        if ((c.positions[c.links[l][0]].x < -0.01f) != (c.positions[c.links[l][1]].x < -0.01f)) cut.push_back(l);
    torn.break_links(cut);
    ASSERT_EQ(torn.pieces()->piece_count(), 2u);
    EXPECT_NE(torn.influence_particles().data(), asset.influence_particles().data());
    EXPECT_EQ(kept.influence_particles().data(), asset.influence_particles().data());
    // The others skin exactly as a Skin bound afresh.
    Skin fresh(placed, c.positions, c.links, {.tear = true});
    ASSERT_EQ(kept.vertex_count(), fresh.vertex_count());
    EXPECT_TRUE(std::equal(kept.influence_particles().begin(), kept.influence_particles().end(), fresh.influence_particles().begin()));
    std::vector<Vec3> x = c.positions;
    for (Vec3& p : x) p = Vec3{p.x, p.y + 0.3f * p.x * p.x, p.z};  // a bend
    for (int i = 0; i < 3; ++i) kept.update(x), fresh.update(x), torn.update(x);
    EXPECT_EQ(0, std::memcmp(kept.positions().data(), fresh.positions().data(), fresh.vertex_count() * sizeof(Vec3)));
    EXPECT_GT(torn.vertex_count(), fresh.vertex_count());
}
