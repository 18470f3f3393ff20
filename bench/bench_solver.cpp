// The cube-N drop: N^3 particles on a 0.1 m lattice, 1 g each, 26-neighbour links of
// compliance 1e-5, bottom 0.5 m above the ground, 10 substeps x 1 iteration at 60 Hz.
#include <benchmark/benchmark.h>

#include <memory>

#include "pbdeform/cage.h"
#include "pbdeform/world.h"

using namespace pbdeform;

namespace {

World make_cube(int n, int substeps) {
    World w({.substeps = substeps, .iterations = 1});
    BodySettings b;
    b.name = "cube";
    float side = 0.1f * float(n - 1);
    b.cage = cage::lattice({-side / 2, 0.5f, -side / 2}, {side / 2, 0.5f + side, side / 2}, 0.1f, 26);
    b.mass = 0.001f * float(n * n * n);
    b.radius = 0.05f;
    b.link_compliance = 1e-5f;
    w.add_body(b);
    w.add_collider({Plane{{0, 1, 0}, 0}});
    return w;
}

void BM_CubeDrop(benchmark::State& state) {
    const int n = int(state.range(0));
    const int threads = int(state.range(1));
    World w = make_cube(n, 10);
    std::unique_ptr<TaskExecutor> exec;
    if (threads > 1) {
        exec = make_tbb_executor(threads);
        w.set_executor(exec.get());
    }
    // Settle into the contact regime first so the timing includes ground contacts.
    for (int i = 0; i < 30; ++i) w.step(1.0f / 60);
    double constraints_ms = 0, collision_ms = 0;
    for (auto _ : state) {
        w.step(1.0f / 60);
        constraints_ms += w.last_step_timings().constraints_ms;
        collision_ms += w.last_step_timings().collision_ms;
    }
    const double frames = double(state.iterations());
    const double projections = double(w.link_count()) * 10 * frames;
    state.counters["links"] = double(w.link_count());
    state.counters["ms_per_frame"] = benchmark::Counter(frames * 1e-3, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
    state.counters["ns_per_link"] = benchmark::Counter(projections * 1e-9, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
    state.counters["links_ms_share"] = constraints_ms / (constraints_ms + collision_ms + 1e-12);
}

}  // namespace

BENCHMARK(BM_CubeDrop)->ArgsProduct({{10, 16, 24}, {1}})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_CubeDrop)->ArgsProduct({{24}, {2}})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_MAIN();
