// The shared particle layout every solver stage works on: one 32-byte record per particle
// with the position in double and the inverse mass beside it, so one cache line brings two
// particles. Positions are double because velocities are taken from position differences
// and corrections are tiny next to a position: in float a body 5 m from the origin rounds
// every correction to 5e-7 m, which broke momentum conservation at the 1e-3 level. The
// constraint maths stays in float; only the accumulation is double. The link sweep works on
// F4 records below (constraints/links.h): positions relative to the body's origin, and the
// sweep's corrections apart, added to the double positions after it.
#pragma once

#include <cstdint>

#include "pbdeform/math.h"

namespace pbdeform {

struct alignas(32) P4 {
    double x, y, z;
    float w;  // inverse mass; 0 = pinned
    float pad_;
};

inline Vec3 xyz(const P4& p) { return {float(p.x), float(p.y), float(p.z)}; }
inline void set_xyz(P4& p, Vec3 v) { p.x = v.x; p.y = v.y; p.z = v.z; }
inline void add_xyz(P4& p, Vec3 d) { p.x += d.x; p.y += d.y; p.z += d.z; }
// a - b in float, exact to float precision however far both are from the origin.
inline Vec3 diff(const P4& a, const P4& b) { return {float(a.x - b.x), float(a.y - b.y), float(a.z - b.z)}; }

// A 16-byte float record for the link sweep (constraints/links.h): a position relative to its
// body's origin with the inverse mass, or the correction the sweep has added so far. Half a
// P4, and no double <-> float conversions in the kernel.
struct alignas(16) F4 {
    float x, y, z, w;
};

}  // namespace pbdeform
