#include "constraints/shape_matching.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "pbdeform/rotation.h"

namespace pbdeform::constraints {

namespace {

constexpr int kRotationIterations = 8;  // warm-started: a few suffice (DESIGN.md, rotation extraction)

Mat3 inverse(const Mat3& m, float& det) {
    det = determinant(m);
    Mat3 r = Mat3::zero();
    if (!(std::fabs(det) > 0)) return r;
    const float id = 1 / det;
    const auto& a = m.m;
    r.m[0][0] = (a[1][1] * a[2][2] - a[1][2] * a[2][1]) * id;
    r.m[0][1] = (a[0][2] * a[2][1] - a[0][1] * a[2][2]) * id;
    r.m[0][2] = (a[0][1] * a[1][2] - a[0][2] * a[1][1]) * id;
    r.m[1][0] = (a[1][2] * a[2][0] - a[1][0] * a[2][2]) * id;
    r.m[1][1] = (a[0][0] * a[2][2] - a[0][2] * a[2][0]) * id;
    r.m[1][2] = (a[0][2] * a[1][0] - a[0][0] * a[1][2]) * id;
    r.m[2][0] = (a[1][0] * a[2][1] - a[1][1] * a[2][0]) * id;
    r.m[2][1] = (a[0][1] * a[2][0] - a[0][0] * a[2][1]) * id;
    r.m[2][2] = (a[0][0] * a[1][1] - a[0][1] * a[1][0]) * id;
    return r;
}

float frobenius(const Mat3& m) {
    float s = 0;
    for (auto& row : m.m)
        for (float v : row) s += v * v;
    return std::sqrt(s);
}

// Weighted centre (double: the particles may sit far from the origin) and A_pq = sum w (x - c) q^T.
void fit(const P4* x, const ShapeMatchArrays& s, std::size_t c, double centre[3], Mat3& apq) {
    double sx = 0, sy = 0, sz = 0, sw = 0;
    for (std::uint32_t k = s.begin[c]; k < s.begin[c + 1]; ++k) {
        const P4& p = x[s.member[k]];
        const double w = s.weight[k];
        sx += w * p.x, sy += w * p.y, sz += w * p.z, sw += w;
    }
    centre[0] = sx / sw, centre[1] = sy / sw, centre[2] = sz / sw;
    apq = Mat3::zero();
    for (std::uint32_t k = s.begin[c]; k < s.begin[c + 1]; ++k) {
        const P4& p = x[s.member[k]];
        const Vec3 r{float(p.x - centre[0]), float(p.y - centre[1]), float(p.z - centre[2])};
        add_outer(apq, r, s.q[k], s.weight[k]);
    }
}

}  // namespace

float shape_matching_omega2(float stiffness) {
    if (stiffness >= 1) return std::numeric_limits<float>::infinity();
    const float h0 = 1.0f / 60;
    return stiffness / (1 - stiffness) / (h0 * h0);
}

void shape_matching_rest(ShapeMatchArrays& s, std::size_t c) {
    Mat3 m = s.sp[c];
    for (int i = 0; i < 3; ++i) m.m[i][i] += 1;
    const float d = determinant(m);
    const float norm = d > 0 ? 1 / std::cbrt(d) : 1.0f;
    Mat3 aqq = Mat3::zero();
    for (std::uint32_t k = s.begin[c]; k < s.begin[c + 1]; ++k) {
        s.q[k] = (m * s.q0[k]) * norm;
        add_outer(aqq, s.q[k], s.q[k], s.weight[k]);
    }
    // A flat or collinear cluster has no linear fit: it still matches rigidly, without plasticity.
    float det;
    Mat3 inv = inverse(aqq, det);
    const float scale = frobenius(aqq);
    s.aqq_inv[c] = std::fabs(det) > 1e-6f * scale * scale * scale ? inv : Mat3::zero();
}

void project_shape_matching(P4* x, ShapeMatchArrays& s, float h, int passes) {
    for (std::uint32_t i : s.particle) s.gx[i] = s.gy[i] = s.gz[i] = 0;
    for (std::size_t c = 0; c < s.clusters(); ++c) {
        double centre[3];
        Mat3 apq;
        fit(x, s, c, centre, apq);
        extract_rotation(apq, s.rot[c], kRotationIterations);
        const Mat3 r = to_matrix(s.rot[c]);
        for (std::uint32_t k = s.begin[c]; k < s.begin[c + 1]; ++k) {
            const Vec3 g = r * s.q[k];
            const std::uint32_t i = s.member[k];
            const double sh = s.share[k];
            s.gx[i] += sh * (centre[0] + g.x), s.gy[i] += sh * (centre[1] + g.y), s.gz[i] += sh * (centre[2] + g.z);
        }
    }
    const double h2 = double(h) * double(h);
    for (std::size_t k = 0; k < s.particle.size(); ++k) {
        P4& p = x[s.particle[k]];
        if (p.w == 0) continue;
        const double w2 = s.omega2[k];
        // An implicit spring toward the goal: w2 h^2 / (1 + w2 h^2), 1 when rigid; or the explicit
        // one, whose pull per second does not depend on h.
        double f = std::isinf(w2) ? 1.0 : s.exact[k] ? std::min(1.0, w2 * h2) : w2 * h2 / (1 + w2 * h2);
        if (passes > 1 && f < 1) f = 1 - std::pow(1 - f, 1.0 / passes);
        const std::uint32_t i = s.particle[k];
        p.x += f * (s.gx[i] - p.x), p.y += f * (s.gy[i] - p.y), p.z += f * (s.gz[i] - p.z);
    }
}

void shape_matching_plasticity(const P4* x, ShapeMatchArrays& s, float h) {
    for (std::size_t c = 0; c < s.clusters(); ++c) {
        const float y = s.yield[c];
        if (!std::isfinite(y) || s.aqq_inv[c].m[0][0] == 0) continue;
        double centre[3];
        Mat3 apq;
        fit(x, s, c, centre, apq);
        extract_rotation(apq, s.rot[c], kRotationIterations);
        // Elastic strain S = R^T A - I (symmetrised), A = A_pq A_qq^-1 the best linear fit.
        Mat3 strain = transpose(to_matrix(s.rot[c])) * (apq * s.aqq_inv[c]);
        for (int i = 0; i < 3; ++i) strain.m[i][i] -= 1;
        strain = Mat3{{{strain.m[0][0], 0.5f * (strain.m[0][1] + strain.m[1][0]), 0.5f * (strain.m[0][2] + strain.m[2][0])},
                       {0.5f * (strain.m[0][1] + strain.m[1][0]), strain.m[1][1], 0.5f * (strain.m[1][2] + strain.m[2][1])},
                       {0.5f * (strain.m[0][2] + strain.m[2][0]), 0.5f * (strain.m[1][2] + strain.m[2][1]), strain.m[2][2]}}};
        const float e = frobenius(strain);
        if (!(e > y)) continue;
        // The excess over yield flows: all of it at once, or 1 - exp(-creep h) of it.
        const float rate = s.creep_rate[c];
        const float flow = (1 - y / e) * (rate > 0 ? 1 - std::exp(-rate * h) : 1.0f);
        Mat3 sp = s.sp[c];
        for (int i = 0; i < 3; ++i)
            for (int j = 0; j < 3; ++j) sp.m[i][j] += flow * strain.m[i][j];
        const float n = frobenius(sp), mx = s.max_plastic[c];
        if (n > mx)
            for (auto& row : sp.m)
                for (float& v : row) v *= mx / n;
        s.sp[c] = sp;
        shape_matching_rest(s, c);
    }
}

}  // namespace pbdeform::constraints
