// The fast paths change nothing: the link kernel's instruction-set paths agree bit for bit,
// the one-region parallel sweep gives the serial result on any worker count, and a step
// after the first allocates nothing.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <functional>
#include <numeric>
#include <random>
#include <thread>
#include <vector>

#include "alloc_counter.h"
#include "constraints/links.h"
#include "pbdeform/cage.h"
#include "pbdeform/world.h"
#include "test_util.h"

namespace {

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

KernelCase kernel_case() {
    const Cage c = cage::lattice({0, 0, 0}, {0.6f, 0.5f, 0.7f}, 0.1f, 26);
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
            // Several sweeps, so a difference in one would feed into the next.
            for (int sweep = 0; sweep < 5; ++sweep)
                for (std::size_t c = 0; c + 1 < k.colour_begin.size(); ++c)
                    constraints::project_links(k.x.data(), k.links, 3.6e5f, k.colour_begin[c], k.colour_begin[c + 1],
                                               with_lambda, kernel);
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

using TwoThreads = pbdeform::test::TwoThreadExecutor;

// Cube-24 (13824 particles, about 6300 links a colour: the colours, contacts, rigid scans
// and velocities all run in pieces on 2 workers, the colours on 4) hit by a dynamic ball,
// so contacts, the rigid body and the sweep all run.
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
