// Heavy, fast rigid bodies against coarse, stiff soft bodies: a 1 kg ball thrown at a
// rim-pinned slab must stay in front of it whatever the cell size (a quarter to two ball
// radii), the ball-to-particle mass ratio (up to 500) and the slab's layers (2 to 5).
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <map>
#include <utility>

#include "heavy_impact_util.h"
#include "pbdeform/scene.h"

using namespace pbdeform;
using test::SlabHit;

namespace {

// Every edge of a closed surface has two triangles, once in each direction.
bool closed(const std::vector<Face>& faces) {
    std::map<std::pair<std::uint32_t, std::uint32_t>, int> directed;
    for (const Face& f : faces)
        for (int k = 0; k < 3; ++k) ++directed[{f[std::size_t(k)], f[std::size_t((k + 1) % 3)]}];
    for (const auto& [e, n] : directed)
        if (n != 1 || directed.count({e.second, e.first}) == 0) return false;
    return true;
}

}  // namespace

TEST(Surface, LatticeSurfaceIsClosedAndFacesOut) {
    const Cage c = cage::lattice({0, 0, 0}, {0.3f, 0.2f, 0.1f}, 0.1f, 26);
    // 4 x 3 x 2 points: 3 x 2 x 1 cells, 2 (3 x 2 + 3 x 1 + 2 x 1) = 22 quads.
    EXPECT_EQ(c.surface.size(), 44u);
    EXPECT_TRUE(closed(c.surface));
    const Vec3 mid{0.15f, 0.1f, 0.05f};
    for (const Face& f : c.surface) {
        const Vec3 a = c.positions[f[0]], b = c.positions[f[1]], d = c.positions[f[2]];
        EXPECT_GT(dot(cross(b - a, d - a), (a + b + d) * (1.0f / 3) - mid), 0) << "a face looks inward";
    }
    // One point thick: a sheet of quads, given once.
    const Cage sheet = cage::lattice({0, 0, 0}, {0.3f, 0.3f, 0}, 0.1f, 26);
    EXPECT_EQ(sheet.surface.size(), 18u);
    EXPECT_FALSE(closed(sheet.surface));
}

TEST(Surface, SceneParticlesTakeASurface) {
    const char* text = R"({ "format": "pbdeform/scene@1", "bodies": [ { "name": "tet",
        "particles": { "positions": [[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.1]],
                       "surface": [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]] },
        "links": { "pairs": [[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]] } } ] })";
    auto r = io::parse_scene(text, "scene.json");
    ASSERT_TRUE(r.ok()) << (r.errors.empty() ? "" : r.errors[0]);
    ASSERT_EQ(r.scene->bodies[0].cage.surface.size(), 4u);
    EXPECT_TRUE(closed(r.scene->bodies[0].cage.surface));
    const char* bad = R"({ "format": "pbdeform/scene@1", "bodies": [ { "name": "tet",
        "particles": { "positions": [[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0]], "surface": [[0, 1, 3], [0, 0, 1], [0, 1]] } } ] })";
    auto e = io::parse_scene(bad, "scene.json");
    ASSERT_EQ(e.errors.size(), 3u);
    EXPECT_NE(e.errors[0].find("/bodies/0/particles/surface/0/2"), std::string::npos) << e.errors[0];
    EXPECT_NE(e.errors[1].find("three different particles"), std::string::npos) << e.errors[1];
    EXPECT_NE(e.errors[2].find("a triangle [i, j, k]"), std::string::npos) << e.errors[2];
}

TEST(HeavyImpactSweep, PrintsTheSpeedsHeld) {
    // The sweep behind bench/results.md; long, so it runs only when asked:
    // PBDEFORM_SWEEP=1 ctest -R HeavyImpactSweep --verbose
    if (!std::getenv("PBDEFORM_SWEEP")) GTEST_SKIP() << "set PBDEFORM_SWEEP=1 to run the sweep";
    const float speeds[] = {10, 20, 30, 50, 70, 100, 150, 200};
    std::printf("iterations spacing_cm layers ratio | held_m_s energy_J deepest_cm | first_failed_m_s\n");
    for (int it : {1, 4})
        for (float s : {0.0125f, 0.025f, 0.05f, 0.1f})
            for (int layers : {2, 3, 5})
                for (float ratio : {100.0f, 265.0f, 500.0f}) {
                    float held = 0, energy = 0, deepest = 0, failed = 0;
                    for (float v : speeds) {
                        SlabHit c{.spacing = s, .layers = layers, .mass_ratio = ratio, .iterations = it, .speed = v,
                                  .width = std::clamp(40 * s, 0.5f, 1.0f)};
                        const test::SlabResult r = test::run_slab_hit(c);
                        if (!r.held) {
                            failed = v;
                            break;
                        }
                        held = v, energy = r.slab_energy, deepest = r.deepest;
                    }
                    std::printf("%d %.2f %d %.0f | %.0f %.1f %.1f | %.0f\n", it, s * 100, layers, ratio, held, energy, deepest * 100, failed);
                    std::fflush(stdout);
                }
}
