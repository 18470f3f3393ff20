// Collision-heavy scenes: the impact scene at N = 16 and 24 (a soft cube on the ground hit by
// a 10 kg ball at 10 m/s) and piles of soft bodies (10, 25, 50) settling in a pen, in ms per
// frame with the share of the step spent on collisions and on constraints.
#include <benchmark/benchmark.h>

#include <string>

#include "pbdeform/cage.h"
#include "pbdeform/world.h"

using namespace pbdeform;

namespace {

void report(benchmark::State& state, const World& w, double frames, double constraints_ms, double collision_ms,
            double integrate_ms) {
    const double total = constraints_ms + collision_ms + integrate_ms;
    state.counters["particles"] = double(w.particle_count());
    state.counters["links"] = double(w.link_count());
    state.counters["ms_per_frame"] = benchmark::Counter(frames * 1e-3, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
    state.counters["constraints_share"] = constraints_ms / total;
    state.counters["collision_share"] = collision_ms / total;
}

void BM_Impact(benchmark::State& state) {
    const int n = int(state.range(0));
    const float side = 0.1f * float(n - 1);
    World w({.substeps = 10});
    BodySettings cube;
    cube.name = "cube";
    cube.cage = cage::lattice({-side / 2, 0.05f, -side / 2}, {side / 2, 0.05f + side, side / 2}, 0.1f, 26);
    cube.mass = 0.2f * float(n * n * n);  // heavy enough that the ball dents it rather than throws it
    cube.radius = 0.05f;
    cube.link_compliance = 5e-5f;
    cube.damping = 0.5f;
    w.add_body(cube);
    w.add_collider({Plane{{0, 1, 0}, 0}});
    w.add_collider({.shape = Sphere{{-side / 2 - 0.5f, 0.05f + side / 2, 0}, 0.3f}, .motion = Motion::dynamic, .mass = 10,
                    .velocity = {10, 0, 0}});
    double con = 0, col = 0, integ = 0, frames = 0;
    for (auto _ : state) {
        // The hit: 0.25 s from launch, then start over so every iteration times a collision.
        for (int f = 0; f < 15; ++f) {
            w.step(1.0f / 60);
            con += w.last_step_timings().constraints_ms, col += w.last_step_timings().collision_ms;
            integ += w.last_step_timings().integrate_ms;
        }
        frames += 15;
        state.PauseTiming();
        w = World({.substeps = 10});
        w.add_body(cube);
        w.add_collider({Plane{{0, 1, 0}, 0}});
        w.add_collider({.shape = Sphere{{-side / 2 - 0.5f, 0.05f + side / 2, 0}, 0.3f}, .motion = Motion::dynamic, .mass = 10,
                        .velocity = {10, 0, 0}});
        state.ResumeTiming();
    }
    report(state, w, frames, con, col, integ);
}

void BM_Pile(benchmark::State& state) {
    const int bodies = int(state.range(0));
    World w({.substeps = 10});
    for (int i = 0; i < bodies; ++i) {
        const int ix = i % 5, iz = (i / 5) % 5, layer = i / 25;
        const Vec3 lo{-0.85f + 0.36f * float(ix), 0.1f + 0.5f * float(layer), -0.85f + 0.36f * float(iz)};
        BodySettings b;
        b.name = "b" + std::to_string(i);
        b.cage = cage::lattice(lo, lo + Vec3{0.2f, 0.2f, 0.2f}, 0.1f, 26);
        b.mass = 0.5f;
        b.radius = 0.05f;
        b.link_compliance = 1e-5f;
        b.damping = 1.0f;
        w.add_body(b);
    }
    w.add_collider({Plane{{0, 1, 0}, 0}});
    for (float s : {-1.0f, 1.0f}) {
        w.add_collider({Box{{s * 1.05f, 0.5f, 0}, {0.05f, 0.5f, 1.1f}, {}}});
        w.add_collider({Box{{0, 0.5f, s * 1.05f}, {1.1f, 0.5f, 0.05f}, {}}});
    }
    // Time the landing and settling, when contacts are busiest.
    double con = 0, col = 0, integ = 0, frames = 0;
    for (auto _ : state) {
        w.step(1.0f / 60);
        con += w.last_step_timings().constraints_ms, col += w.last_step_timings().collision_ms;
        integ += w.last_step_timings().integrate_ms;
        frames += 1;
    }
    report(state, w, frames, con, col, integ);
}

}  // namespace

BENCHMARK(BM_Impact)->Arg(16)->Arg(24)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(4);
BENCHMARK(BM_Pile)->Arg(10)->Arg(25)->Arg(50)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(120);
BENCHMARK_MAIN();
