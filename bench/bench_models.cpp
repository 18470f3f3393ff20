// Real models at game budgets: each procedural test model (tests/models) resting on the ground,
// 10 substeps x 1 iteration at 60 Hz, one thread. material: a preset realised by the library
// (covering cage, fitted clusters in two levels, the soft link net); links: the links-only body
// of before (the same covering cage, 26-neighbour links at compliance 1e-6, nothing else).
// Reports ms per frame and ns per particle-substep, on one thread and on two.
#include <benchmark/benchmark.h>

#include <chrono>
#include <string>

#include "models.h"
#include "pbdeform/cage.h"
#include "pbdeform/executor.h"
#include "pbdeform/material.h"
#include "pbdeform/mesh.h"
#include "pbdeform/world.h"

using namespace pbdeform;

namespace {

struct Case {
    const char* model;
    float spacing;
};
constexpr Case kCases[] = {{"animal", 0.05f}, {"mug", 0.012f}, {"figure", 0.04f}, {"ribbed_panel", 0.02f}, {"duck", 0.02f}};

void BM_Model(benchmark::State& state) {
    const Case c = kCases[state.range(0)];
    const bool material = state.range(1) != 0;
    const int threads = int(state.range(2));
    Mesh mesh = models::make_model(c.model);
    transform_mesh(mesh, {.translation = {0, c.spacing / 2 + 0.002f, 0}});
    World w({.substeps = 10});
    auto exec = make_tbb_executor(threads);
    if (threads > 1) w.set_executor(exec.get());
    w.add_collider({.shape = Plane{{0, 1, 0}, 0}});
    BodySettings b;
    b.name = c.model;
    b.cage = cage::from_mesh(mesh, c.spacing, 26, false, true).cage;
    b.radius = c.spacing / 2;
    if (material) {
        realise_material(b, *material_preset("aluminium"), enclosed_volume(mesh), c.spacing);
    } else {
        b.mass = float(2700 * enclosed_volume(mesh));
        b.link_compliance = 1e-6f;
    }
    const BodyId id = w.add_body(b);
    for (int i = 0; i < 30; ++i) w.step(1.0f / 60);
    double ms = 0;
    for (auto _ : state) {
        const auto t0 = std::chrono::steady_clock::now();
        w.step(1.0f / 60);
        ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    }
    const double frames = double(state.iterations());
    state.SetLabel(std::string(c.model) + (material ? " material" : " links") + (threads > 1 ? " 2 threads" : ""));
    state.counters["particles"] = double(w.particle_count(id));
    state.counters["ms_per_frame"] = ms / frames;
    state.counters["ns_per_particle_substep"] = ms * 1e6 / (frames * 10 * double(w.particle_count(id)));
}
BENCHMARK(BM_Model)->ArgsProduct({{0, 1, 2, 3, 4}, {0, 1}, {1, 2}})->ArgNames({"model", "material", "threads"})->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
