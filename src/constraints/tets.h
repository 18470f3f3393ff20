// Tetrahedral constraints, XPBD (DESIGN.md "XPBD projection"): volume, C = 6 (V - V0), and
// Neo-Hookean (Macklin & Müller 2021), both of a tet's constraints solved together as one
// 2x2 system so the rest state is exact. The tet maths runs in double: the rest state has
// to stay put to 1e-6 m over minutes, and a scalar double costs what a scalar float does.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "core/particles.h"
#include "core/simd_path.h"
#include "pbdeform/settings.h"

namespace pbdeform::constraints {

using Mat3d = std::array<double, 9>;  // row-major

// One array per field, sorted by colour (tets of one colour share no particle) and, within
// a colour, volume tets before Neo-Hookean ones, so each kernel runs over a contiguous range.
struct TetArrays {
    std::vector<std::uint32_t> i0, i1, i2, i3;  // oriented: positive rest volume
    std::vector<Mat3d> dm_inv;                   // rest edge matrix inverse, plastic flow included
    std::vector<double> v0;                      // rest volume (m^3)
    std::vector<float> alpha;    // volume: compliance of C; neo-Hookean: 1 / (mu V0)
    std::vector<float> alpha_h;  // neo-Hookean: 1 / (lambda' V0)
    std::vector<float> gamma;    // neo-Hookean: 1 + mu / lambda'
    std::vector<float> lambda, lambda_h;  // multipliers, reset each substep (iterations > 1)

    std::size_t size() const { return i0.size(); }
    void resize(std::size_t n) {
        i0.resize(n), i1.resize(n), i2.resize(n), i3.resize(n), dm_inv.resize(n), v0.resize(n);
        alpha.resize(n), alpha_h.resize(n), gamma.resize(n), lambda.resize(n), lambda_h.resize(n);
    }
};

// Plastic Neo-Hookean tets: F = Fe Fp with Fp volume-preserving, dm_inv = dm0_inv Fp^-1.
struct TetPlasticArrays {
    std::vector<std::uint32_t> tet;  // slot in TetArrays
    std::vector<Mat3d> dm0_inv, fp;
    std::vector<float> yield, max_plastic, creep_rate;
    std::vector<float> creep_keep;  // exp(-creep h) for the substep size; 0: instant flow

    std::size_t size() const { return tet.size(); }
    void resize(std::size_t n) {
        tet.resize(n), dm0_inv.resize(n), fp.resize(n), yield.resize(n), max_plastic.resize(n);
        creep_rate.resize(n), creep_keep.resize(n);
    }
};

// Lamé parameters from E and nu, with the hydrostatic one corrected to lambda + mu: Macklin
// and Müller's energy linearises to Lamé constants (lambda' - mu, mu), so this makes small
// strains follow the E and nu asked for (DESIGN.md, measured).
struct NeoHookeanParams {
    double mu, lambda_h, gamma;
};
NeoHookeanParams neo_hookean_params(double youngs_modulus, double poisson);

// Inverse of a rest edge matrix [x1 - x0, x2 - x0, x3 - x0] and its determinant (6 V).
Mat3d rest_inverse(Vec3 x0, Vec3 x1, Vec3 x2, Vec3 x3, double& det);

// Greedy colouring in tet order: each tet takes the lowest colour none of its particles has.
std::vector<std::uint16_t> colour_tets(const std::vector<Tet>& tets, std::size_t particle_count);

// One Gauss-Seidel pass over tets [begin, end), which must lie within one colour (no two share
// a particle: the vector path projects 8 at once). With_lambda keeps the multipliers (needed
// when a substep sweeps more than once); without, they are taken as 0, exact for one sweep.
// Path: the AVX-512 kernel where the CPU has it and path allows it, else the scalar loop; both
// give the same bits (the same double operations in the same order).
void project_tet_volume(P4* x, TetArrays& t, double inv_h2, std::size_t begin, std::size_t end, bool with_lambda,
                        simd::Path path = simd::Path::avx512);
void project_tet_neo_hookean(P4* x, TetArrays& t, double inv_h2, std::size_t begin, std::size_t end, bool with_lambda,
                             simd::Path path = simd::Path::avx512);

// After a substep's projection: plastic flow of plastic tets [begin, end) from their shape
// now. Inverted tets (det Fe <= 0) are left alone until they recover.
void project_tet_plasticity(const P4* x, TetArrays& t, TetPlasticArrays& p, std::size_t begin, std::size_t end);

// Signed volume of a tet (m^3).
double tet_volume(const P4* x, std::uint32_t a, std::uint32_t b, std::uint32_t c, std::uint32_t d);

}  // namespace pbdeform::constraints
