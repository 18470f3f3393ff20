#include "pbdeform/rotation.h"

#include <algorithm>
#include <bit>
#include <cassert>
#include <cmath>
#include <cstdint>

namespace pbdeform {

namespace {

constexpr float denominator_epsilon = 1e-9f;
constexpr float stop_omega2 = 1e-18f;  // |omega| < 1e-9

// One iteration on plain floats, shared by the scalar and the batched entry points so
// both do the same operations in the same order (bit-identical results).
// a: A row-major; (w, x, y, z): q, updated in place unless converged.
// Returns false once converged (or on NaN): the caller stops iterating this q.
inline bool iterate_once(const float* a, float& w, float& x, float& y, float& z) {
    // Columns of R(q) for a unit q.
    const float xx = x * x, yy = y * y, zz = z * z;
    const float xy = x * y, xz = x * z, yz = y * z;
    const float wx = w * x, wy = w * y, wz = w * z;
    const float r00 = 1 - 2 * (yy + zz), r10 = 2 * (xy + wz), r20 = 2 * (xz - wy);
    const float r01 = 2 * (xy - wz), r11 = 1 - 2 * (xx + zz), r21 = 2 * (yz + wx);
    const float r02 = 2 * (xz + wy), r12 = 2 * (yz - wx), r22 = 1 - 2 * (xx + yy);
    // Columns of A.
    const float a00 = a[0], a01 = a[1], a02 = a[2];
    const float a10 = a[3], a11 = a[4], a12 = a[5];
    const float a20 = a[6], a21 = a[7], a22 = a[8];

    const float nx = (r10 * a20 - r20 * a10) + (r11 * a21 - r21 * a11) + (r12 * a22 - r22 * a12);
    const float ny = (r20 * a00 - r00 * a20) + (r21 * a01 - r01 * a21) + (r22 * a02 - r02 * a22);
    const float nz = (r00 * a10 - r10 * a00) + (r01 * a11 - r11 * a01) + (r02 * a12 - r12 * a02);
    const float d = (r00 * a00 + r10 * a10 + r20 * a20) + (r01 * a01 + r11 * a11 + r21 * a21) +
                    (r02 * a02 + r12 * a12 + r22 * a22);
    const float inv = 1.0f / (std::fabs(d) + denominator_epsilon);
    const float ox = nx * inv, oy = ny * inv, oz = nz * inv;
    const float o2 = ox * ox + oy * oy + oz * oz;
    if (!(o2 >= stop_omega2)) return false;  // converged; NaN also lands here

    // dq = (1, omega / 2); q' = dq * q.
    const float vx = 0.5f * ox, vy = 0.5f * oy, vz = 0.5f * oz;
    const float nw = w - (vx * x + vy * y + vz * z);
    const float qx = x + w * vx + (vy * z - vz * y);
    const float qy = y + w * vy + (vz * x - vx * z);
    const float qz = z + w * vz + (vx * y - vy * x);
    const float s = 1.0f / std::sqrt(nw * nw + qx * qx + qy * qy + qz * qz);
    w = nw * s;
    x = qx * s;
    y = qy * s;
    z = qz * s;
    return true;
}

// mask ? a : b, bit by bit.
inline float select_bits(uint32_t mask, float a, float b) {
    return std::bit_cast<float>((std::bit_cast<uint32_t>(a) & mask) | (std::bit_cast<uint32_t>(b) & ~mask));
}

}  // namespace

void extract_rotation(const Mat3& A, Quat& q, int max_iterations) {
    const float* a = &A.m[0][0];
    for (int it = 0; it < max_iterations; ++it)
        if (!iterate_once(a, q.w, q.x, q.y, q.z)) break;
}

void extract_rotations(std::span<const Mat3> A, std::span<Quat> q, int max_iterations) {
    assert(A.size() == q.size());
    // Lanes of one block run in lock step; a converged lane stops changing, exactly as the
    // scalar loop's early exit. Same operations per lane as iterate_once.
    constexpr std::size_t lanes = 8;
    const std::size_t n = std::min(A.size(), q.size());
    std::size_t base = 0;
    for (; base + lanes <= n; base += lanes) {
        float a[9][lanes], w[lanes], x[lanes], y[lanes], z[lanes];
        int active[lanes];  // int, not bool: no short-circuit control flow, so the lane loop vectorises
        for (std::size_t l = 0; l < lanes; ++l) {
            const float* m = &A[base + l].m[0][0];
            for (int e = 0; e < 9; ++e) a[e][l] = m[e];
            w[l] = q[base + l].w;
            x[l] = q[base + l].x;
            y[l] = q[base + l].y;
            z[l] = q[base + l].z;
            active[l] = 1;
        }
        for (int it = 0; it < max_iterations; ++it) {
            int any = 0;
            for (std::size_t l = 0; l < lanes; ++l) {
                const float xx = x[l] * x[l], yy = y[l] * y[l], zz = z[l] * z[l];
                const float xy = x[l] * y[l], xz = x[l] * z[l], yz = y[l] * z[l];
                const float wx = w[l] * x[l], wy = w[l] * y[l], wz = w[l] * z[l];
                const float r00 = 1 - 2 * (yy + zz), r10 = 2 * (xy + wz), r20 = 2 * (xz - wy);
                const float r01 = 2 * (xy - wz), r11 = 1 - 2 * (xx + zz), r21 = 2 * (yz + wx);
                const float r02 = 2 * (xz + wy), r12 = 2 * (yz - wx), r22 = 1 - 2 * (xx + yy);
                const float a00 = a[0][l], a01 = a[1][l], a02 = a[2][l];
                const float a10 = a[3][l], a11 = a[4][l], a12 = a[5][l];
                const float a20 = a[6][l], a21 = a[7][l], a22 = a[8][l];
                const float nx = (r10 * a20 - r20 * a10) + (r11 * a21 - r21 * a11) + (r12 * a22 - r22 * a12);
                const float ny = (r20 * a00 - r00 * a20) + (r21 * a01 - r01 * a21) + (r22 * a02 - r02 * a22);
                const float nz = (r00 * a10 - r10 * a00) + (r01 * a11 - r11 * a01) + (r02 * a12 - r12 * a02);
                const float d = (r00 * a00 + r10 * a10 + r20 * a20) + (r01 * a01 + r11 * a11 + r21 * a21) +
                                (r02 * a02 + r12 * a12 + r22 * a22);
                const float inv = 1.0f / (std::fabs(d) + denominator_epsilon);
                const float ox = nx * inv, oy = ny * inv, oz = nz * inv;
                const float o2 = ox * ox + oy * oy + oz * oz;
                const int step = active[l] & int(o2 >= stop_omega2);
                const float vx = 0.5f * ox, vy = 0.5f * oy, vz = 0.5f * oz;
                const float nw = w[l] - (vx * x[l] + vy * y[l] + vz * z[l]);
                const float qx = x[l] + w[l] * vx + (vy * z[l] - vz * y[l]);
                const float qy = y[l] + w[l] * vy + (vz * x[l] - vx * z[l]);
                const float qz = z[l] + w[l] * vz + (vx * y[l] - vy * x[l]);
                const float s = 1.0f / std::sqrt(nw * nw + qx * qx + qy * qy + qz * qz);
                // Bitwise select: exact (keeps the old bits, even where the discarded
                // new value is NaN) and free of branches, which would stop vectorisation.
                const uint32_t keep = uint32_t(step) - 1u;  // all ones when not stepping
                w[l] = select_bits(keep, w[l], nw * s);
                x[l] = select_bits(keep, x[l], qx * s);
                y[l] = select_bits(keep, y[l], qy * s);
                z[l] = select_bits(keep, z[l], qz * s);
                active[l] = step;
                any |= step;
            }
            if (!any) break;
        }
        for (std::size_t l = 0; l < lanes; ++l) q[base + l] = {w[l], x[l], y[l], z[l]};
    }
    for (; base < n; ++base) extract_rotation(A[base], q[base], max_iterations);
}

Quat quat_from_matrix(const Mat3& A) {
    const auto& m = A.m;
    float f2 = 0;
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) f2 += m[r][c] * m[r][c];
    // s plays the part of the 1 in Shepperd's 1 + trace: |R|_F = sqrt(3) for a rotation.
    const float s = std::sqrt(f2 / 3.0f);
    if (!(s > 0) || !std::isfinite(s)) return {};
    const float t = m[0][0] + m[1][1] + m[2][2];
    // 4 w^2, 4 x^2, 4 y^2, 4 z^2 up to the scale; they sum to 4 s, so the largest is >= s > 0.
    const float cw = s + t;
    const float cx = s + 2 * m[0][0] - t;
    const float cy = s + 2 * m[1][1] - t;
    const float cz = s + 2 * m[2][2] - t;
    Quat q;
    if (cw >= cx && cw >= cy && cw >= cz) {
        q = {cw, m[2][1] - m[1][2], m[0][2] - m[2][0], m[1][0] - m[0][1]};
    } else if (cx >= cy && cx >= cz) {
        q = {m[2][1] - m[1][2], cx, m[0][1] + m[1][0], m[0][2] + m[2][0]};
    } else if (cy >= cz) {
        q = {m[0][2] - m[2][0], m[0][1] + m[1][0], cy, m[1][2] + m[2][1]};
    } else {
        q = {m[1][0] - m[0][1], m[0][2] + m[2][0], m[1][2] + m[2][1], cz};
    }
    // Each row above is 4 * (largest component) * q; a positive scale, so normalising suffices.
    const Quat r = normalize(q);
    const bool finite = std::isfinite(r.w) && std::isfinite(r.x) && std::isfinite(r.y) && std::isfinite(r.z);
    if (!finite || (r.w == 0 && r.x == 0 && r.y == 0 && r.z == 0)) return {};
    // Keep w >= 0 so that equal rotations give equal quaternions.
    return r.w < 0 ? Quat{-r.w, -r.x, -r.y, -r.z} : r;
}

float rotation_angle_between(Quat a, Quat b) {
    // 2 atan2(|vec(a* b)|, |w(a* b)|) stays accurate near 0, unlike 2 acos(|a . b|).
    const Quat r = conjugate(a) * b;
    const float v = std::sqrt(r.x * r.x + r.y * r.y + r.z * r.z);
    return 2.0f * std::atan2(v, std::fabs(r.w));
}

}  // namespace pbdeform
