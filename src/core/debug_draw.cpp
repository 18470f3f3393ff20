// World::debug_draw: the World's links, particles, surfaces, contacts and colliders through
// the host's DebugRenderer.
#include "pbdeform/debug_draw.h"

#include <algorithm>
#include <cmath>

#include "core/world_state.h"
#include "pbdeform/world.h"

namespace pbdeform {

DebugColour strain_colour(float strain, float full) {
    const float t = full > 0 ? std::clamp(strain / full, -1.0f, 1.0f) : 0.0f;
    const float grey = 0.6f;
    if (t >= 0) return {grey + (1 - grey) * t, grey * (1 - t), grey * (1 - t), 1};
    return {grey * (1 + t), grey * (1 + t), grey - (1 - grey) * t, 1};
}

namespace {

constexpr DebugColour kContact{1, 0.85f, 0.1f, 1};
constexpr DebugColour kCollider{0.3f, 0.9f, 0.4f, 1};
constexpr int kCircle = 24;

// A circle of radius r about c in the plane spanned by u and v (unit, orthogonal).
void circle(DebugRenderer& r, Vec3 c, Vec3 u, Vec3 v, float radius, DebugColour colour) {
    Vec3 prev = c + u * radius;
    for (int k = 1; k <= kCircle; ++k) {
        const float a = 6.2831853f * float(k) / kCircle;
        const Vec3 next = c + (u * std::cos(a) + v * std::sin(a)) * radius;
        r.line(prev, next, colour);
        prev = next;
    }
}

// Two unit vectors orthogonal to n and to each other.
void basis(Vec3 n, Vec3& u, Vec3& v) {
    u = normalize(std::fabs(n.x) < 0.9f ? cross(n, Vec3{1, 0, 0}) : cross(n, Vec3{0, 1, 0}));
    v = cross(n, u);
}

void draw_collider(DebugRenderer& r, const collision::ColliderRt& c) {
    switch (c.type) {
        case collision::ShapeType::sphere:
            circle(r, c.center, {1, 0, 0}, {0, 1, 0}, c.radius, kCollider);
            circle(r, c.center, {0, 1, 0}, {0, 0, 1}, c.radius, kCollider);
            circle(r, c.center, {0, 0, 1}, {1, 0, 0}, c.radius, kCollider);
            break;
        case collision::ShapeType::box: {
            Vec3 corner[8];
            for (int k = 0; k < 8; ++k)
                corner[k] = c.center + rotate(c.rotation, Vec3{(k & 1) ? c.half_extents.x : -c.half_extents.x,
                                                               (k & 2) ? c.half_extents.y : -c.half_extents.y,
                                                               (k & 4) ? c.half_extents.z : -c.half_extents.z});
            for (int k = 0; k < 8; ++k)
                for (int bit : {1, 2, 4})
                    if (!(k & bit)) r.line(corner[k], corner[k | bit], kCollider);
            break;
        }
        case collision::ShapeType::capsule: {
            const float len = length(c.ab);
            const Vec3 axis = len > 0 ? c.ab / len : Vec3{0, 1, 0};
            Vec3 u, v;
            basis(axis, u, v);
            circle(r, c.a, u, v, c.radius, kCollider);
            circle(r, c.a + c.ab, u, v, c.radius, kCollider);
            for (Vec3 side : {u, v, u * -1.0f, v * -1.0f}) r.line(c.a + side * c.radius, c.a + c.ab + side * c.radius, kCollider);
            break;
        }
        case collision::ShapeType::plane: {
            // A 2 m square around the plane's point nearest the origin.
            Vec3 u, v;
            basis(c.normal, u, v);
            const Vec3 o = c.normal * c.offset;
            const Vec3 p[4] = {o + (u + v), o + (u - v), o - (u + v), o - (u - v)};
            for (int k = 0; k < 4; ++k) r.line(p[k], p[(k + 1) % 4], kCollider);
            break;
        }
        case collision::ShapeType::mesh: {
            // Its bounds: the triangles are the host's own mesh.
            const Vec3 lo = c.bounds_min, hi = c.bounds_max;
            for (int k = 0; k < 8; ++k)
                for (int bit : {1, 2, 4}) {
                    if (k & bit) continue;
                    const int j = k | bit;
                    r.line({(k & 1) ? hi.x : lo.x, (k & 2) ? hi.y : lo.y, (k & 4) ? hi.z : lo.z},
                           {(j & 1) ? hi.x : lo.x, (j & 2) ? hi.y : lo.y, (j & 4) ? hi.z : lo.z}, kCollider);
                }
            break;
        }
    }
}

}  // namespace

void World::debug_draw(DebugRenderer& r, const DebugDrawSettings& ds) const {
    const State& s = *s_;
    if (ds.links)
        for (std::size_t k = 0; k < s.links.size(); ++k) {
            const Vec3 a = xyz(s.x[s.links.a[k]]), b = xyz(s.x[s.links.b[k]]);
            const float d = s.links.rest[k];
            r.line(a, b, strain_colour(d > 0 ? (length(b - a) - d) / d : 0.0f, ds.full_strain));
        }
    if (ds.particles)
        for (std::size_t i = 0; i < s.x.size(); ++i) r.point(xyz(s.x[i]), s.radius[i], strain_colour(0, ds.full_strain));
    if (ds.surfaces)
        for (const State::BodyRec& b : s.bodies) {
            const auto& rest = b.settings.cage.positions;
            for (const Face& f : b.settings.cage.surface) {
                const Vec3 p0 = xyz(s.x[b.first + f[0]]), p1 = xyz(s.x[b.first + f[1]]), p2 = xyz(s.x[b.first + f[2]]);
                // The triangle's mean edge strain against the body's rest shape.
                float strain = 0;
                const Vec3 q[3] = {rest[f[0]], rest[f[1]], rest[f[2]]}, p[3] = {p0, p1, p2};
                for (int e = 0; e < 3; ++e) {
                    const float l0 = length(q[(e + 1) % 3] - q[e]);
                    strain += l0 > 0 ? (length(p[(e + 1) % 3] - p[e]) - l0) / l0 / 3 : 0.0f;
                }
                r.triangle(p0, p1, p2, strain_colour(strain, ds.full_strain));
            }
        }
    if (ds.contacts) {
        for (const auto& c : s.contacts.list) {
            const Vec3 p = xyz(s.x[c.particle]);
            r.line(p, p + c.normal * (2 * s.radius[c.particle]), kContact);
        }
        for (const auto& c : s.rigid_contacts)
            if (c.particle >= 0) {
                const Vec3 p = xyz(s.x[std::size_t(c.particle)]);
                r.line(p, p + c.normal * (2 * c.radius), kContact);
            }
    }
    if (ds.colliders) {
        for (const auto& c : s.fixed) draw_collider(r, c);
        for (const auto& b : s.rigids)
            if (b.active) draw_collider(r, b.shape);
    }
}

}  // namespace pbdeform
