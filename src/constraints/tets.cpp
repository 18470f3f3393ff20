#include "constraints/tets.h"

#include "core/p4_simd.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <stdexcept>

namespace pbdeform::constraints {

namespace {

struct D3 {
    double x, y, z;
};
inline D3 operator+(D3 a, D3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline D3 operator*(D3 a, double s) { return {a.x * s, a.y * s, a.z * s}; }
inline double dot(D3 a, D3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline D3 cross(D3 a, D3 b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }
inline D3 sub(const P4& a, const P4& b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline void add(P4& p, D3 d, double s) { p.x += d.x * s, p.y += d.y * s, p.z += d.z * s; }

Mat3d mul(const Mat3d& a, const Mat3d& b) {
    Mat3d r{};
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            r[std::size_t(3 * i + j)] = a[std::size_t(3 * i)] * b[std::size_t(j)] + a[std::size_t(3 * i + 1)] * b[std::size_t(3 + j)] +
                                        a[std::size_t(3 * i + 2)] * b[std::size_t(6 + j)];
    return r;
}

double det3(const Mat3d& m) {
    return m[0] * (m[4] * m[8] - m[5] * m[7]) - m[1] * (m[3] * m[8] - m[5] * m[6]) + m[2] * (m[3] * m[7] - m[4] * m[6]);
}

Mat3d inverse(const Mat3d& m, double& det) {
    det = det3(m);
    const double id = det != 0 ? 1.0 / det : 0.0;
    return {(m[4] * m[8] - m[5] * m[7]) * id, (m[2] * m[7] - m[1] * m[8]) * id, (m[1] * m[5] - m[2] * m[4]) * id,
            (m[5] * m[6] - m[3] * m[8]) * id, (m[0] * m[8] - m[2] * m[6]) * id, (m[2] * m[3] - m[0] * m[5]) * id,
            (m[3] * m[7] - m[4] * m[6]) * id, (m[1] * m[6] - m[0] * m[7]) * id, (m[0] * m[4] - m[1] * m[3]) * id};
}

// F = [d1 d2 d3] M, as its three columns.
inline void deformation(D3 d1, D3 d2, D3 d3, const Mat3d& m, D3 f[3]) {
    for (int c = 0; c < 3; ++c) {
        const double a = m[std::size_t(c)], b = m[std::size_t(3 + c)], e = m[std::size_t(6 + c)];
        f[c] = {d1.x * a + d2.x * b + d3.x * e, d1.y * a + d2.y * b + d3.y * e, d1.z * a + d2.z * b + d3.z * e};
    }
}

// Gradients with respect to x1, x2, x3 of a function of F with dC/dF = P (given by columns):
// dC/dDs = P M^T, so g_j = sum_c P_c M[j][c].
inline void gradients(const D3 p[3], const Mat3d& m, D3 g[4]) {
    for (int j = 0; j < 3; ++j)
        g[j + 1] = p[0] * m[std::size_t(3 * j)] + p[1] * m[std::size_t(3 * j + 1)] + p[2] * m[std::size_t(3 * j + 2)];
    g[0] = (g[1] + g[2] + g[3]) * -1.0;
}

// Eigen-decomposition of a symmetric 3x3 matrix by cyclic Jacobi rotations: a = v diag(e) v^T,
// v's columns the eigenvectors. Converges quadratically; 8 sweeps reach double round-off.
void sym_eigen(Mat3d a, double e[3], Mat3d& v) {
    v = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    for (int sweep = 0; sweep < 8; ++sweep) {
        const double off = a[1] * a[1] + a[2] * a[2] + a[5] * a[5];
        if (off < 1e-30 * (a[0] * a[0] + a[4] * a[4] + a[8] * a[8]) || off == 0) break;
        for (int pq = 0; pq < 3; ++pq) {
            const int p = pq == 2 ? 1 : 0, q = pq == 0 ? 1 : 2;
            const double apq = a[std::size_t(3 * p + q)];
            if (apq == 0) continue;
            const double theta = (a[std::size_t(3 * q + q)] - a[std::size_t(3 * p + p)]) / (2 * apq);
            const double t = (theta >= 0 ? 1.0 : -1.0) / (std::fabs(theta) + std::sqrt(theta * theta + 1));
            const double c = 1 / std::sqrt(t * t + 1), s = t * c;
            // a = J^T a J with J the rotation in the (p, q) plane.
            for (int k = 0; k < 3; ++k) {
                const double akp = a[std::size_t(3 * k + p)], akq = a[std::size_t(3 * k + q)];
                a[std::size_t(3 * k + p)] = c * akp - s * akq;
                a[std::size_t(3 * k + q)] = s * akp + c * akq;
            }
            for (int k = 0; k < 3; ++k) {
                const double apk = a[std::size_t(3 * p + k)], aqk = a[std::size_t(3 * q + k)];
                a[std::size_t(3 * p + k)] = c * apk - s * aqk;
                a[std::size_t(3 * q + k)] = s * apk + c * aqk;
            }
            for (int k = 0; k < 3; ++k) {
                const double vkp = v[std::size_t(3 * k + p)], vkq = v[std::size_t(3 * k + q)];
                v[std::size_t(3 * k + p)] = c * vkp - s * vkq;
                v[std::size_t(3 * k + q)] = s * vkp + c * vkq;
            }
        }
    }
    e[0] = a[0], e[1] = a[4], e[2] = a[8];
}

// v diag(d) v^T.
Mat3d from_eigen(const Mat3d& v, const double d[3]) {
    Mat3d r{};
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) {
            double s = 0;
            for (int k = 0; k < 3; ++k) s += v[std::size_t(3 * i + k)] * d[k] * v[std::size_t(3 * j + k)];
            r[std::size_t(3 * i + j)] = s;
        }
    return r;
}

}  // namespace

NeoHookeanParams neo_hookean_params(double e, double nu) {
    const double mu = e / (2 * (1 + nu));
    const double lambda = e * nu / ((1 + nu) * (1 - 2 * nu));
    const double lh = lambda + mu;
    return {mu, lh, 1 + mu / lh};
}

Mat3d rest_inverse(Vec3 x0, Vec3 x1, Vec3 x2, Vec3 x3, double& det) {
    const D3 d1{double(x1.x) - x0.x, double(x1.y) - x0.y, double(x1.z) - x0.z};
    const D3 d2{double(x2.x) - x0.x, double(x2.y) - x0.y, double(x2.z) - x0.z};
    const D3 d3{double(x3.x) - x0.x, double(x3.y) - x0.y, double(x3.z) - x0.z};
    const Mat3d dm{d1.x, d2.x, d3.x, d1.y, d2.y, d3.y, d1.z, d2.z, d3.z};
    return inverse(dm, det);
}

std::vector<std::uint16_t> colour_tets(const std::vector<Tet>& tets, std::size_t particle_count) {
    // used[p]: bit c set when colour c already holds a tet of particle p; a lattice needs
    // about 20 colours, so 64 with a scan beyond them is plenty.
    std::vector<std::uint64_t> used(particle_count, 0);
    std::vector<std::vector<std::uint16_t>> overflow;
    std::vector<std::uint16_t> colours(tets.size());
    for (std::size_t k = 0; k < tets.size(); ++k) {
        const Tet& t = tets[k];
        const std::uint64_t all = used[t[0]] | used[t[1]] | used[t[2]] | used[t[3]];
        if (~all) {
            const int c = std::countr_one(all);
            colours[k] = std::uint16_t(c);
            for (auto p : t) used[p] |= std::uint64_t(1) << c;
            continue;
        }
        if (overflow.empty()) overflow.resize(particle_count);
        auto taken = [&](std::uint32_t p, int c) { return std::find(overflow[p].begin(), overflow[p].end(), c) != overflow[p].end(); };
        int c = 64;
        while (taken(t[0], c) || taken(t[1], c) || taken(t[2], c) || taken(t[3], c)) ++c;
        if (c > 65535) throw std::invalid_argument("tet graph needs more than 65536 colours");
        colours[k] = std::uint16_t(c);
        for (auto p : t) overflow[p].push_back(std::uint16_t(c));
    }
    return colours;
}

double tet_volume(const P4* x, std::uint32_t a, std::uint32_t b, std::uint32_t c, std::uint32_t d) {
    return dot(sub(x[b], x[a]), cross(sub(x[c], x[a]), sub(x[d], x[a]))) / 6;
}

namespace {

void volume_scalar(P4* x, TetArrays& t, double inv_h2, std::size_t begin, std::size_t end, bool with_lambda) {
    for (std::size_t k = begin; k < end; ++k) {
        P4 *p[4] = {&x[t.i0[k]], &x[t.i1[k]], &x[t.i2[k]], &x[t.i3[k]]};
        const D3 d1 = sub(*p[1], *p[0]), d2 = sub(*p[2], *p[0]), d3 = sub(*p[3], *p[0]);
        D3 g[4];
        g[1] = cross(d2, d3), g[2] = cross(d3, d1), g[3] = cross(d1, d2);
        g[0] = (g[1] + g[2] + g[3]) * -1.0;
        const double c = dot(d1, g[1]) - 6 * t.v0[k];
        const double at = double(t.alpha[k]) * inv_h2;
        double s = at;
        for (int i = 0; i < 4; ++i) s += double(p[i]->w) * dot(g[i], g[i]);
        if (!(s > 0)) continue;  // collapsed to a point with every particle pinned or gradients zero
        double dl = -c;
        if (with_lambda) dl -= at * double(t.lambda[k]);
        dl /= s;
        if (with_lambda) t.lambda[k] += float(dl);
        for (int i = 0; i < 4; ++i) add(*p[i], g[i], double(p[i]->w) * dl);
    }
}

void neo_hookean_scalar(P4* x, TetArrays& t, double inv_h2, std::size_t begin, std::size_t end, bool with_lambda) {
    for (std::size_t k = begin; k < end; ++k) {
        P4 *p[4] = {&x[t.i0[k]], &x[t.i1[k]], &x[t.i2[k]], &x[t.i3[k]]};
        const double w[4] = {p[0]->w, p[1]->w, p[2]->w, p[3]->w};
        const Mat3d& m = t.dm_inv[k];
        D3 f[3];
        deformation(sub(*p[1], *p[0]), sub(*p[2], *p[0]), sub(*p[3], *p[0]), m, f);

        // Deviatoric: C_D = |F|_F, dC_D/dF = F / |F|_F.
        const double cd = std::sqrt(dot(f[0], f[0]) + dot(f[1], f[1]) + dot(f[2], f[2]));
        const double inv_cd = cd > 1e-12 ? 1 / cd : 0.0;
        const D3 pd[3] = {f[0] * inv_cd, f[1] * inv_cd, f[2] * inv_cd};
        // Hydrostatic: C_H = det F - gamma, dC_H/dF = cof F (well defined through inversion,
        // which is what lets an inverted tet push itself back out).
        const D3 ph[3] = {cross(f[1], f[2]), cross(f[2], f[0]), cross(f[0], f[1])};
        const double ch = dot(f[0], ph[0]) - double(t.gamma[k]);
        D3 gd[4], gh[4];
        gradients(pd, m, gd);
        gradients(ph, m, gh);

        // The 2x2 system of both constraints (Macklin & Müller 2021, eq. 17 with both rows):
        // projecting them one after the other does not keep the rest state and blows up.
        const double ad = double(t.alpha[k]) * inv_h2, ah = double(t.alpha_h[k]) * inv_h2;
        double a00 = ad, a11 = ah, a01 = 0;
        for (int i = 0; i < 4; ++i) {
            a00 += w[i] * dot(gd[i], gd[i]);
            a11 += w[i] * dot(gh[i], gh[i]);
            a01 += w[i] * dot(gd[i], gh[i]);
        }
        double b0 = -cd, b1 = -ch;
        if (with_lambda) b0 -= ad * double(t.lambda[k]), b1 -= ah * double(t.lambda_h[k]);
        const double det = a00 * a11 - a01 * a01;
        // SPD when the compliances are > 0; a zero determinant means no particle can move.
        if (!(det > 1e-300)) continue;
        const double dd = (b0 * a11 - a01 * b1) / det, dh = (a00 * b1 - a01 * b0) / det;
        if (with_lambda) t.lambda[k] += float(dd), t.lambda_h[k] += float(dh);
        for (int i = 0; i < 4; ++i) {
            const D3 step = gd[i] * dd + gh[i] * dh;
            add(*p[i], step, w[i]);
        }
    }
}

#ifdef PBDEFORM_P4_SIMD
// The AVX-512 kernels: 8 tets of one colour at once (they share no particle), each lane doing
// the scalar kernel's IEEE double operations in the same order (no fused multiply-add: the
// build has -ffp-contract=off), so they give the scalar bits and the result does not depend
// on how a colour is cut between threads or blocks.
#define PBDEFORM_TET512 __attribute__((target("avx512f,avx512vl,avx512dq")))
// GCC 12 reports the undefined upper halves inside its own AVX-512 intrinsics (bug 105593).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wuninitialized"
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"

struct V3 {
    __m512d x, y, z;
};
PBDEFORM_TET512 inline V3 vadd(V3 a, V3 b) { return {_mm512_add_pd(a.x, b.x), _mm512_add_pd(a.y, b.y), _mm512_add_pd(a.z, b.z)}; }
PBDEFORM_TET512 inline V3 vsub(V3 a, V3 b) { return {_mm512_sub_pd(a.x, b.x), _mm512_sub_pd(a.y, b.y), _mm512_sub_pd(a.z, b.z)}; }
PBDEFORM_TET512 inline V3 vmul(V3 a, __m512d s) { return {_mm512_mul_pd(a.x, s), _mm512_mul_pd(a.y, s), _mm512_mul_pd(a.z, s)}; }
PBDEFORM_TET512 inline __m512d vdot(V3 a, V3 b) {
    return _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(a.x, b.x), _mm512_mul_pd(a.y, b.y)), _mm512_mul_pd(a.z, b.z));
}
PBDEFORM_TET512 inline V3 vcross(V3 a, V3 b) {
    return {_mm512_sub_pd(_mm512_mul_pd(a.y, b.z), _mm512_mul_pd(a.z, b.y)), _mm512_sub_pd(_mm512_mul_pd(a.z, b.x), _mm512_mul_pd(a.x, b.z)),
            _mm512_sub_pd(_mm512_mul_pd(a.x, b.y), _mm512_mul_pd(a.y, b.x))};
}

// The 8 records x[idx[0..7]] in lanes: positions, and the inverse masses as doubles.
struct Corner8 {
    simd::Rows8 r;
    V3 p;
    __m512d w;
};
PBDEFORM_TET512 inline void load_corner(const P4* x, const std::uint32_t* idx, Corner8& c) {
    __m512d a[4];
    for (int j = 0; j < 4; ++j)
        a[j] = _mm512_insertf64x4(_mm512_castpd256_pd512(_mm256_load_pd(&x[idx[2 * j]].x)), _mm256_load_pd(&x[idx[2 * j + 1]].x), 1);
    simd::rows_from_pairs(a[0], a[1], a[2], a[3], _mm512_setr_epi64(0, 4, 1, 5, 8, 12, 9, 13),
                          _mm512_setr_epi64(2, 6, 3, 7, 10, 14, 11, 15), c.r);
    c.p = {c.r.x, c.r.y, c.r.z};
    // The inverse mass is the float in the low half of each w double.
    c.w = _mm512_cvtps_pd(_mm256_castsi256_ps(_mm512_cvtepi64_epi32(_mm512_castpd_si512(c.r.w))));
}
// Lanes of `on`: p += step * w; the others' records are stored back as they were.
PBDEFORM_TET512 inline void store_corner(P4* x, const std::uint32_t* idx, Corner8& c, V3 step, __mmask8 on) {
    c.r.x = _mm512_mask_add_pd(c.r.x, on, c.r.x, _mm512_mul_pd(step.x, c.w));
    c.r.y = _mm512_mask_add_pd(c.r.y, on, c.r.y, _mm512_mul_pd(step.y, c.w));
    c.r.z = _mm512_mask_add_pd(c.r.z, on, c.r.z, _mm512_mul_pd(step.z, c.w));
    // store8_run's transpose, each pair register's halves to their records.
    const __m512i first = _mm512_setr_epi64(0, 2, 8, 10, 1, 3, 9, 11), second = _mm512_setr_epi64(4, 6, 12, 14, 5, 7, 13, 15);
    const __m512d t0 = _mm512_permutex2var_pd(c.r.x, first, c.r.z), t2 = _mm512_permutex2var_pd(c.r.x, second, c.r.z);
    const __m512d t1 = _mm512_permutex2var_pd(c.r.y, first, c.r.w), t3 = _mm512_permutex2var_pd(c.r.y, second, c.r.w);
    const __m512d pair[4] = {_mm512_unpacklo_pd(t0, t1), _mm512_unpackhi_pd(t0, t1), _mm512_unpacklo_pd(t2, t3),
                             _mm512_unpackhi_pd(t2, t3)};
    for (int j = 0; j < 4; ++j) {
        if ((on >> (2 * j)) & 1) _mm256_store_pd(&x[idx[2 * j]].x, _mm512_castpd512_pd256(pair[j]));
        if ((on >> (2 * j + 1)) & 1) _mm256_store_pd(&x[idx[2 * j + 1]].x, _mm512_extractf64x4_pd(pair[j], 1));
    }
}

// Eight tets' rest inverses, entry j of each in lanes.
PBDEFORM_TET512 inline void load_dm(const Mat3d* m, __m512d e[9]) {
    const __m256i rows = _mm256_setr_epi32(0, 9, 18, 27, 36, 45, 54, 63);
    const double* base = m->data();
    for (int j = 0; j < 9; ++j) e[j] = _mm512_i32gather_pd(rows, base + j, 8);
}

PBDEFORM_TET512 inline __m512d load_f(const float* f) { return _mm512_cvtps_pd(_mm256_loadu_ps(f)); }

// gradients(): g[j + 1] = p0 m[3j] + p1 m[3j + 1] + p2 m[3j + 2], g[0] = -(g1 + g2 + g3).
PBDEFORM_TET512 inline void vgradients(const V3 p[3], const __m512d m[9], V3 g[4]) {
    for (int j = 0; j < 3; ++j) g[j + 1] = vadd(vadd(vmul(p[0], m[3 * j]), vmul(p[1], m[3 * j + 1])), vmul(p[2], m[3 * j + 2]));
    g[0] = vmul(vadd(vadd(g[1], g[2]), g[3]), _mm512_set1_pd(-1.0));
}

template <bool kLambda>
PBDEFORM_TET512 void neo_hookean_avx512(P4* x, TetArrays& t, double inv_h2, std::size_t begin, std::size_t end) {
    const __m512d vinv_h2 = _mm512_set1_pd(inv_h2), zero = _mm512_setzero_pd(), one = _mm512_set1_pd(1.0);
    std::size_t k = begin;
    for (; k + 8 <= end; k += 8) {
        Corner8 c[4];
        load_corner(x, t.i0.data() + k, c[0]), load_corner(x, t.i1.data() + k, c[1]);
        load_corner(x, t.i2.data() + k, c[2]), load_corner(x, t.i3.data() + k, c[3]);
        __m512d m[9];
        load_dm(t.dm_inv.data() + k, m);
        const V3 d1 = vsub(c[1].p, c[0].p), d2 = vsub(c[2].p, c[0].p), d3 = vsub(c[3].p, c[0].p);
        V3 f[3];
        for (int col = 0; col < 3; ++col) {
            const __m512d a = m[col], b = m[3 + col], e = m[6 + col];
            f[col] = {_mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(d1.x, a), _mm512_mul_pd(d2.x, b)), _mm512_mul_pd(d3.x, e)),
                      _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(d1.y, a), _mm512_mul_pd(d2.y, b)), _mm512_mul_pd(d3.y, e)),
                      _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(d1.z, a), _mm512_mul_pd(d2.z, b)), _mm512_mul_pd(d3.z, e))};
        }
        const __m512d cd = _mm512_sqrt_pd(_mm512_add_pd(_mm512_add_pd(vdot(f[0], f[0]), vdot(f[1], f[1])), vdot(f[2], f[2])));
        const __m512d inv_cd = _mm512_maskz_div_pd(_mm512_cmp_pd_mask(cd, _mm512_set1_pd(1e-12), _CMP_GT_OQ), one, cd);
        const V3 pd[3] = {vmul(f[0], inv_cd), vmul(f[1], inv_cd), vmul(f[2], inv_cd)};
        const V3 ph[3] = {vcross(f[1], f[2]), vcross(f[2], f[0]), vcross(f[0], f[1])};
        const __m512d ch = _mm512_sub_pd(vdot(f[0], ph[0]), load_f(t.gamma.data() + k));
        V3 gd[4], gh[4];
        vgradients(pd, m, gd);
        vgradients(ph, m, gh);
        const __m512d ad = _mm512_mul_pd(load_f(t.alpha.data() + k), vinv_h2), ah = _mm512_mul_pd(load_f(t.alpha_h.data() + k), vinv_h2);
        __m512d a00 = ad, a11 = ah, a01 = zero;
        for (int i = 0; i < 4; ++i) {
            a00 = _mm512_add_pd(a00, _mm512_mul_pd(c[i].w, vdot(gd[i], gd[i])));
            a11 = _mm512_add_pd(a11, _mm512_mul_pd(c[i].w, vdot(gh[i], gh[i])));
            a01 = _mm512_add_pd(a01, _mm512_mul_pd(c[i].w, vdot(gd[i], gh[i])));
        }
        const __m512d sign = _mm512_set1_pd(-0.0);
        __m512d b0 = _mm512_xor_pd(cd, sign), b1 = _mm512_xor_pd(ch, sign);
        if constexpr (kLambda) {
            b0 = _mm512_sub_pd(b0, _mm512_mul_pd(ad, load_f(t.lambda.data() + k)));
            b1 = _mm512_sub_pd(b1, _mm512_mul_pd(ah, load_f(t.lambda_h.data() + k)));
        }
        const __m512d det = _mm512_sub_pd(_mm512_mul_pd(a00, a11), _mm512_mul_pd(a01, a01));
        const __mmask8 on = _mm512_cmp_pd_mask(det, _mm512_set1_pd(1e-300), _CMP_GT_OQ);
        if (on == 0) continue;
        const __m512d dd = _mm512_div_pd(_mm512_sub_pd(_mm512_mul_pd(b0, a11), _mm512_mul_pd(a01, b1)), det);
        const __m512d dh = _mm512_div_pd(_mm512_sub_pd(_mm512_mul_pd(a00, b1), _mm512_mul_pd(a01, b0)), det);
        if constexpr (kLambda) {
            _mm256_mask_storeu_ps(t.lambda.data() + k, on, _mm256_add_ps(_mm256_loadu_ps(t.lambda.data() + k), _mm512_cvtpd_ps(dd)));
            _mm256_mask_storeu_ps(t.lambda_h.data() + k, on, _mm256_add_ps(_mm256_loadu_ps(t.lambda_h.data() + k), _mm512_cvtpd_ps(dh)));
        }
        const std::uint32_t* idx[4] = {t.i0.data() + k, t.i1.data() + k, t.i2.data() + k, t.i3.data() + k};
        for (int i = 0; i < 4; ++i) store_corner(x, idx[i], c[i], vadd(vmul(gd[i], dd), vmul(gh[i], dh)), on);
    }
    neo_hookean_scalar(x, t, inv_h2, k, end, kLambda);
    _mm256_zeroupper();
}

template <bool kLambda>
PBDEFORM_TET512 void volume_avx512(P4* x, TetArrays& t, double inv_h2, std::size_t begin, std::size_t end) {
    const __m512d vinv_h2 = _mm512_set1_pd(inv_h2), six = _mm512_set1_pd(6.0);
    std::size_t k = begin;
    for (; k + 8 <= end; k += 8) {
        Corner8 c[4];
        load_corner(x, t.i0.data() + k, c[0]), load_corner(x, t.i1.data() + k, c[1]);
        load_corner(x, t.i2.data() + k, c[2]), load_corner(x, t.i3.data() + k, c[3]);
        const V3 d1 = vsub(c[1].p, c[0].p), d2 = vsub(c[2].p, c[0].p), d3 = vsub(c[3].p, c[0].p);
        V3 g[4];
        g[1] = vcross(d2, d3), g[2] = vcross(d3, d1), g[3] = vcross(d1, d2);
        g[0] = vmul(vadd(vadd(g[1], g[2]), g[3]), _mm512_set1_pd(-1.0));
        const __m512d cc = _mm512_sub_pd(vdot(d1, g[1]), _mm512_mul_pd(six, _mm512_loadu_pd(t.v0.data() + k)));
        const __m512d at = _mm512_mul_pd(load_f(t.alpha.data() + k), vinv_h2);
        __m512d s = at;
        for (int i = 0; i < 4; ++i) s = _mm512_add_pd(s, _mm512_mul_pd(c[i].w, vdot(g[i], g[i])));
        const __mmask8 on = _mm512_cmp_pd_mask(s, _mm512_setzero_pd(), _CMP_GT_OQ);
        if (on == 0) continue;
        __m512d dl = _mm512_xor_pd(cc, _mm512_set1_pd(-0.0));
        if constexpr (kLambda) dl = _mm512_sub_pd(dl, _mm512_mul_pd(at, load_f(t.lambda.data() + k)));
        dl = _mm512_div_pd(dl, s);
        if constexpr (kLambda)
            _mm256_mask_storeu_ps(t.lambda.data() + k, on, _mm256_add_ps(_mm256_loadu_ps(t.lambda.data() + k), _mm512_cvtpd_ps(dl)));
        const std::uint32_t* idx[4] = {t.i0.data() + k, t.i1.data() + k, t.i2.data() + k, t.i3.data() + k};
        // add(p, g, w dl): p += g * (w dl), so the step's factor is w dl and store_corner's w is 1.
        for (int i = 0; i < 4; ++i) {
            const __m512d wdl = _mm512_mul_pd(c[i].w, dl);
            c[i].w = _mm512_set1_pd(1.0);
            store_corner(x, idx[i], c[i], vmul(g[i], wdl), on);
        }
    }
    volume_scalar(x, t, inv_h2, k, end, kLambda);
    _mm256_zeroupper();
}
#pragma GCC diagnostic pop
#endif

const bool kTetAvx512 =
#ifdef PBDEFORM_P4_SIMD
    simd::has_avx512();
#else
    false;
#endif

}  // namespace

void project_tet_volume(P4* x, TetArrays& t, double inv_h2, std::size_t begin, std::size_t end, bool with_lambda,
                        simd::Path path) {
#ifdef PBDEFORM_P4_SIMD
    if (kTetAvx512 && path == simd::Path::avx512)
        return with_lambda ? volume_avx512<true>(x, t, inv_h2, begin, end) : volume_avx512<false>(x, t, inv_h2, begin, end);
#endif
    (void)path;
    volume_scalar(x, t, inv_h2, begin, end, with_lambda);
}

void project_tet_neo_hookean(P4* x, TetArrays& t, double inv_h2, std::size_t begin, std::size_t end, bool with_lambda,
                             simd::Path path) {
#ifdef PBDEFORM_P4_SIMD
    if (kTetAvx512 && path == simd::Path::avx512)
        return with_lambda ? neo_hookean_avx512<true>(x, t, inv_h2, begin, end)
                           : neo_hookean_avx512<false>(x, t, inv_h2, begin, end);
#endif
    (void)path;
    neo_hookean_scalar(x, t, inv_h2, begin, end, with_lambda);
}

void project_tet_plasticity(const P4* x, TetArrays& t, TetPlasticArrays& pl, std::size_t begin, std::size_t end) {
    for (std::size_t e = begin; e < end; ++e) {
        const std::uint32_t k = pl.tet[e];
        const P4 &p0 = x[t.i0[k]], &p1 = x[t.i1[k]], &p2 = x[t.i2[k]], &p3 = x[t.i3[k]];
        D3 f[3];
        deformation(sub(p1, p0), sub(p2, p0), sub(p3, p0), t.dm_inv[k], f);
        if (!(dot(f[0], cross(f[1], f[2])) > 0)) continue;  // inverted: no meaningful stretch
        // C = Fe^T Fe. |C - I| >= |Se - I| for stretches >= 0, so a tet below yield by this
        // cheap measure is below it by the real one and skips the eigen-decomposition.
        const Mat3d c{dot(f[0], f[0]), dot(f[0], f[1]), dot(f[0], f[2]), dot(f[1], f[0]), dot(f[1], f[1]),
                      dot(f[1], f[2]), dot(f[2], f[0]), dot(f[2], f[1]), dot(f[2], f[2])};
        const double y = pl.yield[e];
        double dev2 = 0;
        for (int i = 0; i < 9; ++i) {
            const double d = c[std::size_t(i)] - (i % 4 == 0 ? 1.0 : 0.0);
            dev2 += d * d;
        }
        if (!(dev2 > y * y)) continue;
        double ev[3];
        Mat3d v;
        sym_eigen(c, ev, v);
        double sigma[3], strain2 = 0;
        for (int i = 0; i < 3; ++i) {
            sigma[i] = std::sqrt(std::max(ev[i], 1e-12));
            strain2 += (sigma[i] - 1) * (sigma[i] - 1);
        }
        const double strain = std::sqrt(strain2);
        if (!(strain > y)) continue;
        // Elastic strain after the flow: back to yield at once, or part of the way (creep).
        const double to_yield = y / strain;
        const double keep = pl.creep_keep[e];
        const double scale = to_yield + (1 - to_yield) * keep;
        // Plastic increment dSp = Se_old / Se_new (commuting: same eigenvectors), made
        // volume-preserving so the volume stays elastic.
        double ratio[3], vol = 1;
        for (int i = 0; i < 3; ++i) {
            const double next = 1 + (sigma[i] - 1) * scale;
            ratio[i] = sigma[i] / next;
            vol *= ratio[i];
        }
        const double norm = std::cbrt(vol);
        for (double& r : ratio) r /= norm;
        Mat3d fp = mul(from_eigen(v, ratio), pl.fp[e]);
        // Bound the total plastic strain |Fp - I| by max, back on the volume-preserving set.
        double n2 = 0;
        for (int i = 0; i < 9; ++i) {
            const double d = fp[std::size_t(i)] - (i % 4 == 0 ? 1.0 : 0.0);
            n2 += d * d;
        }
        const double mx = pl.max_plastic[e];
        if (n2 > mx * mx) {
            const double s = mx / std::sqrt(n2);
            for (int i = 0; i < 9; ++i) {
                const double id = i % 4 == 0 ? 1.0 : 0.0;
                fp[std::size_t(i)] = id + (fp[std::size_t(i)] - id) * s;
            }
            const double d = det3(fp);
            if (!(d > 0)) continue;
            const double cr = 1 / std::cbrt(d);
            for (double& q : fp) q *= cr;
        }
        double d;
        const Mat3d fp_inv = inverse(fp, d);
        if (!(d > 0)) continue;
        pl.fp[e] = fp;
        t.dm_inv[k] = mul(pl.dm0_inv[e], fp_inv);
    }
}

}  // namespace pbdeform::constraints
