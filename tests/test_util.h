// Shared helpers for the physics tests.
#pragma once

#include <algorithm>
#include <cmath>
#include <functional>
#include <thread>
#include <vector>

#include "pbdeform/cage.h"
#include "pbdeform/executor.h"
#include "pbdeform/world.h"

namespace pbdeform::test {

// A lattice cube of n^3 particles, spacing s, lowest corner at `lo`.
inline BodySettings lattice_cube(int n, float s, Vec3 lo, float total_mass, float compliance, int hood = 26) {
    BodySettings b;
    b.name = "cube";
    float side = s * float(n - 1);
    b.cage = cage::lattice(lo, lo + Vec3{side, side, side}, s, hood);
    b.mass = total_mass;
    b.radius = s / 2;
    b.link_compliance = compliance;
    return b;
}

// Cells whose corner frames turned inside out: at each of a cell's 8 corners the triple
// product of its three edges must keep the sign it had at rest (positive on a lattice).
inline int inverted_cells(const std::vector<Vec3>& x, std::array<int, 3> dims) {
    const int nx = dims[0], ny = dims[1], nz = dims[2];
    auto at = [&](int i, int j, int k) { return x[std::size_t(i + nx * (j + ny * k))]; };
    int bad = 0;
    for (int k = 0; k + 1 < nz; ++k)
        for (int j = 0; j + 1 < ny; ++j)
            for (int i = 0; i + 1 < nx; ++i) {
                bool inverted = false;
                for (int c = 0; c < 8; ++c) {
                    int ci = i + (c & 1), cj = j + ((c >> 1) & 1), ck = k + ((c >> 2) & 1);
                    int di = (c & 1) ? -1 : 1, dj = ((c >> 1) & 1) ? -1 : 1, dk = ((c >> 2) & 1) ? -1 : 1;
                    Vec3 o = at(ci, cj, ck);
                    Vec3 ex = (at(ci + di, cj, ck) - o) * float(di);
                    Vec3 ey = (at(ci, cj + dj, ck) - o) * float(dj);
                    Vec3 ez = (at(ci, cj, ck + dk) - o) * float(dk);
                    if (!(dot(ex, cross(ey, ez)) > 0)) inverted = true;
                }
                bad += inverted;
            }
    return bad;
}

// Runs each parallel_for on two std::threads whatever the machine: the first half of the
// grain-sized chunks here, the second half on a helper thread started per call.
class TwoThreadExecutor final : public TaskExecutor {
public:
    void parallel_for(std::size_t count, std::size_t grain,
                      const std::function<void(std::size_t, std::size_t)>& body) override {
        if (count == 0) return;
        grain = std::max<std::size_t>(grain, 1);
        const std::size_t chunks = (count + grain - 1) / grain;
        const std::size_t split = std::min(count, (chunks + 1) / 2 * grain);
        std::thread helper([&] {
            for (std::size_t b = split; b < count; b += grain) body(b, std::min(count, b + grain));
        });
        for (std::size_t b = 0; b < split; b += grain) body(b, std::min(split, b + grain));
        helper.join();
    }
    int workers() const override { return 2; }
};

inline bool all_finite(const std::vector<Vec3>& x) {
    for (auto& p : x)
        if (!is_finite(p)) return false;
    return true;
}

}  // namespace pbdeform::test
