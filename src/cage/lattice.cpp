#include <bit>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "pbdeform/cage.h"
#include "cage/neighbours.h"
#include "cage/surface.h"

namespace pbdeform::cage {

using detail::kOffsets;

std::array<std::int64_t, 3> lattice_counts(Vec3 min, Vec3 max, float spacing) {
    if (!(spacing > 0) || !std::isfinite(spacing))
        throw std::invalid_argument("lattice spacing must be a finite number > 0");
    if (!is_finite(min) || !is_finite(max))
        throw std::invalid_argument("lattice min and max must be finite");
    std::array<std::int64_t, 3> n{};
    for (int a = 0; a < 3; ++a) {
        double extent = double(max[a]) - double(min[a]);
        if (extent < 0) throw std::invalid_argument("lattice max must be >= min on every axis");
        double count = std::round(extent / spacing) + 1;
        if (count > double(std::numeric_limits<std::int32_t>::max()))
            throw std::invalid_argument("lattice has too many points along an axis");
        n[a] = std::int64_t(count);
    }
    return n;
}

Cage lattice(Vec3 min, Vec3 max, float spacing, int neighbourhood) {
    if (neighbourhood != 0 && neighbourhood != 6 && neighbourhood != 18 && neighbourhood != 26)
        throw std::invalid_argument("neighbourhood must be 6, 18 or 26, got " + std::to_string(neighbourhood));
    auto n = lattice_counts(min, max, spacing);
    const std::int64_t total = n[0] * n[1] * n[2];
    if (total > (std::int64_t(1) << 24))
        throw std::invalid_argument("lattice of " + std::to_string(total) + " particles exceeds 16777216");
    const int nx = int(n[0]), ny = int(n[1]), nz = int(n[2]);

    Cage c;
    c.lattice_dims = {nx, ny, nz};
    c.positions.reserve(std::size_t(total));
    for (int iz = 0; iz < nz; ++iz)
        for (int iy = 0; iy < ny; ++iy)
            for (int ix = 0; ix < nx; ++ix)
                c.positions.push_back({min.x + float(ix) * spacing, min.y + float(iy) * spacing,
                                       min.z + float(iz) * spacing});

    auto index = [&](const int* g) { return std::uint32_t(g[0] + nx * (g[1] + ny * g[2])); };
    detail::for_each_grid_link(nx, ny, nz, detail::offset_count(neighbourhood), [&](const int* i, const int* j, int colour) {
        c.links.push_back({index(i), index(j)});
        c.link_colours.push_back(std::uint16_t(colour));
    });
    c.surface = detail::grid_surface(nx, ny, nz, [&](int ix, int iy, int iz) { return std::int32_t(ix + nx * (iy + ny * iz)); });
    return c;
}

std::vector<std::uint16_t> colour_links(const std::vector<Link>& links, std::size_t particle_count) {
    // used[p]: bit c set when colour c already touches particle p (first 64 colours);
    // higher colours, rare, fall back to a scan of the particle's coloured links.
    std::vector<std::uint64_t> used(particle_count, 0);
    std::vector<std::vector<std::uint16_t>> overflow;
    std::vector<std::uint16_t> colours(links.size());
    for (std::size_t k = 0; k < links.size(); ++k) {
        auto [a, b] = links[k];
        std::uint64_t both = used[a] | used[b];
        if (~both) {
            int c = std::countr_one(both);
            colours[k] = std::uint16_t(c);
            used[a] |= std::uint64_t(1) << c;
            used[b] |= std::uint64_t(1) << c;
            continue;
        }
        if (overflow.empty()) overflow.resize(particle_count);
        auto taken = [&](std::uint32_t p, int c) {
            for (auto x : overflow[p])
                if (x == c) return true;
            return false;
        };
        int c = 64;
        while (taken(a, c) || taken(b, c)) ++c;
        if (c > 65535) throw std::invalid_argument("link graph needs more than 65536 colours");
        colours[k] = std::uint16_t(c);
        overflow[a].push_back(std::uint16_t(c));
        overflow[b].push_back(std::uint16_t(c));
    }
    return colours;
}

}  // namespace pbdeform::cage
