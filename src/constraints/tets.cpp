#include "constraints/tets.h"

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

void project_tet_volume(P4* x, TetArrays& t, double inv_h2, std::size_t begin, std::size_t end, bool with_lambda) {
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

void project_tet_neo_hookean(P4* x, TetArrays& t, double inv_h2, std::size_t begin, std::size_t end, bool with_lambda) {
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
