#include "core/materials.h"

#include "constraints/clusters.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <unordered_map>

namespace pbdeform {

namespace {

constexpr std::size_t kTetGrain = 256;

[[noreturn]] void fail(const BodySettings& b, const std::string& what) {
    throw std::invalid_argument("body '" + b.name + "': " + what);
}

std::uint64_t splitmix64(std::uint64_t& s) {
    std::uint64_t z = (s += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
}

bool plastic_ok(const LinkPlasticity& p) {
    return !p.enabled || (p.yield > 0 && std::isfinite(p.yield) && p.max >= 0 && std::isfinite(p.max) && p.creep >= 0 &&
                          std::isfinite(p.creep));
}

double signed_volume6(const std::vector<Vec3>& x, const Tet& t) {
    double det;
    constraints::rest_inverse(x[t[0]], x[t[1]], x[t[2]], x[t[3]], det);
    return det;
}

}  // namespace

void MaterialState::validate(const BodySettings& b) {
    const TetMaterial& m = b.tets;
    const std::size_t n = b.cage.positions.size();
    if (m.model == TetMaterial::Model::none) {
        if (!b.cage.tets.empty()) fail(b, "the cage has tets but tets.model is none");
    } else {
        if (b.cage.tets.empty()) fail(b, "tets.model is set but the cage has no tets (cage::lattice_tets makes them)");
        for (std::size_t k = 0; k < b.cage.tets.size(); ++k) {
            const Tet& t = b.cage.tets[k];
            for (int i = 0; i < 4; ++i) {
                if (t[std::size_t(i)] >= n)
                    fail(b, "tet " + std::to_string(k) + " has particle " + std::to_string(t[std::size_t(i)]) + " outside [0, " +
                                std::to_string(n) + ")");
                for (int j = 0; j < i; ++j)
                    if (t[std::size_t(i)] == t[std::size_t(j)]) fail(b, "tet " + std::to_string(k) + " repeats particle " + std::to_string(t[std::size_t(i)]));
            }
            // Degenerate: volume tiny against the cube of its longest edge.
            float edge = 0;
            for (int i = 0; i < 4; ++i)
                for (int j = 0; j < i; ++j) edge = std::max(edge, length(b.cage.positions[t[std::size_t(i)]] - b.cage.positions[t[std::size_t(j)]]));
            if (!(std::fabs(signed_volume6(b.cage.positions, t)) > 1e-6 * double(edge) * edge * edge))
                fail(b, "tet " + std::to_string(k) + " is flat (zero rest volume)");
        }
    }
    if (m.model == TetMaterial::Model::volume) {
        if (!(m.compliance >= 0) || !std::isfinite(m.compliance)) fail(b, "tet volume compliance must be >= 0");
        if (m.plastic.enabled) fail(b, "tet plasticity needs the neo_hookean model");
    }
    if (m.model == TetMaterial::Model::neo_hookean) {
        if (!(m.youngs_modulus > 0) || !std::isfinite(m.youngs_modulus)) fail(b, "Young's modulus must be > 0");
        if (!(m.poisson > -1 && m.poisson < 0.5f)) fail(b, "Poisson's ratio must be in (-1, 0.5)");
        if (!plastic_ok(m.plastic)) fail(b, "tet plasticity needs yield > 0, max >= 0 and creep >= 0");
    }
    const ShapeMatchingSettings& s = b.shape_matching;
    if (s.enabled) {
        if (!(s.stiffness >= 0 && s.stiffness <= 1)) fail(b, "shape matching stiffness must be in [0, 1]");
        if (!(s.cluster_size >= 0) || !std::isfinite(s.cluster_size)) fail(b, "shape matching cluster size must be >= 0");
        if (!(s.frequency >= 0) || !std::isfinite(s.frequency)) fail(b, "shape matching frequency must be a finite number >= 0");
        if (!(s.coarse_size >= 0) || !std::isfinite(s.coarse_size) || !(s.coarse_frequency >= 0) || !std::isfinite(s.coarse_frequency))
            fail(b, "shape matching coarse size and frequency must be finite numbers >= 0");
        if (s.coarse_size > 0 && !s.fitted) fail(b, "a coarse shape-matching level needs fitted clusters");
        if (!(s.damping_ratio >= 0) || !std::isfinite(s.damping_ratio)) fail(b, "shape matching damping ratio must be a finite number >= 0");
        if (s.fitted && !(s.cluster_size > 0)) fail(b, "fitted shape matching clusters need a cluster size > 0");
        if (!plastic_ok(s.plastic)) fail(b, "shape matching plasticity needs yield > 0, max >= 0 and creep >= 0");
        if (s.cluster_size > 0 && n > 0) {
            Vec3 lo = b.cage.positions[0], hi = lo;
            for (Vec3 p : b.cage.positions) lo = vmin(lo, p), hi = vmax(hi, p);
            double blocks = 1;
            for (int a = 0; a < 3; ++a) blocks *= std::max(1.0, std::ceil((double(hi[a]) - lo[a]) / s.cluster_size));
            if (blocks > double(1 << 24)) fail(b, "shape matching cluster size is too small for the body (over 2^24 blocks)");
        }
    }
}

void MaterialState::add_body(const BodySettings& b, std::uint32_t first, const std::vector<float>& masses,
                             std::size_t world_particles) {
    BodyTets bt;
    bt.first = first;
    bt.material = b.tets;
    if (b.tets.model != TetMaterial::Model::none) {
        bt.tets = b.cage.tets;
        for (Tet& t : bt.tets)
            if (signed_volume6(b.cage.positions, t) < 0) std::swap(t[2], t[3]);
        bt.colours = constraints::colour_tets(bt.tets, b.cage.positions.size());
        for (const Tet& t : bt.tets) {
            double det;
            const auto& x = b.cage.positions;
            bt.dm0.push_back(constraints::rest_inverse(x[t[0]], x[t[1]], x[t[2]], x[t[3]], det));
            bt.v0.push_back(det / 6);
        }
    }
    const bool any_tets = !bt.tets.empty();
    bodies.push_back(std::move(bt));
    if (any_tets) rebuild_tets();

    const ShapeMatchingSettings& s = b.shape_matching;
    if (!s.enabled) return;
    const std::size_t n = b.cage.positions.size();
    // Blocks of cluster_size from the lowest corner, closed (with a little slack) so that
    // particles on a block boundary belong to both neighbours: the overlap that lets clusters
    // bend against each other.
    std::vector<std::vector<std::uint32_t>> clusters;
    if (s.fitted && s.cluster_size > 0) {
        clusters = constraints::fitted_clusters(b.cage.positions, b.cage.links, s.cluster_size);
    } else if (s.cluster_size <= 0) {
        clusters.emplace_back(n);
        std::iota(clusters[0].begin(), clusters[0].end(), 0u);
    } else {
        Vec3 lo = b.cage.positions[0], hi = lo;
        for (Vec3 p : b.cage.positions) lo = vmin(lo, p), hi = vmax(hi, p);
        const double size = s.cluster_size, eps = 1e-3 * size;
        std::array<std::int64_t, 3> nb{};
        for (int a = 0; a < 3; ++a) nb[std::size_t(a)] = std::max<std::int64_t>(1, std::int64_t(std::ceil((double(hi[a]) - lo[a]) / size - 1e-3)));
        std::unordered_map<std::int64_t, std::size_t> index;
        for (std::uint32_t i = 0; i < n; ++i) {
            std::int64_t from[3], to[3];
            for (int a = 0; a < 3; ++a) {
                const double u = double(b.cage.positions[i][a]) - lo[a];
                from[a] = std::clamp<std::int64_t>(std::int64_t(std::floor((u - eps) / size)), 0, nb[std::size_t(a)] - 1);
                to[a] = std::clamp<std::int64_t>(std::int64_t(std::floor((u + eps) / size)), 0, nb[std::size_t(a)] - 1);
            }
            for (std::int64_t z = from[2]; z <= to[2]; ++z)
                for (std::int64_t y = from[1]; y <= to[1]; ++y)
                    for (std::int64_t x = from[0]; x <= to[0]; ++x) {
                        const std::int64_t key = x + nb[0] * (y + nb[1] * z);
                        auto [it, fresh] = index.emplace(key, clusters.size());
                        if (fresh) clusters.emplace_back();
                        clusters[it->second].push_back(i);
                    }
        }
        // Too few particles to fit a rotation to: dropped.
        std::erase_if(clusters, [](const auto& c) { return c.size() < 4; });
    }
    const bool exact = s.frequency > 0;
    const float omega2 = exact ? s.frequency * s.frequency : constraints::shape_matching_omega2(s.stiffness);
    append_clusters(sm, clusters, b, first, masses, omega2, exact, s.damping_ratio, s.plastic, s.free_plastic, world_particles);
    if (s.coarse_size > 0 && s.fitted) {
        const auto coarse = constraints::fitted_clusters(b.cage.positions, b.cage.links, s.coarse_size);
        const float w = s.coarse_frequency > 0 ? s.coarse_frequency : s.frequency;
        append_clusters(sm_coarse, coarse, b, first, masses, w * w, true, s.damping_ratio, {}, false, world_particles);
    }
    plastic_rest.resize(world_particles);
    for (std::uint32_t i = 0; i < n; ++i) plastic_rest[first + i] = b.cage.positions[i];
    index_members();
}

namespace {

template <class T>
void erase_range(std::vector<T>& v, std::size_t from, std::size_t to, std::size_t expected_size) {
    if (v.size() == expected_size) v.erase(v.begin() + std::ptrdiff_t(from), v.begin() + std::ptrdiff_t(to));
}

// Takes the clusters holding particles [first, first + count) out of `s` (one body's: they are
// contiguous, since bodies append theirs) and moves later particle indices down by count.
void remove_clusters(constraints::ShapeMatchArrays& s, std::uint32_t first, std::uint32_t count, std::size_t world_particles) {
    const auto inside = [&](std::uint32_t i) { return i >= first && i < first + count; };
    const std::size_t clusters = s.clusters(), members = s.member.size(), entries = s.particle.size();
    std::size_t c0 = clusters, c1 = clusters;
    for (std::size_t c = 0; c < clusters; ++c)
        if (s.begin[c] < s.begin[c + 1] && inside(s.member[s.begin[c]])) {
            if (c0 == clusters) c0 = c;
            c1 = c + 1;
        }
    if (c0 < clusters) {
        const std::uint32_t m0 = s.begin[c0], m1 = s.begin[c1];
        erase_range(s.member, m0, m1, members);
        erase_range(s.weight, m0, m1, members), erase_range(s.share, m0, m1, members);
        erase_range(s.q0, m0, m1, members), erase_range(s.q, m0, m1, members);
        erase_range(s.rest_centre, c0, c1, clusters), erase_range(s.rot, c0, c1, clusters);
        erase_range(s.aqq_inv, c0, c1, clusters), erase_range(s.sp, c0, c1, clusters);
        erase_range(s.yield, c0, c1, clusters), erase_range(s.max_plastic, c0, c1, clusters);
        erase_range(s.creep_rate, c0, c1, clusters), erase_range(s.free_flow, c0, c1, clusters);
        s.begin.erase(s.begin.begin() + std::ptrdiff_t(c0) + 1, s.begin.begin() + std::ptrdiff_t(c1) + 1);
        for (std::size_t c = c0 + 1; c < s.begin.size(); ++c) s.begin[c] -= m1 - m0;
    }
    std::size_t e0 = entries, e1 = entries;
    for (std::size_t k = 0; k < entries; ++k)
        if (inside(s.particle[k])) {
            if (e0 == entries) e0 = k;
            e1 = k + 1;
        }
    if (e0 < entries) {
        erase_range(s.particle, e0, e1, entries), erase_range(s.omega2, e0, e1, entries);
        erase_range(s.exact, e0, e1, entries), erase_range(s.damping, e0, e1, entries);
        erase_range(s.offset, e0, e1, entries), erase_range(s.damping_z, e0, e1, entries);
    }
    for (auto& i : s.member)
        if (i >= first + count) i -= count;
    for (auto& i : s.particle)
        if (i >= first + count) i -= count;
    constraints::index_shape_matching(s, world_particles);
}

}  // namespace

void MaterialState::remove_body(std::size_t body, std::uint32_t first, std::uint32_t count, std::size_t world_particles) {
    // Tets: the body's go; rebuild_tets lays the rest out again with their plastic state.
    const bool had_tets = !bodies[body].tets.empty();
    bodies[body] = BodyTets{};
    for (std::size_t b = body + 1; b < bodies.size(); ++b) bodies[b].first -= count;
    if (had_tets || tets.size() > 0) rebuild_tets();
    if (sm.clusters() == 0 && sm_coarse.clusters() == 0 && plastic_rest.empty()) return;
    remove_clusters(sm, first, count, world_particles);
    remove_clusters(sm_coarse, first, count, world_particles);
    if (plastic_rest.size() >= std::size_t(first) + count)  // it covers the bodies up to the last clustered one
        plastic_rest.erase(plastic_rest.begin() + first, plastic_rest.begin() + first + count);
    index_members();
}

// Clusters of one body into `out`: each member weighs its mass over its cluster count there, so
// the average of the goals conserves momentum.
void MaterialState::append_clusters(constraints::ShapeMatchArrays& out, const std::vector<std::vector<std::uint32_t>>& clusters,
                                    const BodySettings& b, std::uint32_t first, const std::vector<float>& masses, float omega2,
                                    bool exact, float damping, const LinkPlasticity& plastic, bool free_flow,
                                    std::size_t world_particles) {
    const std::size_t n = b.cage.positions.size();
    std::vector<std::uint32_t> count(n, 0);
    for (const auto& c : clusters)
        for (auto i : c) ++count[i];
    const float inf = std::numeric_limits<float>::infinity();
    for (const auto& c : clusters) {
        double sw = 0, sx = 0, sy = 0, sz = 0;
        for (auto i : c) {
            const double w = double(masses[i]) / count[i];
            const Vec3 p = b.cage.positions[i];
            sw += w, sx += w * p.x, sy += w * p.y, sz += w * p.z;
        }
        const Vec3 centre{float(sx / sw), float(sy / sw), float(sz / sw)};
        for (auto i : c) {
            out.member.push_back(first + i);
            out.weight.push_back(masses[i] / float(count[i]));
            out.share.push_back(1.0f / float(count[i]));
            out.q0.push_back(b.cage.positions[i] - centre);
            out.q.push_back(out.q0.back());
        }
        out.begin.push_back(std::uint32_t(out.member.size()));
        out.rest_centre.push_back(centre);
        out.rot.push_back({});
        out.aqq_inv.push_back(Mat3::zero());
        out.sp.push_back(Mat3::zero());
        out.yield.push_back(plastic.enabled ? plastic.yield : inf);
        out.max_plastic.push_back(plastic.max);
        out.creep_rate.push_back(plastic.creep);
        out.free_flow.push_back(free_flow);
        constraints::shape_matching_rest(out, out.clusters() - 1);
    }
    for (std::uint32_t i = 0; i < n; ++i)
        if (count[i] > 0) {
            out.particle.push_back(first + i), out.omega2.push_back(omega2), out.exact.push_back(exact);
            out.damping.push_back(exact ? damping : 0.0f), out.offset.push_back({0, 0, 0});
        }
    out.damping_z.resize(out.damping.size()), out.damping_h = -1;
    constraints::index_shape_matching(out, world_particles);
}

// Which member slots hold each particle, in both levels, and each fine slot's cluster: the map
// the coarse level's rest shape follows the fine level's plastic flow through.
void MaterialState::index_members() {
    const std::size_t np = plastic_rest.size();
    auto csr = [np](const constraints::ShapeMatchArrays& a, std::vector<std::uint32_t>& begin, std::vector<std::uint32_t>& slots) {
        begin.assign(np + 1, 0);
        for (std::uint32_t i : a.member) ++begin[i + 1];
        for (std::size_t i = 0; i < np; ++i) begin[i + 1] += begin[i];
        slots.resize(a.member.size());
        std::vector<std::uint32_t> fill(begin.begin(), begin.end() - 1);
        for (std::uint32_t k = 0; k < a.member.size(); ++k) slots[fill[a.member[k]]++] = k;
    };
    csr(sm, fine_begin, fine_slots);
    csr(sm_coarse, coarse_begin, coarse_slots);
    slot_cluster.resize(sm.member.size());
    for (std::uint32_t c = 0; c < sm.clusters(); ++c)
        for (std::uint32_t k = sm.begin[c]; k < sm.begin[c + 1]; ++k) slot_cluster[k] = c;
    coarse_slot_cluster.resize(sm_coarse.member.size());
    for (std::uint32_t c = 0; c < sm_coarse.clusters(); ++c)
        for (std::uint32_t k = sm_coarse.begin[c]; k < sm_coarse.begin[c + 1]; ++k) coarse_slot_cluster[k] = c;
    flowed.reserve(sm.clusters());
    moved.assign(np, 0);
    moved_list.reserve(np);
    dirty.assign(sm_coarse.clusters(), 0);
    dirty_list.reserve(sm_coarse.clusters());
}

// After fine clusters flowed: each of their particles' plastic rest position (the average over
// its fine clusters of rest centre + rest offset; the rest position itself until one flows), and
// the coarse clusters holding those particles take it as their rest shape.
void MaterialState::follow_plastic_flow() {
    if (sm_coarse.clusters() == 0 || flowed.empty()) return;
    moved_list.clear();
    for (std::uint32_t c : flowed)
        for (std::uint32_t k = sm.begin[c]; k < sm.begin[c + 1]; ++k)
            if (!moved[sm.member[k]]) moved[sm.member[k]] = 1, moved_list.push_back(sm.member[k]);
    dirty_list.clear();
    for (std::uint32_t i : moved_list) {
        moved[i] = 0;
        Vec3 p{0, 0, 0};
        for (std::uint32_t e = fine_begin[i]; e < fine_begin[i + 1]; ++e) {
            const std::uint32_t k = fine_slots[e];
            p = p + sm.share[k] * (sm.rest_centre[slot_cluster[k]] + sm.q[k]);
        }
        plastic_rest[i] = p;
        for (std::uint32_t e = coarse_begin[i]; e < coarse_begin[i + 1]; ++e) {
            const std::uint32_t c = coarse_slot_cluster[coarse_slots[e]];
            if (!dirty[c]) dirty[c] = 1, dirty_list.push_back(c);
        }
    }
    for (std::uint32_t c : dirty_list) {
        dirty[c] = 0;
        double sw = 0, sx = 0, sy = 0, sz = 0;
        auto rest_of = [&](std::uint32_t k) { return plastic_rest[sm_coarse.member[k]]; };
        for (std::uint32_t k = sm_coarse.begin[c]; k < sm_coarse.begin[c + 1]; ++k) {
            const Vec3 p = rest_of(k);
            const double w = sm_coarse.weight[k];
            sw += w, sx += w * p.x, sy += w * p.y, sz += w * p.z;
        }
        const Vec3 centre{float(sx / sw), float(sy / sw), float(sz / sw)};
        for (std::uint32_t k = sm_coarse.begin[c]; k < sm_coarse.begin[c + 1]; ++k) sm_coarse.q[k] = rest_of(k) - centre;
    }
}

// Lays every body's tets out by colour, volume before Neo-Hookean within a colour, carrying
// the plastic state of tets already laid out. Bodies share no particles, so colour c of one
// body and colour c of another run in the same parallel batch.
void MaterialState::rebuild_tets() {
    struct Rec {
        std::uint16_t colour;
        std::uint8_t neo;
        std::uint32_t body, local;
    };
    std::vector<Rec> recs;
    std::uint32_t colours = 0;
    for (std::uint32_t bi = 0; bi < bodies.size(); ++bi)
        for (std::uint32_t k = 0; k < bodies[bi].tets.size(); ++k) {
            const std::uint16_t c = bodies[bi].colours[k];
            recs.push_back({c, std::uint8_t(bodies[bi].material.model == TetMaterial::Model::neo_hookean), bi, k});
            colours = std::max<std::uint32_t>(colours, c + 1u);
        }
    std::stable_sort(recs.begin(), recs.end(), [](const Rec& a, const Rec& b) {
        return a.colour != b.colour ? a.colour < b.colour : a.neo < b.neo;
    });
    const constraints::TetArrays old = std::move(tets);
    const constraints::TetPlasticArrays old_plastic = std::move(tet_plastic);
    std::vector<std::uint32_t> old_plastic_of(old.size(), UINT32_MAX);
    for (std::uint32_t e = 0; e < old_plastic.size(); ++e) old_plastic_of[old_plastic.tet[e]] = e;
    tets = {};
    tet_plastic = {};
    tets.resize(recs.size());
    colour_begin.assign(colours + 1, 0);
    colour_split.assign(colours, 0);
    for (std::uint32_t k = 0; k < recs.size(); ++k) {
        BodyTets& b = bodies[recs[k].body];
        const std::uint32_t local = recs[k].local;
        const Tet& t = b.tets[local];
        tets.i0[k] = b.first + t[0], tets.i1[k] = b.first + t[1], tets.i2[k] = b.first + t[2], tets.i3[k] = b.first + t[3];
        const std::uint32_t old_slot = local < b.slot.size() ? b.slot[local] : UINT32_MAX;
        const constraints::Mat3d& dm0 = b.dm0[local];
        tets.v0[k] = b.v0[local];
        tets.dm_inv[k] = old_slot != UINT32_MAX ? old.dm_inv[old_slot] : dm0;
        const TetMaterial& m = b.material;
        if (m.model == TetMaterial::Model::volume) {
            tets.alpha[k] = m.compliance;
        } else {
            const auto p = constraints::neo_hookean_params(m.youngs_modulus, m.poisson);
            tets.alpha[k] = float(1 / (p.mu * tets.v0[k]));
            tets.alpha_h[k] = float(1 / (p.lambda_h * tets.v0[k]));
            tets.gamma[k] = float(p.gamma);
            if (m.plastic.enabled) {
                const std::uint32_t e = old_slot != UINT32_MAX ? old_plastic_of[old_slot] : UINT32_MAX;
                tet_plastic.tet.push_back(k);
                tet_plastic.dm0_inv.push_back(dm0);
                tet_plastic.fp.push_back(e != UINT32_MAX ? old_plastic.fp[e] : constraints::Mat3d{1, 0, 0, 0, 1, 0, 0, 0, 1});
                tet_plastic.yield.push_back(m.plastic.yield);
                tet_plastic.max_plastic.push_back(m.plastic.max);
                tet_plastic.creep_rate.push_back(m.plastic.creep);
                tet_plastic.creep_keep.push_back(0);
            }
        }
        colour_begin[recs[k].colour + 1u] = k + 1;
        if (!recs[k].neo) colour_split[recs[k].colour] = k + 1;
    }
    for (std::size_t c = 1; c < colour_begin.size(); ++c) colour_begin[c] = std::max(colour_begin[c], colour_begin[c - 1]);
    for (std::size_t c = 0; c < colour_split.size(); ++c) colour_split[c] = std::max(colour_split[c], colour_begin[c]);
    for (auto& b : bodies) b.slot.assign(b.tets.size(), UINT32_MAX);
    for (std::uint32_t k = 0; k < recs.size(); ++k) bodies[recs[k].body].slot[recs[k].local] = k;
    colour_order.resize(colours);
    creep_h = -1;
}

void MaterialState::begin_substep(std::uint64_t seed, std::uint64_t substep, bool symmetric, bool with_lambda, int iterations) {
    passes = iterations;
    pass = 0;
    if (tets.size() > 0 && (!symmetric || substep == 0 || colour_order_fixed != colour_order.size())) {
        std::iota(colour_order.begin(), colour_order.end(), 0u);
        // A stream of its own (the constant), so the tet order is not the link order's twin.
        std::uint64_t rng = seed ^ 0x7e7a0c01u ^ (symmetric ? 0 : substep * 0xd1b54a32d192ed03ull);
        for (std::size_t i = colour_order.size(); i > 1; --i) std::swap(colour_order[i - 1], colour_order[splitmix64(rng) % i]);
        colour_order_fixed = symmetric ? colour_order.size() : SIZE_MAX;
    }
    if (with_lambda) {
        std::fill(tets.lambda.begin(), tets.lambda.end(), 0.0f);
        std::fill(tets.lambda_h.begin(), tets.lambda_h.end(), 0.0f);
    }
}

void MaterialState::project(P4* x, TaskExecutor& exec, float h, bool with_lambda, bool backward) {
    const double inv_h2 = 1.0 / (double(h) * double(h));
    auto sweep = [&](std::uint32_t c) {
        const std::size_t b = colour_begin[c], s = colour_split[c], e = colour_begin[c + 1];
        if (s > b)
            exec.parallel_for(s - b, kTetGrain, [&](std::size_t lb, std::size_t le) {
                constraints::project_tet_volume(x, tets, inv_h2, b + lb, b + le, with_lambda);
            });
        if (e > s)
            exec.parallel_for(e - s, kTetGrain, [&](std::size_t lb, std::size_t le) {
                constraints::project_tet_neo_hookean(x, tets, inv_h2, s + lb, s + le, with_lambda);
            });
    };
    if (backward)
        for (auto c = colour_order.rbegin(); c != colour_order.rend(); ++c) sweep(*c);
    else
        for (std::uint32_t c : colour_order) sweep(c);
    if (!backward && sm.clusters() > 0) constraints::project_shape_matching(x, sm, h, passes, pass == 0, &exec);
    if (!backward && sm_coarse.clusters() > 0) constraints::project_shape_matching(x, sm_coarse, h, passes, pass == 0, &exec);
    if (!backward) ++pass;
}

void MaterialState::after_substep(const P4* x, TaskExecutor& exec, float h) {
    if (tet_plastic.size() > 0) {
        if (creep_h != h) {
            for (std::size_t e = 0; e < tet_plastic.size(); ++e)
                tet_plastic.creep_keep[e] = tet_plastic.creep_rate[e] > 0 ? std::exp(-tet_plastic.creep_rate[e] * h) : 0.0f;
            creep_h = h;
        }
        // Each entry writes only its own tet's rest shape: safe in parallel.
        exec.parallel_for(tet_plastic.size(), kTetGrain, [&](std::size_t b, std::size_t e) {
            constraints::project_tet_plasticity(x, tets, tet_plastic, b, e);
        });
    }
    if (sm.clusters() > 0) {
        constraints::shape_matching_plasticity(x, sm, h, &flowed, &exec);
        follow_plastic_flow();
    }
}

std::vector<std::string> MaterialState::warnings(const std::vector<std::string>& names, const std::vector<float>& body_mass,
                                                 float h) const {
    std::vector<std::string> out;
    for (std::size_t bi = 0; bi < bodies.size() && bi < names.size(); ++bi) {
        const BodyTets& b = bodies[bi];
        if (b.material.model != TetMaterial::Model::neo_hookean || b.tets.empty()) continue;
        double volume = 0;
        for (double v : b.v0) volume += v;
        // Shortest edge from the rest volumes: s^3 / 6 for a lattice corner tet, the smallest.
        const double smallest = *std::min_element(b.v0.begin(), b.v0.end());
        const double s = std::cbrt(6 * smallest);
        const double rho = double(body_mass[bi]) / volume;
        const double mu = constraints::neo_hookean_params(b.material.youngs_modulus, b.material.poisson).mu;
        const double ratio = mu * double(h) * h / (rho * s * s);
        if (ratio <= 0.2) continue;
        char line[320];
        std::snprintf(line, sizeof line,
                      "body '%s': Neo-Hookean stability ratio mu h^2 / (rho s^2) = %.3g at substep h = %.3g s (s = %.3g m, "
                      "rho = %.3g kg/m^3); above about 0.2-0.4 the tets may invert and blow up: use h <= %.3g s",
                      names[bi].c_str(), ratio, double(h), s, rho, s * std::sqrt(0.2 * rho / mu));
        out.emplace_back(line);
    }
    return out;
}

}  // namespace pbdeform
