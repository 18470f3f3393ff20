// Skinning costs: binding, per-frame update, particle-frame rotation extraction, tearing.
// Scene: a 16^3 particle lattice over [-0.5, 0.5]^3 with 26-neighbour links, and a
// rounded-box render mesh of about 100k vertices over it.
#include <benchmark/benchmark.h>

#include <array>
#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "pbdeform/executor.h"
#include "pbdeform/mesh.h"
#include "pbdeform/rotation.h"
#include "pbdeform/skin.h"

namespace {

using namespace pbdeform;

struct Scene {
    std::vector<Vec3> rest;
    std::vector<std::array<uint32_t, 2>> links;
    std::vector<Vec3> pose[2];  // two deformed poses, alternated so warm starts keep working
    Mesh mesh;
};

Vec3 deform(Vec3 p, float amount) {
    const float angle = amount * p.y * 1.5f;
    const float c = std::cos(angle), s = std::sin(angle);
    return {c * p.x - s * p.z + amount * 0.1f * p.y * p.y, p.y * (1 + 0.2f * amount), s * p.x + c * p.z};
}

const Scene& scene() {
    static const Scene s = [] {
        Scene sc;
        const int n = 16;
        const float h = 1.0f / float(n - 1);
        auto id = [n](int i, int j, int k) { return uint32_t((k * n + j) * n + i); };
        for (int k = 0; k < n; ++k)
            for (int j = 0; j < n; ++j)
                for (int i = 0; i < n; ++i) sc.rest.push_back({-0.5f + h * float(i), -0.5f + h * float(j), -0.5f + h * float(k)});
        for (int k = 0; k < n; ++k)
            for (int j = 0; j < n; ++j)
                for (int i = 0; i < n; ++i)
                    for (int dk = -1; dk <= 1; ++dk)
                        for (int dj = -1; dj <= 1; ++dj)
                            for (int di = -1; di <= 1; ++di) {
                                const int a = i + di, b = j + dj, c = k + dk;
                                if (a < 0 || b < 0 || c < 0 || a >= n || b >= n || c >= n) continue;
                                if (id(a, b, c) > id(i, j, k)) sc.links.push_back({id(i, j, k), id(a, b, c)});
                            }
        for (Vec3 p : sc.rest) {
            sc.pose[0].push_back(deform(p, 0.8f));
            sc.pose[1].push_back(deform(p, 0.9f));
        }
        sc.mesh = make_rounded_box({0.5f, 0.5f, 0.5f}, 0.1f, 22);  // ~109k vertices
        return sc;
    }();
    return s;
}

void BM_Bind(benchmark::State& state) {
    const Scene& s = scene();
    for (auto _ : state) {
        Skin skin(s.mesh, s.rest, s.links, {.max_influences = int(state.range(0))});
        benchmark::DoNotOptimize(skin.influence_weights().data());
    }
    state.counters["vertices"] = double(s.mesh.positions.size());
}
BENCHMARK(BM_Bind)->Arg(4)->Unit(benchmark::kMillisecond);

// Args: {method (0 LBS, 1 DQS), threads}. threads 1: no executor (serial, the calling
// thread); more: a oneTBB executor of that many threads, timed in real time.
void BM_SkinUpdate(benchmark::State& state) {
    const Scene& s = scene();
    const auto method = state.range(0) == 0 ? SkinSettings::Method::linear : SkinSettings::Method::dual_quaternion;
    const int threads = int(state.range(1));
    const std::unique_ptr<TaskExecutor> exec = threads > 1 ? make_tbb_executor(threads) : nullptr;
    Skin skin(s.mesh, s.rest, s.links, {.max_influences = 4, .method = method});
    skin.update(s.pose[0], exec.get());
    int frame = 0;
    for (auto _ : state) {
        skin.update(s.pose[++frame & 1], exec.get());
        benchmark::DoNotOptimize(skin.positions().data());
    }
    state.SetLabel(std::string(state.range(0) == 0 ? "LBS" : "DQS") + ", " + std::to_string(threads) + " thread" +
                   (threads > 1 ? "s" : ""));
    state.counters["vertices"] = double(s.mesh.positions.size());
    // Time of the whole update (particle frames included) per vertex, shown in ns.
    state.counters["ns_per_vertex"] = benchmark::Counter(double(s.mesh.positions.size()),
                                                         benchmark::Counter::kIsIterationInvariantRate |
                                                             benchmark::Counter::kInvert);
}
BENCHMARK(BM_SkinUpdate)->Args({0, 1})->Args({1, 1})->Unit(benchmark::kMillisecond);
BENCHMARK(BM_SkinUpdate)->Args({0, 2})->Args({1, 2})->UseRealTime()->Unit(benchmark::kMillisecond);

// The whole particle-frame pass of Skin::update (A_i from 26 neighbours, extraction,
// rotation matrix): a skin with no vertices does nothing else.
void BM_ParticleFrames(benchmark::State& state) {
    const Scene& s = scene();
    const Mesh empty;
    Skin skin(empty, s.rest, s.links, {.rotation_iterations = int(state.range(0))});
    skin.update(s.pose[0]);
    int frame = 0;
    for (auto _ : state) {
        skin.update(s.pose[++frame & 1]);
        benchmark::DoNotOptimize(skin.rotations().data());
    }
    state.counters["per_particle"] = benchmark::Counter(double(s.rest.size()),
                                                        benchmark::Counter::kIsIterationInvariantRate |
                                                            benchmark::Counter::kInvert);
}
BENCHMARK(BM_ParticleFrames)->Arg(4)->Arg(10)->Unit(benchmark::kMicrosecond);

// extract_rotations alone over the lattice's frames, warm-started from the other pose.
struct Frames {
    std::vector<Mat3> a;
    std::vector<Quat> start;
};
const Frames& frames() {
    static const Frames f = [] {
        const Scene& s = scene();
        const Mesh empty;
        Skin a(empty, s.rest, s.links, {.rotation_iterations = 30});
        a.update(s.pose[0]);
        Frames out;
        out.start.assign(a.rotations().begin(), a.rotations().end());
        // A_i of pose 1, rebuilt as the Skin does.
        std::vector<std::vector<uint32_t>> nb(s.rest.size());
        for (auto l : s.links) {
            nb[l[0]].push_back(l[1]);
            nb[l[1]].push_back(l[0]);
        }
        for (std::size_t i = 0; i < s.rest.size(); ++i) {
            Mat3 m = Mat3::zero();
            for (uint32_t j : nb[i]) {
                const Vec3 d = s.rest[j] - s.rest[i];
                const float inv = 1.0f / length(d);
                add_outer(m, (s.pose[1][j] - s.pose[1][i]) * inv, d * inv, 1.0f);
            }
            out.a.push_back(m);
        }
        return out;
    }();
    return f;
}

void BM_ExtractRotationsBatch(benchmark::State& state) {
    const Frames& f = frames();
    std::vector<Quat> q = f.start;
    for (auto _ : state) {
        std::copy(f.start.begin(), f.start.end(), q.begin());
        extract_rotations(f.a, q, int(state.range(0)));
        benchmark::DoNotOptimize(q.data());
    }
    state.counters["per_particle"] = benchmark::Counter(double(f.a.size()),
                                                        benchmark::Counter::kIsIterationInvariantRate |
                                                            benchmark::Counter::kInvert);
}
BENCHMARK(BM_ExtractRotationsBatch)->Arg(4)->Arg(10)->Unit(benchmark::kMicrosecond);

void BM_ExtractRotationScalar(benchmark::State& state) {
    const Frames& f = frames();
    std::vector<Quat> q = f.start;
    for (auto _ : state) {
        std::copy(f.start.begin(), f.start.end(), q.begin());
        for (std::size_t i = 0; i < q.size(); ++i) extract_rotation(f.a[i], q[i], int(state.range(0)));
        benchmark::DoNotOptimize(q.data());
    }
    state.counters["per_particle"] = benchmark::Counter(double(f.a.size()),
                                                        benchmark::Counter::kIsIterationInvariantRate |
                                                            benchmark::Counter::kInvert);
}
BENCHMARK(BM_ExtractRotationScalar)->Arg(4)->Arg(10)->Unit(benchmark::kMicrosecond);

// Tearing: the lattice cut in two at x = 0 (the 2,116 links across it snap).
std::vector<std::uint32_t> cut_links(const Scene& s) {
    std::vector<std::uint32_t> cut;
    for (std::uint32_t l = 0; l < s.links.size(); ++l)
        if ((s.rest[s.links[l][0]].x < 0) != (s.rest[s.links[l][1]].x < 0)) cut.push_back(l);
    return cut;
}

Skin untorn_skin() {
    const Scene& s = scene();
    Skin k(s.mesh, s.rest, s.links, {.max_influences = 4, .tear = true});
    k.update(s.pose[0]);
    return k;
}

// Arg 0: the tearing alone (break_links: pieces, bindings, triangles); 1: break_links and the
// update that follows. A skin bound afresh per iteration, outside the timing.
void BM_TearAfterBreak(benchmark::State& state) {
    const Scene& s = scene();
    const std::vector<std::uint32_t> cut = cut_links(s);
    std::size_t copies = 0;
    for (auto _ : state) {
        state.PauseTiming();
        Skin skin = untorn_skin();
        state.ResumeTiming();
        skin.break_links(cut);
        if (state.range(0) == 1) skin.update(s.pose[1]);
        benchmark::DoNotOptimize(skin.positions().data());
        state.PauseTiming();
        copies = skin.vertex_count() - skin.rest_vertex_count();
        state.ResumeTiming();
    }
    state.SetLabel(state.range(0) == 0 ? "break_links" : "break_links + update");
    state.counters["links_cut"] = double(cut.size());
    state.counters["copies"] = double(copies);
}
BENCHMARK(BM_TearAfterBreak)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

// What a skin without tearing would do instead: bind the whole mesh again to the links left,
// then update (and its mesh would still be one piece).
void BM_RebindAfterBreak(benchmark::State& state) {
    const Scene& s = scene();
    const std::vector<std::uint32_t> cut = cut_links(s);
    std::vector<std::array<uint32_t, 2>> left;
    for (std::uint32_t l = 0, c = 0; l < s.links.size(); ++l)
        if (c < cut.size() && cut[c] == l) ++c;
        else left.push_back(s.links[l]);
    for (auto _ : state) {
        Skin skin(s.mesh, s.rest, left, {.max_influences = 4});
        skin.update(s.pose[1]);
        benchmark::DoNotOptimize(skin.positions().data());
    }
}
BENCHMARK(BM_RebindAfterBreak)->Unit(benchmark::kMillisecond);

// A torn skin's update once nothing more breaks, against the same skin untorn: the copies cost
// their vertices' blend, nothing else.
void BM_TornSkinUpdate(benchmark::State& state) {
    const Scene& s = scene();
    Skin skin = untorn_skin();
    if (state.range(0) == 1) skin.break_links(cut_links(s));
    int frame = 0;
    for (auto _ : state) {
        skin.update(s.pose[++frame & 1]);
        benchmark::DoNotOptimize(skin.positions().data());
    }
    state.SetLabel(state.range(0) == 1 ? "torn in two" : "untorn");
    state.counters["vertices"] = double(skin.vertex_count());
}
BENCHMARK(BM_TornSkinUpdate)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
