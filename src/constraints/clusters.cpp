#include "constraints/clusters.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <set>
#include <unordered_map>

namespace pbdeform::constraints {

std::vector<std::vector<std::uint32_t>> fitted_clusters(std::span<const Vec3> x, std::span<const Link> links, float size) {
    const std::size_t n = x.size();
    std::vector<std::vector<std::uint32_t>> out;
    if (n == 0 || !(size > 0)) return out;
    // Links as adjacency lists (compressed rows).
    std::vector<std::uint32_t> begin(n + 1, 0), adj;
    for (const Link& l : links)
        if (l[0] < n && l[1] < n) ++begin[l[0] + 1], ++begin[l[1] + 1];
    for (std::size_t i = 0; i < n; ++i) begin[i + 1] += begin[i];
    adj.resize(begin[n]);
    {
        std::vector<std::uint32_t> fill(begin.begin(), begin.end() - 1);
        for (const Link& l : links)
            if (l[0] < n && l[1] < n) adj[fill[l[0]]++] = l[1], adj[fill[l[1]]++] = l[0];
    }
    Vec3 lo = x[0];
    for (Vec3 p : x) lo = vmin(lo, p);
    // Cube keys; the small shift keeps lattice points that sit on cube faces on one side.
    auto cube_of = [&](Vec3 p) {
        std::array<std::int64_t, 3> k{};
        for (int a = 0; a < 3; ++a) k[std::size_t(a)] = std::int64_t(std::floor((double(p[a]) - lo[a]) / size + 1e-4));
        return k;
    };
    std::map<std::array<std::int64_t, 3>, std::vector<std::uint32_t>> cubes;
    for (std::uint32_t i = 0; i < n; ++i) cubes[cube_of(x[i])].push_back(i);

    const double reach = 0.625 * size;
    auto within = [&](std::uint32_t c, std::uint32_t j) {
        for (int a = 0; a < 3; ++a)
            if (std::fabs(double(x[j][a]) - x[c][a]) > reach * (1 + 1e-4)) return false;
        return true;
    };
    std::vector<int> mark(n, -1);  // scratch: last cluster (or piece) that visited
    int stamp = 0;
    std::vector<std::uint32_t> stack;
    auto grow = [&](std::uint32_t centre) {
        std::vector<std::uint32_t> members;
        ++stamp;
        if (links.empty()) {
            for (std::uint32_t j = 0; j < n; ++j)
                if (within(centre, j)) members.push_back(j);
            return members;
        }
        stack.assign(1, centre);
        mark[centre] = stamp;
        while (!stack.empty()) {
            const std::uint32_t i = stack.back();
            stack.pop_back();
            members.push_back(i);
            for (std::uint32_t e = begin[i]; e < begin[i + 1]; ++e) {
                const std::uint32_t j = adj[e];
                if (mark[j] != stamp && within(centre, j)) mark[j] = stamp, stack.push_back(j);
            }
        }
        std::sort(members.begin(), members.end());
        return members;
    };

    std::set<std::vector<std::uint32_t>> seen;
    std::vector<std::uint32_t> piece_of(n, UINT32_MAX);
    for (auto& [key, in_cube] : cubes) {
        Vec3 mid;
        for (int a = 0; a < 3; ++a) mid[a] = float(lo[a] + (double(key[std::size_t(a)]) + 0.5) * size);
        std::set<std::uint32_t> here(in_cube.begin(), in_cube.end());
        for (std::uint32_t start : in_cube) {
            if (piece_of[start] != UINT32_MAX) continue;
            // The connected piece of this cube's particles holding `start`.
            std::uint32_t centre = start;
            float best = length(x[start] - mid);
            stack.assign(1, start);
            piece_of[start] = start;
            while (!stack.empty()) {
                const std::uint32_t i = stack.back();
                stack.pop_back();
                if (const float d = length(x[i] - mid); d < best || (d == best && i < centre)) best = d, centre = i;
                for (std::uint32_t e = begin[i]; e < begin[i + 1]; ++e) {
                    const std::uint32_t j = adj[e];
                    if (piece_of[j] == UINT32_MAX && here.count(j)) piece_of[j] = start, stack.push_back(j);
                }
            }
            std::vector<std::uint32_t> members = grow(centre);
            if (members.size() >= 4 && seen.insert(members).second) out.push_back(std::move(members));
        }
    }
    // Particles no cluster holds join a cluster of a linked particle, repeatedly (a chain of
    // stragglers joins one by one).
    std::vector<std::int64_t> cluster_of(n, -1);
    for (std::size_t c = 0; c < out.size(); ++c)
        for (std::uint32_t i : out[c]) cluster_of[i] = std::int64_t(c);
    for (bool changed = true; changed;) {
        changed = false;
        for (std::uint32_t i = 0; i < n; ++i) {
            if (cluster_of[i] >= 0) continue;
            for (std::uint32_t e = begin[i]; e < begin[i + 1]; ++e)
                if (const std::int64_t c = cluster_of[adj[e]]; c >= 0 && cluster_of[adj[e]] >= 0) {
                    out[std::size_t(c)].push_back(i);
                    cluster_of[i] = c;
                    changed = true;
                    break;
                }
        }
    }
    for (auto& c : out) std::sort(c.begin(), c.end());
    return out;
}

}  // namespace pbdeform::constraints
