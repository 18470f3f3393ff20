// The bulk passes of a substep over the particles: position Verlet prediction, and the
// velocities from the substep's displacement. Internal.
#pragma once

#include <cstddef>
#include <cstdint>

#include "core/particles.h"
#include "core/simd_path.h"

namespace pbdeform::core {

// Particles [begin, end): x_prev = x; then, not pinned (w != 0), v += dv and x += v h (the
// product in double, so (x - x_prev) / h gives v back to 1e-16); pinned: v = 0.
// path: the most the pass may use (portable: the plain loop). All give the same bits (a
// test compares them).
void predict(P4* x, P4* x_prev, Vec3* v, Vec3 dv, double h, std::size_t begin, std::size_t end,
             simd::Path path = simd::Path::avx512);

// Particles [begin, end): where done[i] is set, clears it and leaves v alone (the contact
// pass took that velocity); else, not pinned, v = (x - x_prev) * factor[body[i]].
void velocities(const P4* x, const P4* x_prev, Vec3* v, std::uint8_t* done, const std::uint32_t* body,
                const double* factor, std::size_t begin, std::size_t end, simd::Path path = simd::Path::avx512);

// velocities(), then predict(), then the link frame's records (constraints::enter_link_frame)
// of particles [begin, end), in one pass: the same bits as the three one after the other
// (a test compares them), with the positions read once (cube-16: the three took 17% of a
// link domain's ticket).
struct AdvanceArgs {
    P4* x;
    P4* x_prev;
    Vec3* v;
    std::uint8_t* done;
    const std::uint32_t* body;
    const double* factor;  // per body: (1 / h) damping, for the velocities
    Vec3 dv;               // gravity h
    double h;
    const P4* origin;      // per body: the link frame's origin
    F4* base;              // the link frame's records
};
void advance(const AdvanceArgs& args, std::size_t begin, std::size_t end, simd::Path path = simd::Path::avx512);

// One particle's velocity from its displacement, with the body's factor ((1 / h) damping).
inline Vec3 displacement_velocity(const P4& now, const P4& before, double factor) {
    return {float((now.x - before.x) * factor), float((now.y - before.y) * factor), float((now.z - before.z) * factor)};
}

}  // namespace pbdeform::core
