// Closest point on a triangle (Ericson, Real-Time Collision Detection, 5.1.5), for any
// vector type with +, -, * by a scalar and dot(): float for collisions, double for
// voxelising. Also reports the feature it lies on: 0 face, 1..3 edges ab, bc, ca, 4..6
// vertices a, b, c.
#pragma once

#include <algorithm>
#include <type_traits>

namespace pbdeform::geometry {

// Squared distance from p to the box [lo, hi] (0 inside); V indexable by [0..2].
template <class V>
auto box_distance2(const V& p, const V& lo, const V& hi) {
    using T = std::decay_t<decltype(p[0])>;
    T d2 = 0;
    for (int a = 0; a < 3; ++a) {
        const T e = std::max({lo[a] - p[a], T(0), p[a] - hi[a]});
        d2 += e * e;
    }
    return d2;
}

template <class V>
V closest_on_triangle(V p, V a, V b, V c, int& feature) {
    const V ab = b - a, ac = c - a, ap = p - a;
    const auto d1 = dot(ab, ap), d2 = dot(ac, ap);
    if (d1 <= 0 && d2 <= 0) return feature = 4, a;
    const V bp = p - b;
    const auto d3 = dot(ab, bp), d4 = dot(ac, bp);
    if (d3 >= 0 && d4 <= d3) return feature = 5, b;
    const auto vc = d1 * d4 - d3 * d2;
    if (vc <= 0 && d1 >= 0 && d3 <= 0) return feature = 1, a + ab * (d1 / (d1 - d3));
    const V cp = p - c;
    const auto d5 = dot(ab, cp), d6 = dot(ac, cp);
    if (d6 >= 0 && d5 <= d6) return feature = 6, c;
    const auto vb = d5 * d2 - d1 * d6;
    if (vb <= 0 && d2 >= 0 && d6 <= 0) return feature = 3, a + ac * (d2 / (d2 - d6));
    const auto va = d3 * d6 - d5 * d4;
    if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) return feature = 2, b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    const auto denom = 1 / (va + vb + vc);
    feature = 0;
    return a + ab * (vb * denom) + ac * (vc * denom);
}

}  // namespace pbdeform::geometry
