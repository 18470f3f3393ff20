// The cube-N hit of issue 8, in pbdeform and in Bullet 3.24's btSoftBody, in one run.
//
// Scene: N^3 particles on a 0.1 m lattice, 1 g each, links to the 26 neighbours (each pair
// once) with compliance 1e-5, bottom 0.5 m above a static ground, gravity -9.81. At
// t = 0.5 s a 10 kg rigid sphere of radius 0.3 m appears 0.2 m (surface to face) to the
// cube's -x side at the mid-height of the resting cube, moving +x at 10 m/s. 2 s at 60 Hz.
// pbdeform: 10 substeps x 1 iteration. Bullet: piterations 10, one step per frame.
//
// One benchmark iteration runs the whole scene from scratch; only World::step /
// stepSimulation is timed (manual time). Counters: ms per frame, ns per link projection
// (pbdeform: step / (links x substeps x iterations); Bullet: step / (links x piterations))
// and whether the cube survived: no lattice tetrahedron (5 per cell) inverted at the end,
// and the ball never inside or through the cube.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <ctime>
#include <cmath>
#include <memory>
#include <thread>
#include <vector>

#include "pbdeform/cage.h"
#include "pbdeform/world.h"

#if PBDEFORM_BENCH_BULLET
#include <BulletSoftBody/btSoftBody.h>
#include <BulletSoftBody/btSoftBodyRigidBodyCollisionConfiguration.h>
#include <BulletSoftBody/btSoftRigidDynamicsWorld.h>
#include <btBulletDynamicsCommon.h>
#endif

using namespace pbdeform;

namespace {

constexpr float kSpacing = 0.1f, kParticleMass = 0.001f, kCompliance = 1e-5f, kRadius = 0.05f;
constexpr float kBallRadius = 0.3f, kBallMass = 10, kBallSpeed = 10, kSpawn = 0.5f;
constexpr float kDt = 1.0f / 60;
constexpr int kFrames = 120;  // 2 s
constexpr int kSubsteps = 10, kIterations = 1, kBulletIterations = 10;

struct Scene {
    Cage cage;
    std::vector<Tet> tets;  // 5 per lattice cell, positive at rest
    Vec3 ball_start;
};

Scene make_scene(int n) {
    Scene s;
    const float side = kSpacing * float(n - 1);
    s.cage = cage::lattice({-side / 2, 0.5f, -side / 2}, {side / 2, 0.5f + side, side / 2}, kSpacing, 26);
    s.tets = cage::lattice_tets(s.cage.lattice_dims);
    // The cube has landed by 0.5 s (its bottom particles rest at the contact radius).
    s.ball_start = {-side / 2 - 0.2f - kBallRadius, kRadius + side / 2, 0};
    return s;
}

// What the survival check watches, frame by frame, whatever engine moved the particles.
struct Survival {
    float deepest = 0;        // deepest a particle centre got inside the ball's surface (m)
    bool through = false;     // the ball centre passed the cube's centre of mass along x
    std::size_t inverted = 0; // lattice tets with volume <= 0 at the end

    template <class Pos>
    void watch(std::size_t count, Pos pos, Vec3 ball) {
        double cx = 0;
        float nearest2 = 1e30f;
        for (std::size_t i = 0; i < count; ++i) {
            const Vec3 p = pos(i);
            cx += double(p.x);
            nearest2 = std::min(nearest2, length2(p - ball));
        }
        deepest = std::max(deepest, kBallRadius - std::sqrt(nearest2));
        through = through || double(ball.x) > cx / double(count);
    }
    template <class Pos>
    void finish(const std::vector<Tet>& tets, Pos pos) {
        for (const Tet& t : tets) {
            const Vec3 a = pos(t[0]), b = pos(t[1]), c = pos(t[2]), d = pos(t[3]);
            if (!(dot(b - a, cross(c - a, d - a)) > 0)) ++inverted;
        }
    }
    // Inside: a particle centre more than half the ball's radius deep (a contact leaves
    // them at the ball's surface plus their radius; 0.15 m is a ball in the lattice).
    bool survived() const { return inverted == 0 && !through && deepest < 0.5f * kBallRadius; }
};

void report(benchmark::State& state, double step_s, double cpu_s, std::size_t particles, std::size_t links, int projections_per_link,
            const Survival& sv) {
    const double frames = double(state.iterations()) * kFrames;
    state.counters["particles"] = double(particles);
    state.counters["links"] = double(links);
    state.counters["ms_per_frame"] = step_s * 1e3 / frames;
    state.counters["ns_per_link"] = step_s * 1e9 / (frames * double(links) * projections_per_link);
    state.counters["cpu_ms_per_frame"] = cpu_s * 1e3 / frames;
    state.counters["survived"] = sv.survived() ? 1 : 0;
    state.counters["inverted_tets"] = double(sv.inverted);
    state.counters["ball_depth_m"] = sv.deepest;
}

double seconds(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// Process CPU time: on a loaded machine, a one-thread run's CPU time is the steadier figure.
double cpu_seconds() {
    timespec t{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
    return double(t.tv_sec) + 1e-9 * double(t.tv_nsec);
}

// The scene in pbdeform, ready to step.
struct PbdeformRun {
    World w{{.substeps = kSubsteps, .iterations = kIterations}};
    BodyId body;
    ColliderId ball;
    PbdeformRun(const Scene& scene, TaskExecutor* exec) {
        if (exec) w.set_executor(exec);
        BodySettings b;
        b.name = "cube";
        b.cage = scene.cage;
        b.mass = kParticleMass * float(scene.cage.positions.size());
        b.radius = kRadius;
        b.link_compliance = kCompliance;
        body = w.add_body(b);
        w.add_collider({Plane{{0, 1, 0}, 0}});
        ball = w.add_collider({.shape = Sphere{scene.ball_start, kBallRadius},
                               .motion = Motion::dynamic,
                               .mass = kBallMass,
                               .velocity = {kBallSpeed, 0, 0},
                               .spawn_time = kSpawn});
    }
    double step() {  // seconds
        const auto t0 = std::chrono::steady_clock::now();
        w.step(kDt);
        return seconds(t0);
    }
};

// Two runs' frames alternated in blocks of 10, whichever went second going first in the next
// block: both then sample the same phases of a shared host, which moves whole runs by up to
// 1.5x. Adds each run's step times to its total; returns the two together.
template <class A, class B>
double alternate_frames(A& a, B& b, double& a_total, double& b_total) {
    constexpr int kBlock = 10;
    double run = 0;
    for (int f0 = 0; f0 < kFrames; f0 += kBlock)
        for (int turn = 0; turn < 2; ++turn) {
            const bool a_now = (turn == 0) == ((f0 / kBlock) % 2 == 0);
            for (int f = f0; f < std::min(f0 + kBlock, kFrames); ++f) {
                const double t = a_now ? a.step() : b.step();
                (a_now ? a_total : b_total) += t;
                run += t;
            }
        }
    return run;
}

void BM_PbdeformHit(benchmark::State& state) {
    const int n = int(state.range(0)), threads = int(state.range(1));
    const Scene scene = make_scene(n);
    std::unique_ptr<TaskExecutor> exec = threads > 1 ? make_tbb_executor(threads) : nullptr;
    std::array<double, 3> phase{};
    double total = 0, cpu = 0;
    Survival sv;
    std::size_t particles = 0, links = 0;
    for (auto _ : state) {
        PbdeformRun r(scene, exec.get());
        World& w = r.w;
        sv = {};
        double run = 0;
        phase = {};
        for (int f = 0; f < kFrames; ++f) {
            const double c0 = cpu_seconds();
            run += r.step();
            cpu += cpu_seconds() - c0;
            const StepTimings& st = w.last_step_timings();
            phase[0] += st.constraints_ms, phase[1] += st.collision_ms, phase[2] += st.integrate_ms;
            if (w.time() > double(kSpawn)) {
                const std::vector<Vec3> x = w.positions(r.body);
                sv.watch(x.size(), [&](std::size_t i) { return x[i]; }, w.collider_state(r.ball).position);
            }
        }
        const std::vector<Vec3> x = w.positions(r.body);
        sv.finish(scene.tets, [&](std::size_t i) { return x[i]; });
        state.SetIterationTime(run);
        total += run;
        particles = w.particle_count(), links = w.link_count();
    }
    report(state, total, cpu, particles, links, kSubsteps * kIterations, sv);
    // Where the last run's step time went (wall clock, shares of the three phases).
    const double all = phase[0] + phase[1] + phase[2] + 1e-12;
    state.counters["links_share"] = phase[0] / all;
    state.counters["contacts_share"] = phase[1] / all;
    state.counters["integrate_share"] = phase[2] / all;
}

#if PBDEFORM_BENCH_BULLET
// Bullet's soft body: nodes with the same masses, one link per pbdeform link pair, linear
// stiffness from the compliance at Bullet's step (k = w / (w + alpha / dt^2), 0.99998 here:
// effectively rigid links in both engines), a btSphereShape rigid ball and a static box as
// the ground (its top face at y = 0), soft-rigid contacts by the default SDF_RS.
struct BulletRun {
    btSoftBodyRigidBodyCollisionConfiguration config;
    btCollisionDispatcher dispatcher{&config};
    btDbvtBroadphase broadphase;
    btSequentialImpulseConstraintSolver solver;
    btSoftRigidDynamicsWorld world{&dispatcher, &broadphase, &solver, &config};
    btBoxShape ground_shape{{50, 1, 50}};
    btDefaultMotionState ground_motion{btTransform(btQuaternion::getIdentity(), {0, -1, 0})};
    btRigidBody ground{0, &ground_motion, &ground_shape};
    std::vector<btVector3> xs;
    std::unique_ptr<btSoftBody> soft;
    btSphereShape ball_shape{kBallRadius};
    btDefaultMotionState ball_motion;
    std::unique_ptr<btRigidBody> ball;
    bool spawned = false;
    int frame = 0;

    explicit BulletRun(const Scene& scene)
        : ball_motion(btTransform(btQuaternion::getIdentity(), {scene.ball_start.x, scene.ball_start.y, scene.ball_start.z})) {
        world.setGravity({0, -9.81f, 0});
        btSoftBodyWorldInfo& info = world.getWorldInfo();
        info.m_gravity = {0, -9.81f, 0};
        info.air_density = 0;
        info.m_sparsesdf.Initialize();
        ground.setFriction(0.5f);
        world.addRigidBody(&ground);

        std::vector<btScalar> ms(scene.cage.positions.size(), kParticleMass);
        for (const Vec3& p : scene.cage.positions) xs.emplace_back(p.x, p.y, p.z);
        soft = std::make_unique<btSoftBody>(&info, int(xs.size()), xs.data(), ms.data());
        const float w_sum = 2 / kParticleMass;
        soft->m_materials[0]->m_kLST = w_sum / (w_sum + kCompliance / (kDt * kDt));
        for (const Link& l : scene.cage.links) soft->appendLink(int(l[0]), int(l[1]));
        soft->m_cfg.piterations = kBulletIterations;
        soft->m_cfg.kDF = 0.5f;
        soft->m_cfg.kDP = 0;
        soft->getCollisionShape()->setMargin(kRadius);
        // Bullet's own demos shuffle the links: its Gauss-Seidel in generation order is the
        // unstable sweep of docs/design.md.
        soft->randomizeConstraints();
        soft->setActivationState(DISABLE_DEACTIVATION);
        world.addSoftBody(soft.get());

        btVector3 inertia;
        ball_shape.calculateLocalInertia(kBallMass, inertia);
        ball = std::make_unique<btRigidBody>(kBallMass, &ball_motion, &ball_shape, inertia);
        ball->setFriction(0.5f);
        ball->setLinearVelocity({kBallSpeed, 0, 0});
        ball->setActivationState(DISABLE_DEACTIVATION);
    }
    ~BulletRun() {
        if (spawned) world.removeRigidBody(ball.get());
        world.removeSoftBody(soft.get());
        world.removeRigidBody(&ground);
    }
    BulletRun(const BulletRun&) = delete;
    BulletRun& operator=(const BulletRun&) = delete;

    double step() {  // seconds
        // pbdeform spawns the ball in the first substep of frame 30 (t = 0.5 s).
        if (!spawned && frame == int(std::lround(kSpawn / kDt))) {
            world.addRigidBody(ball.get());
            spawned = true;
        }
        ++frame;
        const auto t0 = std::chrono::steady_clock::now();
        world.stepSimulation(kDt, 1, kDt);
        return seconds(t0);
    }
    Vec3 node(std::size_t i) const {
        const btVector3& p = soft->m_nodes[int(i)].m_x;
        return Vec3{p.x(), p.y(), p.z()};
    }
};

void BM_BulletHit(benchmark::State& state) {
    const int n = int(state.range(0));
    const Scene scene = make_scene(n);
    double total = 0, cpu = 0;
    Survival sv;
    std::size_t particles = 0, links = 0;
    for (auto _ : state) {
        BulletRun r(scene);
        sv = {};
        double run = 0;
        const auto node = [&](std::size_t i) { return r.node(i); };
        for (int f = 0; f < kFrames; ++f) {
            const double c0 = cpu_seconds();
            run += r.step();
            cpu += cpu_seconds() - c0;
            if (r.spawned) {
                const btVector3& c = r.ball->getWorldTransform().getOrigin();
                sv.watch(r.xs.size(), node, {c.x(), c.y(), c.z()});
            }
        }
        sv.finish(scene.tets, node);
        state.SetIterationTime(run);
        total += run;
        particles = std::size_t(r.soft->m_nodes.size()), links = std::size_t(r.soft->m_links.size());
    }
    report(state, total, cpu, particles, links, kBulletIterations, sv);
}

// Both engines in one run, their frames alternated (alternate_frames). Counters: each
// engine's ns per link projection over the run, and their ratio.
void BM_PairedHit(benchmark::State& state) {
    const int n = int(state.range(0));
    const Scene scene = make_scene(n);
    double ours = 0, theirs = 0;
    std::size_t links = 0;
    for (auto _ : state) {
        PbdeformRun p(scene, nullptr);
        BulletRun b(scene);
        state.SetIterationTime(alternate_frames(p, b, ours, theirs));
        links = p.w.link_count();
    }
    const double frames = double(state.iterations()) * kFrames;
    const double ns_ours = ours * 1e9 / (frames * double(links) * kSubsteps * kIterations);
    const double ns_theirs = theirs * 1e9 / (frames * double(links) * kBulletIterations);
    state.counters["links"] = double(links);
    state.counters["ns_per_link"] = ns_ours;
    state.counters["bullet_ns_per_link"] = ns_theirs;
    state.counters["ratio"] = ns_theirs / ns_ours;
}
#endif

// One thread against two in one run: the same scene in two worlds, one on the calling thread
// and one on two workers, their frames alternated (alternate_frames), so both sample the
// same phases of the shared host (BM_PbdeformHit's /1 and /2 runs apart can land in
// different ones). The worlds' results are the same bits; the counter `speedup` is the
// one-thread world's time over the two-thread world's.
void BM_PairedThreads(benchmark::State& state) {
    const int n = int(state.range(0));
    const Scene scene = make_scene(n);
    const std::unique_ptr<TaskExecutor> exec = make_tbb_executor(2);
    double one = 0, two = 0;
    for (auto _ : state) {
        PbdeformRun serial(scene, nullptr), parallel(scene, exec.get());
        state.SetIterationTime(alternate_frames(serial, parallel, one, two));
    }
    const double frames = double(state.iterations()) * kFrames;
    state.counters["one_thread_ms"] = one * 1e3 / frames;
    state.counters["two_threads_ms"] = two * 1e3 / frames;
    state.counters["speedup"] = one / two;
}

// What the machine gives two threads right now. Argument 0: a compute loop (no memory
// traffic) on one thread, then the same on two at once: 2 means two whole cores. 1: one
// streaming pass over 4 MB (a cube-24 step's working set, past each core's L2) on one
// thread, then split in halves over two: what the cores get from the memory they share,
// the ceiling of a speedup for memory-bound stages. bench.sh quotes both next to every
// two-thread figure.
double compute_loop(long n) {
    double a = 1.0001, b = 0;
    for (long i = 0; i < n; ++i) b = b * a + 1e-9, a = a * 0.9999999 + 1e-7;
    return a + b;
}

void stream_loop(double* a, const double* b, std::size_t begin, std::size_t end, int passes) {
    for (int r = 0; r < passes; ++r)
        for (std::size_t i = begin; i < end; ++i) a[i] = b[i] * 1.0001 + a[i];
}

void BM_TwoThreadProbe(benchmark::State& state) {
    const bool stream = state.range(0) == 1;
    constexpr long kLoop = 100'000'000;
    constexpr std::size_t kDoubles = (4u << 20) / 8 / 2;  // a and b: 4 MB together
    constexpr int kPasses = 400;
    std::vector<double> a(kDoubles, 1), b(kDoubles, 2);
    stream_loop(a.data(), b.data(), 0, kDoubles, 1);  // warm
    double parallelism = 0;
    volatile double sink = 0;
    for (auto _ : state) {
        if (stream) {
            auto t0 = std::chrono::steady_clock::now();
            stream_loop(a.data(), b.data(), 0, kDoubles, kPasses);
            const double one = seconds(t0);
            t0 = std::chrono::steady_clock::now();
            std::thread worker([&] { stream_loop(a.data(), b.data(), kDoubles / 2, kDoubles, kPasses); });
            stream_loop(a.data(), b.data(), 0, kDoubles / 2, kPasses);
            worker.join();
            const double two = seconds(t0);
            state.SetIterationTime(two);
            parallelism = one / two;
            sink = sink + a[0];
        } else {
            auto t0 = std::chrono::steady_clock::now();
            sink = sink + compute_loop(kLoop);
            const double one = seconds(t0);
            t0 = std::chrono::steady_clock::now();
            double other = 0;
            std::thread worker([&] { other = compute_loop(kLoop); });
            sink = sink + compute_loop(kLoop);
            worker.join();
            sink = sink + other;
            const double two = seconds(t0);
            state.SetIterationTime(two);
            parallelism = 2 * one / two;
        }
    }
    state.SetLabel(stream ? "streaming 4 MB" : "compute");
    state.counters["parallelism"] = parallelism;
}

}  // namespace

BENCHMARK(BM_TwoThreadProbe)->Arg(0)->Arg(1)->Iterations(1)->UseManualTime()->Unit(benchmark::kMillisecond);

// Peers on the sizes the issue compares, then the scaling run and the thread speedup.
BENCHMARK(BM_PbdeformHit)->ArgsProduct({{10, 16, 24, 32, 48}, {1, 2}})->Iterations(1)->UseManualTime()->Unit(benchmark::kMillisecond);
#if PBDEFORM_BENCH_BULLET
BENCHMARK(BM_BulletHit)->Arg(10)->Arg(16)->Arg(24)->Iterations(1)->UseManualTime()->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PairedHit)->Arg(16)->Arg(24)->Iterations(1)->UseManualTime()->Unit(benchmark::kMillisecond);
#endif
BENCHMARK(BM_PairedThreads)->Arg(24)->Arg(48)->Iterations(1)->UseManualTime()->Unit(benchmark::kMillisecond);
BENCHMARK_MAIN();
