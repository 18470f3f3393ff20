#include <cmath>
#include <stdexcept>
#include <string>

#include "cage/cell_tets.h"
#include "pbdeform/cage.h"

namespace pbdeform::cage {

std::vector<Tet> lattice_tets(std::array<int, 3> dims) {
    const std::int64_t nx = dims[0], ny = dims[1], nz = dims[2];
    if (nx < 0 || ny < 0 || nz < 0) throw std::invalid_argument("lattice_tets: grid counts must be >= 0");
    if (nx * ny * nz > (std::int64_t(1) << 24))
        throw std::invalid_argument("lattice_tets: grid of " + std::to_string(nx * ny * nz) + " points exceeds 16777216");
    std::vector<Tet> out;
    if (nx < 2 || ny < 2 || nz < 2) return out;
    out.reserve(std::size_t(5 * (nx - 1) * (ny - 1) * (nz - 1)));
    auto index = [&](std::int64_t ix, std::int64_t iy, std::int64_t iz) { return std::uint32_t(ix + nx * (iy + ny * iz)); };
    for (std::int64_t iz = 0; iz + 1 < nz; ++iz)
        for (std::int64_t iy = 0; iy + 1 < ny; ++iy)
            for (std::int64_t ix = 0; ix + 1 < nx; ++ix) {
                std::uint32_t corner[8];
                for (int k = 0; k < 8; ++k) corner[k] = index(ix + (k & 1), iy + ((k >> 1) & 1), iz + (k >> 2));
                for (const auto& t : detail::kCellTets[std::size_t((ix + iy + iz) & 1)])
                    out.push_back({corner[t[0]], corner[t[1]], corner[t[2]], corner[t[3]]});
            }
    return out;
}

std::vector<float> lumped_masses(const std::vector<Vec3>& x, const std::vector<Tet>& tets, float total_mass) {
    std::vector<double> share(x.size(), 0.0);
    double total = 0;
    for (const Tet& t : tets) {
        for (auto p : t)
            if (p >= x.size()) throw std::invalid_argument("lumped_masses: tet index out of range");
        const Vec3 a = x[t[1]] - x[t[0]], b = x[t[2]] - x[t[0]], c = x[t[3]] - x[t[0]];
        const double v = std::fabs(double(dot(a, cross(b, c))));
        for (auto p : t) share[p] += v / 4;
        total += v;
    }
    if (!(total > 0)) throw std::invalid_argument("lumped_masses: the tets have no volume");
    std::vector<float> out(x.size());
    for (std::size_t i = 0; i < x.size(); ++i) out[i] = float(double(total_mass) * share[i] / total);
    return out;
}

}  // namespace pbdeform::cage
