// Material costs. NeoHookean: a free-floating block of n^3 cells (5 tets each, 5 cm cells,
// E = 1 MPa, nu = 0.45, gravity off, squashed 10% so every tet works), 10 substeps per 60 Hz
// step: tets projected per millisecond of the constraint sweep. Links: a 24^3 lattice cube
// with 26-neighbour links resting on the ground, elastic against plastic (yield 2%), ns per
// link per substep of the whole step: the difference is the cost of plasticity.
#include <benchmark/benchmark.h>

#include <chrono>

#include "pbdeform/cage.h"
#include "pbdeform/world.h"

using namespace pbdeform;

namespace {

void BM_NeoHookeanTets(benchmark::State& state) {
    const int n = int(state.range(0));
    const float s = 0.05f, side = s * float(n);
    World w({.substeps = 10, .gravity = {0, 0, 0}});
    BodySettings b;
    b.name = "block";
    b.cage = cage::lattice({0, 0, 0}, {side, side, side}, s, 0);
    b.cage.tets = cage::lattice_tets(b.cage.lattice_dims);
    b.mass = 1200 * side * side * side;
    b.tets.model = TetMaterial::Model::neo_hookean;
    b.tets.youngs_modulus = 1e6f;
    b.tets.poisson = 0.45f;
    b.damping = 1;
    auto id = w.add_body(b);
    for (std::uint32_t i = 0; i < w.particle_count(id); ++i) {
        const Vec3 p = w.position(id, i);
        w.set_position(id, i, {p.x, p.y * 0.9f, p.z});
    }
    double constraints_ms = 0;
    for (auto _ : state) {
        w.step(1.0f / 60);
        constraints_ms += w.last_step_timings().constraints_ms;
    }
    const double projected = double(w.tet_count()) * 10 * double(state.iterations());
    state.counters["tets"] = double(w.tet_count());
    state.counters["tets_per_ms"] = projected / constraints_ms;
    state.counters["ns_per_tet"] = constraints_ms * 1e6 / projected;
}
BENCHMARK(BM_NeoHookeanTets)->Arg(10)->Arg(20)->Unit(benchmark::kMillisecond);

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

}  // namespace

BENCHMARK_MAIN();
