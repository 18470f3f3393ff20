// Collider runtime: each shape reduced to what the per-particle distance query needs.
// Works on plain values; knows nothing of the World.
#pragma once

#include <cstdint>

#include "collision/mesh_bvh.h"
#include "pbdeform/settings.h"

namespace pbdeform::collision {

enum class ShapeType : std::uint8_t { plane, sphere, box, capsule, mesh };

struct ColliderRt {
    ShapeType type = ShapeType::plane;
    Vec3 normal{0, 1, 0};  // plane
    float offset = 0;      // plane
    Vec3 center{};         // sphere, box
    Quat rotation{};       // box: local to world
    Vec3 half_extents{};   // box
    Vec3 a{}, ab{};        // capsule: segment a -> a + ab
    float inv_ab2 = 0;     // capsule
    float radius = 0;      // sphere, capsule
    Vec3 bounds_min{}, bounds_max{};  // world bounds (plane: unbounded)
    float friction = 0.5f, restitution = 0;
    const MeshBvh* mesh = nullptr;  // mesh: owned by the World (kept trivially copyable)
};

// Builds the runtime form; the shape must have passed validate_shape. A mesh shape needs
// its hierarchy built beforehand (MeshBvh), owned by the caller and outliving the collider.
ColliderRt make_collider(const ColliderSettings& s, const MeshBvh* mesh = nullptr);

// nullptr when valid, else what is wrong.
const char* validate_shape(const Shape& shape);

// Signed distance from p to the surface (negative inside) and the outward unit normal at
// the closest surface point.
struct SurfacePoint {
    float distance;
    Vec3 normal;
};
SurfacePoint closest_surface(const ColliderRt& c, Vec3 p);

// True when a sphere of radius r at p may touch c (a cheap bounds test).
inline bool may_touch(const ColliderRt& c, Vec3 p, float r) {
    if (c.type == ShapeType::plane) return true;
    return p.x + r >= c.bounds_min.x && p.x - r <= c.bounds_max.x && p.y + r >= c.bounds_min.y &&
           p.y - r <= c.bounds_max.y && p.z + r >= c.bounds_min.z && p.z - r <= c.bounds_max.z;
}

// Continuous collision against fixed colliders: where the segment from -> to enters the
// shape grown by radius, returns the entry fraction in [0, 1]; else a value > 1.
float sweep_fixed(const ColliderRt& c, Vec3 from, Vec3 to, float radius);

}  // namespace pbdeform::collision
