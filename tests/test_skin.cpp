// Skin: binding, rest and rigid exactness, normals, determinism, allocation-free updates.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <new>
#include <random>
#include <thread>
#include <vector>

#include "alloc_counter.h"
#include "pbdeform/mesh.h"
#include "pbdeform/rotation.h"
#include "pbdeform/executor.h"
#include "pbdeform/skin.h"
#include "skinning/skin_kernel.h"
#include "test_util.h"

// Counts heap allocations so a test can check that Skin::update (and World::step, in
// test_speed.cpp) makes none. Replacing the global operator new is program-wide; it only
// counts and forwards to malloc. The counter is shared through alloc_counter.h.
namespace pbdeform_test {
std::atomic<long> g_allocations{0};
}
using pbdeform_test::g_allocations;
void* operator new(std::size_t size) {
    g_allocations.fetch_add(1, std::memory_order_relaxed);
    if (void* p = std::malloc(size ? size : 1)) return p;
    throw std::bad_alloc();
}
// GCC sees the malloc behind new only after replacement and warns on a false mismatch.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
#pragma GCC diagnostic pop

namespace {

using namespace pbdeform;

using TwoThreadExecutor = pbdeform::test::TwoThreadExecutor;

struct Lattice {
    std::vector<Vec3> positions;
    std::vector<std::array<uint32_t, 2>> links;
};

// n^3 particles filling [lo, hi]^3, each linked to its 26 neighbours (every pair once).
Lattice make_lattice(int n, float lo, float hi) {
    Lattice l;
    const float h = (hi - lo) / float(n - 1);
    auto id = [n](int i, int j, int k) { return uint32_t((k * n + j) * n + i); };
    for (int k = 0; k < n; ++k)
        for (int j = 0; j < n; ++j)
            for (int i = 0; i < n; ++i) l.positions.push_back({lo + h * float(i), lo + h * float(j), lo + h * float(k)});
    for (int k = 0; k < n; ++k)
        for (int j = 0; j < n; ++j)
            for (int i = 0; i < n; ++i)
                for (int dk = -1; dk <= 1; ++dk)
                    for (int dj = -1; dj <= 1; ++dj)
                        for (int di = -1; di <= 1; ++di) {
                            const int a = i + di, b = j + dj, c = k + dk;
                            if (a < 0 || b < 0 || c < 0 || a >= n || b >= n || c >= n) continue;
                            if (id(a, b, c) > id(i, j, k)) l.links.push_back({id(i, j, k), id(a, b, c)});
                        }
    return l;
}

Mesh test_box() { return make_rounded_box({0.5f, 0.5f, 0.5f}, 0.1f, 4); }

// A smooth non-rigid deformation: twist about y, bend, stretch.
Vec3 deform(Vec3 p, float amount) {
    const float angle = amount * p.y * 1.5f;
    const float c = std::cos(angle), s = std::sin(angle);
    Vec3 q{c * p.x - s * p.z, p.y * (1 + 0.3f * amount), s * p.x + c * p.z};
    q.x += amount * 0.2f * q.y * q.y;
    return q;
}

float max_distance(std::span<const Vec3> a, std::span<const Vec3> b) {
    float worst = 0;
    for (std::size_t i = 0; i < a.size(); ++i) worst = std::max(worst, length(a[i] - b[i]));
    return worst;
}

const SkinSettings::Method methods[] = {SkinSettings::Method::linear, SkinSettings::Method::dual_quaternion};

TEST(Skin, RestCageGivesRestMesh) {
    const Mesh box = test_box();
    const Lattice cage = make_lattice(9, -0.5f, 0.5f);
    for (auto method : methods) {
        Skin skin(box, cage.positions, cage.links, {.method = method});
        skin.update(cage.positions);
        EXPECT_LT(max_distance(skin.positions(), box.positions), 1e-6f);
        EXPECT_LT(max_distance(skin.normals(), box.normals), 1e-6f);
        for (const Quat& q : skin.rotations()) ASSERT_EQ(q, Quat{});  // exactly the identity
        EXPECT_EQ(skin.mesh().indices, box.indices);
        EXPECT_EQ(skin.mesh().uvs, box.uvs);
    }
}

Vec3 rigid(Vec3 p, Quat r, Vec3 t) { return rotate(r, p) + t; }

// A rigid motion of the cage moves the skin rigidly. With enough iterations for the
// rotations to converge, to float precision; the default 4 iterations lag behind a large
// sudden turn (about (s_max / tr S)^4 of it per update), and converge over further updates.
TEST(Skin, RigidMotionIsRigid) {
    const Mesh box = test_box();
    const Lattice cage = make_lattice(9, -0.5f, 0.5f);
    const Quat r = quat_from_axis_angle({1, 2, 3}, 1.1f);
    const Vec3 t{3, -2, 5};
    std::vector<Vec3> moved;
    for (Vec3 p : cage.positions) moved.push_back(rigid(p, r, t));
    std::vector<Vec3> expected, expected_normals;
    for (std::size_t i = 0; i < box.positions.size(); ++i) {
        expected.push_back(rigid(box.positions[i], r, t));
        expected_normals.push_back(rotate(r, box.normals[i]));
    }
    const float size = 1.0f;
    for (auto method : methods) {
        Skin converged(box, cage.positions, cage.links, {.method = method, .rotation_iterations = 40});
        converged.update(moved);  // cold start
        EXPECT_LT(max_distance(converged.positions(), expected), 1e-5f * size);
        EXPECT_LT(max_distance(converged.normals(), expected_normals), 1e-5f);

        // Defaults: after the rest frame, the cage turns 1.1 rad at once and then holds still.
        Skin skin(box, cage.positions, cage.links, {.method = method});
        skin.update(cage.positions);
        std::vector<float> error;
        for (int frame = 0; frame < 6; ++frame) {
            skin.update(moved);
            error.push_back(max_distance(skin.positions(), expected));
        }
        std::printf("%s, 4 iterations, turned 1.1 rad: max vertex error per update %.2g %.2g %.2g %.2g %.2g %.2g\n",
                    method == SkinSettings::Method::linear ? "LBS" : "DQS", error[0], error[1], error[2], error[3],
                    error[4], error[5]);
        EXPECT_LT(error.back(), 1e-5f * size);
        for (std::size_t f = 1; f < error.size(); ++f) EXPECT_LE(error[f], error[f - 1] + 1e-6f);
    }
}

// Far from the origin (rest mesh and cage authored at x = 300, moved by thousands) a rigid
// motion still skins rigidly to a few units in the last place of the coordinates: the blend
// works in coordinates of the body's size, not of the world's.
TEST(Skin, RigidMotionFarFromOriginIsRigid) {
    const Vec3 at{300, 0, 0};
    Mesh box = test_box();
    for (Vec3& p : box.positions) p += at;
    Lattice cage = make_lattice(9, -0.5f, 0.5f);
    for (Vec3& p : cage.positions) p += at;
    const Quat r = quat_from_axis_angle({1, 2, 3}, 1.1f);
    const Vec3 t{1000, -500, 2000};
    std::vector<Vec3> moved;
    for (Vec3 p : cage.positions) moved.push_back(rigid(p - at, r, t));
    const float ulp = 2048.0f * 1.2e-7f;  // about one unit in the last place at 2000
    for (auto method : methods) {
        Skin skin(box, cage.positions, cage.links, {.method = method, .rotation_iterations = 40});
        skin.update(moved);
        float worst = 0;
        for (std::size_t i = 0; i < box.positions.size(); ++i)
            worst = std::max(worst, length(skin.positions()[i] - rigid(box.positions[i] - at, r, t)));
        std::printf("%s far from the origin: max vertex error %.2g (%.1f ulp)\n",
                    method == SkinSettings::Method::linear ? "LBS" : "DQS", worst, worst / ulp);
        EXPECT_LT(worst, 8 * ulp);
    }
}

TEST(Skin, NormalsAreUnit) {
    const Mesh box = test_box();
    const Lattice cage = make_lattice(9, -0.5f, 0.5f);
    std::vector<Vec3> bent;
    for (Vec3 p : cage.positions) bent.push_back(deform(p, 1.0f));
    for (auto method : methods) {
        Skin skin(box, cage.positions, cage.links, {.method = method});
        for (int frame = 0; frame < 3; ++frame) skin.update(bent);
        for (Vec3 n : skin.normals()) ASSERT_NEAR(length(n), 1.0f, 1e-5f);
        for (Vec3 p : skin.positions()) ASSERT_TRUE(is_finite(p));
    }
}

TEST(Skin, WeightsArePartitionOfUnity) {
    Mesh mesh = test_box();
    const Lattice cage = make_lattice(9, -0.5f, 0.5f);
    // Extra vertices: one on a particle, some far outside the cage.
    mesh.positions.push_back(cage.positions[100]);
    mesh.positions.push_back({10, 0, 0});
    mesh.positions.push_back({-3, 7, 2});
    mesh.normals.clear();
    mesh.uvs.clear();
    for (int influences : {1, 4, 8}) {
        const Skin skin(mesh, cage.positions, cage.links, {.max_influences = influences});
        const std::size_t k = std::size_t(skin.influences_per_vertex());
        ASSERT_EQ(k, std::size_t(influences));
        const auto w = skin.influence_weights();
        const auto p = skin.influence_particles();
        ASSERT_EQ(w.size(), mesh.positions.size() * k);
        for (std::size_t v = 0; v < mesh.positions.size(); ++v) {
            float sum = 0;
            for (std::size_t s = 0; s < k; ++s) {
                ASSERT_GE(w[v * k + s], 0.0f);
                ASSERT_LT(p[v * k + s], cage.positions.size());
                sum += w[v * k + s];
            }
            ASSERT_NEAR(sum, 1.0f, 1e-6f) << "vertex " << v;
            ASSERT_GT(w[v * k], 0.0f);  // the nearest particle always counts
        }
        const std::size_t on = mesh.positions.size() - 3;
        EXPECT_EQ(p[on * k], 100u);
        EXPECT_EQ(w[on * k], 1.0f);
        // Offsets are the vertex relative to each particle's rest position.
        const auto o = skin.influence_offsets();
        for (std::size_t s = 0; s < k; ++s) {
            const Vec3 d = mesh.positions[0] - cage.positions[p[s]];
            EXPECT_EQ(o[s], d);
        }
    }
    // Fewer particles than max_influences: all of them.
    const std::vector<Vec3> two{{0, 0, 0}, {1, 0, 0}};
    const std::vector<std::array<uint32_t, 2>> one_link{{0, 1}};
    const Skin small(mesh, two, one_link, {.max_influences = 4});
    EXPECT_EQ(small.influences_per_vertex(), 2);
}

// Weights fade out before a particle leaves a vertex's nearest set, so the skin of a
// deformed cage has no jumps: vertices 1e-4 apart along a line through the cage stay
// within a small multiple of that apart after deformation.
TEST(Skin, NoSeamsWhereNearestSetChanges) {
    const Lattice cage = make_lattice(5, -0.5f, 0.5f);
    Mesh line;
    const int samples = 5000;
    for (int i = 0; i < samples; ++i) {
        const float t = float(i) / float(samples - 1);
        line.positions.push_back({-0.45f + 0.9f * t, 0.13f + 0.2f * t, -0.21f + 0.3f * t});
    }
    const float step = length(line.positions[1] - line.positions[0]);
    std::vector<Vec3> bent;
    for (Vec3 p : cage.positions) bent.push_back(deform(p, 1.0f));
    Skin skin(line, cage.positions, cage.links, {.rotation_iterations = 20});
    skin.update(bent);
    float worst = 0;
    for (int i = 1; i < samples; ++i) worst = std::max(worst, length(skin.positions()[std::size_t(i)] - skin.positions()[std::size_t(i - 1)]));
    EXPECT_LT(worst, 10 * step);  // plain inverse distance: 170 steps here
}

TEST(Skin, TwoThreadsBitIdentical) {
    const Mesh box = test_box();
    const Lattice cage = make_lattice(9, -0.5f, 0.5f);
    TwoThreadExecutor two;
    for (auto method : methods) {
        Skin serial(box, cage.positions, cage.links, {.method = method});
        Skin parallel(box, cage.positions, cage.links, {.method = method}, &two);
        ASSERT_TRUE(std::equal(serial.influence_weights().begin(), serial.influence_weights().end(),
                               parallel.influence_weights().begin()));
        for (int frame = 0; frame < 4; ++frame) {
            std::vector<Vec3> x;
            for (Vec3 p : cage.positions) x.push_back(deform(p, 0.3f * float(frame)));
            serial.update(x);
            parallel.update(x, &two);
            for (std::size_t v = 0; v < serial.vertex_count(); ++v) {
                ASSERT_EQ(serial.positions()[v], parallel.positions()[v]);
                ASSERT_EQ(serial.normals()[v], parallel.normals()[v]);
            }
            for (std::size_t i = 0; i < serial.particle_count(); ++i)
                ASSERT_EQ(serial.rotations()[i], parallel.rotations()[i]);
        }
    }
}

// The same with the oneTBB executor the benchmarks use, on the benchmark-sized grain: ranges
// split wherever TBB's workers take them.
TEST(Skin, TbbTwoThreadsBitIdentical) {
    const Mesh box = make_rounded_box({0.5f, 0.5f, 0.5f}, 0.1f, 10);  // ~12k vertices: several ranges
    const Lattice cage = make_lattice(9, -0.5f, 0.5f);
    const auto tbb2 = make_tbb_executor(2);
    for (auto method : methods) {
        Skin serial(box, cage.positions, cage.links, {.method = method});
        Skin parallel(box, cage.positions, cage.links, {.method = method}, tbb2.get());
        for (int frame = 0; frame < 4; ++frame) {
            std::vector<Vec3> x;
            for (Vec3 p : cage.positions) x.push_back(deform(p, 0.3f * float(frame)));
            serial.update(x);
            parallel.update(x, tbb2.get());
            for (std::size_t v = 0; v < serial.vertex_count(); ++v) {
                ASSERT_EQ(serial.positions()[v], parallel.positions()[v]) << "vertex " << v;
                ASSERT_EQ(serial.normals()[v], parallel.normals()[v]) << "vertex " << v;
            }
        }
    }
}

// The instruction-set paths of the linear blend agree bit for bit (on a CPU without AVX
// both runs take the portable path).
TEST(Skin, KernelPathsAgreeBitForBit) {
    using skinning::SkinKernel;
    const Mesh box = test_box();
    const Lattice cage = make_lattice(9, -0.5f, 0.5f);
    std::printf("best skin kernel: %s\n", skinning::best_skin_kernel() == SkinKernel::avx ? "avx" : "portable");
    for (int influences : {1, 3, 4, 8}) {
        std::vector<Vec3> x;
        for (Vec3 p : cage.positions) x.push_back(deform(p, 0.7f));
        Skin a(box, cage.positions, cage.links, {.max_influences = influences});
        Skin b(box, cage.positions, cage.links, {.max_influences = influences});
        skinning::set_skin_kernel(SkinKernel::portable);
        a.update(x);
        skinning::set_skin_kernel(SkinKernel::avx);
        b.update(x);
        skinning::set_skin_kernel(skinning::best_skin_kernel());
        for (std::size_t v = 0; v < a.vertex_count(); ++v) {
            ASSERT_EQ(a.positions()[v], b.positions()[v]) << influences << " influences, vertex " << v;
            ASSERT_EQ(a.normals()[v], b.normals()[v]) << influences << " influences, vertex " << v;
        }
    }
}

TEST(Skin, UpdateDoesNotAllocate) {
    const Mesh box = test_box();
    const Lattice cage = make_lattice(9, -0.5f, 0.5f);
    std::vector<Vec3> x;
    for (Vec3 p : cage.positions) x.push_back(deform(p, 0.5f));
    for (auto method : methods) {
        Skin skin(box, cage.positions, cage.links, {.method = method});
        skin.update(cage.positions);
        const long before = g_allocations.load();
        skin.update(x);
        skin.update(x);
        EXPECT_EQ(g_allocations.load(), before);
    }
}

// Nor do the loop bodies handed to an executor (std::function keeps them in place).
TEST(Skin, UpdateWithTbbExecutorDoesNotAllocate) {
    const Mesh box = make_rounded_box({0.5f, 0.5f, 0.5f}, 0.1f, 10);
    const Lattice cage = make_lattice(9, -0.5f, 0.5f);
    std::vector<Vec3> x;
    for (Vec3 p : cage.positions) x.push_back(deform(p, 0.5f));
    const auto tbb2 = make_tbb_executor(2);
    for (auto method : methods) {
        Skin skin(box, cage.positions, cage.links, {.method = method});
        skin.update(cage.positions, tbb2.get());  // warms the arena up
        const long before = g_allocations.load();
        skin.update(x, tbb2.get());
        skin.update(x, tbb2.get());
        EXPECT_EQ(g_allocations.load(), before);
    }
}

TEST(Skin, ParticlesWithoutNeighboursKeepIdentity) {
    const Mesh box = test_box();
    Lattice cage = make_lattice(3, -0.5f, 0.5f);
    cage.positions.push_back({0.6f, 0.6f, 0.6f});  // unlinked
    std::vector<Vec3> turned;
    const Quat r = quat_from_axis_angle({0, 1, 0}, 0.7f);
    for (Vec3 p : cage.positions) turned.push_back(rotate(r, p));
    Skin skin(box, cage.positions, cage.links);
    skin.update(turned);
    EXPECT_EQ(skin.rotations().back(), Quat{});
    EXPECT_LT(rotation_angle_between(skin.rotations()[13], r), 1e-4f);  // the centre particle
}

TEST(Skin, CollapsedCageStaysFinite) {
    const Mesh box = test_box();
    const Lattice cage = make_lattice(5, -0.5f, 0.5f);
    for (auto method : methods) {
        Skin skin(box, cage.positions, cage.links, {.method = method});
        skin.update(cage.positions);
        std::vector<Vec3> flat, inverted, point(cage.positions.size(), Vec3{1, 2, 3});
        for (Vec3 p : cage.positions) {
            flat.push_back({p.x, 0, p.z});
            inverted.push_back({p.x, -p.y, p.z});
        }
        for (const auto* x : {&flat, &inverted, &point}) {
            skin.update(*x);
            for (Vec3 p : skin.positions()) ASSERT_TRUE(is_finite(p));
            for (Vec3 n : skin.normals()) ASSERT_NEAR(length(n), 1.0f, 1e-5f);
            for (Quat q : skin.rotations()) ASSERT_NEAR(std::sqrt(q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z), 1.0f, 1e-5f);
        }
    }
}

TEST(Skin, RejectsBadInput) {
    const Mesh box = test_box();
    const Lattice cage = make_lattice(3, -0.5f, 0.5f);
    const std::vector<Vec3> none;
    EXPECT_THROW(Skin(box, none, {}), std::invalid_argument);
    EXPECT_THROW(Skin(box, cage.positions, cage.links, {.max_influences = 0}), std::invalid_argument);
    EXPECT_THROW(Skin(box, cage.positions, cage.links, {.max_influences = 9}), std::invalid_argument);
    EXPECT_THROW(Skin(box, cage.positions, cage.links, {.rotation_iterations = -1}), std::invalid_argument);
    std::vector<std::array<uint32_t, 2>> bad_links = cage.links;
    bad_links.push_back({0, uint32_t(cage.positions.size())});
    EXPECT_THROW(Skin(box, cage.positions, bad_links), std::invalid_argument);
    std::vector<Vec3> nan_particles = cage.positions;
    nan_particles[3].y = std::nanf("");
    EXPECT_THROW(Skin(box, nan_particles, cage.links), std::invalid_argument);
    Mesh nan_mesh = box;
    nan_mesh.positions[5].z = INFINITY;
    EXPECT_THROW(Skin(nan_mesh, cage.positions, cage.links), std::invalid_argument);
    Mesh bad_index = box;
    bad_index.indices[0] = uint32_t(box.positions.size());
    EXPECT_THROW(Skin(bad_index, cage.positions, cage.links), std::invalid_argument);
    try {
        Skin(box, cage.positions, bad_links);
    } catch (const std::invalid_argument& e) {
        EXPECT_NE(std::string(e.what()).find("link"), std::string::npos) << e.what();
    }
    Skin skin(box, cage.positions, cage.links);
    const std::vector<Vec3> fewer(cage.positions.begin(), cage.positions.end() - 1);
    EXPECT_THROW(skin.update(fewer), std::invalid_argument);
}

}  // namespace
