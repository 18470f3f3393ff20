// Heavy, fast rigid bodies against coarse, stiff soft bodies: a 1 kg ball thrown at a
// rim-pinned slab must stay in front of it whatever the cell size (a quarter to two ball
// radii), the ball-to-particle mass ratio (up to 500) and the slab's layers (2 to 5).
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>

#include "heavy_impact_util.h"

using test::SlabHit;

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
