// Link plasticity's screened scan (constraints::project_plasticity) gives the bits of the
// plain formula applied to every link: the same rest lengths and the same snapped links in
// the same order, on every instruction-set path, round after round as the rest lengths move.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <numeric>
#include <random>
#include <vector>

#include "constraints/links.h"
#include "pbdeform/cage.h"

namespace {

using namespace pbdeform;
using constraints::LinkArrays;
using constraints::LinkKernel;

// The plastic flow as it was written before the scan screened it: every link, every time.
void reference_plasticity(const P4* x, LinkArrays& l, std::vector<std::uint32_t>& broken) {
    for (std::size_t k = 0; k < l.size(); ++k) {
        const P4& p = x[l.a[k]];
        const P4& q = x[l.b[k]];
        const float dx = float(p.x - q.x), dy = float(p.y - q.y), dz = float(p.z - q.z);
        const float len = std::sqrt(dx * dx + dy * dy + dz * dz);
        const float rest0 = l.rest0[k];
        if (len - rest0 > l.break_at[k] * rest0) {
            broken.push_back(std::uint32_t(k));
            continue;
        }
        const float d = l.rest[k];
        const float strain = (len - d) / d;
        const float y = l.yield[k];
        if (!(std::fabs(strain) > y)) continue;
        const float target = len / (1 + (strain > 0 ? y : -y));
        float next = target + (d - target) * l.creep_keep[k];
        const float lo = rest0 * (1 - l.max_plastic[k]), hi = rest0 * (1 + l.max_plastic[k]);
        l.rest[k] = std::clamp(next, lo, hi);
    }
}

struct ScanCase {
    std::vector<P4> x;
    LinkArrays links;
    std::vector<constraints::LinkSpan> spans;
    std::vector<std::vector<constraints::RunHead>> heads;
};

// A lattice with rows of 16 particles (so its rows end in blocks of 7), its links sorted by
// colour and laid out as the World lays them out (runs_first, spans with run heads), far from
// the origin; elastic, plastic (instant and creeping), breakable and both kinds of link mixed.
ScanCase scan_case() {
    const Cage c = cage::lattice({0, 0, 0}, {1.5f, 0.3f, 0.4f}, 0.1f, 26);
    ScanCase s;
    for (const Vec3& p : c.positions) {
        P4 q{};
        set_xyz(q, p);
        q.x += 40, q.y -= 7;
        q.w = 1000;
        s.x.push_back(q);
    }
    const std::size_t n = s.x.size();
    std::vector<std::uint32_t> order(c.links.size());
    std::iota(order.begin(), order.end(), 0u);
    std::stable_sort(order.begin(), order.end(), [&](auto a, auto b) { return c.link_colours[a] < c.link_colours[b]; });
    LinkArrays& l = s.links;
    l.resize(order.size());
    std::vector<std::uint32_t> colour_begin(std::size_t(*std::max_element(c.link_colours.begin(), c.link_colours.end())) + 2, 0);
    for (std::size_t i = 0; i < order.size(); ++i) {
        l.a[i] = c.links[order[i]][0], l.b[i] = c.links[order[i]][1];
        colour_begin[c.link_colours[order[i]] + 1u] = std::uint32_t(i + 1);
    }
    for (std::size_t i = 1; i < colour_begin.size(); ++i) colour_begin[i] = std::max(colour_begin[i], colour_begin[i - 1]);
    std::vector<std::uint32_t> sorted;
    for (std::size_t ci = 0; ci + 1 < colour_begin.size(); ++ci) {
        const std::size_t cb = colour_begin[ci], ce = colour_begin[ci + 1];
        constraints::runs_first(l.a.data(), l.b.data(), cb, ce, sorted, 0, std::uint32_t(n));
        const std::vector<std::uint32_t> a = l.a, b = l.b;
        for (std::size_t j = 0; j < sorted.size(); ++j) l.a[cb + j] = a[cb + sorted[j]], l.b[cb + j] = b[cb + sorted[j]];
        s.spans.push_back(constraints::link_span(l.a.data(), l.b.data(), cb, ce, 0, std::uint32_t(n)));
    }
    for (constraints::LinkSpan& span : s.spans) {
        s.heads.emplace_back(constraints::run_blocks(span));
        constraints::run_heads(l.a.data(), l.b.data(), span, s.heads.back().data());
        span.heads = s.heads.back().data();
    }
    const float inf = std::numeric_limits<float>::infinity();
    std::mt19937 rng(11);
    std::uniform_real_distribution<float> unit(0, 1);
    for (std::size_t k = 0; k < l.size(); ++k) {
        l.rest0[k] = length(diff(s.x[l.a[k]], s.x[l.b[k]]));
        l.rest[k] = l.rest0[k];
        l.compliance[k] = 1e-6f;
        const int kind = int(k % 5);  // elastic, plastic, creeping, breakable, plastic and breakable
        l.yield[k] = kind == 0 || kind == 3 ? inf : 0.005f + 0.03f * unit(rng);
        l.creep_keep[k] = kind == 2 ? 0.7f : 0.0f;
        l.max_plastic[k] = kind == 0 || kind == 3 ? 0.0f : 0.2f;
        l.break_at[k] = kind >= 3 ? 0.04f + 0.05f * unit(rng) : inf;
    }
    constraints::prepare_links(s.x.data(), l, 3.6e5f);
    return s;
}

TEST(PlasticScan, GivesTheFormulasBitsOnEveryPath) {
    const ScanCase start = scan_case();
    const std::size_t n = start.x.size();
    const std::vector<std::uint32_t> body_of(n, 0);
    const std::vector<P4> origin{start.x[n / 2]};
    const LinkKernel best = constraints::best_link_kernel();
    std::vector<LinkKernel> kernels{LinkKernel::scalar};
    if (best == LinkKernel::avx512) kernels.push_back(LinkKernel::avx512);
    // Paths: the formula on every link; the range scan; the span scan on each kernel.
    std::vector<LinkArrays> links(kernels.size() + 2, start.links);
    std::vector<P4> x = start.x;
    std::mt19937 rng(5);
    std::normal_distribution<float> bend(0, 1);
    std::size_t flowed = 0, snapped = 0;
    for (int round = 0; round < 12; ++round) {
        // Stretch, squash and shear the lattice more each round, with noise: some links pass
        // their yield or break strain, some come back inside, most stay calm.
        const float amount = 0.008f * float(round);
        for (std::size_t i = 0; i < n; ++i) {
            const double u = start.x[i].x - 40, v = start.x[i].y + 7;
            x[i].x = start.x[i].x + double(amount) * (u * 0.8 + v) + 3e-4 * double(bend(rng));
            x[i].y = start.x[i].y - double(amount) * 0.5 * v + 3e-4 * double(bend(rng));
            x[i].z = start.x[i].z + 3e-4 * double(bend(rng));
        }
        std::vector<std::vector<std::uint32_t>> broken(links.size());
        const std::vector<float> before = links[0].rest;
        reference_plasticity(x.data(), links[0], broken[0]);
        constraints::project_plasticity(x.data(), links[1], 0, links[1].size(), broken[1]);
        std::vector<F4> frame(n);
        for (std::size_t p = 0; p < kernels.size(); ++p) {
            const float slack = constraints::enter_plastic_frame(x.data(), body_of.data(), origin.data(), frame.data(), 0, n, kernels[p]);
            for (const constraints::LinkSpan& span : start.spans)
                constraints::project_plasticity(x.data(), frame.data(), slack, links[p + 2], span, broken[p + 2], kernels[p]);
        }
        for (std::size_t p = 1; p < links.size(); ++p) {
            EXPECT_EQ(std::memcmp(links[p].rest.data(), links[0].rest.data(), links[0].size() * sizeof(float)), 0)
                << "round " << round << " path " << p;
            EXPECT_EQ(broken[p], broken[0]) << "round " << round << " path " << p;
        }
        for (std::size_t k = 0; k < before.size(); ++k) flowed += before[k] != links[0].rest[k];
        snapped += broken[0].size();
    }
    // The rounds exercised flow and breaking (the comparison is not of untouched links).
    EXPECT_GT(flowed, start.links.size() / 4);
    EXPECT_GT(snapped, 50u);
}

// Lengths right at the calm bounds: a hair inside and outside each link's yield and break
// lengths, where a screen too tight would skip a link the formula changes.
TEST(PlasticScan, LengthsAtTheYieldAndBreakBoundsTakeTheFormula) {
    const ScanCase start = scan_case();
    const std::size_t n = start.x.size();
    const std::vector<std::uint32_t> body_of(n, 0);
    const std::vector<P4> origin{start.x[n / 2]};
    for (const float side : {-1.0f, 1.0f})
        for (const float nudge : {-3e-7f, -1e-7f, 0.0f, 1e-7f, 3e-7f}) {
            LinkArrays ref = start.links, scan = start.links;
            // Every link stretched along itself to its own bound, its b end moved.
            std::vector<P4> x = start.x;
            std::vector<std::uint32_t> moved(n, 0);
            for (std::size_t k = 0; k < ref.size(); ++k) {
                if (moved[ref.a[k]] || moved[ref.b[k]]) continue;
                const float d = ref.rest[k];
                const float strain = std::isinf(ref.yield[k]) ? ref.break_at[k] : side > 0 ? std::min(ref.yield[k], ref.break_at[k])
                                                                                        : -ref.yield[k];
                if (std::isinf(strain)) continue;
                const double want = double(d) * (1 + double(strain) + double(nudge));
                const P4& p = x[ref.a[k]];
                P4& q = x[ref.b[k]];
                const double dx = q.x - p.x, dy = q.y - p.y, dz = q.z - p.z, len = std::sqrt(dx * dx + dy * dy + dz * dz);
                q.x = p.x + dx * want / len, q.y = p.y + dy * want / len, q.z = p.z + dz * want / len;
                moved[ref.a[k]] = moved[ref.b[k]] = 1;
            }
            std::vector<std::uint32_t> broken_ref, broken_scan;
            reference_plasticity(x.data(), ref, broken_ref);
            std::vector<F4> frame(n);
            const float slack = constraints::enter_plastic_frame(x.data(), body_of.data(), origin.data(), frame.data(), 0, n);
            for (const constraints::LinkSpan& span : start.spans)
                constraints::project_plasticity(x.data(), frame.data(), slack, scan, span, broken_scan);
            EXPECT_EQ(std::memcmp(scan.rest.data(), ref.rest.data(), ref.size() * sizeof(float)), 0) << side << " " << nudge;
            EXPECT_EQ(broken_scan, broken_ref) << side << " " << nudge;
        }
}

}  // namespace
