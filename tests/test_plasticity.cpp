// Permanent deformation and breaking of links.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <vector>

#include "pbdeform/cage.h"
#include "pbdeform/world.h"
#include "test_util.h"

using namespace pbdeform;

namespace {

// A 20 kg, 0.5 m square panel, 5 cm thick, 2.5 cm cells, pinned along its rim, gravity off; a 1 kg
// ball strikes its centre from above and flies back off. Returns the dent depth at the
// centre of the top face after the panel has settled.
struct PanelRun {
    float dent = 0;
    float ball_vy_end = 0;
};

PanelRun dent_panel(float speed, bool plastic, int substeps) {
    World w({.substeps = substeps, .gravity = {0, 0, 0}});
    BodySettings b;
    b.name = "panel";
    b.cage = cage::lattice({-0.25f, 0, -0.25f}, {0.25f, 0.05f, 0.25f}, 0.025f, 26);
    b.mass = 20.0f;
    b.radius = 0.0125f;
    b.damping = 3.0f;
    // Compliance-dominated (alpha / h^2 well above the inverse mass): stiffness that holds
    // whatever the substep count (docs/design.md).
    b.link_compliance = 3e-3f;
    if (plastic) b.plastic = {.enabled = true, .yield = 0.01f, .max = 0.5f, .creep = 0};
    for (std::uint32_t i = 0; i < b.cage.positions.size(); ++i) {
        Vec3 p = b.cage.positions[i];
        if (std::fabs(p.x) > 0.24f || std::fabs(p.z) > 0.24f) b.fixed.push_back(i);
    }
    const auto [nx, ny, nz] = b.cage.lattice_dims;
    const std::uint32_t centre = std::uint32_t(nx / 2 + nx * ((ny - 1) + ny * (nz / 2)));
    auto id = w.add_body(b);
    const float y0 = w.position(id, centre).y;
    ColliderSettings ball;
    ball.shape = Sphere{{0, 0.05f + 0.0125f + 0.08f + 0.01f, 0}, 0.08f};
    ball.motion = Motion::dynamic;
    ball.mass = 1.0f;
    ball.velocity = {0, -speed, 0};
    auto bid = w.add_collider(ball);
    for (int f = 0; f < 150; ++f) w.step(1.0f / 60);
    return {y0 - w.position(id, centre).y, w.collider_state(bid).velocity.y};
}

int components(std::size_t n, const std::vector<Link>& links) {
    std::vector<std::uint32_t> parent(n);
    std::iota(parent.begin(), parent.end(), 0u);
    auto find = [&](std::uint32_t a) {
        while (parent[a] != a) a = parent[a] = parent[parent[a]];
        return a;
    };
    for (auto [a, b] : links) parent[find(a)] = find(b);
    int count = 0;
    for (std::uint32_t i = 0; i < n; ++i) count += find(i) == i;
    return count;
}

}  // namespace

TEST(Plasticity, BallLeavesAPermanentDentThatGrowsWithSpeed) {
    std::vector<float> dents;
    for (float speed : {1.0f, 2.0f, 3.0f, 4.0f, 5.0f}) {
        PanelRun r = dent_panel(speed, true, 10);
        EXPECT_GT(r.ball_vy_end, 0.0f) << "the ball must have left, at " << speed << " m/s";
        dents.push_back(r.dent);
    }
    EXPECT_GT(dents.front(), 0.001f);
    for (std::size_t i = 1; i < dents.size(); ++i) EXPECT_GT(dents[i], dents[i - 1]) << "speed step " << i;
    std::printf("dent depth (mm) at 1..5 m/s:");
    for (float d : dents) std::printf(" %.2f", d * 1e3);
    std::printf("\n");
}

TEST(Plasticity, DentHardlyChangesWhenSubstepsDouble) {
    const float d10 = dent_panel(4.0f, true, 10).dent, d20 = dent_panel(4.0f, true, 20).dent;
    std::printf("dent at 4 m/s: %.2f mm at 10 substeps, %.2f mm at 20\n", d10 * 1e3, d20 * 1e3);
    EXPECT_GT(d10, 0.002f);
    EXPECT_LT(std::fabs(d20 - d10), 0.2f * d10) << d10 << " vs " << d20;
}

TEST(Plasticity, ElasticPanelSpringsBack) {
    PanelRun r = dent_panel(4.0f, false, 10);
    EXPECT_GT(r.ball_vy_end, 0.0f);
    EXPECT_LT(std::fabs(r.dent), 0.001f);
}

TEST(Plasticity, NoCreepUnderGravityBelowYield) {
    World w({.substeps = 10});
    BodySettings b = test::lattice_cube(6, 0.1f, {-0.25f, 0.05f, -0.25f}, 5.0f, 1e-4f);
    b.plastic = {.enabled = true, .yield = 0.05f, .max = 0.3f, .creep = 0.5f};
    b.damping = 2.0f;
    auto id = w.add_body(b);
    w.add_collider({Plane{{0, 1, 0}, 0}});
    for (int f = 0; f < 60; ++f) w.step(1.0f / 60);
    const auto settled = w.positions(id);
    const auto rest_then = w.link_rest_lengths(id);
    for (int f = 0; f < 540; ++f) w.step(1.0f / 60);
    const auto later = w.positions(id);
    float worst = 0;
    for (std::size_t i = 0; i < later.size(); ++i) worst = std::max(worst, length(later[i] - settled[i]));
    EXPECT_LT(worst, 0.0005f);
    EXPECT_EQ(w.link_rest_lengths(id), rest_then);
}

TEST(Breaking, HangingBarSnapsPastItsBreakStrainOnly) {
    auto run = [](float break_strain) {
        World w({.substeps = 10});
        BodySettings b;
        b.name = "bar";
        b.cage = cage::lattice({0, 0, 0}, {0.1f, 1.0f, 0.1f}, 0.1f, 26);  // 2 x 11 x 2, hanging
        b.mass = 2.0f;
        b.link_compliance = 2e-3f;  // soft: the top links stretch by several percent
        b.break_strain = break_strain;
        for (std::uint32_t i = 0; i < b.cage.positions.size(); ++i)
            if (b.cage.positions[i].y > 0.95f) b.fixed.push_back(i);
        auto id = w.add_body(b);
        std::size_t events = 0;
        for (int f = 0; f < 120; ++f) {
            w.step(1.0f / 60);
            events += w.events().size();
            for (const auto& e : w.events()) {
                EXPECT_EQ(e.body, id);
                EXPECT_EQ(e.kind, LinkEvent::Kind::broke);
            }
        }
        EXPECT_EQ(events, w.broken_link_count(id));
        return std::pair{components(w.particle_count(id), w.links(id)), w.broken_link_count(id)};
    };
    auto [pieces_strong, broken_strong] = run(0.5f);
    EXPECT_EQ(broken_strong, 0u);
    EXPECT_EQ(pieces_strong, 1);
    auto [pieces_weak, broken_weak] = run(0.05f);
    EXPECT_GT(broken_weak, 0u);
    EXPECT_GE(pieces_weak, 2);
}
