// Moving rigid bodies against each other (sphere, box, capsule, any pair), XPBD style as
// against the fixed colliders: positional corrections through both bodies' generalised
// inverse masses, Coulomb friction at position level, restitution in the velocity pass. A
// pair closing faster than half the smaller core per substep is marched along its relative
// path in steps that short (continuous collision), so a fast ball cannot jump a thin box;
// marching moves both bodies, so it keeps their momentum.
#pragma once

#include <cstdint>
#include <vector>

#include "collision/rigid.h"

namespace pbdeform::collision {

struct RigidPairContact {
    std::uint32_t a, b;
    Vec3 normal;        // from b toward a
    Vec3 arm_a, arm_b;  // the contact point minus each centre
    float vn_before;    // normal velocity of a relative to b before the solve
    float restitution;
};

// Every pair of active bodies of which one at least is dynamic; record: keep the contacts
// (first iteration) for the velocity pass, replacing the last substep's.
void solve_rigid_pairs(std::vector<Rigid>& rigids, std::vector<RigidPairContact>& out, bool record);

// Restitution of the recorded contacts (after the bodies' velocities are taken); clears them.
void rigid_pair_velocities(std::vector<Rigid>& rigids, std::vector<RigidPairContact>& contacts, float h,
                           float gravity_length);

// True when some pair may touch: two bodies, one of them dynamic.
bool rigid_pairs_possible(const std::vector<Rigid>& rigids);

}  // namespace pbdeform::collision
