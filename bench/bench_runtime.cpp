// What a game's frame pays for the World's runtime API: bodies far apart (culled from the
// particle-pair search), adding a prop into a populated world, ray casts.
#include <benchmark/benchmark.h>

#include <vector>

#include "pbdeform/asset.h"
#include "pbdeform/cage.h"
#include "pbdeform/mesh.h"
#include "pbdeform/world.h"

using namespace pbdeform;

namespace {

// A 1000-particle lattice prop (10^3, 5 cm cells) with its lowest corner at `at`.
BodySettings prop(Vec3 at, bool collide) {
    BodySettings b;
    b.name = "prop";
    b.cage = cage::lattice(at, at + Vec3{0.45f, 0.45f, 0.45f}, 0.05f, 26);
    b.mass = 5;
    b.radius = 0.025f;
    b.link_compliance = 1e-5f;
    b.collide_with_bodies = collide;
    return b;
}

// Five props 3 m apart on the ground, with particle-pair contacts on (arg 1) or off (0).
void BM_FarApartBodies(benchmark::State& state) {
    World w;
    for (int k = 0; k < 5; ++k) w.add_body(prop({3.0f * float(k), 0.05f, 0}, state.range(0) != 0));
    w.add_collider({Plane{{0, 1, 0}, 0}});
    for (int i = 0; i < 30; ++i) w.step(1.0f / 60);
    for (auto _ : state) w.step(1.0f / 60);
}
BENCHMARK(BM_FarApartBodies)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

// The spawned body: a 2,000-particle lattice (20 x 10 x 10).
BodySettings spawned() {
    BodySettings b;
    b.cage = cage::lattice({0, 2, 0}, {0.95f, 2.45f, 0.45f}, 0.05f, 26);
    b.mass = 10;
    b.radius = 0.025f;
    return b;
}

// A world of `others` 1,000-particle props, added as one batch.
void fill(World& w, int others) {
    std::vector<BodySettings> bodies;
    for (int k = 0; k < others; ++k) bodies.push_back(prop({1.0f * float(k % 5), 0.05f, 1.0f * float(k / 5)}, true));
    if (!bodies.empty()) w.add_bodies(bodies);
}

// Adding the spawned body into a world of `range(0)` props, against building that body's
// world alone (range 0).
void BM_AddBody(benchmark::State& state) {
    const BodySettings added = spawned();
    for (auto _ : state) {
        state.PauseTiming();
        World w;
        fill(w, int(state.range(0)));
        state.ResumeTiming();
        benchmark::DoNotOptimize(w.add_body(added));
    }
}
BENCHMARK(BM_AddBody)->Arg(0)->Arg(20)->Unit(benchmark::kMillisecond);

// Taking it out again: of a world of `range(0)` props, against of its own.
void BM_RemoveBody(benchmark::State& state) {
    const BodySettings added = spawned();
    for (auto _ : state) {
        state.PauseTiming();
        World w;
        fill(w, int(state.range(0)));
        const BodyId id = w.add_body(added);
        state.ResumeTiming();
        w.remove_body(id);
    }
}
BENCHMARK(BM_RemoveBody)->Arg(0)->Arg(20)->Unit(benchmark::kMillisecond);

// A ray down onto a 1000-particle prop among 20 (surface triangles where the cage has them).
void BM_RayCast(benchmark::State& state) {
    World w;
    std::vector<BodySettings> bodies;
    for (int k = 0; k < 20; ++k) bodies.push_back(prop({1.0f * float(k % 5), 0.05f, 1.0f * float(k / 5)}, true));
    w.add_bodies(bodies);
    for (auto _ : state) benchmark::DoNotOptimize(w.ray_cast({0.2f, 5, 0.2f}, {0, -1, 0}, 100));
}
BENCHMARK(BM_RayCast)->Unit(benchmark::kMicrosecond);

// A 50 cm crate with a render mesh of ~20k vertices: making its asset (voxelising at 5 cm,
// colouring, binding the skin) against placing 50 instances of it (add_instances + a skin
// copy each).
Mesh crate_mesh() { return make_rounded_box({0.25f, 0.25f, 0.25f}, 0.05f, 10); }

BodyAsset crate_asset(const Mesh& mesh) {
    BodySettings b;
    b.cage = cage::from_mesh(mesh, 0.05f, 26, false, true).cage;
    b.mass = 20;
    b.radius = 0.025f;
    b.link_compliance = 1e-5f;
    return make_body_asset(b, &mesh);
}

void BM_MakeAsset(benchmark::State& state) {
    const Mesh mesh = crate_mesh();
    for (auto _ : state) benchmark::DoNotOptimize(crate_asset(mesh));
    state.counters["vertices"] = double(mesh.positions.size());
}
BENCHMARK(BM_MakeAsset)->Unit(benchmark::kMillisecond);

void BM_Place50Instances(benchmark::State& state) {
    const BodyAsset asset = crate_asset(crate_mesh());
    std::vector<Transform> poses(50);
    for (int k = 0; k < 50; ++k) poses[std::size_t(k)].translation = {1.0f * float(k % 10), 0.3f, 1.0f * float(k / 10)};
    for (auto _ : state) {
        World w;
        const auto ids = w.add_instances(asset.body, poses);
        std::vector<Skin> skins(ids.size(), *asset.skin);
        for (std::size_t k = 0; k < skins.size(); ++k) skins[k].reset_rotations(poses[k].rotation);
        benchmark::DoNotOptimize(skins.data());
    }
    state.counters["particles"] = double(50 * asset.body.cage.positions.size());
}
BENCHMARK(BM_Place50Instances)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
