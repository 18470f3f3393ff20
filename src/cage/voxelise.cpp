// cage::from_mesh: particles on the grid points inside a closed mesh (docs/design.md, "Making a
// cage from a mesh"). Inside means a generalised winding number >= 1/2 (Jacobson et al.
// 2013), which degrades gracefully with holes, evaluated with a bounding volume hierarchy
// whose far nodes are replaced by their dipole (Barill et al. 2018, first order): a few
// hundred node visits per grid point instead of one solid angle per triangle.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

#include "pbdeform/cage.h"
#include "cage/cell_tets.h"
#include "cage/neighbours.h"
#include "cage/surface.h"
#include "core/triangle_geometry.h"

namespace pbdeform::cage {

namespace {

// Double precision throughout: the solid angles of thousands of triangles are summed and
// the result compared with 1/2.
struct D3 {
    double x = 0, y = 0, z = 0;
    double operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }
};
D3 operator+(D3 a, D3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
D3 operator-(D3 a, D3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
D3 operator*(D3 a, double s) { return {a.x * s, a.y * s, a.z * s}; }
double dot(D3 a, D3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
D3 cross(D3 a, D3 b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }
double norm(D3 a) { return std::sqrt(dot(a, a)); }
D3 dmin(D3 a, D3 b) { return {std::min(a.x, b.x), std::min(a.y, b.y), std::min(a.z, b.z)}; }
D3 dmax(D3 a, D3 b) { return {std::max(a.x, b.x), std::max(a.y, b.y), std::max(a.z, b.z)}; }
D3 to_d3(Vec3 v) { return {v.x, v.y, v.z}; }

struct Triangle {
    D3 a, b, c;
};

// Signed solid angle of a triangle seen from the origin (Van Oosterom and Strackee 1983);
// positive when the triangle's front (counter-clockwise) side faces away from the origin.
double solid_angle(D3 a, D3 b, D3 c) {
    const double la = norm(a), lb = norm(b), lc = norm(c);
    const double det = dot(a, cross(b, c));
    const double den = la * lb * lc + dot(a, b) * lc + dot(b, c) * la + dot(c, a) * lb;
    return 2 * std::atan2(det, den);
}

// Squared distance from p to a triangle.
double distance2(D3 p, const Triangle& t) {
    int feature = 0;
    const D3 q = geometry::closest_on_triangle(p, t.a, t.b, t.c, feature);
    return dot(p - q, p - q);
}


class WindingTree {
public:
    explicit WindingTree(std::vector<Triangle> tris) : tris_(std::move(tris)) {
        order_.resize(tris_.size());
        for (std::uint32_t i = 0; i < order_.size(); ++i) order_[i] = i;
        nodes_.reserve(2 * tris_.size() / kLeaf + 2);
        build(0, std::uint32_t(tris_.size()));
        std::vector<Triangle> sorted(tris_.size());
        for (std::size_t i = 0; i < order_.size(); ++i) sorted[i] = tris_[order_[i]];
        tris_ = std::move(sorted);
    }

    // Winding number at p. Triangles within sqrt(exclude2) of p are left out: for a point
    // on the surface the result is then the fraction of directions that see the inside
    // (1/2 on a face, 1/4 on a convex right-angled edge, 0 on an open sheet).
    double winding(D3 p, double exclude2 = -1) const {
        double sum = 0;
        std::uint32_t stack[128];
        int top = 0;
        stack[top++] = 0;
        while (top > 0) {
            const Node& n = nodes_[stack[--top]];
            const D3 d = n.centre - p;
            const double r2 = dot(d, d);
            if (r2 > kFar2 * n.radius2 && r2 > 0) {
                sum += dot(n.area, d) / (r2 * std::sqrt(r2));
                continue;
            }
            if (n.count > 0) {
                for (std::uint32_t t = n.first; t < n.first + n.count; ++t) {
                    const Triangle& tri = tris_[t];
                    if (exclude2 >= 0 && distance2(p, tri) <= exclude2) continue;
                    sum += solid_angle(tri.a - p, tri.b - p, tri.c - p);
                }
            } else {
                stack[top++] = n.left;
                stack[top++] = n.right;
            }
        }
        return sum / (4 * std::numbers::pi);
    }

    // Whether some triangle is within sqrt(r2) of p.
    bool near(D3 p, double r2) const {
        std::uint32_t stack[128];
        int top = 0;
        stack[top++] = 0;
        while (top > 0) {
            const Node& n = nodes_[stack[--top]];
            if (geometry::box_distance2(p, n.lo, n.hi) > r2) continue;
            if (n.count > 0) {
                for (std::uint32_t t = n.first; t < n.first + n.count; ++t)
                    if (distance2(p, tris_[t]) <= r2) return true;
            } else {
                stack[top++] = n.left;
                stack[top++] = n.right;
            }
        }
        return false;
    }

private:
    static constexpr std::uint32_t kLeaf = 8;
    // A node is "far" beyond 2.5 of its radii; checked against exact sums in the tests.
    static constexpr double kFar2 = 2.5 * 2.5;

    struct Node {
        D3 lo, hi;           // bounds of the node's triangles
        D3 centre;           // area-weighted centroid (bounds centre when the area is 0)
        D3 area;             // sum of the triangles' vector areas (1/2 (b - a) x (c - a))
        double radius2 = 0;  // squared distance from centre to the farthest vertex
        std::uint32_t first = 0, count = 0;  // leaf: triangles [first, first + count)
        std::uint32_t left = 0, right = 0;   // inner node (count == 0)
    };

    // Median split along the widest axis of the centroids; depth stays near log2(n / 8),
    // far below the traversal stacks' 128.
    std::uint32_t build(std::uint32_t begin, std::uint32_t end) {
        const std::uint32_t index = std::uint32_t(nodes_.size());
        nodes_.emplace_back();
        Node n;
        n.lo = {INFINITY, INFINITY, INFINITY};
        n.hi = {-INFINITY, -INFINITY, -INFINITY};
        D3 clo = n.lo, chi = n.hi, weighted{};
        double total = 0;
        for (std::uint32_t i = begin; i < end; ++i) {
            const Triangle& t = tris_[order_[i]];
            n.lo = dmin(dmin(n.lo, t.a), dmin(t.b, t.c));
            n.hi = dmax(dmax(n.hi, t.a), dmax(t.b, t.c));
            const D3 centroid = (t.a + t.b + t.c) * (1.0 / 3);
            clo = dmin(clo, centroid);
            chi = dmax(chi, centroid);
            const D3 va = cross(t.b - t.a, t.c - t.a) * 0.5;
            n.area = n.area + va;
            const double a = norm(va);
            weighted = weighted + centroid * a;
            total += a;
        }
        n.centre = total > 0 ? weighted * (1 / total) : (n.lo + n.hi) * 0.5;
        for (std::uint32_t i = begin; i < end; ++i) {
            const Triangle& t = tris_[order_[i]];
            for (D3 v : {t.a, t.b, t.c}) n.radius2 = std::max(n.radius2, dot(v - n.centre, v - n.centre));
        }
        if (end - begin <= kLeaf) {
            n.first = begin;
            n.count = end - begin;
            nodes_[index] = n;
            return index;
        }
        const D3 ext = chi - clo;
        const int axis = ext.x >= ext.y && ext.x >= ext.z ? 0 : (ext.y >= ext.z ? 1 : 2);
        const std::uint32_t mid = begin + (end - begin) / 2;
        std::nth_element(order_.begin() + begin, order_.begin() + mid, order_.begin() + end,
                         [&](std::uint32_t l, std::uint32_t r) {
                             const Triangle &a = tris_[l], &b = tris_[r];
                             return a.a[axis] + a.b[axis] + a.c[axis] < b.a[axis] + b.b[axis] + b.c[axis];
                         });
        n.left = build(begin, mid);
        n.right = build(mid, end);
        nodes_[index] = n;
        return index;
    }

    std::vector<Triangle> tris_;
    std::vector<std::uint32_t> order_;
    std::vector<Node> nodes_;
};

// The mesh's triangles with vertices welded by exact position (uv seams repeat positions
// bit for bit), isolated flipped triangles turned, degenerate ones dropped.
struct CleanMesh {
    std::vector<Triangle> triangles;
    std::size_t flipped = 0;
    std::size_t open_edges = 0;
};

CleanMesh clean(const Mesh& mesh) {
    const std::size_t nv = mesh.positions.size();
    std::vector<std::uint32_t> order(nv);
    for (std::uint32_t i = 0; i < nv; ++i) order[i] = i;
    auto less = [&](std::uint32_t l, std::uint32_t r) {
        const Vec3 a = mesh.positions[l], b = mesh.positions[r];
        return std::array{a.x, a.y, a.z} < std::array{b.x, b.y, b.z};
    };
    std::sort(order.begin(), order.end(), less);
    std::vector<std::uint32_t> weld(nv);
    std::uint32_t id = 0;
    for (std::size_t i = 0; i < nv; ++i) {
        if (i > 0 && less(order[i - 1], order[i])) ++id;
        weld[order[i]] = id;
    }

    std::vector<std::array<std::uint32_t, 3>> tris;
    tris.reserve(mesh.indices.size() / 3);
    for (std::size_t t = 0; t + 2 < mesh.indices.size(); t += 3) {
        const std::array<std::uint32_t, 3> w{weld[mesh.indices[t]], weld[mesh.indices[t + 1]], weld[mesh.indices[t + 2]]};
        if (w[0] != w[1] && w[1] != w[2] && w[2] != w[0]) tris.push_back(w);
    }
    auto key = [](std::uint32_t a, std::uint32_t b) { return (std::uint64_t(a) << 32) | b; };
    std::vector<std::uint64_t> directed, undirected;
    directed.reserve(3 * tris.size());
    undirected.reserve(3 * tris.size());
    for (const auto& t : tris)
        for (int e = 0; e < 3; ++e) {
            const std::uint32_t a = t[std::size_t(e)], b = t[std::size_t((e + 1) % 3)];
            directed.push_back(key(a, b));
            undirected.push_back(key(std::min(a, b), std::max(a, b)));
        }
    std::sort(directed.begin(), directed.end());
    std::sort(undirected.begin(), undirected.end());
    auto count = [](const std::vector<std::uint64_t>& v, std::uint64_t k) {
        auto [lo, hi] = std::equal_range(v.begin(), v.end(), k);
        return std::size_t(hi - lo);
    };

    CleanMesh out;
    for (std::size_t i = 0; i < undirected.size();) {
        std::size_t j = i;
        while (j < undirected.size() && undirected[j] == undirected[i]) ++j;
        if (j - i == 1) ++out.open_edges;
        i = j;
    }
    // A triangle that runs its edges the same way as the neighbours across them, more often
    // than the opposite way, is wound against them; decided from the original windings, so
    // the result does not depend on triangle order.
    std::vector<bool> flip(tris.size(), false);
    for (std::size_t t = 0; t < tris.size(); ++t) {
        std::size_t same = 0, opposite = 0;
        for (int e = 0; e < 3; ++e) {
            const std::uint32_t a = tris[t][std::size_t(e)], b = tris[t][std::size_t((e + 1) % 3)];
            same += count(directed, key(a, b)) - 1;
            opposite += count(directed, key(b, a));
        }
        flip[t] = same > opposite;
    }
    // Welded ids back to positions: any vertex of the id will do, they are equal.
    std::vector<Vec3> welded(std::size_t(id) + 1);
    for (std::size_t v = 0; v < nv; ++v) welded[weld[v]] = mesh.positions[v];
    out.triangles.reserve(tris.size());
    for (std::size_t t = 0; t < tris.size(); ++t) {
        const D3 a = to_d3(welded[tris[t][0]]), b = to_d3(welded[tris[t][1]]), c = to_d3(welded[tris[t][2]]);
        if (flip[t]) {
            out.triangles.push_back({a, c, b});
            ++out.flipped;
        } else {
            out.triangles.push_back({a, b, c});
        }
    }
    return out;
}

[[noreturn]] void invalid(const std::string& what) { throw std::invalid_argument("cage::from_mesh: " + what); }

std::string metres(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.3g", v);
    return buf;
}

}  // namespace

MeshCage from_mesh(const Mesh& mesh, float spacing, int neighbourhood, bool tets, bool cover) {
    if (!(spacing > 0) || !std::isfinite(spacing)) invalid("spacing must be a finite number > 0");
    if (neighbourhood != 0 && neighbourhood != 6 && neighbourhood != 18 && neighbourhood != 26)
        invalid("neighbourhood must be 6, 18 or 26, got " + std::to_string(neighbourhood));
    if (mesh.indices.size() < 3 || mesh.indices.size() % 3 != 0) invalid("the mesh has no triangles");
    for (std::uint32_t i : mesh.indices)
        if (i >= mesh.positions.size()) invalid("mesh index " + std::to_string(i) + " out of range");
    D3 lo{INFINITY, INFINITY, INFINITY}, hi{-INFINITY, -INFINITY, -INFINITY};
    for (std::uint32_t i : mesh.indices) {
        const Vec3 p = mesh.positions[i];
        if (!is_finite(p)) invalid("non-finite mesh vertex " + std::to_string(i));
        lo = dmin(lo, to_d3(p));
        hi = dmax(hi, to_d3(p));
    }

    MeshCage result;
    MeshCageReport& report = result.report;
    const double s = spacing;
    std::array<double, 3> start{};
    double total = 1;
    for (int a = 0; a < 3; ++a) {
        const double extent = hi[a] - lo[a];
        // The small slack keeps a side that is a multiple of the spacing from losing its
        // last point to round-off (1.0 / 0.1f is 9.99999985).
        const double n = std::floor(extent / s + 1e-4) + 1;
        total *= n;
        if (total > double(std::int64_t(1) << 24))
            invalid("spacing " + metres(s) + " m makes more than 16777216 grid points over the mesh bounds; raise it");
        report.grid[std::size_t(a)] = int(n);
        start[std::size_t(a)] = lo[a] + (extent - (n - 1) * s) / 2;  // centred in the bounds
    }
    const int nx = report.grid[0], ny = report.grid[1], nz = report.grid[2];
    report.grid_points = std::size_t(nx) * std::size_t(ny) * std::size_t(nz);

    CleanMesh cleaned = clean(mesh);
    if (cleaned.triangles.empty()) invalid("the mesh has no triangle of non-zero size");
    report.flipped_faces = cleaned.flipped;
    report.open_edges = cleaned.open_edges;
    const WindingTree tree(std::move(cleaned.triangles));

    // On the surface: within this of a triangle (1e-4 spacing, far above float round-off of
    // the grid coordinates, far below anything a cage resolves).
    const double surface2 = (1e-4 * s) * (1e-4 * s);
    std::vector<std::int32_t> slot(report.grid_points, -1);
    Cage& c = result.cage;
    for (int iz = 0; iz < nz; ++iz)
        for (int iy = 0; iy < ny; ++iy)
            for (int ix = 0; ix < nx; ++ix) {
                const Vec3 p{float(start[0] + ix * s), float(start[1] + iy * s), float(start[2] + iz * s)};
                const D3 q = to_d3(p);
                // A point on the surface sees its own triangles edge-on, where the solid
                // angle jumps by 4 pi: leave them out and keep the point unless it is on
                // the outside of an edge or an open sheet.
                const bool on_surface = tree.near(q, surface2);
                const bool keep = on_surface ? tree.winding(q, surface2) >= 0.1 : tree.winding(q) >= 0.5;
                if (!keep) continue;
                slot[std::size_t(ix) + std::size_t(nx) * (std::size_t(iy) + std::size_t(ny) * std::size_t(iz))] =
                    std::int32_t(c.positions.size());
                c.positions.push_back(p);
            }
    if (cover) {
        // Every corner of a cell the solid reaches: its centre inside, or the surface within half
        // its diagonal. Thin parts get whole cells (8 corners, rigid with 26 links), not chains.
        const double half_diagonal2 = 0.75 * s * s;
        std::vector<std::uint8_t> keep(report.grid_points, 0);
        for (int iz = 0; iz + 1 < nz; ++iz)
            for (int iy = 0; iy + 1 < ny; ++iy)
                for (int ix = 0; ix + 1 < nx; ++ix) {
                    const D3 q{start[0] + (ix + 0.5) * s, start[1] + (iy + 0.5) * s, start[2] + (iz + 0.5) * s};
                    if (!tree.near(q, half_diagonal2) && tree.winding(q) < 0.5) continue;
                    bool any_inside = false;
                    for (int k = 0; k < 8; ++k) {
                        const std::size_t g = std::size_t(ix + (k & 1)) + std::size_t(nx) * (std::size_t(iy + ((k >> 1) & 1)) + std::size_t(ny) * std::size_t(iz + (k >> 2)));
                        keep[g] = 1;
                        any_inside = any_inside || slot[g] >= 0;
                    }
                    if (!any_inside) ++report.thin_cells;
                }
        c.positions.clear();
        for (int iz = 0; iz < nz; ++iz)
            for (int iy = 0; iy < ny; ++iy)
                for (int ix = 0; ix < nx; ++ix) {
                    const std::size_t g = std::size_t(ix) + std::size_t(nx) * (std::size_t(iy) + std::size_t(ny) * std::size_t(iz));
                    if (!keep[g] && slot[g] < 0) {
                        slot[g] = -1;
                        continue;
                    }
                    if (slot[g] < 0) ++report.covered;
                    slot[g] = std::int32_t(c.positions.size());
                    c.positions.push_back({float(start[0] + ix * s), float(start[1] + iy * s), float(start[2] + iz * s)});
                }
    }
    if (c.positions.empty())
        invalid("no grid point at spacing " + metres(s) + " m lies inside the mesh (bounds " + metres(hi.x - lo.x) +
                " x " + metres(hi.y - lo.y) + " x " + metres(hi.z - lo.z) +
                " m): the mesh is too thin or not closed; use a smaller spacing");

    // Links as cage::lattice makes them, skipping pairs with a point outside: the colour
    // classes still share no particle, since the kept points are a subset.
    const auto slot_at = [&](const int* g) {
        return slot[std::size_t(g[0]) + std::size_t(nx) * (std::size_t(g[1]) + std::size_t(ny) * std::size_t(g[2]))];
    };
    detail::for_each_grid_link(nx, ny, nz, detail::offset_count(neighbourhood), [&](const int* i, const int* j, int colour) {
        const std::int32_t a = slot_at(i), b = slot_at(j);
        if (a < 0 || b < 0) return;
        c.links.push_back({std::uint32_t(a), std::uint32_t(b)});
        c.link_colours.push_back(std::uint16_t(colour));
    });
    if (tets)
        for (int iz = 0; iz + 1 < nz; ++iz)
            for (int iy = 0; iy + 1 < ny; ++iy)
                for (int ix = 0; ix + 1 < nx; ++ix) {
                    std::array<std::int32_t, 8> corner{};
                    bool whole = true;
                    for (int k = 0; k < 8; ++k) {
                        corner[std::size_t(k)] = slot[std::size_t(ix + (k & 1)) +
                                                      std::size_t(nx) * (std::size_t(iy + ((k >> 1) & 1)) +
                                                                         std::size_t(ny) * std::size_t(iz + (k >> 2)))];
                        whole = whole && corner[std::size_t(k)] >= 0;
                    }
                    if (!whole) continue;
                    for (const auto& t : detail::kCellTets[std::size_t((ix + iy + iz) & 1)])
                        c.tets.push_back({std::uint32_t(corner[t[0]]), std::uint32_t(corner[t[1]]),
                                          std::uint32_t(corner[t[2]]), std::uint32_t(corner[t[3]])});
                }
    c.surface = detail::grid_surface(nx, ny, nz, [&](int ix, int iy, int iz) {
        return slot[std::size_t(ix) + std::size_t(nx) * (std::size_t(iy) + std::size_t(ny) * std::size_t(iz))];
    });
    if (c.positions.size() == report.grid_points) c.lattice_dims = {nx, ny, nz};
    report.particles = c.positions.size();
    report.links = c.links.size();
    return result;
}

}  // namespace pbdeform::cage
