// Particle-versus-collider contacts: C = (x - q) . n - r >= 0, projected while violated,
// static friction at position level and dynamic friction plus restitution in the velocity
// pass (Mueller et al. 2020).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "collision/colliders.h"
#include "core/particles.h"
#include "core/simd_path.h"

namespace pbdeform::collision {

// One per particle touching something this substep; its normal corrections summed over
// the substep's iterations, so friction sees the whole normal impulse however many sweeps.
struct Contact {
    std::uint32_t particle;
    Vec3 normal;
    float depth;      // total normal correction this substep (m)
    float vn_before;  // normal velocity before the solve, for restitution
    float friction, restitution;
    Vec3 friction_applied;  // tangential correction friction made so far this substep
    std::uint32_t collider = 0;  // the fixed collider that set the normal (index into the solve's list)
};

struct ParticleMaterial {
    const float* radius;         // per particle
    const std::uint32_t* body;   // per particle
    const float* friction;       // per body
    const float* restitution;    // per body
};

// Mixing rules (Box2D's): friction sqrt(a b), restitution max(a, b).
inline float mix_friction(float a, float b) { return std::sqrt(a * b); }
inline float mix_restitution(float a, float b) { return a > b ? a : b; }

// Per-substep contact state: the list and, per particle, its slot in it (or -1).
struct ContactBuffer {
    std::vector<Contact> list;
    std::vector<std::int32_t> slot;  // sized to the particle count, all -1 between substeps
    // Per particle: the normal correction of recent substeps, low-pass filtered. With one
    // Gauss-Seidel sweep per substep the load a particle passes to the ground arrives in
    // uneven pieces, substep to substep; a friction cone from that substep's share alone let
    // a stiff cube creep down a 20 degree slope at mu 0.5 (1.8 cm/s). The cone uses the
    // larger of this substep's correction and the filtered one; it is 0 off contact.
    std::vector<float> normal_memory;

    // Particles of the list before last; their memory is cleared when they left contact.
    // Unknown (false) at the start and after a snapshot restore: then every particle is
    // checked once.
    std::vector<std::uint32_t> previous;
    bool previous_known = false;

    // New contacts of one pass, staged per piece of the particle range so the pieces can run
    // in parallel: piece j of `pieces` writes from index particles * j / pieces on, and
    // merge_staged appends them in piece order, which is particle order: the list is the
    // same whatever the number of pieces.
    static constexpr std::size_t kMaxPieces = 64;
    std::vector<Contact> staged;
    std::vector<std::uint32_t> staged_count;
    // Scratch of solve_contacts, per particle: the pass's candidates (piece j from its first
    // particle on, like `staged`).
    std::vector<std::uint32_t> near;

    void begin_substep(std::size_t particles) {
        // Bodies only append particles, so indices stay valid when the world grows. Sized
        // here (it grows only when particles are added), so a step never allocates.
        slot.resize(particles, -1);
        normal_memory.resize(particles, 0.0f);
        staged.resize(particles);
        near.resize(particles);
        staged_count.resize(kMaxPieces, 0);
        if (list.capacity() < particles) list.reserve(particles);
        if (previous.capacity() < particles) previous.reserve(particles);
        // Forget particles that left contact: those of the list before last that are not in
        // the last one (memory is non-zero only for particles of those two lists).
        for (const Contact& c : list) slot[c.particle] = -2;
        if (previous_known) {
            for (std::uint32_t i : previous)
                if (slot[i] != -2) normal_memory[i] = 0;
        } else {
            for (std::size_t i = 0; i < particles; ++i)
                if (slot[i] != -2) normal_memory[i] = 0;
        }
        previous.clear();
        for (const Contact& c : list) slot[c.particle] = -1, previous.push_back(c.particle);
        previous_known = true;
        list.clear();
    }

    // Appends the staged contacts of `pieces` pieces (see `staged`) and gives them slots.
    void merge_staged(std::size_t particles, std::size_t pieces) {
        for (std::size_t j = 0; j < pieces; ++j) {
            const std::size_t first = particles * j / pieces;
            for (std::uint32_t k = 0; k < staged_count[j]; ++k) {
                slot[staged[first + k].particle] = std::int32_t(list.size());
                list.push_back(staged[first + k]);
            }
            staged_count[j] = 0;
        }
    }
};

// Candidates of the contact pass when every collider is a plane (at most 4): the indices of
// the particles of [begin, end), not pinned, closer than their radius to one, into out, in
// order; returns how many. path: the most it may use (portable: the plain loop; every path
// lists the same particles, a test compares them).
std::size_t planes_in_reach(const P4* x, const float* radius, const std::vector<ColliderRt>& planes, std::size_t begin,
                            std::size_t end, std::uint32_t* out, simd::Path path = simd::Path::avx512);

// Projects particles [begin, end) out of every collider, updating their contacts in the
// list and staging new ones at contacts.staged[begin...] (count in contacts.staged_count[piece]);
// pieces over disjoint ranges may run concurrently. ccd: first sweep fast particles against
// thin colliders (once per substep).
void solve_contacts(P4* x, const P4* x_prev, const Vec3* v, const ParticleMaterial& mat,
                    const std::vector<ColliderRt>& colliders, std::size_t begin, std::size_t end,
                    ContactBuffer& contacts, std::size_t piece, bool ccd);

// Dynamic friction and restitution on the velocities of the recorded contacts.
void contact_velocities(Vec3* v, ContactBuffer& contacts, float h, float gravity_length);

// Deepest penetration of particles [begin, end) into any collider (m), 0 when none.
float max_penetration(const P4* x, const float* radius, const std::vector<ColliderRt>& colliders,
                      std::size_t begin, std::size_t end);

}  // namespace pbdeform::collision
