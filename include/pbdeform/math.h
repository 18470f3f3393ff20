// Small value types shared by every module: 3-vectors, quaternions, 3x3 matrices.
// Plain aggregates in float, the precision the solver runs in.
#pragma once

#include <cmath>
#include <cstdint>

namespace pbdeform {

struct Vec3 {
    float x = 0, y = 0, z = 0;

    constexpr Vec3() = default;
    constexpr Vec3(float x_, float y_, float z_) : x(x_), y(y_), z(z_) {}

    constexpr float& operator[](int i) { return i == 0 ? x : (i == 1 ? y : z); }
    constexpr float operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }

    constexpr Vec3& operator+=(Vec3 o) { x += o.x; y += o.y; z += o.z; return *this; }
    constexpr Vec3& operator-=(Vec3 o) { x -= o.x; y -= o.y; z -= o.z; return *this; }
    constexpr Vec3& operator*=(float s) { x *= s; y *= s; z *= s; return *this; }
    friend constexpr bool operator==(Vec3, Vec3) = default;
};

constexpr Vec3 operator+(Vec3 a, Vec3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
constexpr Vec3 operator-(Vec3 a, Vec3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
constexpr Vec3 operator-(Vec3 a) { return {-a.x, -a.y, -a.z}; }
constexpr Vec3 operator*(Vec3 a, float s) { return {a.x * s, a.y * s, a.z * s}; }
constexpr Vec3 operator*(float s, Vec3 a) { return {a.x * s, a.y * s, a.z * s}; }
constexpr Vec3 operator/(Vec3 a, float s) { return {a.x / s, a.y / s, a.z / s}; }
constexpr float dot(Vec3 a, Vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
constexpr Vec3 cross(Vec3 a, Vec3 b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
constexpr Vec3 cmul(Vec3 a, Vec3 b) { return {a.x * b.x, a.y * b.y, a.z * b.z}; }
inline float length(Vec3 a) { return std::sqrt(dot(a, a)); }
constexpr float length2(Vec3 a) { return dot(a, a); }
inline Vec3 normalize(Vec3 a) {
    float l = length(a);
    return l > 0 ? a / l : Vec3{};
}
inline Vec3 vmin(Vec3 a, Vec3 b) { return {std::fmin(a.x, b.x), std::fmin(a.y, b.y), std::fmin(a.z, b.z)}; }
inline Vec3 vmax(Vec3 a, Vec3 b) { return {std::fmax(a.x, b.x), std::fmax(a.y, b.y), std::fmax(a.z, b.z)}; }
inline bool is_finite(Vec3 a) { return std::isfinite(a.x) && std::isfinite(a.y) && std::isfinite(a.z); }

// Unit quaternion for rotations, stored w first as in the scene format's [w, x, y, z].
struct Quat {
    float w = 1, x = 0, y = 0, z = 0;
    friend constexpr bool operator==(Quat, Quat) = default;
};

constexpr Quat operator*(Quat a, Quat b) {
    return {a.w * b.w - a.x * b.x - a.y * b.y - a.z * b.z,
            a.w * b.x + a.x * b.w + a.y * b.z - a.z * b.y,
            a.w * b.y - a.x * b.z + a.y * b.w + a.z * b.x,
            a.w * b.z + a.x * b.y - a.y * b.x + a.z * b.w};
}
constexpr Quat conjugate(Quat q) { return {q.w, -q.x, -q.y, -q.z}; }
inline Quat normalize(Quat q) {
    float n = std::sqrt(q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z);
    return n > 0 ? Quat{q.w / n, q.x / n, q.y / n, q.z / n} : Quat{};
}
// v' = q v q*, expanded (t = 2 q.xyz x v; v' = v + w t + q.xyz x t).
constexpr Vec3 rotate(Quat q, Vec3 v) {
    Vec3 u{q.x, q.y, q.z};
    Vec3 t = 2.0f * cross(u, v);
    return v + q.w * t + cross(u, t);
}
inline Quat quat_from_axis_angle(Vec3 axis, float angle) {
    Vec3 a = normalize(axis);
    float s = std::sin(angle * 0.5f);
    return {std::cos(angle * 0.5f), a.x * s, a.y * s, a.z * s};
}

// Row-major 3x3 matrix; m[r][c].
struct Mat3 {
    float m[3][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};

    static constexpr Mat3 zero() { return {{{0, 0, 0}, {0, 0, 0}, {0, 0, 0}}}; }
    constexpr Vec3 col(int c) const { return {m[0][c], m[1][c], m[2][c]}; }
    constexpr Vec3 row(int r) const { return {m[r][0], m[r][1], m[r][2]}; }
    constexpr void set_col(int c, Vec3 v) { m[0][c] = v.x; m[1][c] = v.y; m[2][c] = v.z; }
};

constexpr Vec3 operator*(const Mat3& a, Vec3 v) { return {dot(a.row(0), v), dot(a.row(1), v), dot(a.row(2), v)}; }
constexpr Mat3 operator*(const Mat3& a, const Mat3& b) {
    Mat3 r = Mat3::zero();
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            for (int k = 0; k < 3; ++k) r.m[i][j] += a.m[i][k] * b.m[k][j];
    return r;
}
constexpr Mat3 transpose(const Mat3& a) {
    Mat3 r = Mat3::zero();
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) r.m[i][j] = a.m[j][i];
    return r;
}
constexpr float determinant(const Mat3& a) { return dot(a.col(0), cross(a.col(1), a.col(2))); }
// a b^T accumulated into m, scaled by s.
constexpr void add_outer(Mat3& m, Vec3 a, Vec3 b, float s) {
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) m.m[i][j] += s * a[i] * b[j];
}
constexpr Mat3 to_matrix(Quat q) {
    Mat3 r;
    r.set_col(0, rotate(q, {1, 0, 0}));
    r.set_col(1, rotate(q, {0, 1, 0}));
    r.set_col(2, rotate(q, {0, 0, 1}));
    return r;
}

// Placing a shape: scale first (per axis), then rotation, then translation.
struct Transform {
    Vec3 scale{1, 1, 1};
    Quat rotation{};
    Vec3 translation{0, 0, 0};

    constexpr Vec3 apply(Vec3 p) const { return rotate(rotation, Vec3{p.x * scale.x, p.y * scale.y, p.z * scale.z}) + translation; }
    // A normal goes through the inverse transpose: divided by the scale, rotated (then normalised).
    inline Vec3 apply_normal(Vec3 n) const { return normalize(rotate(rotation, Vec3{n.x / scale.x, n.y / scale.y, n.z / scale.z})); }
    constexpr bool identity() const {
        return scale.x == 1 && scale.y == 1 && scale.z == 1 && rotation == Quat{} && translation.x == 0 && translation.y == 0 &&
               translation.z == 0;
    }
};

}  // namespace pbdeform
