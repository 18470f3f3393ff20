// Ray casts against the soft bodies (a bullet, a mouse pick) and the impulse that answers one.
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "core/world_state.h"
#include "pbdeform/world.h"

namespace pbdeform {

namespace {

// Möller-Trumbore, both faces: the t of the hit, or a negative value.
float ray_triangle(Vec3 o, Vec3 d, Vec3 a, Vec3 b, Vec3 c) {
    const Vec3 e1 = b - a, e2 = c - a, p = cross(d, e2);
    const float det = dot(e1, p);
    if (std::fabs(det) < 1e-12f) return -1;
    const float inv = 1 / det;
    const Vec3 s = o - a;
    const float u = dot(s, p) * inv;
    if (u < 0 || u > 1) return -1;
    const Vec3 q = cross(s, e1);
    const float v = dot(d, q) * inv;
    if (v < 0 || u + v > 1) return -1;
    return dot(e2, q) * inv;
}

// The first t >= 0 where the ray enters the sphere, or a negative value (inside counts as 0).
float ray_sphere(Vec3 o, Vec3 d, Vec3 c, float r) {
    const Vec3 m = o - c;
    const float b = dot(m, d), cc = dot(m, m) - r * r;
    if (cc <= 0) return 0;
    if (b > 0) return -1;
    const float disc = b * b - cc;
    if (disc < 0) return -1;
    return -b - std::sqrt(disc);
}

// Where the ray enters the box [lo, hi], or a negative value when it misses it.
float ray_box(Vec3 o, Vec3 d, Vec3 lo, Vec3 hi) {
    float t0 = 0, t1 = std::numeric_limits<float>::infinity();
    for (int a = 0; a < 3; ++a) {
        if (std::fabs(d[a]) < 1e-30f) {
            if (o[a] < lo[a] || o[a] > hi[a]) return -1;
            continue;
        }
        float near = (lo[a] - o[a]) / d[a], far = (hi[a] - o[a]) / d[a];
        if (near > far) std::swap(near, far);
        t0 = std::max(t0, near), t1 = std::min(t1, far);
        if (t0 > t1) return -1;
    }
    return t0;
}

}  // namespace

std::optional<RayHit> World::ray_cast(Vec3 origin, Vec3 direction, float max_distance) const {
    if (!is_finite(origin) || !is_finite(direction)) throw std::invalid_argument("ray_cast: origin and direction must be finite");
    const float len = length(direction);
    if (!(len > 0)) throw std::invalid_argument("ray_cast: direction must not be zero");
    if (!(max_distance >= 0)) throw std::invalid_argument("ray_cast: max_distance must be >= 0");
    const State& s = *s_;
    const Vec3 d = direction / len;
    std::optional<RayHit> best;
    float best_t = max_distance;
    for (std::uint32_t bi = 0; bi < s.bodies.size(); ++bi) {
        const State::BodyRec& b = s.bodies[bi];
        if (b.count == 0) continue;
        // The body's bounds first (a pass over its particles, cheaper than its triangles).
        Vec3 lo = xyz(s.x[b.first]), hi = lo;
        float reach = 0;
        for (std::uint32_t i = b.first; i < b.first + b.count; ++i) {
            const Vec3 p = xyz(s.x[i]);
            lo = vmin(lo, p), hi = vmax(hi, p), reach = std::max(reach, s.radius[i]);
        }
        const Vec3 grow{reach + 1e-4f, reach + 1e-4f, reach + 1e-4f};
        const float enter = ray_box(origin, d, lo - grow, hi + grow);
        if (!(enter >= 0 && enter <= best_t)) continue;
        const auto& faces = b.settings.cage.surface;
        if (!faces.empty()) {
            for (std::size_t f = 0; f < faces.size(); ++f) {
                const Vec3 p0 = xyz(s.x[b.first + faces[f][0]]), p1 = xyz(s.x[b.first + faces[f][1]]),
                           p2 = xyz(s.x[b.first + faces[f][2]]);
                const float t = ray_triangle(origin, d, p0, p1, p2);
                if (!(t >= 0 && t <= best_t)) continue;
                best_t = t;
                RayHit h;
                h.body = {bi, b.generation};
                h.triangle = std::int32_t(f);
                h.distance = t;
                h.point = origin + d * t;
                Vec3 n = normalize(cross(p1 - p0, p2 - p0));
                h.normal = dot(n, d) > 0 ? n * -1.0f : n;
                const float d0 = length2(h.point - p0), d1 = length2(h.point - p1), d2 = length2(h.point - p2);
                h.particle = faces[f][d0 <= d1 && d0 <= d2 ? 0 : d1 <= d2 ? 1 : 2];
                best = h;
            }
            continue;
        }
        for (std::uint32_t i = 0; i < b.count; ++i) {
            const float r = s.radius[b.first + i];
            if (!(r > 0)) continue;
            const Vec3 c = xyz(s.x[b.first + i]);
            const float t = ray_sphere(origin, d, c, r);
            if (!(t >= 0 && t <= best_t)) continue;
            best_t = t;
            RayHit h;
            h.body = {bi, b.generation};
            h.particle = i;
            h.distance = t;
            h.point = origin + d * t;
            const Vec3 out = h.point - c;
            h.normal = length2(out) > 0 ? normalize(out) : d * -1.0f;
            best = h;
        }
    }
    return best;
}

void World::apply_impulse(BodyId id, std::uint32_t particle, Vec3 impulse) {
    s_->not_while_stepping("apply_impulse");
    const auto& b = s_->body(id);
    if (particle >= b.count) throw std::invalid_argument("apply_impulse: particle " + std::to_string(particle) + " out of range");
    if (!is_finite(impulse)) throw std::invalid_argument("apply_impulse: impulse must be finite");
    const std::size_t i = b.first + particle;
    if (s_->x[i].w == 0) return;
    s_->v[i] += impulse * s_->x[i].w;
}

}  // namespace pbdeform
