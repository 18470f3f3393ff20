#include "collision/colliders.h"

#include <algorithm>
#include <cmath>

namespace pbdeform::collision {

const char* validate_shape(const Shape& shape) {
    struct V {
        const char* operator()(const Plane& p) const {
            if (!is_finite(p.normal) || !std::isfinite(p.offset)) return "plane normal and offset must be finite";
            if (length(p.normal) < 1e-6f) return "plane normal must not be zero";
            return nullptr;
        }
        const char* operator()(const Sphere& s) const {
            if (!is_finite(s.center)) return "sphere center must be finite";
            if (!(s.radius > 0) || !std::isfinite(s.radius)) return "sphere radius must be > 0";
            return nullptr;
        }
        const char* operator()(const Box& b) const {
            if (!is_finite(b.center)) return "box center must be finite";
            if (!(b.half_extents.x > 0 && b.half_extents.y > 0 && b.half_extents.z > 0) || !is_finite(b.half_extents))
                return "box half_extents must be > 0";
            const Quat& q = b.rotation;
            float n = std::sqrt(q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z);
            if (!std::isfinite(n) || std::fabs(n - 1) > 1e-3f) return "box rotation must be a unit quaternion";
            return nullptr;
        }
        const char* operator()(const TriangleMesh& m) const { return validate_mesh(m); }
        const char* operator()(const Capsule& c) const {
            if (!is_finite(c.a) || !is_finite(c.b)) return "capsule end points must be finite";
            if (!(c.radius > 0) || !std::isfinite(c.radius)) return "capsule radius must be > 0";
            return nullptr;
        }
    };
    return std::visit(V{}, shape);
}

ColliderRt make_collider(const ColliderSettings& s, const MeshBvh* mesh) {
    ColliderRt c;
    c.friction = s.friction;
    c.restitution = s.restitution;
    if (auto* p = std::get_if<Plane>(&s.shape)) {
        float l = length(p->normal);
        c.type = ShapeType::plane;
        c.normal = p->normal / l;
        c.offset = p->offset / l;
    } else if (auto* sp = std::get_if<Sphere>(&s.shape)) {
        c.type = ShapeType::sphere;
        c.center = sp->center;
        c.radius = sp->radius;
        Vec3 r{sp->radius, sp->radius, sp->radius};
        c.bounds_min = sp->center - r;
        c.bounds_max = sp->center + r;
    } else if (auto* b = std::get_if<Box>(&s.shape)) {
        c.type = ShapeType::box;
        c.center = b->center;
        c.rotation = normalize(b->rotation);
        c.half_extents = b->half_extents;
        // World bounds of a rotated box: |R| h.
        Mat3 r = to_matrix(c.rotation);
        Vec3 e;
        for (int i = 0; i < 3; ++i)
            e[i] = std::fabs(r.m[i][0]) * b->half_extents.x + std::fabs(r.m[i][1]) * b->half_extents.y +
                   std::fabs(r.m[i][2]) * b->half_extents.z;
        c.bounds_min = b->center - e;
        c.bounds_max = b->center + e;
    } else if (std::holds_alternative<TriangleMesh>(s.shape) && mesh) {
        c.type = ShapeType::mesh;
        c.mesh = mesh;
        c.bounds_min = c.mesh->bounds_min();
        c.bounds_max = c.mesh->bounds_max();
    } else if (auto* cp = std::get_if<Capsule>(&s.shape)) {
        c.type = ShapeType::capsule;
        c.a = cp->a;
        c.ab = cp->b - cp->a;
        float l2 = length2(c.ab);
        c.inv_ab2 = l2 > 0 ? 1 / l2 : 0;
        c.radius = cp->radius;
        Vec3 r{cp->radius, cp->radius, cp->radius};
        c.bounds_min = vmin(cp->a, cp->b) - r;
        c.bounds_max = vmax(cp->a, cp->b) + r;
    }
    return c;
}

namespace {

SurfacePoint from_centre(Vec3 p, Vec3 centre, float radius) {
    Vec3 d = p - centre;
    float l = length(d);
    // At the exact centre any direction is closest; pick +y so the answer is defined.
    Vec3 n = l > 1e-12f ? d / l : Vec3{0, 1, 0};
    return {l - radius, n};
}

}  // namespace

SurfacePoint closest_surface(const ColliderRt& c, Vec3 p) {
    switch (c.type) {
        case ShapeType::plane:
            return {dot(c.normal, p) - c.offset, c.normal};
        case ShapeType::sphere:
            return from_centre(p, c.center, c.radius);
        case ShapeType::capsule: {
            float t = std::clamp(dot(p - c.a, c.ab) * c.inv_ab2, 0.0f, 1.0f);
            return from_centre(p, c.a + t * c.ab, c.radius);
        }
        case ShapeType::mesh: {
            const MeshBvh::Hit hit = c.mesh->closest(p);
            return {hit.distance, hit.normal};
        }
        case ShapeType::box: {
            Vec3 local = rotate(conjugate(c.rotation), p - c.center);
            const Vec3 h = c.half_extents;
            Vec3 q{std::clamp(local.x, -h.x, h.x), std::clamp(local.y, -h.y, h.y), std::clamp(local.z, -h.z, h.z)};
            Vec3 d = local - q;
            float l2 = length2(d);
            if (l2 > 0) {
                float l = std::sqrt(l2);
                return {l, rotate(c.rotation, d / l)};
            }
            // Inside: leave through the nearest face.
            int axis = 0;
            float best = h.x - std::fabs(local.x);
            for (int a = 1; a < 3; ++a) {
                float gap = h[a] - std::fabs(local[a]);
                if (gap < best) best = gap, axis = a;
            }
            Vec3 n{};
            n[axis] = local[axis] >= 0 ? 1.0f : -1.0f;
            return {-best, rotate(c.rotation, n)};
        }
    }
    return {1e30f, {0, 1, 0}};
}

float sweep_fixed(const ColliderRt& c, Vec3 from, Vec3 to, float radius) {
    if (c.type == ShapeType::plane) return 2;  // a half-space: the discrete test never misses
    const Vec3 d = to - from;
    const float len = length(d);
    if (len == 0) return 2;
    // Conservative advancement: the distance to a convex shape never shrinks faster than
    // the point moves, so stepping by it cannot overshoot the surface.
    float t = 0;
    const float tolerance = std::max(0.05f * radius, 1e-5f);
    float dist = closest_surface(c, from).distance - radius;
    if (dist <= 0) return 2;  // already touching: the discrete contact handles it
    for (int it = 0; it < 48; ++it) {
        if (dist < tolerance) return t;
        t += dist / len;
        if (t > 1) return 2;
        dist = closest_surface(c, from + d * t).distance - radius;
        if (dist <= 0) return t;
    }
    return 2;
}

}  // namespace pbdeform::collision
