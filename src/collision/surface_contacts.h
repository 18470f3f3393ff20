// Rigid bodies against the closed surfaces of soft bodies (docs/design.md, "Contacts
// against the surface"): a moving sphere, capsule or box meets the cage's boundary
// triangles, thickened by the particle radius, so it cannot slip between particles. A fast
// body is marched along its path in steps shorter than its core, so its centre never
// crosses a face. On a body whose links are stiffer than one sweep can follow, each
// contact's impulse is spread over the patch of particles a wave crosses in one substep
// (the contact triangle and its link rings), so a heavy body meets the mass a converged
// solve would give it instead of three light particles.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "collision/contacts.h"
#include "collision/rigid.h"
#include "core/particles.h"

namespace pbdeform::collision {

// Every soft body's surface triangles, in global particle indices.
struct SoftSurface {
    std::vector<std::uint32_t> a, b, c;   // per face
    std::vector<std::uint32_t> body;      // per face
    std::vector<std::uint8_t> two_sided;  // per face: its surface has an open edge (a sheet)
    std::vector<std::uint32_t> vertices;  // particles on some face, ascending
    std::vector<std::uint32_t> vert_begin, vert_face;  // CSR: particle -> its faces
    float reach = 0;                      // the longest rest edge of any face (m)
    // Per body: sqrt(link compliance x mean particle mass) (s), what sets the patch's rings.
    std::vector<float> body_wave;
    // Per body: its surface particles, vertices[body_vert[b], body_vert[b + 1]); the bounds of
    // their spheres when measure_bodies last ran.
    std::vector<std::uint32_t> body_vert;
    std::vector<Vec3> body_lo, body_hi;
    // Per body: its particles' spheres leave holes in its faces deeper than half a radius
    // (half the longest edge less the radius), where a fixed collider's edge could sink in.
    std::vector<std::uint8_t> body_holes;
    bool any_holes = false;

    // Scratch of one solve, sized by build_surface (no allocation in a step).
    std::vector<std::uint32_t> face_stamp, particle_stamp;
    std::uint32_t stamp = 0, bfs_stamp = 0;
    std::vector<std::uint32_t> faces;  // candidate faces of the current solve
    std::vector<std::uint32_t> patch_at;  // per face: where its patch starts in the arena (when stamped)
    std::vector<std::uint32_t> patch_particle;
    std::vector<float> patch_phi;  // per patch entry; entry 0 of a patch is its size, 1 its mass sum
    std::vector<std::uint32_t> queue;

    bool empty() const { return a.empty(); }
};

struct SurfaceBody {
    std::uint32_t first;
    std::span<const Face> faces;
    std::span<const Vec3> rest;  // the cage's positions
    float compliance, mean_mass, radius;
};
// Rebuilds the surface from every body (call after bodies are added or removed).
void build_surface(SoftSurface& s, std::span<const SurfaceBody> bodies, std::size_t particles);
// Adds one more body, whose particles run from the last one's end to `particles`.
void append_surface(SoftSurface& s, const SurfaceBody& body, std::size_t particles);
// Takes body `body`'s faces out (its particles [first, first + count) leave the store, the later
// ones move down); its slot stays, empty, as build_surface makes a removed body's. The reach
// stays the longest edge of any body so far: a longer reach only gathers more candidates.
void drop_surface(SoftSurface& s, std::uint32_t body, std::uint32_t first, std::uint32_t count);

struct SoftContext {
    P4* x;
    const P4* x_prev;
    const float* mass;
    const ParticleMaterial& mat;
    const std::uint32_t* adj_begin;  // CSR of linked neighbours
    const std::uint32_t* adj;
    float h;
    bool reverse;  // take the faces in reverse order (every other substep)
    BodyTally* tally = nullptr;  // what the faces' bodies took, when not null
};

// The faces within reach of b's swept bounds, then b marched along its substep's travel
// against them; the particles' sphere contacts follow (solve_particles_rigid). A fixed b
// (motion fixed, a fixed collider) takes no patch: it is no heavy body a patch must carry.
// bodies_measured: skip the bodies whose bounds (measure_bodies, at these positions) are out
// of reach, instead of testing every surface particle, and those without holes (a fixed
// collider's use: the particles' own contacts leave it nothing to sink into).
void solve_rigid_surface(const SoftContext& ctx, Rigid& b, SoftSurface& s, float min_radius, bool bodies_measured = false);
// Each body's surface bounds, for several solves at the same positions.
void measure_bodies(const SoftContext& ctx, SoftSurface& s);

// The rings of the patch a contact on a body spreads over at substep h (0: the triangle alone).
int patch_rings(float wave, float h);

}  // namespace pbdeform::collision
