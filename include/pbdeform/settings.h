// Settings: what a user describes. Plain, copyable data, validated when handed to a
// World (World::add_body / add_collider throw std::invalid_argument and change nothing
// when a field is out of range). Runtime state lives in the World alone.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <variant>
#include <vector>

#include "pbdeform/abi.h"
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
    // With an executor of several workers: each step runs on all of them or on one, whichever
    // recent steps measured faster (another process holding a core makes the parallel step
    // the slower); false: always on all. Results are the same either way.
    bool adaptive_threads = true;
};

using Link = std::array<std::uint32_t, 2>;
// Four particle indices; any order (the World orients each tet by its rest volume).
using Tet = std::array<std::uint32_t, 4>;
// Three particle indices of a surface triangle.
using Face = std::array<std::uint32_t, 3>;

// The particle graph of a body: rest positions, masses and links. Built by cage::lattice,
// from a scene's "particles", or by hand. link_colours is optional: links of one colour
// share no particle (cage::lattice fills it; otherwise the World colours greedily).
struct Cage {
    std::vector<Vec3> positions{};
    std::vector<float> masses{};  // per particle (kg); empty: total mass spread evenly
    std::vector<Link> links{};
    std::vector<std::uint16_t> link_colours{};
    std::array<int, 3> lattice_dims{0, 0, 0};  // grid counts when built on a lattice
    std::vector<Tet> tets{};  // used when BodySettings::tets.model is not none (cage::lattice_tets)
    // The body's boundary as triangles of particle indices, counter-clockwise seen from outside,
    // that rigid bodies collide with so they cannot pass between particles (cage::lattice and
    // cage::from_mesh fill it; empty: particles collide as spheres only). A surface where some
    // edge has one triangle (a sheet) is two-sided.
    std::vector<Face> surface{};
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

// Tetrahedral material (DESIGN.md "XPBD projection"). volume: C = 6 (V - V0) with
// `compliance` (m^5/N; 0: incompressible). neo_hookean: Macklin & Müller 2021 from Young's
// modulus (Pa) and Poisson's ratio, the deviatoric and hydrostatic constraints solved together
// per tet, the Lamé constants corrected so small strains follow E and nu. The density is the
// body's mass over its tets' volume, its particle masses as the cage gives them (evenly spread
// by default; cage::lumped_masses gives the FEM lumping by tet volume, which makes boundary
// particles light: up to 24 times lighter at a lattice corner, and as much less stable).
// Plasticity (neo_hookean only): beyond `yield` (Frobenius norm of the elastic stretch minus I)
// the rest shape flows, volume-preserving, so the elastic strain returns to yield: at once
// with creep 0, else 1 - exp(-creep h) of the excess per substep; the plastic strain
// (Frobenius norm of Fp - I) never passes `max`.
struct TetMaterial {
    enum class Model : std::uint8_t { none, volume, neo_hookean };
    Model model = Model::none;
    float compliance = 0;         // volume model
    float youngs_modulus = 1e6f;  // neo_hookean, Pa, > 0
    float poisson = 0.3f;         // neo_hookean, [0, 0.5)
    LinkPlasticity plastic{};       // the same fields, strains of the tet's stretch
};

// Shape matching (Müller et al. 2005): clusters pulled toward their best rigid fit. Clusters
// are the particles in axis-aligned blocks of `cluster_size` metres from the body's lowest
// corner, each block closed so neighbours share their boundary particles (0: one cluster,
// the whole body). `stiffness` in [0, 1]: the fraction of the way to the goal a 60 Hz step
// with one substep would go; smaller substeps go the fraction that keeps the same pull per
// second (an implicit spring of fixed frequency), 1 is rigid at every substep count.
// Plasticity (Müller 2005, with the link semantics): where the elastic strain R^T A - I
// passes `yield` (Frobenius), the excess flows into the plastic strain S_p (at once, or at
// `creep` per second), |S_p| <= max, and the rest shape becomes (I + S_p) q, volume-normalised.
// `frequency` (rad/s, > 0) replaces `stiffness` by a spring of that angular frequency toward the
// goal, integrated explicitly: each substep pulls min(1, (frequency h)^2) of the way, so the
// restoring acceleration frequency^2 * offset is the same at every substep length h up to
// 1 / frequency (a material's stiffness that does not change with the budget).
// `fitted`: instead of blocks, one cluster per connected piece of the particles in each cube of
// cluster_size (its centre the particle nearest the cube's middle), holding the particles reached
// from the centre through the cage's links within 0.625 cluster_size of it (on a lattice with
// cluster_size two spacings: the 3x3x3 points around the centre, neighbours sharing a layer of
// 9), so clusters follow the cage's parts: two legs side by side are not glued, a thin horn gets
// clusters of its own, and every particle is held by clusters that overlap in a plane, not a hinge.
struct ShapeMatchingSettings {
    bool enabled = false;
    float stiffness = 1.0f;
    float cluster_size = 0;  // m; 0: the whole body
    float frequency = 0;     // rad/s; 0: use stiffness
    bool fitted = false;
    // With fitted clusters: a second, coarse level of fitted clusters of this size (m; 0: none)
    // pulling at coarse_frequency (rad/s; 0: frequency), elastic, whose rest shape follows the fine
    // level's plastic flow. Fine clusters resolve dents; coarse ones carry the body's weight
    // (a modulus grows with the square of the cluster size at the same pull).
    float coarse_size = 0;
    float coarse_frequency = 0;
    // With a frequency: the damping ratio of the pull (1: critical), which damps the motion of
    // the particles relative to their goals only, never the body's rigid motion.
    float damping_ratio = 0;
    // Plasticity measured and flowing member by member: the strain is the members' rms offset
    // from the cluster's fit over their rms rest offset, and past yield each member's rest offset
    // moves toward its place in the fit, so the rest shape can take any dent, not only the
    // cluster's affine stretch; `max` bounds the rms plastic offset the same way.
    bool free_plastic = false;
    LinkPlasticity plastic{};
};

struct BodySettings {
    std::string name{};
    Cage cage{};
    float mass = 1.0f;               // total mass when cage.masses is empty (kg)
    float radius = 0.01f;            // contact radius of every particle (m)
    Vec3 velocity{0, 0, 0};          // initial velocity (m/s)
    float friction = 0.5f;           // Coulomb coefficient, mixed with the collider's
    float restitution = 0.0f;        // [0, 1]
    float damping = 0.0f;            // 1/s: velocities decay like exp(-damping t)
    float link_compliance = 0.0f;    // m/N, 0 = rigid links
    LinkPlasticity plastic{};
    // Particle-particle contacts: with other bodies (on by default) and within this body
    // (self-collision; linked pairs and pairs closer than their radii at rest are skipped).
    bool collide_with_bodies = true;
    bool self_collision = false;
    float break_strain = 0;          // a link snaps when stretched past this strain (against
                                     // its original length); 0: unbreakable
    std::vector<std::uint32_t> fixed{};  // pinned particle indices (inverse mass 0)
    TetMaterial tets{};                  // with cage.tets
    ShapeMatchingSettings shape_matching{};
    std::uint64_t user_data = 0;       // the host's own (an entity id, a pointer); never read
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
// A static triangle mesh (fixed colliders only). Closed meshes have an inside; open ones a
// front side (the side their triangles' normals, counter-clockwise winding, face).
struct TriangleMesh {
    std::vector<Vec3> positions{};
    std::vector<std::uint32_t> indices{};  // 3 per triangle
};
using Shape = std::variant<Plane, Sphere, Box, Capsule, TriangleMesh>;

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
    std::uint64_t user_data = 0;       // the host's own; never read
};

}  // namespace pbdeform
