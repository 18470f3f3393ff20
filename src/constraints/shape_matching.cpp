#include "constraints/shape_matching.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "pbdeform/rotation.h"

namespace pbdeform::constraints {

namespace {

constexpr int kRotationIterations = 4;  // warm-started from the last substep: a few suffice (docs/design.md, rotation extraction)
// After the substep's projection the rotation was fitted moments ago: one warm step refines it.
constexpr int kRefitIterations = 2;
constexpr std::size_t kClusterGrain = 16, kParticleGrain = 256;
constexpr std::size_t kRotationBatch = 32;  // clusters whose rotations are extracted together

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

// Weighted centre (double: the particles may sit far from the origin) and A_pq = sum w (x - c) q^T,
// in one pass: the rest offsets are centred (sum w q = 0), so offsets from any member give the
// same A_pq; the first member's keeps them small in float.
void fit(const P4* x, const ShapeMatchArrays& s, std::size_t c, double centre[3], Mat3& apq) {
    const P4& ref = x[s.member[s.begin[c]]];
    double sx = 0, sy = 0, sz = 0, sw = 0;
    apq = Mat3::zero();
    for (std::uint32_t k = s.begin[c]; k < s.begin[c + 1]; ++k) {
        const P4& p = x[s.member[k]];
        const float w = s.weight[k];
        const Vec3 r{float(p.x - ref.x), float(p.y - ref.y), float(p.z - ref.z)};
        sx += double(w) * r.x, sy += double(w) * r.y, sz += double(w) * r.z, sw += w;
        add_outer(apq, r, s.q[k], w);
    }
    centre[0] = ref.x + sx / sw, centre[1] = ref.y + sy / sw, centre[2] = ref.z + sz / sw;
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

void index_shape_matching(ShapeMatchArrays& s, std::size_t world_particles) {
    std::vector<std::uint32_t> index(world_particles, UINT32_MAX);
    for (std::uint32_t k = 0; k < s.particle.size(); ++k) index[s.particle[k]] = k;
    s.slot_begin.assign(s.particle.size() + 1, 0);
    for (std::uint32_t i : s.member) ++s.slot_begin[index[i] + 1];
    for (std::size_t k = 0; k < s.particle.size(); ++k) s.slot_begin[k + 1] += s.slot_begin[k];
    s.slots.resize(s.member.size());
    std::vector<std::uint32_t> fill(s.slot_begin.begin(), s.slot_begin.end() - 1);
    for (std::uint32_t m = 0; m < s.member.size(); ++m) s.slots[fill[index[s.member[m]]]++] = m;
    s.slot_goal.resize(3 * s.member.size());
    s.flowed_flag.assign(s.clusters(), 0);
}

void project_shape_matching(P4* x, ShapeMatchArrays& s, float h, int passes, bool first_pass, TaskExecutor* exec) {
    SerialExecutor serial;
    TaskExecutor& ex = exec ? *exec : serial;
    // Each cluster writes its members' goals into their own slots...
    // The rotations of a batch of clusters extracted together (extract_rotations runs several
    // per SIMD register and gives extract_rotation's bits).
    ex.parallel_for(s.clusters(), kClusterGrain, [&](std::size_t cb, std::size_t ce) {
        for (std::size_t c0 = cb; c0 < ce; c0 += kRotationBatch) {
            const std::size_t n = std::min(kRotationBatch, ce - c0);
            double centre[kRotationBatch][3];
            Mat3 apq[kRotationBatch];
            for (std::size_t i = 0; i < n; ++i) fit(x, s, c0 + i, centre[i], apq[i]);
            extract_rotations(std::span<const Mat3>(apq, n), std::span<Quat>(s.rot.data() + c0, n), kRotationIterations);
            for (std::size_t i = 0; i < n; ++i) {
                const std::size_t c = c0 + i;
                const Mat3 r = to_matrix(s.rot[c]);
                for (std::uint32_t k = s.begin[c]; k < s.begin[c + 1]; ++k) {
                    const Vec3 g = r * s.q[k];
                    s.slot_goal[3 * k] = centre[i][0] + g.x, s.slot_goal[3 * k + 1] = centre[i][1] + g.y,
                                    s.slot_goal[3 * k + 2] = centre[i][2] + g.z;
                }
            }
        }
    });
    if (first_pass && s.damping_h != h) {
        for (std::size_t j = 0; j < s.damping.size(); ++j)
            s.damping_z[j] = float(1 - std::exp(-2.0 * s.damping[j] * std::sqrt(double(s.omega2[j])) * h));
        s.damping_h = h;
    }
    // ... and each particle averages its slots in cluster order, whatever the worker count.
    const double h2 = double(h) * double(h);
    ex.parallel_for(s.particle.size(), kParticleGrain, [&](std::size_t pb, std::size_t pe) {
        for (std::size_t k = pb; k < pe; ++k) {
            const std::uint32_t i = s.particle[k];
            double gx = 0, gy = 0, gz = 0;
            for (std::uint32_t e = s.slot_begin[k]; e < s.slot_begin[k + 1]; ++e) {
                const std::uint32_t m = s.slots[e];
                const double sh = s.share[m];
                gx += sh * s.slot_goal[3 * m], gy += sh * s.slot_goal[3 * m + 1], gz += sh * s.slot_goal[3 * m + 2];
            }
            P4& p = x[i];
            if (p.w == 0) continue;
            const double w2 = s.omega2[k];
            // An implicit spring toward the goal: w2 h^2 / (1 + w2 h^2), 1 when rigid; or the explicit
            // one, whose pull per second does not depend on h.
            double f = std::isinf(w2) ? 1.0 : s.exact[k] ? std::min(1.0, w2 * h2) : w2 * h2 / (1 + w2 * h2);
            if (passes > 1 && f < 1) f = 1 - std::pow(1 - f, 1.0 / passes);
            p.x += f * (gx - p.x), p.y += f * (gy - p.y), p.z += f * (gz - p.z);
            if (!first_pass || !(s.damping[k] > 0)) continue;
            // Damping of the motion relative to the goal: the offset from it resists changing, by
            // 1 - exp(-2 zeta omega h) of its change a substep (zeta 1: critical), the same decay per
            // second at any h.
            const double z = s.damping_z[k];
            const Vec3 d{float(gx - p.x), float(gy - p.y), float(gz - p.z)};
            const Vec3 change = d - s.offset[k];
            p.x += z * change.x, p.y += z * change.y, p.z += z * change.z;
            s.offset[k] = {float(gx - p.x), float(gy - p.y), float(gz - p.z)};
        }
    });
}

// Free flow: the strain is the members' rms offset from the cluster's fit over their rms rest
// offset (any dent shape, not only the fit's affine part); past yield, every member's rest offset
// moves toward where the fit finds it, by the excess, then the offsets are re-centred (their
// weighted mean back to 0, the rest centre moved by it) so the goals keep the cluster's momentum.
// From the cluster's fit (centre) and its rotation s.rot[c] refined against it.
bool free_plastic_flow(const P4* x, ShapeMatchArrays& s, std::size_t c, float h, const double centre[3]) {
    const Quat back = conjugate(s.rot[c]);
    double dev2 = 0, q2 = 0, sw = 0;
    for (std::uint32_t k = s.begin[c]; k < s.begin[c + 1]; ++k) {
        const P4& p = x[s.member[k]];
        const Vec3 local = rotate(back, Vec3{float(p.x - centre[0]), float(p.y - centre[1]), float(p.z - centre[2])});
        const Vec3 d = local - s.q[k];
        const double w = s.weight[k];
        dev2 += w * dot(d, d), q2 += w * dot(s.q[k], s.q[k]), sw += w;
    }
    if (!(q2 > 0)) return false;
    const double e = std::sqrt(dev2 / q2), y = s.yield[c];
    if (!(e > y)) return false;
    const float rate = s.creep_rate[c];
    const float flow = float((1 - y / e) * (rate > 0 ? 1 - std::exp(-double(rate) * h) : 1.0));
    Vec3 mean{0, 0, 0};
    for (std::uint32_t k = s.begin[c]; k < s.begin[c + 1]; ++k) {
        const P4& p = x[s.member[k]];
        const Vec3 local = rotate(back, Vec3{float(p.x - centre[0]), float(p.y - centre[1]), float(p.z - centre[2])});
        s.q[k] = s.q[k] + flow * (local - s.q[k]);
        mean = mean + (s.weight[k] / float(sw)) * s.q[k];
    }
    double plastic2 = 0, rest2 = 0;
    for (std::uint32_t k = s.begin[c]; k < s.begin[c + 1]; ++k) {
        s.q[k] = s.q[k] - mean;
        const Vec3 d = s.q[k] - s.q0[k];
        plastic2 += s.weight[k] * dot(d, d), rest2 += s.weight[k] * dot(s.q0[k], s.q0[k]);
    }
    s.rest_centre[c] = s.rest_centre[c] + mean;
    // The plastic strain (rms offset from the original rest shape) never passes max.
    const double total = std::sqrt(plastic2 / rest2), mx = s.max_plastic[c];
    if (total > mx) {
        const float keep = float(mx / total);
        for (std::uint32_t k = s.begin[c]; k < s.begin[c + 1]; ++k) s.q[k] = s.q0[k] + keep * (s.q[k] - s.q0[k]);
    }
    return true;
}

// How cluster c's plastic flow starts: not at all (an elastic or flat cluster), from a fit
// and a refit of the rotation (free flow), or from a fit and the projection's rotation.
enum class Flow : std::uint8_t { none, free, fitted };
Flow flow_kind(const ShapeMatchArrays& s, std::size_t c) {
    if (!std::isfinite(s.yield[c])) return Flow::none;
    if (!s.free_flow.empty() && s.free_flow[c]) return Flow::free;
    return s.aqq_inv[c].m[0][0] == 0 ? Flow::none : Flow::fitted;
}

// One cluster's plastic flow (each writes only its own rest shape) from its fit (centre, apq)
// and its rotation s.rot[c] refined against it; whether it flowed.
bool plastic_flow(ShapeMatchArrays& s, std::size_t c, float h, const Mat3& apq) {
    const float y = s.yield[c];
    // Elastic strain S = R^T A - I (symmetrised), A = A_pq A_qq^-1 the best linear fit.
    Mat3 strain = transpose(to_matrix(s.rot[c])) * (apq * s.aqq_inv[c]);
    for (int i = 0; i < 3; ++i) strain.m[i][i] -= 1;
    strain = Mat3{{{strain.m[0][0], 0.5f * (strain.m[0][1] + strain.m[1][0]), 0.5f * (strain.m[0][2] + strain.m[2][0])},
                   {0.5f * (strain.m[0][1] + strain.m[1][0]), strain.m[1][1], 0.5f * (strain.m[1][2] + strain.m[2][1])},
                   {0.5f * (strain.m[0][2] + strain.m[2][0]), 0.5f * (strain.m[1][2] + strain.m[2][1]), strain.m[2][2]}}};
    const float e = frobenius(strain);
    if (!(e > y)) return false;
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
    return true;
}


void shape_matching_plasticity(const P4* x, ShapeMatchArrays& s, float h, std::vector<std::uint32_t>* flowed, TaskExecutor* exec) {
    SerialExecutor serial;
    // A batch's fits first, their rotations extracted together (extract_rotations gives
    // extract_rotation's bits), one batch per iteration count, then each cluster's flow.
    (exec ? *exec : serial).parallel_for(s.clusters(), kClusterGrain, [&](std::size_t cb, std::size_t ce) {
        for (std::size_t c0 = cb; c0 < ce; c0 += kRotationBatch) {
            const std::size_t n = std::min(kRotationBatch, ce - c0);
            double centre[kRotationBatch][3];
            Mat3 apq[kRotationBatch], batch_a[kRotationBatch];
            Quat batch_q[kRotationBatch];
            Flow kind[kRotationBatch];
            for (std::size_t i = 0; i < n; ++i) {
                kind[i] = flow_kind(s, c0 + i);
                if (kind[i] != Flow::none) fit(x, s, c0 + i, centre[i], apq[i]);
            }
            for (const Flow k : {Flow::free, Flow::fitted}) {
                std::size_t m = 0;
                for (std::size_t i = 0; i < n; ++i)
                    if (kind[i] == k) batch_a[m] = apq[i], batch_q[m++] = s.rot[c0 + i];
                if (m == 0) continue;
                extract_rotations(std::span<const Mat3>(batch_a, m), std::span<Quat>(batch_q, m),
                                  k == Flow::free ? kRefitIterations : kRotationIterations);
                m = 0;
                for (std::size_t i = 0; i < n; ++i)
                    if (kind[i] == k) s.rot[c0 + i] = batch_q[m++];
            }
            for (std::size_t i = 0; i < n; ++i) {
                const std::size_t c = c0 + i;
                s.flowed_flag[c] = kind[i] == Flow::free     ? free_plastic_flow(x, s, c, h, centre[i])
                                   : kind[i] == Flow::fitted ? plastic_flow(s, c, h, apq[i])
                                                             : false;
            }
        }
    });
    if (flowed) {
        flowed->clear();
        for (std::uint32_t c = 0; c < s.clusters(); ++c)
            if (s.flowed_flag[c]) flowed->push_back(c);
    }
}

}  // namespace pbdeform::constraints
