#include "cage/surface.h"

#include <array>

namespace pbdeform::cage::detail {

std::vector<Face> grid_surface(int nx, int ny, int nz, const std::function<std::int32_t(int, int, int)>& index) {
    const std::array<int, 3> n{nx, ny, nz};
    std::vector<Face> out;
    const auto at = [&](std::array<int, 3> g) {
        for (int a = 0; a < 3; ++a)
            if (g[std::size_t(a)] < 0 || g[std::size_t(a)] >= n[std::size_t(a)]) return std::int32_t(-1);
        return index(g[0], g[1], g[2]);
    };
    const auto cell_kept = [&](std::array<int, 3> c) {
        for (int k = 0; k < 8; ++k)
            if (at({c[0] + (k & 1), c[1] + ((k >> 1) & 1), c[2] + (k >> 2)}) < 0) return false;
        return true;
    };
    // The quad at grid point g spanning axes u = a + 1 and v = a + 2 (cyclic, so u x v = +a):
    // corners g, g + u, g + u + v, g + v are counter-clockwise seen from +a.
    const auto quad = [&](std::array<int, 3> g, int a, bool facing_plus) {
        const std::size_t u = std::size_t((a + 1) % 3), v = std::size_t((a + 2) % 3);
        std::array<int, 3> g10 = g, g11 = g, g01 = g;
        ++g10[u], ++g11[u], ++g11[v], ++g01[v];
        const std::int32_t p00 = at(g), p10 = at(g10), p11 = at(g11), p01 = at(g01);
        if (p00 < 0 || p10 < 0 || p11 < 0 || p01 < 0) return;
        const auto f = [](std::int32_t i) { return std::uint32_t(i); };
        if (facing_plus) {
            out.push_back({f(p00), f(p10), f(p11)});
            out.push_back({f(p00), f(p11), f(p01)});
        } else {
            out.push_back({f(p00), f(p11), f(p10)});
            out.push_back({f(p00), f(p01), f(p11)});
        }
    };
    int flat = -1, thin = 0;
    for (int a = 0; a < 3; ++a)
        if (n[std::size_t(a)] == 1) flat = a, ++thin;
    if (thin >= 2) return out;  // a line of points: no faces
    if (thin == 1) {
        const std::size_t u = std::size_t((flat + 1) % 3), v = std::size_t((flat + 2) % 3);
        std::array<int, 3> g{0, 0, 0};
        for (g[v] = 0; g[v] + 1 < n[v]; ++g[v])
            for (g[u] = 0; g[u] + 1 < n[u]; ++g[u]) quad(g, flat, true);
        return out;
    }
    // Faces normal to axis a at grid plane k lie between cells k - 1 and k along a.
    for (int a = 0; a < 3; ++a) {
        const std::size_t au = std::size_t(a), u = std::size_t((a + 1) % 3), v = std::size_t((a + 2) % 3);
        std::array<int, 3> g{0, 0, 0};
        for (g[au] = 0; g[au] < n[au]; ++g[au])
            for (g[v] = 0; g[v] + 1 < n[v]; ++g[v])
                for (g[u] = 0; g[u] + 1 < n[u]; ++g[u]) {
                    std::array<int, 3> below = g;
                    --below[au];
                    const bool lo = g[au] > 0 && cell_kept(below), hi = g[au] + 1 < n[au] && cell_kept(g);
                    if (lo != hi) quad(g, a, lo);
                }
    }
    return out;
}

}  // namespace pbdeform::cage::detail
