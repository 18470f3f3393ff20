// What the rigid bodies' surface contacts cost, against the particle contacts alone (the
// same scene with Cage::surface cleared), the two worlds' frames alternated in blocks so
// both sample the same phases of a shared host:
// - StoppingSlab: the coarse game slab (1 m x 1 m, 5 cm cells, 3 layers, 3.8 g particles,
//   links at compliance 1e-6, rim pinned) hit by a 1 kg, 5 cm ball at 20 m/s (1 iteration)
//   or 50 m/s (4 iterations), 10 substeps, 24 frames from the throw. Counters: ms per frame
//   each way, and whether the ball was held (1) or went through (0).
// - CubeHit: the cube-24 hit (bench_peers' scene: 1 g particles on a 0.1 m lattice, links at
//   1e-5, a 10 kg ball of 0.3 m at 10 m/s from 0.5 s), 2 s, ms per frame each way.
// - Pile: bench_collision's 50 cubes in a pen of fixed boxes, 2 s.
#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>
#include <memory>
#include <string>

#include "pbdeform/cage.h"
#include "pbdeform/world.h"

using namespace pbdeform;

namespace {

struct Run {
    std::unique_ptr<World> w;
    BodyId body;
    ColliderId ball;
    double seconds = 0;
    void step() {
        const auto t0 = std::chrono::steady_clock::now();
        w->step(1.0f / 60);
        seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    }
};

Run slab(int iterations, float speed, bool surface) {
    Run r;
    r.w = std::make_unique<World>(WorldSettings{.substeps = 10, .iterations = iterations});
    BodySettings b;
    b.name = "slab";
    b.cage = cage::lattice({-0.5f, -0.5f, 0}, {0.5f, 0.5f, 0.1f}, 0.05f, 26);
    if (!surface) b.cage.surface.clear();
    b.mass = 0.0038f * float(b.cage.positions.size());
    b.radius = 0.025f;
    b.link_compliance = 1e-6f;
    for (std::uint32_t i = 0; i < b.cage.positions.size(); ++i)
        if (std::fabs(b.cage.positions[i].x) > 0.49f || std::fabs(b.cage.positions[i].y) > 0.49f) b.fixed.push_back(i);
    r.body = r.w->add_body(b);
    r.ball = r.w->add_collider({.shape = Sphere{{0, 0, -0.1f}, 0.05f}, .motion = Motion::dynamic, .mass = 1, .velocity = {0, 0, speed}});
    return r;
}

Run cube_hit(int n, bool surface) {
    Run r;
    r.w = std::make_unique<World>(WorldSettings{.substeps = 10, .iterations = 1});
    const float side = 0.1f * float(n - 1);
    BodySettings b;
    b.name = "cube";
    b.cage = cage::lattice({-side / 2, 0.5f, -side / 2}, {side / 2, 0.5f + side, side / 2}, 0.1f, 26);
    if (!surface) b.cage.surface.clear();
    b.mass = 0.001f * float(b.cage.positions.size());
    b.radius = 0.05f;
    b.link_compliance = 1e-5f;
    r.body = r.w->add_body(b);
    r.w->add_collider({Plane{{0, 1, 0}, 0}});
    r.ball = r.w->add_collider({.shape = Sphere{{-side / 2 - 0.5f, 0.05f + side / 2, 0}, 0.3f}, .motion = Motion::dynamic,
                                .mass = 10, .velocity = {10, 0, 0}, .spawn_time = 0.5f});
    return r;
}

// Frames of both runs in blocks of 6, the one that went second going first next.
void alternate(Run& a, Run& b, int frames) {
    for (int f0 = 0; f0 < frames; f0 += 6)
        for (int turn = 0; turn < 2; ++turn) {
            Run& r = (turn == 0) == ((f0 / 6) % 2 == 0) ? a : b;
            for (int f = f0; f < f0 + 6 && f < frames; ++f) r.step();
        }
}

void BM_StoppingSlab(benchmark::State& state) {
    const int iterations = int(state.range(0));
    const float speed = iterations > 1 ? 50.0f : 20.0f;
    constexpr int kFrames = 24;
    double with = 0, without = 0, frames = 0;
    bool held_with = true, held_without = true;
    for (auto _ : state) {
        Run a = slab(iterations, speed, true), b = slab(iterations, speed, false);
        alternate(a, b, kFrames);
        with += a.seconds, without += b.seconds, frames += kFrames;
        state.SetIterationTime(a.seconds + b.seconds);
        held_with = held_with && a.w->collider_state(a.ball).position.z < 0;
        held_without = held_without && b.w->collider_state(b.ball).position.z < 0;
    }
    state.counters["ms_surface"] = 1e3 * with / frames;
    state.counters["ms_spheres"] = 1e3 * without / frames;
    state.counters["ratio"] = with / without;
    state.counters["held_surface"] = held_with;
    state.counters["held_spheres"] = held_without;
}

void BM_CubeHit(benchmark::State& state) {
    const int n = int(state.range(0));
    constexpr int kFrames = 120;
    double with = 0, without = 0, frames = 0;
    for (auto _ : state) {
        Run a = cube_hit(n, true), b = cube_hit(n, false);
        alternate(a, b, kFrames);
        with += a.seconds, without += b.seconds, frames += kFrames;
        state.SetIterationTime(a.seconds + b.seconds);
    }
    state.counters["ms_surface"] = 1e3 * with / frames;
    state.counters["ms_spheres"] = 1e3 * without / frames;
    state.counters["ratio"] = with / without;
}

// bench_collision's pile: 50 small cubes settling in a pen of four fixed boxes, whose
// contacts with the cubes' surfaces are what the surface costs there.
Run pile(int bodies, bool surface) {
    Run r;
    r.w = std::make_unique<World>(WorldSettings{.substeps = 10});
    for (int i = 0; i < bodies; ++i) {
        const int ix = i % 5, iz = (i / 5) % 5, layer = i / 25;
        const Vec3 lo{-0.85f + 0.36f * float(ix), 0.1f + 0.5f * float(layer), -0.85f + 0.36f * float(iz)};
        BodySettings b;
        b.name = "b" + std::to_string(i);
        b.cage = cage::lattice(lo, lo + Vec3{0.2f, 0.2f, 0.2f}, 0.1f, 26);
        if (!surface) b.cage.surface.clear();
        b.mass = 0.5f;
        b.radius = 0.05f;
        b.link_compliance = 1e-5f;
        b.damping = 1.0f;
        r.w->add_body(b);
    }
    r.w->add_collider({Plane{{0, 1, 0}, 0}});
    for (float s : {-1.0f, 1.0f}) {
        r.w->add_collider({Box{{s * 1.05f, 0.5f, 0}, {0.05f, 0.5f, 1.1f}, {}}});
        r.w->add_collider({Box{{0, 0.5f, s * 1.05f}, {1.1f, 0.5f, 0.05f}, {}}});
    }
    return r;
}

void BM_Pile(benchmark::State& state) {
    constexpr int kFrames = 120;
    double with = 0, without = 0, frames = 0;
    for (auto _ : state) {
        Run a = pile(int(state.range(0)), true), b = pile(int(state.range(0)), false);
        alternate(a, b, kFrames);
        with += a.seconds, without += b.seconds, frames += kFrames;
        state.SetIterationTime(a.seconds + b.seconds);
    }
    state.counters["ms_surface"] = 1e3 * with / frames;
    state.counters["ms_spheres"] = 1e3 * without / frames;
    state.counters["ratio"] = with / without;
}

}  // namespace

BENCHMARK(BM_Pile)->Arg(50)->Unit(benchmark::kMillisecond)->UseManualTime()->Iterations(3);
BENCHMARK(BM_StoppingSlab)->Arg(1)->Arg(4)->Unit(benchmark::kMillisecond)->UseManualTime()->Iterations(5);
BENCHMARK(BM_CubeHit)->Arg(24)->Unit(benchmark::kMillisecond)->UseManualTime()->Iterations(3);
BENCHMARK_MAIN();
