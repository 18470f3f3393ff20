// A game scene: examples/game_scene.json, 20 plastic crates (the ribbed crate mesh of 21,602
// vertices, scaled 0.8-1.3, voxelised at 5 cm) on the ground, each skinned with its mesh, hit
// in turn by 6 balls of 10 kg at 10 m/s; 60 Hz, 10 substeps, 2.5 s. Frame = World::step plus
// every crate's Skin::update.
//
// One run steps, their frames alternated in blocks of 10 so all sample the same phases of a
// shared host: the scene on one thread, the scene on two (its skins updated on the two as
// well), the scene with elastic links (plasticity's cost: the difference of the constraint
// phase), and each crate alone (its ground and the ball aimed at it, its skin). Counters: ms
// per frame of each, the one-thread split (links and materials = the constraint phase less
// plasticity; contacts = the collision phase; integration; plasticity; skinning), the
// two-thread speedup and the scene's cost against the sum of its crates alone.
#include <benchmark/benchmark.h>

#include <chrono>
#include <ctime>
#include <filesystem>
#include <limits>
#include <memory>
#include <optional>
#include <vector>

#include "pbdeform/executor.h"
#include "pbdeform/scene.h"
#include "pbdeform/skin.h"
#include "pbdeform/world.h"

using namespace pbdeform;

namespace {

const io::Scene& game_scene() {
    static const io::Scene scene = [] {
        auto r = io::load_scene(std::filesystem::path(PBDEFORM_SOURCE_DIR) / "examples" / "game_scene.json");
        if (!r.ok()) throw std::runtime_error(r.errors.empty() ? "game_scene.json" : r.errors.front());
        return *r.scene;
    }();
    return scene;
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// What a run of frames cost, summed over its frames (ms).
struct Cost {
    double frame = 0, constraints = 0, collision = 0, integrate = 0, skin = 0;
};

// A world with skins for some of its bodies, stepped frame by frame.
struct Run {
    World w;
    std::vector<BodyId> skinned;
    std::vector<Skin> skins;
    TaskExecutor* exec = nullptr;
    Cost cost;

    explicit Run(World world) : w(std::move(world)) {}
    void step(float dt) {
        const auto t0 = std::chrono::steady_clock::now();
        w.step(dt);
        const auto t1 = std::chrono::steady_clock::now();
        for (std::size_t k = 0; k < skins.size(); ++k) skins[k].update(w, skinned[k], exec);
        const double skin_ms = seconds_since(t1) * 1e3;
        cost.frame += seconds_since(t0) * 1e3;
        cost.skin += skin_ms;
        const StepTimings& st = w.last_step_timings();
        cost.constraints += st.constraints_ms, cost.collision += st.collision_ms, cost.integrate += st.integrate_ms;
    }
};

void add_skins(Run& r, const io::Scene& s, const std::vector<std::size_t>& bodies) {
    r.skins.reserve(bodies.size());
    for (std::size_t i = 0; i < bodies.size(); ++i) {
        const auto& desc = s.skins[bodies[i]];
        if (!desc) continue;
        r.skinned.push_back(r.w.body_at(i));
        r.skins.emplace_back(desc->mesh, r.w, r.skinned.back(), desc->settings);
    }
}

// The crate a ball is thrown at: the body nearest the line ahead of the ball's centre.
std::size_t target_of(const io::Scene& s, const ColliderSettings& c) {
    const Sphere& ball = std::get<Sphere>(c.shape);
    const Vec3 dir = c.velocity / length(c.velocity);
    std::size_t best = 0;
    float best_d = std::numeric_limits<float>::infinity();
    for (std::size_t b = 0; b < s.bodies.size(); ++b) {
        Vec3 centre{};
        for (const Vec3& p : s.bodies[b].cage.positions) centre = centre + p;
        centre = centre / float(s.bodies[b].cage.positions.size());
        const Vec3 to = centre - ball.center;
        const float along = dot(to, dir);
        if (along <= 0) continue;
        const float off = length(to - dir * along);
        if (off < best_d) best_d = off, best = b;
    }
    return best;
}

// Body b alone: the scene's solver, the body, the fixed colliders and the balls aimed at it.
World alone(const io::Scene& s, std::size_t b) {
    io::Scene one = s;
    one.bodies = {s.bodies[b]};
    one.skins = {s.skins[b]};
    one.mesh_cages = {s.mesh_cages[b]};
    one.materials = {s.materials[b]};
    one.colliders.clear();
    for (const io::SceneCollider& c : s.colliders)
        if (c.settings.motion != Motion::dynamic || target_of(s, c.settings) == b) one.colliders.push_back(c);
    return io::make_world(one);
}

void BM_GameScene(benchmark::State& state) {
    const io::Scene& s = game_scene();
    const float dt = s.solver.dt;
    const int frames = int(std::lround(s.duration / double(dt)));
    const std::unique_ptr<TaskExecutor> two = make_tbb_executor(2);
    std::vector<std::size_t> all(s.bodies.size());
    for (std::size_t b = 0; b < all.size(); ++b) all[b] = b;
    io::Scene elastic_scene = s;
    for (BodySettings& b : elastic_scene.bodies) b.plastic.enabled = false;
    Cost one_c, two_c, elastic_c, alone_c;
    std::size_t particles = 0, vertices = 0;
    for (auto _ : state) {
        Run one(io::make_world(s)), par(io::make_world(s)), elastic(io::make_world(elastic_scene));
        add_skins(one, s, all), add_skins(par, s, all);
        par.w.set_executor(two.get()), par.exec = two.get();
        std::vector<std::unique_ptr<Run>> solo;
        for (std::size_t b = 0; b < s.bodies.size(); ++b) {
            solo.push_back(std::make_unique<Run>(alone(s, b)));
            add_skins(*solo.back(), s, {b});
        }
        constexpr int kBlock = 10;
        for (int f0 = 0; f0 < frames; f0 += kBlock) {
            const int f1 = std::min(frames, f0 + kBlock);
            // Whoever went first goes last in the next block.
            std::vector<Run*> order{&one, &par, &elastic};
            for (auto& r : solo) order.push_back(r.get());
            if ((f0 / kBlock) % 2 == 1) std::reverse(order.begin(), order.end());
            for (Run* r : order)
                for (int f = f0; f < f1; ++f) r->step(dt);
        }
        const auto add = [](Cost& to, const Cost& c) {
            to.frame += c.frame, to.constraints += c.constraints, to.collision += c.collision;
            to.integrate += c.integrate, to.skin += c.skin;
        };
        add(one_c, one.cost), add(two_c, par.cost), add(elastic_c, elastic.cost);
        for (auto& r : solo) add(alone_c, r->cost);
        double run_s = (one.cost.frame + par.cost.frame + elastic.cost.frame) / 1e3;
        for (auto& r : solo) run_s += r->cost.frame / 1e3;
        state.SetIterationTime(run_s);
        particles = one.w.particle_count(), vertices = 0;
        for (const Skin& k : one.skins) vertices += k.vertex_count();
        if (one.w.find_non_finite()) state.SkipWithError("non-finite state");
    }
    const double n = double(state.iterations()) * frames;
    const double plastic_ms = (one_c.constraints - elastic_c.constraints) / n;
    state.counters["particles"] = double(particles);
    state.counters["skin_vertices"] = double(vertices);
    state.counters["one_thread_ms"] = one_c.frame / n;
    state.counters["two_threads_ms"] = two_c.frame / n;
    state.counters["speedup"] = one_c.frame / two_c.frame;
    state.counters["links_ms"] = one_c.constraints / n - plastic_ms;
    state.counters["plasticity_ms"] = plastic_ms;
    state.counters["contacts_ms"] = one_c.collision / n;
    state.counters["integrate_ms"] = one_c.integrate / n;
    state.counters["skinning_ms"] = one_c.skin / n;
    state.counters["two_threads_skinning_ms"] = two_c.skin / n;
    state.counters["elastic_step_ms"] = elastic_c.frame / n;  // no skins
    state.counters["bodies_alone_ms"] = alone_c.frame / n;
    state.counters["scene_over_alone"] = one_c.frame / alone_c.frame;
}
BENCHMARK(BM_GameScene)->Iterations(1)->UseManualTime()->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
