// Physics of the core solver: links, pins, stiffness, momentum, the sweep order.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <random>
#include <string>

#include "core/world_state.h"
#include "pbdeform/cage.h"
#include "pbdeform/world.h"
#include "test_util.h"

using namespace pbdeform;

namespace {
std::string sweep_name(const ::testing::TestParamInfo<Sweep>& param) {
    return param.param == Sweep::shuffled ? "shuffled" : "symmetric";
}
}  // namespace

class HangingCloth : public ::testing::TestWithParam<Sweep> {};

TEST_P(HangingCloth, PinsHoldAndSheetRests) {
    // The thesis's Figure 12: a sheet hanging from its two top corners, rigid links.
    World w({.substeps = 20, .sweep = GetParam()});
    BodySettings b;
    b.name = "cloth";
    b.cage = cage::lattice({0, 0, 0}, {1, 1, 0}, 0.1f, 18);  // 11 x 11 in the x-y plane
    b.mass = 0.2f;
    b.link_compliance = 0;
    b.damping = 1.0f;
    const std::uint32_t left = 10 * 11, right = 10 * 11 + 10;  // the top row's ends
    b.fixed = {left, right};
    auto id = w.add_body(b);
    const Vec3 pin_l = w.position(id, left), pin_r = w.position(id, right);
    for (int f = 0; f < 180; ++f) w.step(1.0f / 60);
    EXPECT_EQ(w.position(id, left), pin_l);
    EXPECT_EQ(w.position(id, right), pin_r);
    // Symmetric sweeps come to rest exactly. Shuffled sweeps keep a jitter: each substep's
    // sweep leaves a different residual, ~1e-4 m, read as velocity; 1e-3 J here is a 0.2 kg
    // sheet whose particles move 0.1 mm per substep back and forth, 5e-4 of m g L.
    if (GetParam() == Sweep::symmetric) EXPECT_LT(w.kinetic_energy(), 1e-9);
    else EXPECT_LT(w.kinetic_energy(), 1.5e-3);
    auto strains = w.link_strains(id);
    float worst = 0;
    for (float s : strains) worst = std::max(worst, s);
    EXPECT_LT(worst, 0.01f) << "a rigid link stretched by " << worst * 100 << "%";
    // And it did hang: the free bottom corners dropped.
    EXPECT_LT(w.position(id, 0).y, 0.05f);
}

INSTANTIATE_TEST_SUITE_P(Sweeps, HangingCloth, ::testing::Values(Sweep::shuffled, Sweep::symmetric), sweep_name);

class XpbdStiffness : public ::testing::TestWithParam<std::tuple<int, int>> {};

TEST_P(XpbdStiffness, HangingParticleSettlesAtMgAlpha) {
    const auto [substeps, iterations] = GetParam();
    World w({.substeps = substeps, .iterations = iterations});
    const float m = 0.5f, alpha = 2e-3f, g = 9.81f;
    BodySettings b;
    b.name = "spring";
    b.cage.positions = {{0, 1, 0}, {0, 0.5f, 0}};
    b.cage.masses = {1.0f, m};
    b.cage.links = {{0, 1}};
    b.fixed = {0};
    b.link_compliance = alpha;
    b.damping = 4.0f;
    auto id = w.add_body(b);
    for (int f = 0; f < 600; ++f) w.step(1.0f / 60);
    const float extension = 0.5f - w.position(id, 1).y;
    EXPECT_NEAR(extension, m * g * alpha, 0.02 * m * g * alpha) << substeps << " substeps, " << iterations << " iterations";
}

INSTANTIATE_TEST_SUITE_P(SubstepsAndIterations, XpbdStiffness,
                         ::testing::Combine(::testing::Values(5, 10, 50), ::testing::Values(1, 4)));

TEST(Solver, FreeFlyingBodyKeepsLinearMomentum) {
    World w({.substeps = 10, .gravity = {0, 0, 0}});
    BodySettings b = test::lattice_cube(6, 0.1f, {0, 0, 0}, 2.0f, 1e-4f);
    b.velocity = {1.5f, -0.5f, 2.0f};
    // Perturb the particles so the links work hard while it flies.
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> jitter(-0.02f, 0.02f);
    for (auto& p : b.cage.positions) p += Vec3{jitter(rng), jitter(rng), jitter(rng)};
    auto id = w.add_body(b);
    // Rest lengths come from the perturbed shape, so also stretch it after adding.
    for (std::uint32_t i = 0; i < 216; i += 5) w.set_position(id, i, w.position(id, i) + Vec3{0.03f, 0, 0}, false);
    const Vec3 p0 = w.linear_momentum(id);
    for (int f = 0; f < 120; ++f) w.step(1.0f / 60);
    const Vec3 p1 = w.linear_momentum(id);
    EXPECT_LT(length(p1 - p0) / length(p0), 1e-5) << "momentum drifted from " << p0.x << "," << p0.y << "," << p0.z;
}

// The link sweep works in float relative to each body's origin (constraints/links.h), so a
// body 2 km from the world's origin deforms as one at it: the same lattice (exact in float
// at both places), stretched and let go, in both; their shapes after a second agree to
// 1e-6 m where the deformation is 1e-2 m. With one float frame for the whole world the
// positions there would be rounded to 1e-4 m.
TEST(Solver, BodyFarFromTheOriginDeformsAsOneNearIt) {
    const auto run = [](Vec3 lo, int frames) {
        auto w = std::make_unique<World>(WorldSettings{.substeps = 10});
        BodySettings b = test::lattice_cube(6, 0.125f, lo, 2.0f, 1e-5f);
        for (std::size_t i = 0; i < b.cage.positions.size(); i += 3) b.cage.positions[i].x += 0.0625f;
        auto id = w->add_body(b);
        for (std::uint32_t i = 0; i < 216; i += 7) w->set_position(id, i, w->position(id, i) + Vec3{0, 0.03125f, 0}, false);
        for (int f = 0; f < frames; ++f) w->step(1.0f / 60);
        return w;
    };
    const Vec3 far{2048, -1024, 4096};
    const auto start = run({0, 0, 0}, 0), near_w = run({0, 0, 0}, 60), far_w = run(far, 60);
    const auto& x0 = start->internal_state().x;
    const auto& a = near_w->internal_state().x;
    const auto& b = far_w->internal_state().x;
    ASSERT_EQ(a.size(), b.size());
    double worst = 0, deformed = 0;
    for (std::size_t i = 0; i < a.size(); ++i) {
        const double dx = (b[i].x - far.x) - a[i].x, dy = (b[i].y - far.y) - a[i].y, dz = (b[i].z - far.z) - a[i].z;
        worst = std::max(worst, std::sqrt(dx * dx + dy * dy + dz * dz));
        // Shape change: motion relative to particle 0's (the fall is common to all).
        const double sx = (a[i].x - a[0].x) - (x0[i].x - x0[0].x), sy = (a[i].y - a[0].y) - (x0[i].y - x0[0].y);
        const double sz = (a[i].z - a[0].z) - (x0[i].z - x0[0].z);
        deformed = std::max(deformed, std::sqrt(sx * sx + sy * sy + sz * sz));
    }
    EXPECT_LT(worst, 1e-6) << "shapes differ by " << worst << " m";
    EXPECT_GT(deformed, 1e-2) << "the lattice hardly deformed";
}

class StiffLattice : public ::testing::TestWithParam<Sweep> {};

// docs/design.md "The sweep order decides stability": n^3, compliance 1e-5, 1 g particles,
// 10 substeps, falling 0.5 m onto the plane and resting there for 10 s.
void expect_stable_fall_and_rest(int n, Sweep sweep) {
    World w({.substeps = 10, .sweep = sweep});
    const float side = 0.1f * float(n - 1);
    BodySettings b = test::lattice_cube(n, 0.1f, {-side / 2, 0.5f, -side / 2}, 0.001f * float(n * n * n), 1e-5f);
    auto id = w.add_body(b);
    w.add_collider({Plane{{0, 1, 0}, 0}});
    int worst_inverted = 0;
    for (int f = 0; f < 600; ++f) {
        w.step(1.0f / 60);
        if (f % 30 == 29) {
            auto x = w.positions(id);
            ASSERT_TRUE(test::all_finite(x)) << "non-finite at frame " << f;
            worst_inverted = std::max(worst_inverted, test::inverted_cells(x, b.cage.lattice_dims));
        }
    }
    EXPECT_EQ(worst_inverted, 0);
    EXPECT_LT(w.max_penetration(), 0.005f);
    // The fall's energy (m g 0.5 m: 20 J at 16^3, 68 J at 24^3) is gone but for the body's
    // ringing (no damping is set): 0.05 J at 16^3, the same per kilogram for other sizes
    // (24^3 rings at 0.04-0.09 J with the shuffled sweep, as it did before link domains).
    EXPECT_LT(w.kinetic_energy(), 0.05 * double(n * n * n) / 4096);
    EXPECT_NEAR(w.aabb(id).min.y, 0.05f, 0.005f);
}

// 16^3 is swept in 2 link domains, 24^3 in 4 with the cross links of 3 cuts (rebuild_links).
TEST_P(StiffLattice, SweepOrderIsStableInFallAndRest) { expect_stable_fall_and_rest(16, GetParam()); }
TEST_P(StiffLattice, FourDomainSweepIsStableInFallAndRest) { expect_stable_fall_and_rest(24, GetParam()); }

INSTANTIATE_TEST_SUITE_P(Sweeps, StiffLattice, ::testing::Values(Sweep::shuffled, Sweep::symmetric), sweep_name);

TEST(Solver, DampingDoesNotMoveTheRestPoint) {
    auto rest_height = [](float damping) {
        World w({.substeps = 10});
        BodySettings b;
        b.name = "spring";
        b.cage.positions = {{0, 1, 0}, {0, 0.5f, 0}};
        b.cage.links = {{0, 1}};
        b.fixed = {0};
        b.link_compliance = 1e-2f;
        b.damping = damping;
        auto id = w.add_body(b);
        for (int f = 0; f < 1200; ++f) w.step(1.0f / 60);
        return w.position(id, 1).y;
    };
    EXPECT_NEAR(rest_height(0.5f), rest_height(20.0f), 1e-4);
}

TEST(Solver, DampingDecaysVelocityExponentially) {
    World w({.substeps = 10, .gravity = {0, 0, 0}});
    BodySettings b;
    b.name = "p";
    b.cage.positions = {{0, 0, 0}};
    b.velocity = {1, 0, 0};
    b.damping = 2.0f;
    auto id = w.add_body(b);
    for (int f = 0; f < 60; ++f) w.step(1.0f / 60);
    EXPECT_NEAR(w.velocities(id)[0].x, std::exp(-2.0), 1e-4);
}

TEST(Solver, ColouringSeparatesLinksOfOneParticle) {
    for (int hood : {6, 18, 26}) {
        Cage c = cage::lattice({0, 0, 0}, {0.5f, 0.4f, 0.3f}, 0.1f, hood);
        std::vector<int> last(c.positions.size(), -1);
        std::vector<std::size_t> order(c.links.size());
        for (std::size_t k = 0; k < order.size(); ++k) order[k] = k;
        std::stable_sort(order.begin(), order.end(), [&](auto a, auto bb) { return c.link_colours[a] < c.link_colours[bb]; });
        for (auto k : order)
            for (auto p : c.links[k]) {
                EXPECT_NE(last[p], c.link_colours[k]);
                last[p] = c.link_colours[k];
            }
    }
    // Counts: a 6 x 5 x 4 lattice has 3 axis link families...
    Cage c6 = cage::lattice({0, 0, 0}, {0.5f, 0.4f, 0.3f}, 0.1f, 6);
    EXPECT_EQ(c6.positions.size(), 120u);
    EXPECT_EQ(c6.links.size(), std::size_t(5 * 5 * 4 + 6 * 4 * 4 + 6 * 5 * 3));
    Cage c26 = cage::lattice({0, 0, 0}, {0.5f, 0.4f, 0.3f}, 0.1f, 26);
    // ... plus 2 face diagonals per face-cell and 4 body diagonals per cell.
    std::size_t faces = 2 * (5 * 4 * 4 + 5 * 5 * 3 + 6 * 4 * 3), cells = 4 * 5 * 4 * 3;
    EXPECT_EQ(c26.links.size(), c6.links.size() + faces + cells);
}

TEST(Solver, ThreadCountDoesNotChangeTheResult) {
    auto run = [](int threads) {
        World w({.substeps = 10});
        w.add_body(test::lattice_cube(12, 0.1f, {-0.5f, 0.3f, -0.5f}, 1.7f, 1e-5f));
        w.add_collider({Plane{{0, 1, 0}, 0}});
        w.add_collider({Sphere{{0.2f, 0.1f, 0.1f}, 0.3f}});
        auto exec = threads > 1 ? make_tbb_executor(threads) : nullptr;
        w.set_executor(exec.get());
        for (int f = 0; f < 60; ++f) w.step(1.0f / 60);
        return w.positions(w.body_at(0));
    };
    auto a = run(1), b = run(2), c = run(4), d = run(1);
    ASSERT_EQ(a.size(), b.size());
    EXPECT_TRUE(a == b);
    EXPECT_TRUE(a == c);
    EXPECT_TRUE(a == d);
}

TEST(Solver, MisuseThrowsAndLeavesTheWorldUntouched) {
    World w;
    auto id = w.add_body(test::lattice_cube(3, 0.1f, {0, 0, 0}, 1, 0));
    auto before = w.positions(id);
    EXPECT_THROW(w.step(0), std::invalid_argument);
    EXPECT_THROW(w.step(-1), std::invalid_argument);
    EXPECT_THROW(w.step(std::nanf("")), std::invalid_argument);
    EXPECT_THROW(w.positions(BodyId{}), std::invalid_argument);
    EXPECT_THROW(w.positions(BodyId{5, 1}), std::invalid_argument);
    EXPECT_THROW(w.positions(BodyId{0, 7}), std::invalid_argument);
    EXPECT_THROW(w.position(id, 27), std::invalid_argument);
    BodySettings bad;
    bad.cage.positions = {{0, 0, 0}};
    bad.cage.links = {{0, 1}};
    EXPECT_THROW(w.add_body(bad), std::invalid_argument);
    bad.cage.links = {};
    bad.cage.positions = {{0, std::nanf(""), 0}};
    EXPECT_THROW(w.add_body(bad), std::invalid_argument);
    EXPECT_THROW(w.add_collider({Sphere{{0, 0, 0}, -1}}), std::invalid_argument);
    EXPECT_THROW(w.add_collider({Box{{0, 0, 0}, {1, 1, 1}, {2, 0, 0, 0}}}), std::invalid_argument);
    EXPECT_THROW(w.set_substeps(0), std::invalid_argument);
    EXPECT_EQ(w.body_count(), 1u);
    EXPECT_EQ(w.collider_count(), 0u);
    EXPECT_EQ(w.positions(id), before);
    EXPECT_EQ(w.time(), 0.0);
}

TEST(Solver, MaterialSettersChangeAHangingSpringAndItsYield) {
    World w({.substeps = 10});
    BodySettings b;
    b.name = "spring";
    b.cage.positions = {{0, 1, 0}, {0, 0.5f, 0}};
    b.cage.masses = {1.0f, 0.5f};
    b.cage.links = {{0, 1}};
    b.fixed = {0};
    b.link_compliance = 1e-3f;
    b.damping = 4.0f;
    auto id = w.add_body(b);
    for (int f = 0; f < 300; ++f) w.step(1.0f / 60);
    EXPECT_NEAR(0.5f - w.position(id, 1).y, 0.5f * 9.81f * 1e-3f, 1e-4f);
    w.set_link_compliance(id, 4e-3f);
    for (int f = 0; f < 300; ++f) w.step(1.0f / 60);
    EXPECT_NEAR(0.5f - w.position(id, 1).y, 0.5f * 9.81f * 4e-3f, 4e-4f);
    // A yield below the spring's strain (0.0392 / 0.5 = 7.8%) makes the stretch permanent.
    w.set_link_yield(id, 0.01f);
    for (int f = 0; f < 60; ++f) w.step(1.0f / 60);
    EXPECT_GT(w.link_rest_lengths(id)[0], 0.52f);
    EXPECT_THROW(w.set_link_compliance(id, -1), std::invalid_argument);
    EXPECT_THROW(w.set_link_yield(BodyId{}, 0.1f), std::invalid_argument);
}

TEST(Solver, AttachmentHoldsAParticleAtItsComplianceSag) {
    World w({.substeps = 10});
    BodySettings b;
    b.name = "p";
    b.cage.positions = {{0, 0, 0}};
    b.mass = 0.5f;
    b.damping = 4.0f;
    auto id = w.add_body(b);
    const float alpha = 2e-3f;
    w.set_attachment(id, 0, {0, 1, 0}, alpha);
    for (int f = 0; f < 600; ++f) w.step(1.0f / 60);
    // Static balance of weight and the attachment: sag m g alpha below the target.
    EXPECT_NEAR(1 - w.position(id, 0).y, 0.5f * 9.81f * alpha, 0.02f * 0.5f * 9.81f * alpha);
    w.set_attachment(id, 0, {0.3f, 1, 0}, alpha);  // moving the target drags it along
    for (int f = 0; f < 600; ++f) w.step(1.0f / 60);
    EXPECT_NEAR(w.position(id, 0).x, 0.3f, 1e-3f);
    w.clear_attachments();
    for (int f = 0; f < 30; ++f) w.step(1.0f / 60);
    EXPECT_LT(w.position(id, 0).y, 0.9f);  // released, it falls
    EXPECT_THROW(w.set_attachment(id, 1, {0, 0, 0}, 0), std::invalid_argument);
}
