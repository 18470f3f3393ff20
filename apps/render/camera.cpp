#include "camera.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <variant>

namespace pbdeform::render {

Mat4 operator*(const Mat4& a, const Mat4& b) {
    Mat4 r;
    for (int c = 0; c < 4; ++c)
        for (int row = 0; row < 4; ++row) {
            float s = 0;
            for (int k = 0; k < 4; ++k) s += a.m[k * 4 + row] * b.m[c * 4 + k];
            r.m[c * 4 + row] = s;
        }
    return r;
}

Vec3 Camera::forward() const {
    const float cp = std::cos(pitch);
    return normalize(Vec3{-std::sin(yaw) * cp, -std::sin(pitch), -std::cos(yaw) * cp});
}
Vec3 Camera::right() const { return normalize(cross(forward(), {0, 1, 0})); }
Vec3 Camera::up() const { return cross(right(), forward()); }
Vec3 Camera::eye() const { return target - forward() * distance; }

Mat4 Camera::view() const {
    const Vec3 f = forward(), r = right(), u = up(), e = eye();
    Mat4 v;
    v.m[0] = r.x, v.m[4] = r.y, v.m[8] = r.z, v.m[12] = -dot(r, e);
    v.m[1] = u.x, v.m[5] = u.y, v.m[9] = u.z, v.m[13] = -dot(u, e);
    v.m[2] = -f.x, v.m[6] = -f.y, v.m[10] = -f.z, v.m[14] = dot(f, e);
    return v;
}

Mat4 Camera::projection(float aspect) const {
    const float n = std::max(1e-4f, distance * 0.01f), f = distance * 100.0f;
    const float t = 1.0f / std::tan(0.5f * fov_y);
    Mat4 p;
    p.m[0] = t / aspect;
    p.m[5] = t;
    p.m[10] = (f + n) / (n - f);
    p.m[11] = -1;
    p.m[14] = 2 * f * n / (n - f);
    p.m[15] = 0;
    return p;
}

void Camera::orbit(float dyaw, float dpitch) {
    yaw += dyaw;
    pitch = std::clamp(pitch + dpitch, -1.55f, 1.55f);
}

void Camera::pan(float dx, float dy) { target += (right() * dx + up() * dy) * distance; }

void Camera::zoom(float factor) { distance = std::clamp(distance * factor, 1e-3f, 1e5f); }

Ray Camera::ray(float px, float py, int width, int height) const {
    const float aspect = float(width) / float(std::max(height, 1));
    const float x = 2.0f * px / float(std::max(width, 1)) - 1.0f;
    const float y = 1.0f - 2.0f * py / float(std::max(height, 1));
    const float t = std::tan(0.5f * fov_y);
    return {eye(), normalize(forward() + right() * (x * t * aspect) + up() * (y * t))};
}

void Camera::frame(const Aabb& box, float aspect) {
    target = (box.min + box.max) * 0.5f;
    // The nearest distance at which every corner of the box projects inside the view, from
    // this yaw and pitch: |x| <= (d + z) tan(half width) and |y| <= (d + z) tan(half height).
    const float ty = std::tan(0.5f * fov_y), tx = ty * aspect;
    const Vec3 f = forward(), r = right(), u = up();
    float d = 0.05f;
    for (int k = 0; k < 8; ++k) {
        const Vec3 c{k & 1 ? box.max.x : box.min.x, k & 2 ? box.max.y : box.min.y, k & 4 ? box.max.z : box.min.z};
        const Vec3 rel = c - target;
        const float z = dot(rel, f);
        d = std::max({d, std::fabs(dot(rel, r)) / tx - z, std::fabs(dot(rel, u)) / ty - z});
    }
    distance = 1.08f * d + 1e-3f;
}

void Camera::look_at(Vec3 eye, Vec3 at) {
    const Vec3 d = at - eye;
    const float len = length(d);
    if (!(len > 1e-6f)) return;
    const Vec3 f = d / len;
    target = at;
    distance = len;
    pitch = std::clamp(std::asin(std::clamp(-f.y, -1.0f, 1.0f)), -1.55f, 1.55f);
    yaw = std::atan2(-f.x, -f.z);
}

bool Camera::sees(Vec3 p, float aspect) const {
    const Vec3 d = p - eye();
    const float z = dot(d, forward());
    if (z <= 0) return false;
    const float t = std::tan(0.5f * fov_y);
    return std::fabs(dot(d, up())) <= z * t * 1.0001f && std::fabs(dot(d, right())) <= z * t * aspect * 1.0001f;
}

bool parse_eye_target(const std::string& text, Vec3& eye, Vec3& at) {
    float v[6];
    const char* p = text.data();
    const char* end = text.data() + text.size();
    for (int i = 0; i < 6; ++i) {
        const auto r = std::from_chars(p, end, v[i]);
        if (r.ec != std::errc() || !std::isfinite(v[i])) return false;
        p = r.ptr;
        if (i < 5) {
            if (p == end || *p != ',') return false;
            ++p;
        }
    }
    if (p != end) return false;
    eye = {v[0], v[1], v[2]};
    at = {v[3], v[4], v[5]};
    return length(eye - at) > 1e-6f;
}

Aabb scene_bounds(const World& world) {
    Aabb box{{1e30f, 1e30f, 1e30f}, {-1e30f, -1e30f, -1e30f}};
    auto add = [&box](Vec3 lo, Vec3 hi) {
        box.min = vmin(box.min, lo);
        box.max = vmax(box.max, hi);
    };
    for (std::size_t i = 0; i < world.body_count(); ++i) {
        Aabb b = world.aabb(world.body_at(i));
        add(b.min, b.max);
    }
    for (std::size_t i = 0; i < world.collider_count(); ++i) {
        const Shape& s = world.collider_settings(world.collider_at(i)).shape;
        if (auto* sp = std::get_if<Sphere>(&s)) {
            Vec3 r{sp->radius, sp->radius, sp->radius};
            add(sp->center - r, sp->center + r);
        } else if (auto* bx = std::get_if<Box>(&s)) {
            float r = length(bx->half_extents);  // any rotation fits in this
            add(bx->center - Vec3{r, r, r}, bx->center + Vec3{r, r, r});
        } else if (auto* cp = std::get_if<Capsule>(&s)) {
            Vec3 r{cp->radius, cp->radius, cp->radius};
            add(vmin(cp->a, cp->b) - r, vmax(cp->a, cp->b) + r);
        }
    }
    if (box.min.x > box.max.x) return {{-1, 0, -1}, {1, 1, 1}};
    return box;
}

}  // namespace pbdeform::render
