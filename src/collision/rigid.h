// Dynamic and kinematic rigid bodies (sphere, box, capsule) advanced in the same substep
// loop as the particles, XPBD style (Mueller et al. 2020): positional contact corrections
// shared between body and particle through generalised inverse masses, velocities from
// the pose change, then a velocity pass for restitution.
#pragma once

#include <cstdint>
#include <vector>

#include "collision/colliders.h"
#include "collision/contacts.h"
#include "core/particles.h"
#include "core/simd_path.h"

namespace pbdeform::collision {

struct Rigid {
    ColliderRt shape;                 // world space, refreshed from the pose
    Motion motion = Motion::dynamic;
    bool active = true;               // false until spawn_time
    float spawn_time = 0;
    float inv_mass = 0;               // 0 for kinematic
    Vec3 inv_inertia{};               // local principal axes
    float capsule_half = 0;           // capsule: half the segment length along local y
    double px = 0, py = 0, pz = 0;    // centre of mass
    Quat q{};
    Vec3 v{}, w{};                    // linear and angular velocity
    double ppx = 0, ppy = 0, ppz = 0; // pose at the substep's start
    Quat q_prev{};
    // The body's velocity and rotation at spawn, for the reset a kinematic body keeps.
    Vec3 v_set{}, w_set{};
    // Kinematic: the pose the host asked for at the end of the next step.
    bool has_target = false;
    double tx = 0, ty = 0, tz = 0;
    Quat tq{};
    // What contacts gave the body this step (apply_*_impulse add it), linear and about its
    // centre: positional (kg m; an impulse once divided by the substep) and velocity-level (kg m/s).
    double jp[3]{}, ap[3]{}, jv[3]{}, av[3]{};

    Vec3 position() const { return {float(px), float(py), float(pz)}; }
};

Rigid make_rigid(const ColliderSettings& s);
void refresh_shape(Rigid& b);
void predict(Rigid& b, Vec3 gravity, float h);
void update_velocity(Rigid& b, float h);
// The angular velocity that turns `from` into `to` in 1 / inv_h seconds (the shorter way).
Vec3 angular_velocity_between(Quat from, Quat to, double inv_h);
// Aims a kinematic body at a pose dt seconds ahead: the velocities that get it there.
void set_target(Rigid& b, Vec3 position, Quat rotation, float dt);
// Ends the step on the target pose exactly (float velocities miss it by rounding).
void reach_target(Rigid& b);

// Inverse inertia in world space and the generalised inverse mass along n at arm r.
Mat3 inv_inertia_world(const Rigid& b);
float inv_mass_at(const Rigid& b, Vec3 r, Vec3 n);
// A positional impulse p (kg m) at arm r: moves and turns the body.
void apply_position_impulse(Rigid& b, Vec3 p, Vec3 r);
void apply_velocity_impulse(Rigid& b, Vec3 p, Vec3 r);

struct RigidContact {
    std::uint32_t rigid;
    std::int32_t particle;  // -1: against a fixed collider
    Vec3 normal;            // fixed: out of the collider into the rigid; particle: out of the rigid
    Vec3 arm;               // contact point minus the rigid's centre
    float vn_before;        // normal velocity (relative to the rigid) before the solve
    float restitution;
    float radius;           // the particle's, 0 against a fixed collider
};

// Rigid against fixed colliders: pushes the body out, friction at position level.
void solve_rigid_fixed(Rigid& b, std::uint32_t index, const std::vector<ColliderRt>& fixed, float h,
                       std::vector<RigidContact>& out, bool record);

// Particles [begin, end) against one moving rigid, two-way. A body that moves more than
// half a particle radius in the substep is marched along its path in steps that short, so a
// fast projectile pushes what lies in its path instead of jumping past it.
// What the contacts of one solve gave each soft body (by body slot), for contact events:
// position impulses (kg m; over the substep h, N s) and their points weighted by magnitude.
// Empty vectors: nothing is tallied.
struct BodyTally {
    std::vector<Vec3> impulse, point;
    std::vector<float> weight;
    std::vector<float> approach;  // the fastest closing speed along a contact's normal (m/s)
    void add(std::uint32_t body, Vec3 j, Vec3 at) {
        if (weight.empty()) return;
        const float w = length(j);
        impulse[body] += j, point[body] += at * w, weight[body] += w;
    }
    void closing(std::uint32_t body, float speed) {
        if (!approach.empty() && speed > approach[body]) approach[body] = speed;
    }
    void resize(std::size_t bodies) { impulse.resize(bodies), point.resize(bodies), weight.resize(bodies), approach.resize(bodies); }
};

struct ParticleRigidScratch {
    BodyTally tally;  // the particles' sphere contacts with the rigid being solved
    std::vector<std::uint32_t> candidates;
    std::vector<std::int32_t> slot;  // per particle: index into the contact list, -1 none
    // Candidates found in parallel pieces: piece j of the particle range [0, n) writes from
    // index n * j / pieces on (count in staged_count[j]); appended in piece order, they are
    // the serial scan's list.
    std::vector<std::uint32_t> staged;
    std::vector<std::uint32_t> staged_count;
};
// The particles of [begin, end) within b's bounds swept over the substep, in index order,
// written to out; returns how many. path: the most it may use (portable: the plain loop;
// every path lists the same particles).
std::uint32_t rigid_candidates(const P4* x, const float* radius, const Rigid& b, std::size_t begin, std::size_t end,
                               std::uint32_t* out, simd::Path path = simd::Path::avx512);
// scan: find the candidates among [begin, end) first; else scratch.candidates holds them.
void solve_particles_rigid(P4* x, const P4* x_prev, const Vec3* v, const ParticleMaterial& mat, Rigid& b,
                           std::uint32_t index, std::size_t begin, std::size_t end, float min_radius,
                           ParticleRigidScratch& scratch, std::vector<RigidContact>& out, bool record,
                           bool scan = true);

// Restitution for every recorded rigid contact.
void rigid_contact_velocities(std::vector<Rigid>& rigids, Vec3* v, const P4* x, const std::vector<RigidContact>& contacts,
                              float h, float gravity_length);

}  // namespace pbdeform::collision
