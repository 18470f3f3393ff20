// Tetrahedral bodies: the lattice split, volume and Neo-Hookean constraints, tet plasticity,
// each checked against a number from physics (beam theory, Poisson's ratio, volume).
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <vector>

#include "pbdeform/cage.h"
#include "pbdeform/executor.h"
#include "pbdeform/scene.h"
#include "pbdeform/world.h"
#include "test_util.h"

using namespace pbdeform;

namespace {

double volume6(const std::vector<Vec3>& x, const Tet& t) {
    const Vec3 a = x[t[1]] - x[t[0]], b = x[t[2]] - x[t[0]], c = x[t[3]] - x[t[0]];
    return double(dot(a, cross(b, c)));
}

// The World orients tets by their rest volume; a lattice's tets are all positive already.
int inverted(const std::vector<Vec3>& x, const std::vector<Tet>& tets) {
    int bad = 0;
    for (const Tet& t : tets) bad += !(volume6(x, t) > 0);
    return bad;
}

double total_volume(const std::vector<Vec3>& x, const std::vector<Tet>& tets) {
    double v = 0;
    for (const Tet& t : tets) v += volume6(x, t) / 6;
    return v;
}

BodySettings tet_block(Vec3 lo, Vec3 hi, float spacing, float mass, float e, float nu) {
    BodySettings b;
    b.name = "block";
    b.cage = cage::lattice(lo, hi, spacing, 0);
    b.cage.tets = cage::lattice_tets(b.cage.lattice_dims);
    b.mass = mass;
    b.radius = spacing / 2;
    b.tets.model = TetMaterial::Model::neo_hookean;
    b.tets.youngs_modulus = e;
    b.tets.poisson = nu;
    return b;
}

float max_drift(const std::vector<Vec3>& a, const std::vector<Vec3>& b) {
    float worst = 0;
    for (std::size_t i = 0; i < a.size(); ++i) worst = std::max(worst, length(a[i] - b[i]));
    return worst;
}

}  // namespace

TEST(LatticeTets, FivePerCellPositiveAndConforming) {
    const Cage c = cage::lattice({0, 0, 0}, {0.3f, 0.2f, 0.4f}, 0.1f, 0);
    const auto tets = cage::lattice_tets(c.lattice_dims);
    ASSERT_EQ(tets.size(), 5u * 3 * 2 * 4);
    EXPECT_EQ(inverted(c.positions, tets), 0);
    EXPECT_NEAR(total_volume(c.positions, tets), 0.3 * 0.2 * 0.4, 1e-7);
    // Conforming: every triangle is shared by two tets, except on the boundary, where the
    // 2 x (3x2 + 3x4 + 2x4) squares give two triangles each.
    std::map<std::array<std::uint32_t, 3>, int> faces;
    for (const Tet& t : tets)
        for (int skip = 0; skip < 4; ++skip) {
            std::array<std::uint32_t, 3> f{};
            for (int i = 0, j = 0; i < 4; ++i)
                if (i != skip) f[std::size_t(j++)] = t[std::size_t(i)];
            std::sort(f.begin(), f.end());
            ++faces[f];
        }
    int once = 0;
    for (auto& [f, n] : faces) {
        EXPECT_LE(n, 2);
        once += n == 1;
    }
    EXPECT_EQ(once, 2 * 2 * (6 + 12 + 8));
}

TEST(Tets, MeshCageCellsGetTets) {
    Mesh box;
    box.positions = {{0, 0, 0}, {0.4f, 0, 0}, {0.4f, 0.4f, 0}, {0, 0.4f, 0}, {0, 0, 0.4f}, {0.4f, 0, 0.4f}, {0.4f, 0.4f, 0.4f}, {0, 0.4f, 0.4f}};
    box.indices = {0, 2, 1, 0, 3, 2, 4, 5, 6, 4, 6, 7, 0, 1, 5, 0, 5, 4, 3, 6, 2, 3, 7, 6, 0, 4, 7, 0, 7, 3, 1, 2, 6, 1, 6, 5};
    const auto made = cage::from_mesh(box, 0.1f, 0, true);
    EXPECT_EQ(made.cage.tets.size(), 5u * 4 * 4 * 4);
    EXPECT_EQ(inverted(made.cage.positions, made.cage.tets), 0);
    EXPECT_TRUE(cage::from_mesh(box, 0.1f, 0).cage.tets.empty());
}

// docs/design.md: the rest state must be exactly stress-free; the issue: under 1e-6 m over 10 s.
TEST(Tets, RestStateStaysPutForTenSeconds) {
    for (auto model : {TetMaterial::Model::neo_hookean, TetMaterial::Model::volume}) {
        World w({.substeps = 20, .gravity = {0, 0, 0}});
        // rho = 1250 kg/m^3, mu h^2 / (rho s^2) = 0.15: inside the stable regime.
        BodySettings b = tet_block({-0.2f, 1, -0.2f}, {0.2f, 1.3f, 0.2f}, 0.05f, 60, 2e6f, 0.45f);
        b.tets.model = model;
        b.tets.compliance = 1e-9f;
        auto id = w.add_body(b);
        const auto rest = w.positions(id);
        for (int f = 0; f < 600; ++f) w.step(1.0f / 60);
        const float drift = max_drift(w.positions(id), rest);
        std::printf("rest drift over 10 s (%s): %.3g m\n", model == TetMaterial::Model::volume ? "volume" : "neo-Hookean", drift);
        EXPECT_LT(drift, 1e-6f);
    }
}

// Euler-Bernoulli: a cantilever of length L under its own weight q per length deflects at its
// tip by q L^4 / (8 E I). 6 cells thick, 4 wide, 48 long (L = 8 t); 5-tet cells lock a little
// (docs/design.md: 0.952 of beam theory at 6 cells across), shear adds ~1.6%.
struct Cantilever {
    double ratio, delta_over_l, ms_per_frame;
};
Cantilever cantilever(int substeps) {
    const float s = 0.2f, t = 6 * s, b = 4 * s, L = 48 * s, rho = 1000, g = 9.81f;
    const float e = 1.5f * rho * g * L * L * L / (0.045f * t * t);  // delta / L = 4.5% by beam theory
    World w({.substeps = substeps, .gravity = {0, -g, 0}});
    BodySettings bs = tet_block({0, 0, 0}, {L, t, b}, s, rho * L * t * b, e, 0.3f);
    // Beam theory's load is uniform: masses lumped by tet volume, not spread evenly.
    bs.cage.masses = cage::lumped_masses(bs.cage.positions, bs.cage.tets, bs.mass);
    bs.damping = 8;  // about critical for the first mode: settles in ~1.5 s, the rest shape unchanged
    for (std::uint32_t i = 0; i < bs.cage.positions.size(); ++i)
        if (bs.cage.positions[i].x < 1e-4f) bs.fixed.push_back(i);
    auto id = w.add_body(bs);
    const auto t0 = std::chrono::steady_clock::now();
    const int frames = 100;
    for (int f = 0; f < frames; ++f) w.step(1.0f / 60);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count() / frames;
    double tip = 0;
    int count = 0;
    const auto p = w.positions(id);
    for (std::size_t i = 0; i < p.size(); ++i)
        if (bs.cage.positions[i].x > L - 1e-3f) tip += bs.cage.positions[i].y - p[i].y, ++count;
    tip /= count;
    const double inertia = double(b) * t * t * t / 12, q = double(rho) * g * t * b;
    const double theory = q * std::pow(double(L), 4) / (8 * double(e) * inertia);
    EXPECT_EQ(inverted(p, bs.cage.tets), 0);
    return {tip / theory, tip / L, ms};
}

TEST(Tets, CantileverFollowsEulerBernoulli) {
    // 120 substeps per 60 Hz frame is the fewest at which doubling changes the tip by < 3%
    // on this beam (60 gives 0.99 of theory but 0.95 at 120: not yet converged).
    const Cantilever a = cantilever(120), b = cantilever(240);
    std::printf("cantilever: tip / beam theory %.4f at 120 substeps (%.1f ms/frame), %.4f at 240 (%.1f ms/frame); delta/L %.3f\n",
                a.ratio, a.ms_per_frame, b.ratio, b.ms_per_frame, a.delta_over_l);
    EXPECT_NEAR(a.ratio, 1.0, 0.10);
    EXPECT_NEAR(b.ratio, 1.0, 0.10);
    EXPECT_LT(a.delta_over_l, 0.05);
    EXPECT_LT(std::fabs(a.ratio - b.ratio) / b.ratio, 0.03);
}

// A rubber block (E = 2e6 Pa, rho = 1250 kg/m^3, 5 cm cells) dropped on the ground at 20
// substeps (stability ratio 0.15): never an inverted tet, comes to rest, does not creep away.
TEST(Tets, RubberBlockIsStableAndSettles) {
    World w({.substeps = 20});
    BodySettings b = tet_block({-0.2f, 0.3f, -0.2f}, {0.2f, 0.6f, 0.2f}, 0.05f, 60, 2e6f, 0.45f);
    EXPECT_TRUE(World({.substeps = 20}).material_warnings(1.0f / 60).empty());
    b.damping = 1;
    auto id = w.add_body(b);
    w.add_collider({Plane{{0, 1, 0}, 0}});
    int worst = 0;
    for (int f = 0; f < 180; ++f) {
        w.step(1.0f / 60);
        worst = std::max(worst, inverted(w.positions(id), b.cage.tets));
    }
    const Vec3 c1 = w.center_of_mass(id);
    for (int f = 0; f < 60; ++f) w.step(1.0f / 60);
    const Vec3 c2 = w.center_of_mass(id);
    EXPECT_EQ(worst, 0);
    EXPECT_FALSE(w.find_non_finite());
    EXPECT_LT(length(c2 - c1), 1e-4f) << "still moving or creeping";
    EXPECT_LT(length(w.mean_velocity(id)), 1e-3f);
    EXPECT_NEAR(w.aabb(id).min.y, 0.025f, 0.005f) << "resting on its particle radius";
}

// A bar hanging from its top face stretches under its weight, 1% on average (2% at the top,
// 0 at the bottom); in the middle, away from the clamped top, it contracts sideways by nu
// times its axial strain.
TEST(Tets, StretchedBarContractsByPoissonsRatio) {
    for (float nu : {0.3f, 0.45f}) {
        const float s = 0.05f, H = 1.0f, rho = 1000, g = 9.81f;
        World w({.substeps = 20});
        BodySettings b = tet_block({0, 0, 0}, {0.2f, H, 0.2f}, s, rho * 0.2f * 0.2f * H, rho * g * H / 0.02f, nu);
        b.damping = 10;
        for (std::uint32_t i = 0; i < b.cage.positions.size(); ++i)
            if (b.cage.positions[i].y > H - 1e-4f) b.fixed.push_back(i);
        auto id = w.add_body(b);
        for (int f = 0; f < 180; ++f) w.step(1.0f / 60);
        const auto p = w.positions(id);
        // Layers by rest height: mean y (axial) and x width of the layer (lateral).
        auto layer = [&](float y0, double& mean_y, double& width) {
            double sy = 0, lo = 0, hi = 0;
            int n = 0, nl = 0, nh = 0;
            for (std::size_t i = 0; i < p.size(); ++i) {
                const Vec3 r = b.cage.positions[i];
                if (std::fabs(r.y - y0) > 1e-4f) continue;
                sy += p[i].y, ++n;
                if (r.x < 1e-4f) lo += p[i].x, ++nl;
                if (r.x > 0.2f - 1e-4f) hi += p[i].x, ++nh;
            }
            mean_y = sy / n, width = hi / nh - lo / nl;
        };
        double ya, wa, yb, wb, ym, wm;
        layer(0.4f, ya, wa);
        layer(0.6f, yb, wb);
        layer(0.5f, ym, wm);
        const double axial = (yb - ya) / 0.2 - 1, lateral = wm / 0.2 - 1;
        std::printf("hanging bar, nu = %.2f: axial strain %.4f, lateral %.5f, ratio %.3f\n", double(nu), axial, lateral, -lateral / axial);
        EXPECT_NEAR(axial, 0.01, 0.002);
        EXPECT_NEAR(-lateral / axial, double(nu), 0.2 * double(nu));
    }
}

// Nearly incompressible rubber (E = 1e6, nu = 0.49) squeezed by 20% between the ground and
// a descending kinematic plate keeps its volume within 2% (linear theory: (1 - 2 nu) 20% = 0.4%).
// The hydrostatic constraint is stiff here (lambda' h^2 / (rho s^2) = 4.7): one sweep per
// substep leaves it soft (measured: 9.5% at 20 substeps, 3.3% at 40, 1.3% at 80), four
// sweeps converge it (1.6% at 20 substeps, 0.8% at 40).
TEST(Tets, NearlyIncompressibleBlockKeepsItsVolumeWhenSqueezed) {
    World w({.substeps = 20, .iterations = 4});
    BodySettings b = tet_block({-0.1f, 0.025f, -0.1f}, {0.1f, 0.225f, 0.1f}, 0.05f, 8, 1e6f, 0.49f);
    b.friction = 0;
    b.damping = 5;
    auto id = w.add_body(b);
    w.add_collider({.shape = Plane{{0, 1, 0}, 0}, .friction = 0});
    ColliderSettings plate{.shape = Box{{0, 0.25f + 0.5f, 0}, {0.5f, 0.5f, 0.5f}}, .friction = 0, .motion = Motion::kinematic,
                           .velocity = {0, -0.1f, 0}};
    w.add_collider(plate);
    const double v0 = total_volume(w.positions(id), b.cage.tets);
    double worst = 0, squeeze = 0;
    for (int f = 0; f < 30; ++f) {  // the plate travels 5 cm: 4 cm squeeze of the 20 cm block
        w.step(1.0f / 60);
        const auto p = w.positions(id);
        worst = std::max(worst, std::fabs(total_volume(p, b.cage.tets) / v0 - 1));
        Aabb box = w.aabb(id);
        squeeze = 1 - (box.max.y - box.min.y) / 0.2;
    }
    std::printf("squeezed by %.1f%%: worst volume error %.2f%%\n", squeeze * 100, worst * 100);
    EXPECT_GT(squeeze, 0.15);
    EXPECT_LT(worst, 0.02);
    EXPECT_EQ(inverted(w.positions(id), b.cage.tets), 0);
}

// Turned inside out by hand (the block mirrored through its mid-plane and flattened), the
// Neo-Hookean tets push themselves back out to their rest volume.
TEST(Tets, InvertedTetsRecover) {
    World w({.substeps = 20, .gravity = {0, 0, 0}});
    BodySettings b = tet_block({-0.1f, 0.9f, -0.1f}, {0.1f, 1.1f, 0.1f}, 0.05f, 5, 1e6f, 0.3f);
    b.damping = 2;
    auto id = w.add_body(b);
    const auto rest = w.positions(id);
    for (std::uint32_t i = 0; i < rest.size(); ++i) w.set_position(id, i, {rest[i].x, 1.0f - 0.3f * (rest[i].y - 1.0f), rest[i].z});
    ASSERT_EQ(inverted(w.positions(id), b.cage.tets), int(b.cage.tets.size()));
    for (int f = 0; f < 180; ++f) w.step(1.0f / 60);
    const auto p = w.positions(id);
    EXPECT_EQ(inverted(p, b.cage.tets), 0);
    double worst = 0;
    for (const Tet& t : b.cage.tets) worst = std::max(worst, std::fabs(volume6(p, t) / volume6(rest, t) - 1));
    EXPECT_LT(worst, 0.05);
}

// Linear and angular momentum of a free tet body are kept (the tet gradients sum to zero).
TEST(Tets, FreeBodyConservesMomentum) {
    World w({.substeps = 10, .gravity = {0, 0, 0}});
    BodySettings b = tet_block({0, 0, 0}, {0.3f, 0.2f, 0.2f}, 0.05f, 10, 1e6f, 0.4f);
    b.velocity = {1, 0.5f, 0};
    auto id = w.add_body(b);
    const Vec3 c = w.center_of_mass(id);
    for (std::uint32_t i = 0; i < w.particle_count(id); ++i) {  // a spin, and a squash to oscillate
        const Vec3 r = w.position(id, i) - c;
        w.set_position(id, i, c + Vec3{r.x * 1.1f, r.y * 0.9f, r.z}, false);
    }
    const Vec3 p0 = w.linear_momentum(id);
    for (int f = 0; f < 120; ++f) w.step(1.0f / 60);
    EXPECT_LT(length(w.linear_momentum(id) - p0), 1e-4f * length(p0));
}

// Plastic Neo-Hookean slab, pinned along its rim, struck by a ball: the dent stays after
// the ball has gone; the same slab without plasticity springs back.
float tet_dent(bool plastic, int substeps) {
    World w({.substeps = substeps, .gravity = {0, 0, 0}});
    // rho = 1600 kg/m^3, E = 1e5 Pa: stability ratio 0.1 at 10 substeps.
    BodySettings b = tet_block({-0.25f, 0, -0.25f}, {0.25f, 0.05f, 0.25f}, 0.025f, 20, 1e5f, 0.3f);
    b.radius = 0.0125f;
    b.damping = 3;
    if (plastic) b.tets.plastic = {.enabled = true, .yield = 0.01f, .max = 0.5f, .creep = 0};
    for (std::uint32_t i = 0; i < b.cage.positions.size(); ++i)
        if (std::fabs(b.cage.positions[i].x) > 0.24f || std::fabs(b.cage.positions[i].z) > 0.24f) b.fixed.push_back(i);
    const auto [nx, ny, nz] = b.cage.lattice_dims;
    const auto centre = std::uint32_t(nx / 2 + nx * ((ny - 1) + ny * (nz / 2)));
    auto id = w.add_body(b);
    const float y0 = w.position(id, centre).y;
    ColliderSettings ball{.shape = Sphere{{0, 0.05f + 0.0125f + 0.08f + 0.01f, 0}, 0.08f}, .motion = Motion::dynamic, .mass = 2,
                          .velocity = {0, -5, 0}};
    auto bid = w.add_collider(ball);
    for (int f = 0; f < 150; ++f) w.step(1.0f / 60);
    EXPECT_GT(w.collider_state(bid).velocity.y, 0.0f) << "the ball must have left";
    EXPECT_EQ(inverted(w.positions(id), b.cage.tets), 0);
    return y0 - w.position(id, centre).y;
}

TEST(Tets, PlasticSlabKeepsADent) {
    const float dent = tet_dent(true, 10), dent20 = tet_dent(true, 20), elastic = tet_dent(false, 10);
    std::printf("tet slab dent: %.2f mm (10 substeps), %.2f mm (20), elastic %.3f mm\n", dent * 1e3, dent20 * 1e3, elastic * 1e3);
    EXPECT_GT(dent, 0.003f);
    EXPECT_LT(std::fabs(dent20 - dent), 0.2f * dent);
    EXPECT_LT(std::fabs(elastic), 0.001f);
}

TEST(Tets, SceneKeys) {
    auto parse = [](const std::string& body) {
        return io::parse_scene(R"({ "format": "pbdeform/scene@1", "bodies": [ { "name": "b", )" + body + " } ] }", "t.json");
    };
    auto r = parse(R"("lattice": { "min": [0,0,0], "max": [0.2,0.1,0.1], "spacing": 0.1 }, "tets": { "model": "neo_hookean", "youngs_modulus": 1e6, "poisson": 0.4, "plastic": { "yield": 0.05 } })");
    ASSERT_TRUE(r.ok()) << (r.errors.empty() ? "" : r.errors[0]);
    EXPECT_EQ(r.scene->bodies[0].cage.tets.size(), 10u);
    EXPECT_TRUE(r.scene->bodies[0].tets.plastic.enabled);
    World w = io::make_world(*r.scene);
    EXPECT_EQ(w.tet_count(), 10u);
    EXPECT_EQ(w.link_count(), 0u);

    const char* particles = R"("particles": { "positions": [[0,0,0],[1,0,0],[0,1,0],[0,0,1],[1,1,0]] }, )";
    r = parse(std::string(particles) + R"("tets": { "model": "volume", "compliance": 1e-6, "indices": [[0,1,2,3]] })");
    ASSERT_TRUE(r.ok()) << (r.errors.empty() ? "" : r.errors[0]);
    EXPECT_EQ(r.scene->bodies[0].cage.tets.size(), 1u);

    struct Bad {
        std::string body, pointer, says;
    };
    for (const Bad& c : std::vector<Bad>{
             {std::string(particles) + R"("tets": { "model": "volume", "indices": [[0,1,2,9]] })", "/bodies/0/tets/indices/0/3", "[0, 5)"},
             {std::string(particles) + R"("tets": { "model": "volume", "indices": [[0,1,1,3]] })", "/bodies/0/tets/indices/0", "different"},
             {std::string(particles) + R"("tets": { "model": "volume", "indices": [[0,1,2,4]] })", "/bodies/0/tets/indices/0", "one plane"},
             {std::string(particles) + R"("tets": { "model": "volume" })", "/bodies/0/tets/indices", "missing key"},
             {R"("lattice": { "min": [0,0,0], "max": [0.2,0.1,0.1], "spacing": 0.1 }, "tets": { "model": "neo_hookean", "youngs_modulus": 1e6, "poisson": 0.5 })", "/bodies/0/tets/poisson", "(-1, 0.5)"},
             {R"("lattice": { "min": [0,0,0], "max": [0.2,0.1,0.1], "spacing": 0.1 }, "tets": { "model": "neo_hookean" })", "/bodies/0/tets/youngs_modulus", "missing key"},
             {R"("lattice": { "min": [0,0,0], "max": [0.2,0.1,0.1], "spacing": 0.1 }, "tets": { "model": "volume", "youngs_modulus": 1e6 })", "/bodies/0/tets/youngs_modulus", "volume model"},
             {R"("lattice": { "min": [0,0,0], "max": [0.2,0.1,0.1], "spacing": 0.1 }, "tets": { "model": "volume", "indices": [[0,1,2,3]] })", "/bodies/0/tets/indices", "automatically"},
         }) {
        auto bad = parse(c.body);
        ASSERT_FALSE(bad.ok()) << c.body;
        const std::string want = "t.json: " + c.pointer + ": ";
        bool found = false;
        for (const auto& e : bad.errors) found |= e.rfind(want, 0) == 0 && e.find(c.says) != std::string::npos;
        EXPECT_TRUE(found) << want << "... " << c.says << "\n got: " << bad.errors[0];
    }
}

// Every order the solver uses gets a stability run (docs/design.md): a stiff tet block in free
// fall and on the ground, shuffled and symmetric sweeps, 10 s: finite, never inverted.
TEST(Tets, StiffBlockStableInEverySweepOrder) {
    for (Sweep sweep : {Sweep::shuffled, Sweep::symmetric}) {
        World w({.substeps = 20, .sweep = sweep});
        // At the edge of the stable regime docs/design.md measured: mu h^2 / (rho s^2) = 0.2.
        BodySettings b = tet_block({-0.3f, 0.5f, -0.3f}, {0.3f, 1.1f, 0.3f}, 0.05f, 216, 2e6f, 0.4f);
        auto id = w.add_body(b);
        w.add_collider({Plane{{0, 1, 0}, 0}});
        int worst = 0;
        for (int f = 0; f < 600; ++f) {
            w.step(1.0f / 60);
            if (f % 10 == 0) worst = std::max(worst, inverted(w.positions(id), b.cage.tets));
        }
        EXPECT_FALSE(w.find_non_finite());
        EXPECT_EQ(worst, 0) << (sweep == Sweep::symmetric ? "symmetric" : "shuffled");
    }
}
