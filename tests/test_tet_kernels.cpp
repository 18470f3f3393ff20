// The tet kernels' vector path gives the scalar loop's bits, and a tet body's step is the same
// bit for bit on one and on two threads (volume and Neo-Hookean, one and two iterations).
#include <gtest/gtest.h>

#include <cstring>
#include <random>
#include <vector>

#include "constraints/tets.h"
#include "core/p4_simd.h"
#include "pbdeform/cage.h"
#include "pbdeform/executor.h"
#include "pbdeform/world.h"

namespace {

using namespace pbdeform;

// One colour's worth of tets that share no particle: 8 cells' worth of lattice tets (each tet
// given its own 4 particles), jittered, some squashed through inversion, a pinned particle and
// soft and stiff compliances, so every select in the kernels is taken both ways; 61 tets, so
// the blocks of 8 leave a tail.
struct TetCase {
    std::vector<P4> x;
    constraints::TetArrays t;
};

TetCase tet_case() {
    const Cage c = cage::lattice({0, 0, 0}, {0.2f, 0.2f, 0.2f}, 0.1f, 0);
    const std::vector<Tet> cell = cage::lattice_tets(c.lattice_dims);
    TetCase k;
    std::mt19937 rng(3);
    std::uniform_real_distribution<float> jitter(-0.02f, 0.02f), unit(0, 1);
    const std::size_t count = 61;
    k.t.resize(count);
    for (std::size_t e = 0; e < count; ++e) {
        Tet tet = cell[e % cell.size()];
        const Vec3 p0 = c.positions[tet[0]], p1 = c.positions[tet[1]], p2 = c.positions[tet[2]], p3 = c.positions[tet[3]];
        double det;
        k.t.dm_inv[e] = constraints::rest_inverse(p0, p1, p2, p3, det);
        if (det < 0) k.t.dm_inv[e] = constraints::rest_inverse(p0, p1, p3, p2, det), std::swap(tet[2], tet[3]);
        k.t.v0[e] = det / 6;
        const std::uint32_t first = std::uint32_t(k.x.size());
        for (int i = 0; i < 4; ++i) {
            P4 q{};
            Vec3 p = c.positions[tet[std::size_t(i)]] + Vec3{jitter(rng), jitter(rng), jitter(rng)};
            if (e % 7 == 3) p.y *= -0.5f;  // through inversion
            set_xyz(q, p);
            q.x += 3;
            q.w = (e * 4 + std::size_t(i)) % 37 == 5 ? 0.0f : 500 * (0.5f + unit(rng));
            k.x.push_back(q);
        }
        k.t.i0[e] = first, k.t.i1[e] = first + 1, k.t.i2[e] = first + 2, k.t.i3[e] = first + 3;
        const auto params = constraints::neo_hookean_params(1e6 * (0.2 + unit(rng)), 0.3 + 0.15 * unit(rng));
        k.t.alpha[e] = e % 5 == 0 ? 0.0f : float(1 / (params.mu * k.t.v0[e]));
        k.t.alpha_h[e] = float(1 / (params.lambda_h * k.t.v0[e]));
        k.t.gamma[e] = float(params.gamma);
        k.t.lambda[e] = 1e-3f * (unit(rng) - 0.5f), k.t.lambda_h[e] = 1e-3f * (unit(rng) - 0.5f);
    }
    return k;
}

TEST(TetKernels, VectorPathGivesTheScalarBits) {
    if (simd::path_for(simd::Path::avx512) != simd::Path::avx512) GTEST_SKIP() << "no AVX-512 here";
    const TetCase start = tet_case();
    for (bool neo : {false, true})
        for (bool with_lambda : {false, true}) {
            TetCase scalar = start, vector = start;
            // Several passes, ranges that start and end off the blocks of 8.
            for (int pass = 0; pass < 4; ++pass)
                for (auto [b, e] : {std::pair<std::size_t, std::size_t>{0, 61}, {3, 50}, {11, 19}}) {
                    if (neo) {
                        constraints::project_tet_neo_hookean(scalar.x.data(), scalar.t, 3.6e5, b, e, with_lambda, simd::Path::portable);
                        constraints::project_tet_neo_hookean(vector.x.data(), vector.t, 3.6e5, b, e, with_lambda, simd::Path::avx512);
                    } else {
                        constraints::project_tet_volume(scalar.x.data(), scalar.t, 3.6e5, b, e, with_lambda, simd::Path::portable);
                        constraints::project_tet_volume(vector.x.data(), vector.t, 3.6e5, b, e, with_lambda, simd::Path::avx512);
                    }
                }
            EXPECT_EQ(std::memcmp(scalar.x.data(), vector.x.data(), scalar.x.size() * sizeof(P4)), 0) << neo << with_lambda;
            EXPECT_TRUE(scalar.t.lambda == vector.t.lambda) << neo << with_lambda;
            EXPECT_TRUE(scalar.t.lambda_h == vector.t.lambda_h) << neo << with_lambda;
            // The passes moved the particles (the comparison is not of untouched data).
            EXPECT_NE(std::memcmp(scalar.x.data(), start.x.data(), start.x.size() * sizeof(P4)), 0);
        }
}

TEST(TetKernels, TetBodySameOnOneAndTwoThreads) {
    for (TetMaterial::Model model : {TetMaterial::Model::volume, TetMaterial::Model::neo_hookean})
        for (int iterations : {1, 2}) {
            std::vector<Vec3> result[2];
            for (int t = 0; t < 2; ++t) {
                auto exec = make_tbb_executor(t + 1);
                World w({.substeps = 10, .iterations = iterations});
                w.set_executor(exec.get());
                BodySettings b;
                b.name = "block";
                // 16 x 8 x 16 cells: colours of about 500 tets, cut between the workers.
                b.cage = cage::lattice({-0.4f, 0.05f, -0.4f}, {0.4f, 0.45f, 0.4f}, 0.05f, 0);
                b.cage.tets = cage::lattice_tets(b.cage.lattice_dims);
                b.mass = 120;
                b.radius = 0.025f;
                b.tets.model = model;
                b.tets.youngs_modulus = 2e6f;
                b.tets.poisson = 0.4f;
                b.tets.compliance = 1e-7f;
                const BodyId id = w.add_body(b);
                w.add_collider({Plane{{0, 1, 0}, 0}});
                w.add_collider({.shape = Sphere{{-0.6f, 0.2f, 0}, 0.1f}, .motion = Motion::dynamic, .mass = 20, .velocity = {8, 0, 0},
                                .spawn_time = 0.1f});
                for (int f = 0; f < 30; ++f) w.step(1.0f / 60);
                result[t] = w.positions(id);
            }
            ASSERT_EQ(result[0].size(), result[1].size());
            for (std::size_t i = 0; i < result[0].size(); ++i) ASSERT_EQ(result[0][i], result[1][i]) << int(model) << " " << iterations << " " << i;
        }
}

}  // namespace
