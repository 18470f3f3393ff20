// Material costs. NeoHookeanTets / VolumeTets: a free-floating block of n^3 cells (5 tets each,
// 5 cm cells, E = 1 MPa, nu = 0.45 or volume compliance 1e-7, gravity off, squashed 10% so every
// tet works), 10 substeps per 60 Hz step, no links: ns per tet projection. Links: a 24^3 lattice cube
// with 26-neighbour links resting on the ground, elastic against plastic (yield 2%), ns per
// link per substep of the whole step: the difference is the cost of plasticity.
// PlasticHit: bench_peers' cube-24 hit (24^3 particles of 1 g on a 0.1 m lattice, 26-neighbour
// links at 1e-5, a 10 kg ball at 10 m/s from t = 0.5 s, 2 s at 60 Hz, 10 substeps), one world
// elastic and one plastic (yield 2%, max 30%), one thread each, their frames alternated in
// blocks of 10 so both sample the same phases of a shared host; ns per link projection of the
// whole step (wall and thread CPU time) and the plastic / elastic ratio.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>

#include "pbdeform/cage.h"
#include "pbdeform/world.h"

using namespace pbdeform;

namespace {

double thread_cpu_seconds() {
    timespec t{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
    return double(t.tv_sec) + 1e-9 * double(t.tv_nsec);
}

World tet_block(int n, TetMaterial::Model model) {
    const float s = 0.05f, side = s * float(n);
    World w({.substeps = 10, .gravity = {0, 0, 0}});
    BodySettings b;
    b.name = "block";
    b.cage = cage::lattice({0, 0, 0}, {side, side, side}, s, 0);
    b.cage.tets = cage::lattice_tets(b.cage.lattice_dims);
    b.mass = 1200 * side * side * side;
    b.tets.model = model;
    b.tets.youngs_modulus = 1e6f;
    b.tets.poisson = 0.45f;
    b.tets.compliance = 1e-7f;
    b.damping = 1;
    auto id = w.add_body(b);
    for (std::uint32_t i = 0; i < w.particle_count(id); ++i) {
        const Vec3 p = w.position(id, i);
        w.set_position(id, i, {p.x, p.y * 0.9f, p.z});
    }
    return w;
}

// Counters: ns per tet projection of the constraint phase (ns_per_tet) and of the whole step
// (step_ns_per_tet, wall; step_cpu_ns_per_tet, this thread's CPU time).
void tet_counters(benchmark::State& state, TetMaterial::Model model) {
    World w = tet_block(int(state.range(0)), model);
    double constraints_ms = 0, step_s = 0, cpu_s = 0;
    for (auto _ : state) {
        const double c0 = thread_cpu_seconds();
        const auto t0 = std::chrono::steady_clock::now();
        w.step(1.0f / 60);
        step_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        cpu_s += thread_cpu_seconds() - c0;
        constraints_ms += w.last_step_timings().constraints_ms;
    }
    const double projected = double(w.tet_count()) * 10 * double(state.iterations());
    state.counters["tets"] = double(w.tet_count());
    state.counters["ns_per_tet"] = constraints_ms * 1e6 / projected;
    state.counters["step_ns_per_tet"] = step_s * 1e9 / projected;
    state.counters["step_cpu_ns_per_tet"] = cpu_s * 1e9 / projected;
}

void BM_NeoHookeanTets(benchmark::State& state) { tet_counters(state, TetMaterial::Model::neo_hookean); }
BENCHMARK(BM_NeoHookeanTets)->Arg(10)->Arg(16)->Arg(20)->Unit(benchmark::kMillisecond);
void BM_VolumeTets(benchmark::State& state) { tet_counters(state, TetMaterial::Model::volume); }
BENCHMARK(BM_VolumeTets)->Arg(16)->Unit(benchmark::kMillisecond);

void BM_Links(benchmark::State& state) {
    const bool plastic = state.range(0) != 0;
    World w({.substeps = 10});
    BodySettings b;
    b.name = "cube";
    b.cage = cage::lattice({-1.15f, 0.05f, -1.15f}, {1.15f, 2.35f, 1.15f}, 0.1f, 26);  // 24^3
    b.mass = 13.8f;
    b.radius = 0.05f;
    b.link_compliance = 1e-5f;
    if (plastic) b.plastic = {.enabled = true, .yield = 0.02f, .max = 0.3f, .creep = 0};
    w.add_body(b);
    w.add_collider({Plane{{0, 1, 0}, 0}});
    for (int i = 0; i < 30; ++i) w.step(1.0f / 60);
    double ms = 0;
    for (auto _ : state) {
        const auto t0 = std::chrono::steady_clock::now();
        w.step(1.0f / 60);
        ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    }
    state.counters["ns_per_link_substep"] = ms * 1e6 / (double(w.link_count()) * 10 * double(state.iterations()));
}
BENCHMARK(BM_Links)->Arg(0)->Arg(1)->ArgName("plastic")->Unit(benchmark::kMillisecond);

struct HitRun {
    World w{{.substeps = 10}};
    BodyId body;
    double wall = 0, cpu = 0;
    explicit HitRun(bool plastic) {
        constexpr float kSpacing = 0.1f, kBallRadius = 0.3f;
        constexpr int n = 24;
        const float side = kSpacing * float(n - 1);
        BodySettings b;
        b.name = "cube";
        b.cage = cage::lattice({-side / 2, 0.5f, -side / 2}, {side / 2, 0.5f + side, side / 2}, kSpacing, 26);
        b.mass = 0.001f * float(b.cage.positions.size());
        b.radius = 0.05f;
        b.link_compliance = 1e-5f;
        if (plastic) b.plastic = {.enabled = true, .yield = 0.02f, .max = 0.3f, .creep = 0};
        body = w.add_body(b);
        w.add_collider({Plane{{0, 1, 0}, 0}});
        w.add_collider({.shape = Sphere{{-side / 2 - 0.2f - kBallRadius, 0.05f + side / 2, 0}, kBallRadius},
                        .motion = Motion::dynamic,
                        .mass = 10,
                        .velocity = {10, 0, 0},
                        .spawn_time = 0.5f});
    }
    void step() {
        const double c0 = thread_cpu_seconds();
        const auto t0 = std::chrono::steady_clock::now();
        w.step(1.0f / 60);
        wall += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        cpu += thread_cpu_seconds() - c0;
    }
};

void BM_PlasticHit(benchmark::State& state) {
    constexpr int kFrames = 120, kBlock = 10;
    double elastic_wall = 0, elastic_cpu = 0, plastic_wall = 0, plastic_cpu = 0;
    std::size_t links = 0, flowed = 0;
    for (auto _ : state) {
        HitRun elastic(false), plastic(true);
        for (int f0 = 0; f0 < kFrames; f0 += kBlock)
            for (int turn = 0; turn < 2; ++turn) {
                HitRun& r = (turn == 0) == ((f0 / kBlock) % 2 == 0) ? elastic : plastic;
                for (int f = f0; f < f0 + kBlock; ++f) r.step();
            }
        elastic_wall += elastic.wall, elastic_cpu += elastic.cpu, plastic_wall += plastic.wall, plastic_cpu += plastic.cpu;
        state.SetIterationTime(elastic.wall + plastic.wall);
        links = elastic.w.link_count();
        // How many links the hit left with a new rest length (the plastic path did work).
        const std::vector<float> rest = plastic.w.link_rest_lengths(plastic.body), start = elastic.w.link_rest_lengths(elastic.body);
        flowed = 0;
        for (std::size_t k = 0; k < std::min(rest.size(), start.size()); ++k) flowed += rest[k] != start[k];
    }
    const double per = 1e9 / (double(state.iterations()) * kFrames * double(links) * 10);
    state.counters["links"] = double(links);
    state.counters["links_flowed"] = double(flowed);
    state.counters["elastic_ns"] = elastic_wall * per;
    state.counters["plastic_ns"] = plastic_wall * per;
    state.counters["elastic_cpu_ns"] = elastic_cpu * per;
    state.counters["plastic_cpu_ns"] = plastic_cpu * per;
    state.counters["ratio"] = plastic_wall / elastic_wall;
    state.counters["cpu_ratio"] = plastic_cpu / elastic_cpu;
}
BENCHMARK(BM_PlasticHit)->Iterations(1)->UseManualTime()->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
