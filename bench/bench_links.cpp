// The link kernel alone: one Gauss-Seidel sweep of cube-N's 26-neighbour links, colour by
// colour, in the World's layout (links sorted by colour), per instruction-set path, with the
// passes into and out of the link frame (constraints/links.h). The gap
// to bench_peers' whole-step figure is what contacts, prediction and velocities cost.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <numeric>
#include <vector>

#include "constraints/links.h"
#include "pbdeform/cage.h"

using namespace pbdeform;
using constraints::LinkKernel;

namespace {

struct Sweep {
    std::vector<P4> x;
    constraints::LinkArrays links;
    std::vector<std::uint32_t> colour_begin;
    std::vector<constraints::LinkSpan> spans;  // per colour, with its run blocks' heads as the World has them
    std::vector<constraints::RunHead> heads;
};

Sweep make_sweep(int n) {
    const float side = 0.1f * float(n - 1);
    const Cage c = cage::lattice({0, 0, 0}, {side, side, side}, 0.1f, 26);
    Sweep s;
    for (const Vec3& p : c.positions) {
        P4 q{};
        set_xyz(q, p * 1.01f);  // slightly stretched: every link does work
        q.w = 1000;
        s.x.push_back(q);
    }
    std::vector<std::uint32_t> order(c.links.size());
    std::iota(order.begin(), order.end(), 0u);
    std::stable_sort(order.begin(), order.end(), [&](auto a, auto b) { return c.link_colours[a] < c.link_colours[b]; });
    // Within each colour, whole row blocks first, then blocks of 7, as the World lays links
    // out in a domain (here the whole cube, swept by one thread).
    {
        std::vector<std::uint32_t> ea(order.size()), eb(order.size()), run, by_colour = order;
        for (std::size_t i = 0; i < order.size(); ++i) ea[i] = c.links[order[i]][0], eb[i] = c.links[order[i]][1];
        for (std::size_t cb = 0; cb < order.size();) {
            std::size_t ce = cb;
            while (ce < order.size() && c.link_colours[by_colour[ce]] == c.link_colours[by_colour[cb]]) ++ce;
            constraints::runs_first(ea.data(), eb.data(), cb, ce, run, 0, std::uint32_t(c.positions.size()));
            for (std::size_t k = cb; k < ce; ++k) order[k] = by_colour[cb + run[k - cb]];
            cb = ce;
        }
    }
    s.links.resize(order.size());
    s.colour_begin.assign(std::size_t(*std::max_element(c.link_colours.begin(), c.link_colours.end())) + 2, 0);
    for (std::size_t i = 0; i < order.size(); ++i) {
        const Link& l = c.links[order[i]];
        s.links.a[i] = l[0], s.links.b[i] = l[1];
        s.links.rest[i] = length(c.positions[l[0]] - c.positions[l[1]]);
        s.links.compliance[i] = 1e-5f;
        s.colour_begin[c.link_colours[order[i]] + 1u] = std::uint32_t(i + 1);
    }
    for (std::size_t i = 1; i < s.colour_begin.size(); ++i)
        s.colour_begin[i] = std::max(s.colour_begin[i], s.colour_begin[i - 1]);
    for (std::size_t col = 0; col + 1 < s.colour_begin.size(); ++col)
        s.spans.push_back(constraints::link_span(s.links.a.data(), s.links.b.data(), s.colour_begin[col],
                                                 s.colour_begin[col + 1], 0, std::uint32_t(s.x.size())));
    std::vector<std::size_t> first;
    for (const constraints::LinkSpan& span : s.spans) {
        first.push_back(s.heads.size());
        s.heads.resize(s.heads.size() + constraints::run_blocks(span));
        constraints::run_heads(s.links.a.data(), s.links.b.data(), span, s.heads.data() + first.back());
    }
    for (std::size_t col = 0; col < s.spans.size(); ++col) s.spans[col].heads = s.heads.data() + first[col];
    constraints::prepare_links(s.x.data(), s.links, 3.6e5f);
    return s;
}

void BM_LinkSweep(benchmark::State& state) {
    const auto kernel = LinkKernel(state.range(1));
    if (kernel > constraints::best_link_kernel()) {
        state.SkipWithError("path not supported by this CPU");
        return;
    }
    Sweep s = make_sweep(int(state.range(0)));
    const std::size_t n = s.x.size();
    std::vector<std::uint32_t> body_of(n, 0);
    const std::vector<P4> origin{s.x[n / 2]};
    std::vector<F4> frame(constraints::link_frame_delta_at(n) + n);  // as the World lays it out
    F4 *base = frame.data(), *delta = frame.data() + constraints::link_frame_delta_at(n);
    // A sweep as the World runs it: into the link frame, every colour, back.
    for (auto _ : state) {
        constraints::enter_link_frame(s.x.data(), body_of.data(), origin.data(), base, 0, n, kernel);
        for (const constraints::LinkSpan& span : s.spans) constraints::project_links(base, delta, s.links, 3.6e5f, span, false, kernel);
        constraints::leave_link_frame(s.x.data(), delta, 0, n, kernel);
    }
    benchmark::DoNotOptimize(s.x.data());
    state.counters["ns_per_link"] = benchmark::Counter(double(state.iterations()) * double(s.links.size()) * 1e-9,
                                                       benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

}  // namespace

// Second argument: 0 scalar, 1 AVX2, 2 AVX-512 (constraints::LinkKernel).
BENCHMARK(BM_LinkSweep)->ArgsProduct({{16, 24, 48}, {0, 1, 2}})->Unit(benchmark::kMillisecond);
BENCHMARK_MAIN();
