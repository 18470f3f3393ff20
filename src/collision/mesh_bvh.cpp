#include "collision/mesh_bvh.h"
#include "core/triangle_geometry.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <utility>

namespace pbdeform::collision {

namespace {

float angle_at(Vec3 a, Vec3 b, Vec3 c) {  // angle at a in triangle abc
    const Vec3 u = normalize(b - a), w = normalize(c - a);
    return std::acos(std::clamp(dot(u, w), -1.0f, 1.0f));
}

}  // namespace

const char* validate_mesh(const TriangleMesh& m) {
    if (m.indices.empty() || m.indices.size() % 3 != 0) return "a mesh collider needs triangles (3 indices each)";
    for (auto i : m.indices)
        if (i >= m.positions.size()) return "a mesh collider index is out of range";
    for (auto& p : m.positions)
        if (!is_finite(p)) return "a mesh collider position is not finite";
    for (std::size_t t = 0; t < m.indices.size(); t += 3) {
        const Vec3 a = m.positions[m.indices[t]], b = m.positions[m.indices[t + 1]], c = m.positions[m.indices[t + 2]];
        if (length(cross(b - a, c - a)) > 0) return nullptr;
    }
    return "a mesh collider has no triangle of non-zero area";
}

MeshBvh::MeshBvh(const TriangleMesh& m) {
    // Weld vertices at equal positions: render meshes split them at uv and normal seams, which
    // would open the surface there and break the pseudo-normals' signs along the seam.
    std::map<std::array<float, 3>, std::uint32_t> weld;
    std::vector<std::uint32_t> remap(m.positions.size());
    for (std::size_t i = 0; i < m.positions.size(); ++i) {
        const Vec3 p = m.positions[i];
        auto [it, fresh] = weld.emplace(std::array<float, 3>{p.x, p.y, p.z}, std::uint32_t(v_.size()));
        if (fresh) v_.push_back(p);
        remap[i] = it->second;
    }
    for (std::size_t t = 0; t + 2 < m.indices.size(); t += 3) {
        std::array<std::uint32_t, 3> f{remap[m.indices[t]], remap[m.indices[t + 1]], remap[m.indices[t + 2]]};
        const Vec3 n = cross(v_[f[1]] - v_[f[0]], v_[f[2]] - v_[f[0]]);
        if (!(length(n) > 0)) continue;  // degenerate: no area, no normal
        tri_.push_back(f);
        face_n_.push_back(normalize(n));
    }
    // Pseudo-normals: vertices by incident angles, edges by their (one or two) faces.
    vertex_n_.assign(v_.size(), {});
    edge_n_.assign(tri_.size(), {});
    std::map<std::pair<std::uint32_t, std::uint32_t>, std::vector<std::pair<std::uint32_t, int>>> edges;
    for (std::uint32_t t = 0; t < tri_.size(); ++t) {
        const auto& f = tri_[t];
        for (int k = 0; k < 3; ++k) {
            vertex_n_[f[k]] += face_n_[t] * angle_at(v_[f[k]], v_[f[(k + 1) % 3]], v_[f[(k + 2) % 3]]);
            const std::uint32_t a = f[k], b = f[(k + 1) % 3];
            edges[{std::min(a, b), std::max(a, b)}].push_back({t, k});
        }
    }
    for (auto& n : vertex_n_) n = normalize(n);
    closed_ = true;
    for (auto& [key, uses] : edges) {
        Vec3 n{};
        for (auto [t, k] : uses) n += face_n_[t];
        n = normalize(n);
        for (auto [t, k] : uses) edge_n_[t][std::size_t(k)] = n;
        if (uses.size() != 2) closed_ = false;
    }
    centroid_.resize(tri_.size());
    for (std::size_t t = 0; t < tri_.size(); ++t)
        centroid_[t] = (v_[tri_[t][0]] + v_[tri_[t][1]] + v_[tri_[t][2]]) / 3.0f;
    order_.resize(tri_.size());
    for (std::uint32_t t = 0; t < tri_.size(); ++t) order_[t] = t;
    nodes_.reserve(2 * tri_.size() + 1);
    nodes_.push_back({});
    build(0, 0, std::uint32_t(tri_.size()));
}

void MeshBvh::build(std::uint32_t node, std::uint32_t begin, std::uint32_t end) {
    Vec3 lo{std::numeric_limits<float>::max(), std::numeric_limits<float>::max(), std::numeric_limits<float>::max()};
    Vec3 hi = -lo, clo = lo, chi = hi;
    for (std::uint32_t i = begin; i < end; ++i) {
        for (auto vi : tri_[order_[i]]) lo = vmin(lo, v_[vi]), hi = vmax(hi, v_[vi]);
        clo = vmin(clo, centroid_[order_[i]]), chi = vmax(chi, centroid_[order_[i]]);
    }
    nodes_[node].lo = lo, nodes_[node].hi = hi;
    if (end - begin <= 4) {
        nodes_[node].first = begin, nodes_[node].count = end - begin;
        return;
    }
    const Vec3 ext = chi - clo;
    const int axis = ext.x > ext.y ? (ext.x > ext.z ? 0 : 2) : (ext.y > ext.z ? 1 : 2);
    const std::uint32_t mid = begin + (end - begin) / 2;
    std::nth_element(order_.begin() + begin, order_.begin() + mid, order_.begin() + end,
                     [&](std::uint32_t a, std::uint32_t b) { return centroid_[a][axis] < centroid_[b][axis]; });
    const auto left = std::uint32_t(nodes_.size());
    nodes_.push_back({});
    nodes_.push_back({});
    nodes_[node].first = left, nodes_[node].count = 0;
    build(left, begin, mid);
    build(left + 1, mid, end);
}

MeshBvh::Hit MeshBvh::closest(Vec3 p) const {
    float best = std::numeric_limits<float>::max();
    Vec3 best_q{};
    Vec3 best_pseudo{0, 1, 0};
    std::uint32_t stack[64];
    int top = 0;
    stack[top++] = 0;
    while (top > 0) {
        const Node& n = nodes_[stack[--top]];
        if (geometry::box_distance2(p, n.lo, n.hi) >= best) continue;
        if (n.count == 0) {
            // Nearer child first, so the other is more often pruned.
            const std::uint32_t a = n.first, b = n.first + 1;
            const float da = geometry::box_distance2(p, nodes_[a].lo, nodes_[a].hi), db = geometry::box_distance2(p, nodes_[b].lo, nodes_[b].hi);
            if (top + 2 > 64) continue;
            if (da < db) stack[top++] = b, stack[top++] = a;
            else stack[top++] = a, stack[top++] = b;
            continue;
        }
        for (std::uint32_t i = n.first; i < n.first + n.count; ++i) {
            const std::uint32_t t = order_[i];
            const auto& f = tri_[t];
            int feature = 0;
            const Vec3 q = geometry::closest_on_triangle(p, v_[f[0]], v_[f[1]], v_[f[2]], feature);
            const float d2 = length2(p - q);
            if (d2 < best) {
                best = d2, best_q = q;
                best_pseudo = feature == 0 ? face_n_[t] : feature <= 3 ? edge_n_[t][std::size_t(feature - 1)] : vertex_n_[f[std::size_t(feature - 4)]];
            }
        }
    }
    const Vec3 d = p - best_q;
    const float len = std::sqrt(best);
    const bool front = dot(d, best_pseudo) >= 0;
    Vec3 normal = len > 1e-9f ? d / len : best_pseudo;
    if (!front) normal = -normal;
    return {front ? len : -len, normal};
}

}  // namespace pbdeform::collision
