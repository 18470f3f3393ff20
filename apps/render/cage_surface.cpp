#include "cage_surface.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <unordered_map>
#include <unordered_set>

namespace pbdeform::render {

namespace {

using Key = std::uint64_t;

// Grid coordinates packed 21 bits each (offset so negative coordinates fit).
Key pack(std::array<int, 3> g) {
    constexpr int kBias = 1 << 20;
    return (Key(std::uint32_t(g[0] + kBias)) << 42) | (Key(std::uint32_t(g[1] + kBias)) << 21) | Key(std::uint32_t(g[2] + kBias));
}

Key edge_key(std::uint32_t a, std::uint32_t b) {
    if (a > b) std::swap(a, b);
    return (Key(a) << 32) | b;
}

// Grid coordinates of every particle, or nothing when they do not sit on one grid.
std::optional<std::vector<std::array<int, 3>>> grid_of(const Cage& cage) {
    const auto& x = cage.positions;
    const auto& dims = cage.lattice_dims;
    std::vector<std::array<int, 3>> g(x.size());
    if (dims[0] > 0 && dims[1] > 0 && dims[2] > 0 && std::size_t(dims[0]) * std::size_t(dims[1]) * std::size_t(dims[2]) == x.size()) {
        for (std::size_t i = 0; i < x.size(); ++i) {
            const int ix = int(i % std::size_t(dims[0])), iy = int(i / std::size_t(dims[0]) % std::size_t(dims[1]));
            g[i] = {ix, iy, int(i / (std::size_t(dims[0]) * std::size_t(dims[1])))};
        }
        return g;
    }
    // The grid's axes and spacing from the shortest links: two perpendicular ones span it.
    float s = 1e30f;
    for (const Link& l : cage.links) {
        const float d = length(x[l[1]] - x[l[0]]);
        if (d > 1e-9f) s = std::min(s, d);
    }
    if (s >= 1e30f) return std::nullopt;
    Vec3 e[3];
    int found = 0;
    for (const Link& l : cage.links) {
        const Vec3 d = x[l[1]] - x[l[0]];
        if (std::fabs(length(d) - s) > 1e-3f * s) continue;
        const Vec3 u = normalize(d);
        if (found == 0 || (found == 1 && std::fabs(dot(u, e[0])) < 1e-2f)) e[found++] = u;
        if (found == 2) break;
    }
    if (found < 2) return std::nullopt;
    e[2] = normalize(cross(e[0], e[1]));
    e[1] = cross(e[2], e[0]);
    for (std::size_t i = 0; i < x.size(); ++i)
        for (int a = 0; a < 3; ++a) {
            const float t = dot(x[i] - x[0], e[a]) / s;
            const float r = std::round(t);
            if (std::fabs(t - r) > 0.05f || std::fabs(r) > float(1 << 19)) return std::nullopt;
            g[i][std::size_t(a)] = int(r);
        }
    return g;
}

}  // namespace

std::optional<CageSurface> CageSurface::build(const Cage& cage, float radius) {
    const auto grid = grid_of(cage);
    if (!grid) return std::nullopt;
    const auto& g = *grid;
    std::unordered_map<Key, std::uint32_t> at;
    at.reserve(g.size() * 2);
    for (std::uint32_t i = 0; i < g.size(); ++i) at.emplace(pack(g[i]), i);
    auto find = [&](std::array<int, 3> c) -> std::int64_t {
        const auto it = at.find(pack(c));
        return it == at.end() ? -1 : std::int64_t(it->second);
    };

    CageSurface s;
    // Filled cells: all eight corners are particles (keyed by their lowest corner).
    std::unordered_set<Key> filled;
    for (const auto& c : g) {
        bool all = true;
        for (int k = 1; k < 8 && all; ++k) all = find({c[0] + (k & 1), c[1] + (k >> 1 & 1), c[2] + (k >> 2 & 1)}) >= 0;
        if (all) filled.insert(pack(c));
    }
    auto corner = [&](std::array<int, 3> c) { return std::uint32_t(find(c)); };
    if (!filled.empty()) {
        for (const auto& c : g) {
            if (!filled.count(pack(c))) continue;
            for (int a = 0; a < 3; ++a)
                for (int sign : {-1, 1}) {
                    std::array<int, 3> n = c;
                    n[std::size_t(a)] += sign;
                    if (filled.count(pack(n))) continue;
                    const std::size_t b = std::size_t((a + 1) % 3), cc = std::size_t((a + 2) % 3);
                    std::array<int, 3> base = c;
                    base[std::size_t(a)] += sign > 0 ? 1 : 0;
                    auto at_bc = [&](int i, int j) {
                        std::array<int, 3> p = base;
                        p[b] += i, p[cc] += j;
                        return corner(p);
                    };
                    // b x c = a: counter-clockwise in (b, c) faces +a.
                    if (sign > 0) s.quads_.push_back({at_bc(0, 0), at_bc(1, 0), at_bc(1, 1), at_bc(0, 1)});
                    else s.quads_.push_back({at_bc(0, 0), at_bc(0, 1), at_bc(1, 1), at_bc(1, 0)});
                }
        }
        s.offset_ = radius;
    } else {
        // A flat sheet (cloth): every grid square in its plane.
        int flat = -1;
        for (int a = 0; a < 3 && flat < 0; ++a) {
            bool same = true;
            for (const auto& c : g) same = same && c[std::size_t(a)] == g[0][std::size_t(a)];
            if (same) flat = a;
        }
        if (flat < 0) return std::nullopt;
        const std::size_t b = std::size_t((flat + 1) % 3), cc = std::size_t((flat + 2) % 3);
        for (const auto& c : g) {
            std::array<int, 3> p1 = c, p2 = c, p3 = c;
            p1[b] += 1, p2[b] += 1, p2[cc] += 1, p3[cc] += 1;
            const auto i1 = find(p1), i2 = find(p2), i3 = find(p3);
            if (i1 >= 0 && i2 >= 0 && i3 >= 0) s.quads_.push_back({corner(c), std::uint32_t(i1), std::uint32_t(i2), std::uint32_t(i3)});
        }
    }
    if (s.quads_.empty()) return std::nullopt;

    // The cage link along each quad edge, so a torn edge can hide its faces.
    std::unordered_map<Key, std::int32_t> link_of;
    for (std::size_t l = 0; l < cage.links.size(); ++l) link_of.emplace(edge_key(cage.links[l][0], cage.links[l][1]), std::int32_t(l));
    for (const auto& q : s.quads_) {
        std::array<std::int32_t, 4> e{};
        for (int k = 0; k < 4; ++k) {
            const auto it = link_of.find(edge_key(q[std::size_t(k)], q[std::size_t((k + 1) % 4)]));
            e[std::size_t(k)] = it == link_of.end() ? -1 : it->second;
        }
        s.quad_links_.push_back(e);
    }

    // Catmull-Clark, one level, as fixed weights of the particles: vertex, edge and face points.
    std::map<Key, std::vector<std::uint32_t>> edge_faces;  // ordered: a deterministic layout
    for (std::uint32_t f = 0; f < s.quads_.size(); ++f)
        for (int k = 0; k < 4; ++k) edge_faces[edge_key(s.quads_[f][std::size_t(k)], s.quads_[f][std::size_t((k + 1) % 4)])].push_back(f);
    using Weights = std::map<std::uint32_t, float>;
    std::vector<Weights> stencil;
    auto face_point = [&](std::uint32_t f) {
        Weights w;
        for (std::uint32_t p : s.quads_[f]) w[p] += 0.25f;
        return w;
    };
    auto add = [](Weights& into, const Weights& w, float scale) {
        for (const auto& [p, v] : w) into[p] += v * scale;
    };
    // Face points first.
    std::vector<std::uint32_t> face_vertex(s.quads_.size());
    for (std::uint32_t f = 0; f < s.quads_.size(); ++f) face_vertex[f] = std::uint32_t(stencil.size()), stencil.push_back(face_point(f));
    // Edge points.
    std::unordered_map<Key, std::uint32_t> edge_vertex;
    std::unordered_map<std::uint32_t, std::vector<std::uint32_t>> vertex_edges_boundary, vertex_neighbours, vertex_faces;
    for (const auto& [key, faces] : edge_faces) {
        const auto a = std::uint32_t(key >> 32), b = std::uint32_t(key & 0xffffffffu);
        Weights w;
        if (faces.size() == 2) {
            w[a] += 0.25f, w[b] += 0.25f;
            add(w, stencil[face_vertex[faces[0]]], 0.25f);
            add(w, stencil[face_vertex[faces[1]]], 0.25f);
        } else {
            w[a] += 0.5f, w[b] += 0.5f;
            vertex_edges_boundary[a].push_back(b);
            vertex_edges_boundary[b].push_back(a);
        }
        vertex_neighbours[a].push_back(b);
        vertex_neighbours[b].push_back(a);
        edge_vertex.emplace(key, std::uint32_t(stencil.size()));
        stencil.push_back(std::move(w));
    }
    for (std::uint32_t f = 0; f < s.quads_.size(); ++f)
        for (std::uint32_t p : s.quads_[f]) vertex_faces[p].push_back(f);
    // Vertex points: interior (Favg + 2 Ravg + (n - 3) V) / n; boundary 3/4 V + 1/8 each
    // boundary neighbour; anything else stays where it is.
    std::map<std::uint32_t, std::uint32_t> vertex_vertex;
    for (const auto& [p, faces] : vertex_faces) {
        Weights w;
        const auto& nb = vertex_neighbours[p];
        const auto bd = vertex_edges_boundary.find(p);
        if (bd == vertex_edges_boundary.end() && nb.size() == faces.size() && nb.size() >= 3) {
            const float n = float(nb.size());
            for (std::uint32_t f : faces) add(w, stencil[face_vertex[f]], 1.0f / (n * n));
            for (std::uint32_t q : nb) w[p] += 1.0f / (n * n), w[q] += 1.0f / (n * n);
            w[p] += (n - 3) / n;
        } else if (bd != vertex_edges_boundary.end() && bd->second.size() == 2) {
            w[p] += 0.75f, w[bd->second[0]] += 0.125f, w[bd->second[1]] += 0.125f;
        } else {
            w[p] = 1;
        }
        vertex_vertex.emplace(p, std::uint32_t(stencil.size()));
        stencil.push_back(std::move(w));
    }
    for (std::uint32_t f = 0; f < s.quads_.size(); ++f) {
        const auto& q = s.quads_[f];
        auto ev = [&](int k) { return edge_vertex.at(edge_key(q[std::size_t(k)], q[std::size_t((k + 1) % 4)])); };
        const std::uint32_t fv = face_vertex[f];
        for (int k = 0; k < 4; ++k) {
            s.fine_quads_.push_back({vertex_vertex.at(q[std::size_t(k)]), ev(k), fv, ev((k + 3) % 4)});
            s.fine_parent_.push_back(f);
        }
    }
    for (const Weights& w : stencil) {
        const auto begin = std::uint32_t(s.terms_.size());
        for (const auto& [p, v] : w) s.terms_.push_back({p, v});
        s.stencils_.push_back({begin, std::uint32_t(s.terms_.size())});
    }
    s.pos_.resize(stencil.size());
    s.nrm_.resize(stencil.size());
    s.val_.resize(stencil.size());
    return s;
}

void CageSurface::update(std::span<const Vec3> x, std::span<const float> values, const std::vector<bool>& intact) {
    for (std::size_t i = 0; i < stencils_.size(); ++i) {
        Vec3 p{};
        float v = 0;
        for (std::uint32_t t = stencils_[i].begin; t < stencils_[i].end; ++t) {
            const Term& term = terms_[t];
            if (term.particle >= x.size()) continue;
            p += x[term.particle] * term.weight;
            if (term.particle < values.size()) v += values[term.particle] * term.weight;
        }
        pos_[i] = p;
        val_[i] = v;
        nrm_[i] = {};
    }
    tri_.clear();
    covered_.assign(x.size(), 0);
    for (std::size_t q = 0; q < fine_quads_.size(); ++q) {
        bool whole = true;
        for (std::int32_t l : quad_links_[fine_parent_[q]])
            if (l >= 0 && std::size_t(l) < intact.size() && !intact[std::size_t(l)]) whole = false;
        if (!whole) continue;
        for (std::uint32_t p : quads_[fine_parent_[q]])
            if (p < covered_.size()) covered_[p] = 1;
        const auto& f = fine_quads_[q];
        // Area-weighted normals: the cross product of the diagonals is twice the quad's area.
        const Vec3 n = cross(pos_[f[2]] - pos_[f[0]], pos_[f[3]] - pos_[f[1]]);
        for (std::uint32_t k : f) nrm_[k] += n;
        tri_.insert(tri_.end(), {f[0], f[1], f[2], f[0], f[2], f[3]});
    }
    for (std::size_t i = 0; i < pos_.size(); ++i) {
        const float len = length(nrm_[i]);
        nrm_[i] = len > 0 ? nrm_[i] / len : Vec3{0, 1, 0};
        pos_[i] += nrm_[i] * offset_;
    }
}

}  // namespace pbdeform::render
