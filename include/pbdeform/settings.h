// Settings: what a user describes. Plain, copyable data, validated when handed to a
// World (World::add_body / add_collider throw std::invalid_argument and change nothing
// when a field is out of range). Runtime state lives in the World alone.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <variant>
#include <vector>

#include "pbdeform/math.h"

namespace pbdeform {

// The order of the Gauss-Seidel sweep over colour groups (DESIGN.md, "The sweep order
// decides stability"). shuffled: a new random colour sequence every substep, one pass; the
// fastest stable order, but with stiff links the residual of each sweep differs between
// substeps, a position jitter of ~1e-4 m that keeps some kinetic energy in a body at rest.
// symmetric: one fixed random sequence forward then backward, provably stable, comes to
// rest exactly, twice the cost per iteration.
enum class Sweep : std::uint8_t { shuffled, symmetric };

struct WorldSettings {
    int substeps = 10;     // substeps per step(dt); h = dt / substeps
    int iterations = 1;    // Gauss-Seidel sweeps per substep
    Vec3 gravity{0, -9.81f, 0};
    Sweep sweep = Sweep::shuffled;
    std::uint64_t seed = 0x5eed;  // drives the colour order (deterministic)
};

using Link = std::array<std::uint32_t, 2>;

// The particle graph of a body: rest positions, masses and links. Built by cage::lattice,
// from a scene's "particles", or by hand. link_colours is optional: links of one colour
// share no particle (cage::lattice fills it; otherwise the World colours greedily).
struct Cage {
    std::vector<Vec3> positions;
    std::vector<float> masses;  // per particle (kg); empty: total mass spread evenly
    std::vector<Link> links;
    std::vector<std::uint16_t> link_colours;
    std::array<int, 3> lattice_dims{0, 0, 0};  // grid counts when built on a lattice
};

// Permanent deformation of links, node/beam style (DESIGN.md "Permanent deformation"). All
// strains are relative length changes. Beyond `yield` (elastic strain against the current
// rest length) the rest length follows so the elastic strain stays at yield: at once when
// creep is 0 (metal), else relaxing at `creep` per second, 1 - exp(-creep h) of the excess
// per substep. The plastic strain (rest against the original length) never passes `max`.
struct LinkPlasticity {
    bool enabled = false;
    float yield = 0.02f;
    float max = 0.3f;
    float creep = 0;  // 1/s; 0: instant
};

struct BodySettings {
    std::string name;
    Cage cage;
    float mass = 1.0f;               // total mass when cage.masses is empty (kg)
    float radius = 0.01f;            // contact radius of every particle (m)
    Vec3 velocity{0, 0, 0};          // initial velocity (m/s)
    float friction = 0.5f;           // Coulomb coefficient, mixed with the collider's
    float restitution = 0.0f;        // [0, 1]
    float damping = 0.0f;            // 1/s: velocities decay like exp(-damping t)
    float link_compliance = 0.0f;    // m/N, 0 = rigid links
    LinkPlasticity plastic;
    float break_strain = 0;          // a link snaps when stretched past this strain (against
                                     // its original length); 0: unbreakable
    std::vector<std::uint32_t> fixed;  // pinned particle indices (inverse mass 0)
};

// Collider shapes, in world space at creation.
struct Plane {
    Vec3 normal{0, 1, 0};  // unit; the solid side is where dot(normal, x) < offset
    float offset = 0;
};
struct Sphere {
    Vec3 center{0, 0, 0};
    float radius = 0.5f;
};
struct Box {
    Vec3 center{0, 0, 0};
    Vec3 half_extents{0.5f, 0.5f, 0.5f};
    Quat rotation{};  // unit quaternion, local to world
};
struct Capsule {
    Vec3 a{0, 0, 0}, b{0, 1, 0};
    float radius = 0.1f;
};
using Shape = std::variant<Plane, Sphere, Box, Capsule>;

// How a collider moves. fixed: never. dynamic: a rigid body with mass and inertia, moved by
// gravity and contacts, pushing soft bodies back (two-way). kinematic: moves at its set
// velocities whatever it touches (pushes, is never pushed). Planes can only be fixed.
enum class Motion : std::uint8_t { fixed, dynamic, kinematic };

struct ColliderSettings {
    Shape shape = Plane{};  // for moving colliders, the pose at spawn time
    float friction = 0.5f;
    float restitution = 0.0f;
    Motion motion = Motion::fixed;
    float mass = 0;                    // kg, dynamic only (> 0)
    Vec3 velocity{0, 0, 0};            // m/s, dynamic: initial; kinematic: constant
    Vec3 angular_velocity{0, 0, 0};    // rad/s, same
    float spawn_time = 0;              // s: absent from the world before this time
};

}  // namespace pbdeform
