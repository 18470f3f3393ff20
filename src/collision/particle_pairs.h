// Particle-particle contacts, between soft bodies and within one (self-collision), through a
// spatial hash. Candidate pairs are found once per step with a margin covering the step's
// motion, then each substep projects the ones that touch: C = |x_a - x_b| - (r_a + r_b) >= 0.
#pragma once

#include <algorithm>
#include <cstdint>
#include <vector>

#include "collision/contacts.h"
#include "core/particles.h"

namespace pbdeform::collision {

struct PairFilter {
    const std::uint32_t* body;          // per particle
    const std::uint8_t* self_collide;   // per body: pairs inside it are considered
    const std::uint8_t* collide;        // per body: takes part at all
    // Per particle, its linked neighbours (CSR): linked pairs never collide.
    const std::uint32_t* adj_begin;     // size particles + 1
    const std::uint32_t* adj;           // sorted within each particle's range
    const Vec3* rest;                   // per particle rest position: pairs closer than their
                                        // radii at rest never collide with each other
    // Per body, or null: 0 for a body no other is within reach of (nor itself: it does not
    // self-collide), whose particles then stay out of the hash: no pair of them can be found.
    const std::uint8_t* near = nullptr;
};

class ParticlePairs {
public:
    // At most this many candidates per particle as the pair's lower index (the first found
    // in cell and index order): particles cannot pack that densely without overlapping, and
    // bodies placed on top of one another (40k coincident particles) made the list
    // quadratic, gigabytes of pairs and seconds a step.
    static constexpr std::size_t kMaxPairsPerParticle = 256;
    // And at most this many particles looked at for one (in the 27 cells around it), so a
    // pile of particles that may not collide with each other costs linear time, not quadratic.
    static constexpr std::size_t kMaxScannedPerParticle = 8192;
    // Rebuilds the candidate list: pairs closer than r_a + r_b + margin now.
    void find(const P4* x, const float* radius, std::size_t count, const PairFilter& filter, float margin);
    // Pushes touching candidates apart (Gauss-Seidel in a fixed order) with Coulomb friction
    // on their relative tangential motion this substep.
    void solve(P4* x, const P4* x_prev, const float* radius, const ParticleMaterial& mat) const;
    std::size_t candidates() const { return a_.size(); }
    // No candidates this step (no two bodies' bounds within reach).
    void clear() { a_.clear(), b_.clear(); }
    // Sizes the scratch for `particles` (when bodies are added), so find() allocates nothing
    // unless a step has more than 4 candidate pairs per particle (bodies crushed together:
    // the list then grows, amortised).
    void reserve(std::size_t particles) {
        a_.reserve(std::max<std::size_t>(4 * particles, 2 * particles + 65));
        b_.reserve(4 * particles);
        bucket_start_.reserve(std::max<std::size_t>(2 * particles, 64) + 1);
        items_.reserve(particles), cell_of_.reserve(particles);
    }

private:
    std::vector<std::uint32_t> a_, b_;
    std::vector<std::uint32_t> bucket_start_, items_, cell_of_;
};

}  // namespace pbdeform::collision
