#include "collision/particle_pairs.h"

#include <algorithm>
#include <cmath>

namespace pbdeform::collision {

namespace {

std::uint32_t hash_cell(std::int64_t i, std::int64_t j, std::int64_t k, std::uint32_t buckets) {
    const auto h = std::uint64_t(i) * 73856093ull ^ std::uint64_t(j) * 19349663ull ^ std::uint64_t(k) * 83492791ull;
    return std::uint32_t(h % buckets);
}

bool linked(const PairFilter& f, std::uint32_t a, std::uint32_t b) {
    const std::uint32_t* lo = f.adj + f.adj_begin[a];
    const std::uint32_t* hi = f.adj + f.adj_begin[a + 1];
    return std::binary_search(lo, hi, b);
}

}  // namespace

void ParticlePairs::find(const P4* x, const float* radius, std::size_t count, const PairFilter& f, float margin) {
    a_.clear(), b_.clear();
    if (count < 2) return;
    float max_r = 0;
    for (std::size_t i = 0; i < count; ++i) max_r = std::max(max_r, radius[i]);
    if (!(max_r > 0)) return;
    // Cells as wide as the largest contact distance: a pair's partners lie in the 27 cells
    // around each other.
    const float cell = 2 * max_r + margin;
    const float inv = 1 / cell;
    const auto buckets = std::uint32_t(std::max<std::size_t>(2 * count, 64));
    bucket_start_.assign(std::size_t(buckets) + 1, 0);
    items_.resize(count);
    cell_of_.resize(count);
    // Clamped: a particle flung past 1e18 cells away made the conversion undefined.
    auto cell_index = [&](double c) {
        const double q = std::floor(c * double(inv));
        return q < 4e18 ? (q > -4e18 ? std::int64_t(q) : std::int64_t(-4e18)) : std::int64_t(4e18);  // NaN: +4e18
    };
    // Counting sort of the particles into buckets, in index order (deterministic).
    for (std::size_t i = 0; i < count; ++i) {
        if (!f.collide[f.body[i]] || (f.near && !f.near[f.body[i]])) {
            cell_of_[i] = UINT32_MAX;
            continue;
        }
        cell_of_[i] = hash_cell(cell_index(x[i].x), cell_index(x[i].y), cell_index(x[i].z), buckets);
        ++bucket_start_[cell_of_[i] + 1];
    }
    for (std::uint32_t bkt = 0; bkt < buckets; ++bkt) bucket_start_[bkt + 1] += bucket_start_[bkt];
    std::vector<std::uint32_t>& fill = a_;  // reused as the fill cursor, cleared below
    fill.assign(bucket_start_.begin(), bucket_start_.end() - 1);
    for (std::size_t i = 0; i < count; ++i)
        if (cell_of_[i] != UINT32_MAX) items_[fill[cell_of_[i]]++] = std::uint32_t(i);
    a_.clear();

    std::uint32_t seen[27];
    for (std::size_t i = 0; i < count; ++i) {
        if (cell_of_[i] == UINT32_MAX) continue;
        const std::int64_t ci = cell_index(x[i].x), cj = cell_index(x[i].y), ck = cell_index(x[i].z);
        int nseen = 0;
        std::size_t mine = 0, scanned = 0;  // candidates with i as the lower index; particles looked at
        for (int dz = -1; dz <= 1 && mine < kMaxPairsPerParticle; ++dz)
            for (int dy = -1; dy <= 1 && mine < kMaxPairsPerParticle; ++dy)
                for (int dx = -1; dx <= 1 && mine < kMaxPairsPerParticle; ++dx) {
                    const std::uint32_t bkt = hash_cell(ci + dx, cj + dy, ck + dz, buckets);
                    // Two neighbour cells may hash to one bucket: scan it once.
                    if (std::find(seen, seen + nseen, bkt) != seen + nseen) continue;
                    seen[nseen++] = bkt;
                    // A bucket holds its particles in index order: start past i.
                    const std::uint32_t* first = items_.data() + bucket_start_[bkt];
                    const std::uint32_t* last = items_.data() + bucket_start_[bkt + 1];
                    for (const std::uint32_t* s = std::upper_bound(first, last, std::uint32_t(i));
                         s != last && mine < kMaxPairsPerParticle && scanned < kMaxScannedPerParticle; ++s, ++scanned) {
                        const std::uint32_t j = *s;
                        const std::uint32_t bi = f.body[i], bj = f.body[j];
                        const float reach = radius[i] + radius[j];
                        if (bi == bj) {
                            if (!f.self_collide[bi]) continue;
                            if (length(f.rest[i] - f.rest[j]) < reach * 1.01f) continue;
                            if (linked(f, std::uint32_t(i), j)) continue;
                        }
                        const float dx_ = float(x[i].x - x[j].x), dy_ = float(x[i].y - x[j].y), dz_ = float(x[i].z - x[j].z);
                        const float lim = reach + margin;
                        if (dx_ * dx_ + dy_ * dy_ + dz_ * dz_ < lim * lim) {
                            a_.push_back(std::uint32_t(i));
                            b_.push_back(j);
                            ++mine;
                        }
                    }
                }
    }
}

void ParticlePairs::solve(P4* x, const P4* x_prev, const float* radius, const ParticleMaterial& mat) const {
    for (std::size_t k = 0; k < a_.size(); ++k) {
        P4& p = x[a_[k]];
        P4& q = x[b_[k]];
        const float wsum = p.w + q.w;
        if (wsum == 0) continue;
        Vec3 d = diff(p, q);
        const float len = length(d);
        const float reach = radius[a_[k]] + radius[b_[k]];
        if (!(len < reach) || len < 1e-9f) continue;
        const Vec3 n = d / len;
        const float depth = reach - len;
        Vec3 corr = n * (depth / wsum);
        // Friction on the relative tangential motion of the substep, within mu x depth.
        Vec3 rel = diff(p, x_prev[a_[k]]) - diff(q, x_prev[b_[k]]);
        Vec3 rt = rel - n * dot(n, rel);
        const float rt_len = length(rt);
        const float mu = mix_friction(mat.friction[mat.body[a_[k]]], mat.friction[mat.body[b_[k]]]);
        Vec3 tang{};
        if (rt_len > 0) tang = rt * (std::min(rt_len, mu * depth) / rt_len / wsum);
        add_xyz(p, (corr - tang) * p.w);
        add_xyz(q, (tang - corr) * q.w);
    }
}

}  // namespace pbdeform::collision
