// The fast paths change nothing: the link kernel's instruction-set paths agree bit for bit,
// the one-region parallel sweep gives the serial result on any worker count, and a step
// after the first allocates nothing.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <functional>
#include <limits>
#include <numeric>
#include <random>
#include <thread>
#include <vector>

#include "alloc_counter.h"
#include "collision/contacts.h"
#include "collision/rigid.h"
#include "core/integrate.h"
#include "core/p4_simd.h"
#include "core/schedule.h"
#include "constraints/links.h"
#include "core/world_state.h"
#include "pbdeform/cage.h"
#include "pbdeform/world.h"
#include "test_util.h"

namespace {

// The vector paths this CPU has (each bulk pass is compared with its portable loop on each).
std::vector<pbdeform::simd::Path> vector_paths() {
    using pbdeform::simd::Path;
    std::vector<Path> out;
#ifdef PBDEFORM_P4_SIMD
    for (Path p : {Path::avx2, Path::avx512})
        if (pbdeform::simd::path_for(p) == p) out.push_back(p);
#endif
    return out;
}

// How many particles list(path, out) finds on the portable path, after checking that every
// vector path lists the same ones in the same order (n: room for the list).
template <class List>
std::size_t listed_on_every_path(std::size_t n, List list) {
    std::vector<std::uint32_t> portable(n);
    const std::size_t count = list(pbdeform::simd::Path::portable, portable.data());
    for (pbdeform::simd::Path path : vector_paths()) {
        std::vector<std::uint32_t> found(n);
        EXPECT_EQ(list(path, found.data()), count) << "path " << int(path);
        EXPECT_TRUE(std::equal(found.begin(), found.begin() + std::ptrdiff_t(count), portable.begin())) << int(path);
    }
    return count;
}

using namespace pbdeform;
using constraints::LinkKernel;

// A lattice's links sorted by colour, as the World lays them out, with jittered particles,
// mixed inverse masses (pinned ones included), a zero-length pair, and compliances from
// rigid to soft, so every select in the kernel is taken both ways.
struct KernelCase {
    std::vector<P4> x;
    constraints::LinkArrays links;
    std::vector<std::uint32_t> colour_begin;
};

KernelCase kernel_case(Vec3 size = {0.6f, 0.5f, 0.7f}) {
    const Cage c = cage::lattice({0, 0, 0}, size, 0.1f, 26);
    KernelCase k;
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> jitter(-0.03f, 0.03f), unit(0, 1);
    for (const Vec3& p : c.positions) {
        P4 q{};
        set_xyz(q, p + Vec3{jitter(rng), jitter(rng), jitter(rng)});
        q.x += 5;  // away from the origin, where double and float differ most
        const float u = unit(rng);
        q.w = u < 0.1f ? 0.0f : 1000 * (0.5f + u);
        k.x.push_back(q);
    }
    k.x[1] = k.x[0];  // 0 and 1 are linked: a zero-length pair
    std::vector<std::uint32_t> order(c.links.size());
    std::iota(order.begin(), order.end(), 0u);
    std::stable_sort(order.begin(), order.end(), [&](auto a, auto b) { return c.link_colours[a] < c.link_colours[b]; });
    k.links.resize(order.size());
    const std::uint16_t colours = std::uint16_t(*std::max_element(c.link_colours.begin(), c.link_colours.end()) + 1);
    k.colour_begin.assign(std::size_t(colours) + 1, 0);
    for (std::size_t i = 0; i < order.size(); ++i) {
        const Link& l = c.links[order[i]];
        k.links.a[i] = l[0], k.links.b[i] = l[1];
        k.links.rest[i] = 0.1f * (0.8f + 0.4f * unit(rng));
        k.links.compliance[i] = i % 3 == 0 ? 0.0f : 1e-6f * unit(rng);
        k.links.lambda[i] = 1e-4f * (unit(rng) - 0.5f);
        k.colour_begin[c.link_colours[order[i]] + 1u] = std::uint32_t(i + 1);
    }
    for (std::size_t i = 1; i < k.colour_begin.size(); ++i)
        k.colour_begin[i] = std::max(k.colour_begin[i], k.colour_begin[i - 1]);
    constraints::prepare_links(k.x.data(), k.links, 3.6e5f);
    return k;
}

TEST(LinkKernel, InstructionSetPathsAgreeBitForBit) {
    const KernelCase start = kernel_case();
    const LinkKernel best = constraints::best_link_kernel();
    for (bool with_lambda : {false, true}) {
        std::vector<std::vector<P4>> x;
        std::vector<std::vector<float>> lambda;
        for (LinkKernel kernel : {LinkKernel::scalar, LinkKernel::avx2, LinkKernel::avx512}) {
            if (kernel > best) break;
            KernelCase k = start;
            // Two bodies, so the frame passes meet a block that spans both, and ranges that
            // leave a tail.
            const std::size_t n = k.x.size();
            std::vector<std::uint32_t> body_of(n);
            for (std::size_t i = 0; i < n; ++i) body_of[i] = i < 3 * n / 5 + 3 ? 0 : 1;
            const std::vector<P4> origin{k.x[n / 3], k.x[4 * n / 5]};
            std::vector<F4> base(n), delta(n);
            // Several sweeps, so a difference in one would feed into the next.
            for (int sweep = 0; sweep < 5; ++sweep) {
                constraints::enter_link_frame(k.x.data(), body_of.data(), origin.data(), base.data(), 0, n - 5, kernel);
                constraints::enter_link_frame(k.x.data(), body_of.data(), origin.data(), base.data(), n - 5, n, kernel);
                for (std::size_t c = 0; c + 1 < k.colour_begin.size(); ++c)
                    constraints::project_links(base.data(), delta.data(), k.links, 3.6e5f, k.colour_begin[c],
                                               k.colour_begin[c + 1], with_lambda, kernel);
                constraints::leave_link_frame(k.x.data(), delta.data(), 0, 3, kernel);
                constraints::leave_link_frame(k.x.data(), delta.data(), 3, n, kernel);
                for (const F4& d : delta) ASSERT_TRUE(d.x == 0 && d.y == 0 && d.z == 0 && d.w == 0) << "delta not reset";
            }
            x.push_back(k.x);
            lambda.push_back(k.links.lambda);
        }
        for (std::size_t i = 1; i < x.size(); ++i) {
            EXPECT_EQ(std::memcmp(x[i].data(), x[0].data(), x[0].size() * sizeof(P4)), 0) << "path " << i;
            EXPECT_TRUE(lambda[i] == lambda[0]) << "path " << i;
        }
        // The sweep really moved the particles (the comparison is not of untouched data).
        EXPECT_NE(std::memcmp(x[0].data(), start.x.data(), start.x.size() * sizeof(P4)), 0);
    }
}

// Blocks of 7 (constraints::LinkSpan): a lattice with rows of 16 particles, so its rows of 15
// links end in 7, laid out as the World does (runs_first, then the spans). Every path gives
// the plain sweep's bits, and a block's eighth particles come out of it unchanged: a colour
// sweep leaves every particle that none of its links joins bit for bit as it was.
TEST(LinkKernel, BlocksOfSevenGiveThePlainSweepsBits) {
    KernelCase start = kernel_case({1.5f, 0.3f, 0.4f});
    const std::size_t n = start.x.size();
    ASSERT_EQ(n, 16u * 4u * 5u);
    std::vector<constraints::LinkSpan> spans;
    std::size_t sevens = 0;
    {
        constraints::LinkArrays& l = start.links;
        std::vector<std::uint32_t> order;
        for (std::size_t c = 0; c + 1 < start.colour_begin.size(); ++c) {
            const std::size_t cb = start.colour_begin[c], ce = start.colour_begin[c + 1];
            constraints::runs_first(l.a.data(), l.b.data(), cb, ce, order, 0, std::uint32_t(n));
            const constraints::LinkArrays old = l;
            for (std::size_t j = 0; j < order.size(); ++j) {
                const std::size_t from = cb + order[j], to = cb + j;
                l.a[to] = old.a[from], l.b[to] = old.b[from], l.rest[to] = old.rest[from];
                l.compliance[to] = old.compliance[from], l.lambda[to] = old.lambda[from], l.inv_denom[to] = old.inv_denom[from];
            }
            spans.push_back(constraints::link_span(l.a.data(), l.b.data(), cb, ce, 0, std::uint32_t(n)));
            sevens += spans.back().sevens_end - spans.back().sevens;
        }
    }
    EXPECT_GT(sevens, start.links.size() / 5);  // rows of 15 links: 7 in 15 of those rows' links
    // The same spans with their run blocks' heads (as the World sweeps them).
    std::vector<std::vector<constraints::RunHead>> heads;
    std::vector<constraints::LinkSpan> headed = spans;
    for (constraints::LinkSpan& span : headed) {
        heads.emplace_back(constraints::run_blocks(span));
        constraints::run_heads(start.links.a.data(), start.links.b.data(), span, heads.back().data());
        span.heads = heads.back().data();
    }
    const LinkKernel best = constraints::best_link_kernel();
    for (bool with_lambda : {false, true}) {
        std::vector<std::vector<P4>> x;
        // The plain scalar sweep, then each path over the spans, then over the spans with heads.
        for (int kind = 0; kind < 7; ++kind) {
            const LinkKernel kernel = kind == 0 ? LinkKernel::scalar : LinkKernel((kind - 1) % 3);
            if (kernel > best) continue;
            const std::vector<constraints::LinkSpan>& sweep_spans = kind >= 4 ? headed : spans;
            KernelCase k = start;
            std::vector<std::uint32_t> body_of(n, 0);
            const std::vector<P4> origin{k.x[n / 2]};
            std::vector<F4> base(n), delta(n);
            for (int sweep = 0; sweep < 5; ++sweep) {
                constraints::enter_link_frame(k.x.data(), body_of.data(), origin.data(), base.data(), 0, n, kernel);
                for (const constraints::LinkSpan& span : sweep_spans) {
                    if (kind == 0) {
                        constraints::project_links(base.data(), delta.data(), k.links, 3.6e5f, span.begin, span.end, with_lambda,
                                                   kernel);
                        continue;
                    }
                    // Particles no link of this colour joins must come out as they went in, even
                    // infinite (a zero step times an infinite vector would make NaN there).
                    std::vector<char> joined(n, 0);
                    for (std::size_t j = span.begin; j < span.end; ++j) joined[k.links.a[j]] = joined[k.links.b[j]] = 1;
                    const std::vector<F4> before = delta;
                    const float inf = std::numeric_limits<float>::infinity();
                    const F4 far{inf, -inf, inf, 0};
                    for (std::size_t i = 0; i < n; ++i)
                        if (!joined[i]) delta[i] = far;
                    constraints::project_links(base.data(), delta.data(), k.links, 3.6e5f, span, with_lambda, kernel);
                    for (std::size_t i = 0; i < n; ++i) {
                        if (joined[i]) continue;
                        ASSERT_EQ(std::memcmp(&delta[i], &far, sizeof(F4)), 0) << "particle " << i;
                        delta[i] = before[i];
                    }
                }
                constraints::leave_link_frame(k.x.data(), delta.data(), 0, n, kernel);
            }
            x.push_back(k.x);
        }
        for (std::size_t i = 1; i < x.size(); ++i)
            EXPECT_EQ(std::memcmp(x[i].data(), x[0].data(), n * sizeof(P4)), 0) << "sweep " << i << " lambda " << with_lambda;
        EXPECT_NE(std::memcmp(x[0].data(), start.x.data(), n * sizeof(P4)), 0);
    }
}

// The layout's test for a block of 7: its eighth particles inside the range, its two ends'
// particles 8 or more apart.
TEST(LinkKernel, BlockOfSevenFitsOnlyInsideItsRangeAndApart) {
    EXPECT_TRUE(constraints::seven_block_fits(10, 30, 10, 38));
    EXPECT_FALSE(constraints::seven_block_fits(10, 30, 10, 37));  // b + 7 = 37 outside
    EXPECT_FALSE(constraints::seven_block_fits(10, 30, 11, 40));  // a outside
    EXPECT_FALSE(constraints::seven_block_fits(10, 17, 0, 100));  // a + 7 is b's first particle
    EXPECT_TRUE(constraints::seven_block_fits(10, 18, 0, 100));
    EXPECT_FALSE(constraints::seven_block_fits(10, 30, 0, 0));     // an empty range: none
}

// The contact pass's plane candidates: every vector path lists exactly the particles the
// portable loop does (jittered about the planes, pinned ones, a NaN, every count of planes,
// ranges that leave a tail).
TEST(PlaneCandidates, VectorPathListsTheSameParticles) {
    std::mt19937 rng(3);
    std::uniform_real_distribution<float> u(-0.2f, 0.2f);
    std::vector<P4> x(1003);
    std::vector<float> radius(x.size());
    for (std::size_t i = 0; i < x.size(); ++i) {
        x[i] = {5 + u(rng), u(rng), u(rng), i % 7 == 0 ? 0.0f : 100.0f, 0};
        radius[i] = 0.02f + 0.05f * (u(rng) + 0.2f);
    }
    x[11].y = std::numeric_limits<double>::quiet_NaN();
    const Plane all[4] = {{{0, 1, 0}, 0}, {{1, 0, 0}, 5.1f}, {normalize(Vec3{1, 1, 0}), 3.6f}, {{0, 0, -1}, 0.05f}};
    for (std::size_t count = 1; count <= 4; ++count) {
        std::vector<collision::ColliderRt> planes;
        for (std::size_t c = 0; c < count; ++c) planes.push_back(collision::make_collider({all[c]}, nullptr));
        for (auto [b, e] : {std::pair<std::size_t, std::size_t>{0, x.size()}, {3, 998}, {5, 12}}) {
            SCOPED_TRACE(std::to_string(count) + " planes");
            const std::size_t lo = b, hi = e;  // (clang 14 captures no structured bindings)
            const std::size_t n_port = listed_on_every_path(x.size(), [&](simd::Path path, std::uint32_t* out) {
                return collision::planes_in_reach(x.data(), radius.data(), planes, lo, hi, out, path);
            });
            if (e - b > 100) {
                EXPECT_GT(n_port, 0u);
            }
        }
    }
}

// The rigid-body candidate scan: every vector path lists exactly the particles the portable
// loop does (particles on both sides of each face of the swept bounds, a NaN, tails).
TEST(RigidCandidates, VectorPathListsTheSameParticles) {
    std::mt19937 rng(4);
    std::uniform_real_distribution<float> u(-1, 1);
    std::vector<P4> x(1003);
    std::vector<float> radius(x.size());
    for (std::size_t i = 0; i < x.size(); ++i) {
        x[i] = {3 + u(rng), u(rng), u(rng), i % 9 == 0 ? 0.0f : 10.0f, 0};
        radius[i] = 0.05f + 0.05f * u(rng);
    }
    x[17].z = std::numeric_limits<double>::quiet_NaN();
    collision::Rigid ball = collision::make_rigid(
        {.shape = Sphere{{3.2f, 0.1f, -0.2f}, 0.4f}, .motion = Motion::dynamic, .mass = 1, .velocity = {5, 0, 0}});
    ball.active = true;
    collision::predict(ball, {0, 0, 0}, 0.05f);  // swept 0.25 m along x
    for (auto [b, e] : {std::pair<std::size_t, std::size_t>{0, x.size()}, {3, 998}, {5, 12}}) {
        const std::size_t lo = b, hi = e;  // (clang 14 captures no structured bindings)
        const std::size_t n_port = listed_on_every_path(x.size(), [&](simd::Path path, std::uint32_t* out) {
            return std::size_t(collision::rigid_candidates(x.data(), radius.data(), ball, lo, hi, out, path));
        });
        if (e - b > 100) {
            EXPECT_GT(n_port, 20u);
            EXPECT_LT(n_port, e - b - 100);
        }
    }
}

// The prediction and velocity passes: the AVX-512 path gives the portable loop's bits
// (pinned particles, contact particles whose velocity was taken, two bodies meeting inside
// a block of 8, a range with a tail).
// Particles for the integration passes: pinned ones, contact particles whose velocity was
// taken (done), two bodies meeting inside a block of 8.
struct PassCase {
    std::vector<P4> x, x_prev;
    std::vector<Vec3> v;
    std::vector<std::uint8_t> done;
    std::vector<std::uint32_t> body;
    double factor[2] = {600.0 * 0.999, 600.0};
};

PassCase pass_case(unsigned seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(-1, 1);
    const std::size_t n = 1005;
    PassCase c{std::vector<P4>(n), std::vector<P4>(n), std::vector<Vec3>(n), std::vector<std::uint8_t>(n),
               std::vector<std::uint32_t>(n)};
    for (std::size_t i = 0; i < n; ++i) {
        c.x[i] = {1000 + u(rng), u(rng), 3 * u(rng), i % 53 == 0 ? 0.0f : 1 + u(rng) * u(rng), 0};
        c.x_prev[i] = c.x[i];
        c.x_prev[i].x -= 0.01 * u(rng), c.x_prev[i].y -= 0.01 * u(rng), c.x_prev[i].z -= 0.01 * u(rng);
        c.v[i] = {u(rng), u(rng), u(rng)};
        c.done[i] = i % 37 == 0;
        c.body[i] = i < 501 ? 0 : 1;
    }
    return c;
}

TEST(IntegratePasses, VectorPathGivesThePortableBits) {
    const PassCase c = pass_case(5);
    const auto& [x, x_prev, v, done, body, factor] = c;
    const std::size_t n = x.size();
    for (auto [b, e] : {std::pair<std::size_t, std::size_t>{0, n}, {3, 1000}}) {
        auto xs = x, ps = x_prev, xp = x, pp = x_prev;
        auto vs = v, vp = v;
        auto ds = done, dp = done;
        core::velocities(xs.data(), ps.data(), vs.data(), ds.data(), body.data(), factor, b, e, simd::Path::avx512);
        core::velocities(xp.data(), pp.data(), vp.data(), dp.data(), body.data(), factor, b, e, simd::Path::portable);
        EXPECT_EQ(std::memcmp(vs.data(), vp.data(), n * sizeof(Vec3)), 0);
        EXPECT_TRUE(ds == dp);
        core::predict(xs.data(), ps.data(), vs.data(), {0, -9.81f / 600, 0}, 1.0 / 600, b, e, simd::Path::avx512);
        core::predict(xp.data(), pp.data(), vp.data(), {0, -9.81f / 600, 0}, 1.0 / 600, b, e, simd::Path::portable);
        EXPECT_EQ(std::memcmp(xs.data(), xp.data(), n * sizeof(P4)), 0);
        EXPECT_EQ(std::memcmp(ps.data(), pp.data(), n * sizeof(P4)), 0);
        EXPECT_EQ(std::memcmp(vs.data(), vp.data(), n * sizeof(Vec3)), 0);
        EXPECT_NE(std::memcmp(xs.data(), x.data(), n * sizeof(P4)), 0);  // the passes did move things
    }
}

// The fused pass of a domain ticket (core::advance): the bits of the velocity pass, the
// prediction and the link frame's entry one after the other, on both paths (pinned and
// contact particles, two bodies meeting inside a block of 8, tails).
TEST(IntegratePasses, FusedPassGivesTheThreePassesBits) {
    const PassCase c = pass_case(9);
    const auto& [x, x_prev, v, done, body, factor] = c;
    const std::size_t n = x.size();
    const P4 origin[2] = {x[250], x[700]};
    const Vec3 dv{0, -9.81f / 600, 0};
    for (auto [b, e] : {std::pair<std::size_t, std::size_t>{0, n}, {3, 1000}}) {
        auto x3 = x, p3 = x_prev;
        auto v3 = v;
        auto d3 = done;
        std::vector<F4> base3(n);
        core::velocities(x3.data(), p3.data(), v3.data(), d3.data(), body.data(), factor, b, e, simd::Path::portable);
        core::predict(x3.data(), p3.data(), v3.data(), dv, 1.0 / 600, b, e, simd::Path::portable);
        constraints::enter_link_frame(x3.data(), body.data(), origin, base3.data(), b, e, LinkKernel::scalar);
        for (simd::Path path : {simd::Path::portable, simd::Path::avx2, simd::Path::avx512}) {
            const int simd = int(path);  // for the messages
            auto x1 = x, p1 = x_prev;
            auto v1 = v;
            auto d1 = done;
            std::vector<F4> base1(n);
            core::advance({x1.data(), p1.data(), v1.data(), d1.data(), body.data(), factor, dv, 1.0 / 600, origin, base1.data()},
                          b, e, path);
            EXPECT_EQ(std::memcmp(x1.data(), x3.data(), n * sizeof(P4)), 0) << simd;
            EXPECT_EQ(std::memcmp(p1.data(), p3.data(), n * sizeof(P4)), 0) << simd;
            EXPECT_EQ(std::memcmp(v1.data(), v3.data(), n * sizeof(Vec3)), 0) << simd;
            EXPECT_EQ(std::memcmp(base1.data(), base3.data(), n * sizeof(F4)), 0) << simd;
            EXPECT_TRUE(d1 == d3) << simd;
        }
        EXPECT_NE(std::memcmp(x3.data(), x.data(), n * sizeof(P4)), 0);  // the passes did move things
    }
}

// The choice between all workers and one (core::choose_mode), on made-up run times.
TEST(AdaptiveThreads, KeepsTheFasterModeAndProbesOnlyFromSerial) {
    const auto run = [](core::WaitState& w, double parallel_ms, double serial_ms) {
        const core::RunMode m = core::choose_mode(w);
        if (m.record) core::record_run(w, m, m.parallel ? parallel_ms : serial_ms);
        return m;
    };
    {
        // Parallel twice as fast: after one run of each (the first of each unrecorded), it
        // never goes serial again, and one run three times slower does not switch it.
        core::WaitState w;
        EXPECT_TRUE(run(w, 1, 2).parallel);   // wakes the workers: not recorded
        EXPECT_TRUE(run(w, 1, 2).parallel);
        EXPECT_FALSE(run(w, 1, 2).parallel);  // the first serial figure
        EXPECT_FALSE(run(w, 1, 2).parallel);
        int serial = 0;
        for (int i = 0; i < 500; ++i) serial += !run(w, i == 100 ? 3.0 : 1.0, 2).parallel;
        EXPECT_EQ(serial, 0);
        // Nor does one run held up for ten times as long by the host.
        for (int i = 0; i < 100; ++i) serial += !run(w, i == 10 ? 10.0 : 1.0, 2).parallel;
        EXPECT_EQ(serial, 0);
        // Parallel runs slower than serial ones in a row do, within a few runs.
        int until = 0;
        while (run(w, 3, 2).parallel && until < 100) ++until;
        EXPECT_LE(until, 6);
    }
    {
        // Serial faster (another process holds a core): 2 parallel runs in every 50, the
        // first of them unrecorded; when the core comes back, the next probe finds it and
        // parallel runs stay.
        core::WaitState w;
        for (int i = 0; i < 4; ++i) run(w, 3, 1);
        int parallel = 0;
        for (int i = 0; i < 500; ++i) parallel += run(w, 3, 1).parallel;
        EXPECT_EQ(parallel, 20);
        int serial_after = 0, parallel_after = 0;
        for (int i = 0; i < 100; ++i) {
            const bool p = run(w, 0.5, 1).parallel;
            (p ? parallel_after : serial_after) += 1;
            if (parallel_after > 0 && !p) serial_after += 1000;  // went back to serial
        }
        EXPECT_LE(serial_after, 50);
        EXPECT_GE(parallel_after, 50);
    }
}

using TwoThreads = pbdeform::test::TwoThreadExecutor;

// Cube-24 (13824 particles, links in 4 domains and the cross links of 3 cuts: the links,
// contacts, rigid scans and velocities all run in pieces on 2 workers and 4) hit by a
// dynamic ball, so contacts, the rigid body and the sweep all run.
World hit_world(Sweep sweep) {
    // Always on every worker: the parallel stages must be what runs.
    World w({.substeps = 10, .iterations = 1, .sweep = sweep, .adaptive_threads = false});
    w.add_body(test::lattice_cube(24, 0.1f, {-0.75f, 0.05f, -1.15f}, 13.824f, 1e-5f));
    w.add_collider({Plane{{0, 1, 0}, 0}});
    w.add_collider({.shape = Sphere{{-1.25f, 0.8f, 0}, 0.3f},
                    .motion = Motion::dynamic,
                    .mass = 10,
                    .velocity = {10, 0, 0},
                    .spawn_time = 0.05f});
    return w;
}

// The link layout's invariants (rebuild_links): every link in exactly one segment; a
// segment's links share no particle (a colour); a domain's links stay inside its particle
// range; and, when the cuts run in parallel, no particle is on links of two cuts.
void expect_valid_link_layout(const World& w) {
    const World::State& s = w.internal_state();
    const std::size_t n = s.x.size(), colours = s.colour_order.size(), domains = s.link_domains;
    ASSERT_EQ(s.segment_begin.size(), s.link_groups() * colours + 1);
    ASSERT_EQ(s.segment_begin.front(), 0u);
    ASSERT_EQ(s.segment_begin.back(), s.links.size());
    // The domains' particle ranges cover the particles in order (a body spawned later
    // lengthens the last one).
    ASSERT_EQ(s.domain_begin.size(), domains + 1);
    ASSERT_EQ(s.domain_begin.front(), 0u);
    ASSERT_EQ(s.domain_begin.back(), n);
    for (std::size_t g = 0; g < domains; ++g) ASSERT_LE(s.domain_begin[g], s.domain_begin[g + 1]);
    std::vector<std::size_t> seen(n, SIZE_MAX), cut_of(n, SIZE_MAX);
    for (std::size_t g = 0; g < s.link_groups(); ++g)
        for (std::size_t c = 0; c < colours; ++c) {
            const std::size_t seg = g * colours + c;
            ASSERT_LE(s.segment_begin[seg], s.segment_begin[seg + 1]);
            for (std::size_t k = s.segment_begin[seg]; k < s.segment_begin[seg + 1]; ++k)
                for (std::uint32_t p : {s.links.a[k], s.links.b[k]}) {
                    EXPECT_NE(seen[p], seg) << "particle " << p << " twice in segment " << seg;
                    seen[p] = seg;
                    if (domains > 1 && g < domains) {
                        EXPECT_GE(p, s.domain_begin[g]);
                        EXPECT_LT(p, s.domain_begin[g + 1]);
                    } else if (domains > 1 && s.cross_tickets > 1 && !(s.middle_cut_split() && g == s.corner_group())) {
                        EXPECT_TRUE(cut_of[p] == SIZE_MAX || cut_of[p] == g) << "particle " << p << " on two cuts";
                        cut_of[p] = g;
                    }
                }
            // Blocks of 7 (constraints::LinkSpan) only in a domain, along rows, their eighth
            // particles in it too: no other ticket touches those while the domain is swept.
            const std::size_t tail = s.segment_tail[seg], sevens = s.segment_sevens[seg];
            ASSERT_LE(s.segment_begin[seg], tail);
            ASSERT_LE(tail, sevens);
            ASSERT_LE(sevens, s.segment_begin[seg + 1]);
            ASSERT_EQ((sevens - tail) % 7, 0u);
            if (domains == 1 || g >= domains) {
                EXPECT_EQ(sevens, tail) << "blocks of 7 outside a domain";
            }
            for (std::size_t k = tail; k < sevens; k += 7) {
                for (std::uint32_t j = 1; j < 7; ++j)
                    ASSERT_TRUE(s.links.a[k + j] == s.links.a[k] + j && s.links.b[k + j] == s.links.b[k] + j);
                for (std::uint32_t p : {s.links.a[k] + 7, s.links.b[k] + 7}) {
                    EXPECT_GE(p, s.domain_begin[g]);
                    EXPECT_LT(p, s.domain_begin[g + 1]);
                }
            }
        }
}

// How many links the layout sweeps in blocks of 7.
std::size_t links_in_sevens(const World& w) {
    const World::State& s = w.internal_state();
    std::size_t count = 0;
    for (std::size_t seg = 0; seg < s.segment_tail.size(); ++seg) count += s.segment_sevens[seg] - s.segment_tail[seg];
    return count;
}

TEST(Sweep, LinkDomainsFollowTheLayout) {
    const auto domains = [](const World& w) { return std::pair{w.internal_state().link_domains, w.internal_state().cross_tickets}; };
    {
        World w = hit_world(Sweep::shuffled);  // cube-24: slabs of 6 layers, 9% cross links
        EXPECT_EQ(domains(w), (std::pair<std::uint16_t, std::uint16_t>{4, 4}));  // the middle cut split
        expect_valid_link_layout(w);
        // Rows of 23 links end in 7: 8 of the 13 directions, less the cross links'.
        EXPECT_GT(links_in_sevens(w), w.link_count() / 7);
    }
    {
        World w;
        w.add_body(test::lattice_cube(16, 0.1f, {0, 0, 0}, 4.096f, 1e-5f));  // 4 slabs: 14% cross
        EXPECT_EQ(domains(w), (std::pair<std::uint16_t, std::uint16_t>{2, 1}));  // its one cut too small to split
        expect_valid_link_layout(w);
        EXPECT_EQ(w.internal_state().domain_begin, (std::vector<std::uint32_t>{0, 2048, 4096}));  // cut evenly
        EXPECT_GT(links_in_sevens(w), w.link_count() / 4);  // rows of 15 links
        w.add_body(test::lattice_cube(10, 0.1f, {3, 0, 0}, 1.0f, 1e-5f));
        expect_valid_link_layout(w);
    }
    {
        // Cube-48: halving its 8 domains would leave 880 KB of positions each, so 10.3%
        // cross links are taken for 8.
        World w;
        w.add_body(test::lattice_cube(48, 0.1f, {0, 0, 0}, 110.592f, 1e-5f));
        EXPECT_EQ(domains(w), (std::pair<std::uint16_t, std::uint16_t>{8, 8}));
        expect_valid_link_layout(w);
    }
    {
        // The split middle cut's corner: the links between its halves, a lattice layer's
        // rows 11 and 12 (3 directions x 2 x 24 columns, less the edges).
        World w = hit_world(Sweep::shuffled);
        const World::State& s = w.internal_state();
        ASSERT_TRUE(s.middle_cut_split());
        const std::size_t colours = s.colour_order.size(), g = s.corner_group();
        const std::size_t corner = s.segment_begin[(g + 1) * colours] - s.segment_begin[g * colours];
        const std::size_t half = s.segment_begin[(s.link_domains + 2) * colours] - s.segment_begin[(s.link_domains + 1) * colours];
        EXPECT_GT(corner, 100u);
        EXPECT_LT(corner, 160u);
        EXPECT_GT(half, 10 * corner);
    }
    {
        // Particles numbered at random within each layer: the layers (so the domains and
        // cuts) stay, but half the middle cut's links would join its halves: no split.
        World w;
        BodySettings b = test::lattice_cube(24, 0.1f, {0, 0, 0}, 13.824f, 1e-5f);
        const std::uint32_t layer = 24 * 24, n = std::uint32_t(b.cage.positions.size());
        std::vector<std::uint32_t> to(n);
        std::iota(to.begin(), to.end(), 0u);
        std::mt19937 rng(5);
        for (std::uint32_t l = 0; l < n; l += layer) std::shuffle(to.begin() + l, to.begin() + l + layer, rng);
        std::vector<Vec3> moved(n);
        for (std::uint32_t i = 0; i < n; ++i) moved[to[i]] = b.cage.positions[i];
        b.cage.positions = moved;
        for (Link& l : b.cage.links) l = {to[l[0]], to[l[1]]};
        b.cage.link_colours.clear();
        b.cage.lattice_dims = {};
        w.add_body(b);
        EXPECT_EQ(domains(w), (std::pair<std::uint16_t, std::uint16_t>{4, 3}));
        expect_valid_link_layout(w);
    }
    {
        World w;
        w.add_body(test::lattice_cube(10, 0.1f, {0, 0, 0}, 1.0f, 1e-5f));  // too small to cut
        EXPECT_EQ(domains(w).first, 1);
        expect_valid_link_layout(w);
    }
    for (std::uint32_t long_links : {200u, 41000u}) {
        // Links joining particles half the index range apart: a few make the cuts share
        // particles (one worker sweeps all cross links); a quarter of all links leave no
        // cut worth making.
        World w;
        BodySettings b = test::lattice_cube(24, 0.1f, {0, 0, 0}, 13.824f, 1e-5f);
        const std::uint32_t n = std::uint32_t(b.cage.positions.size());
        for (std::uint32_t k = 0; k < long_links; ++k) b.cage.links[k] = {k % n, (k % n + n / 2) % n};
        b.cage.link_colours.clear();
        w.add_body(b);
        if (long_links == 200) {
            EXPECT_EQ(domains(w), (std::pair<std::uint16_t, std::uint16_t>{4, 1}));
        } else {
            EXPECT_EQ(domains(w).first, 1);
        }
        expect_valid_link_layout(w);
    }
    {
        // Breaking links compacts the layout in place: still valid, still the same domains.
        World w = hit_world(Sweep::shuffled);
        BodySettings wall = test::lattice_cube(6, 0.1f, {2.0f, 1.0f, -0.25f}, 0.216f, 2e-4f);
        wall.break_strain = 0.02f;
        const BodyId id = w.add_body(wall);
        for (int f = 0; f < 40; ++f) w.step(1.0f / 60);
        EXPECT_GT(w.broken_link_count(id), 0u);
        expect_valid_link_layout(w);
    }
}

TEST(Sweep, OneRegionParallelSweepIsBitIdenticalToSerial) {
    for (Sweep sweep : {Sweep::shuffled, Sweep::symmetric}) {
        auto run = [&](TaskExecutor* exec) {
            World w = hit_world(sweep);
            w.set_executor(exec);
            for (int f = 0; f < 12; ++f) w.step(1.0f / 60);
            auto x = w.positions(w.body_at(0));
            const Vec3 ball = w.collider_state(w.collider_at(1)).position;
            x.push_back(ball);
            return x;
        };
        const auto serial = run(nullptr);
        auto tbb2 = make_tbb_executor(2), tbb4 = make_tbb_executor(4);
        TwoThreads two;
        EXPECT_TRUE(run(tbb2.get()) == serial);
        EXPECT_TRUE(run(tbb4.get()) == serial);
        EXPECT_TRUE(run(&two) == serial);
        // The ball reached the cube: the frames compared include the hit.
        EXPECT_GT(serial.back().x, -1.05f);
    }
}

TEST(World, StepDoesNotAllocateAfterTheFirst) {
    auto tbb2 = make_tbb_executor(2);
    for (TaskExecutor* exec : {static_cast<TaskExecutor*>(nullptr), tbb2.get()}) {
        World w = hit_world(Sweep::shuffled);
        w.set_executor(exec);
        w.step(1.0f / 60);
        // The window spans the ball's spawn, its hit and the ground contacts.
        const long before = pbdeform_test::g_allocations.load();
        for (int f = 0; f < 30; ++f) w.step(1.0f / 60);
        EXPECT_EQ(pbdeform_test::g_allocations.load() - before, 0) << (exec ? "two threads" : "serial");
    }
}

// Breaking and plastic flow too: links snap and leave the layout (compacted in place) and
// their events are recorded, all in storage sized when the bodies were added.
TEST(World, BreakingLinksDoesNotAllocate) {
    auto tbb2 = make_tbb_executor(2);
    for (TaskExecutor* exec : {static_cast<TaskExecutor*>(nullptr), tbb2.get()}) {
        World w = hit_world(Sweep::shuffled);
        // Dropped onto the ground beside the hit, from 1 m: the landing snaps links.
        BodySettings wall = test::lattice_cube(6, 0.1f, {2.0f, 1.0f, -0.25f}, 0.216f, 2e-4f);
        wall.break_strain = 0.02f;
        wall.plastic = {.enabled = true, .yield = 0.01f, .max = 0.2f, .creep = 0};
        const BodyId id = w.add_body(wall);
        w.set_executor(exec);
        w.step(1.0f / 60);
        const long before = pbdeform_test::g_allocations.load();
        std::size_t events = 0;
        for (int f = 0; f < 60; ++f) w.step(1.0f / 60), events += w.events().size();
        EXPECT_EQ(pbdeform_test::g_allocations.load() - before, 0) << (exec ? "two threads" : "serial");
        // The window really broke links.
        EXPECT_GT(w.broken_link_count(id), 0u);
        EXPECT_EQ(events, w.broken_link_count(id));
    }
}

}  // namespace
