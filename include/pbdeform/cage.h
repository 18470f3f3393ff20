// Building a body's particle graph from a shape.
#pragma once

#include "pbdeform/settings.h"

namespace pbdeform::cage {

// Particles on the grid points from min to max (count per axis round((max-min)/spacing)+1),
// x fastest: index = ix + nx * (iy + ny * iz). neighbourhood 6, 18 or 26 links each grid
// neighbour pair once (axes, + face diagonals, + body diagonals), grouped in
// offset x parity colour classes, each sorted by particle index. 0: no links.
// Throws std::invalid_argument on a bad spacing, box or neighbourhood.
Cage lattice(Vec3 min, Vec3 max, float spacing, int neighbourhood = 26);

// Grid counts for a lattice without building it (throws like lattice()).
std::array<std::int64_t, 3> lattice_counts(Vec3 min, Vec3 max, float spacing);

// Greedy colouring of links (links of one colour share no particle), in link order.
std::vector<std::uint16_t> colour_links(const std::vector<Link>& links, std::size_t particle_count);

}  // namespace pbdeform::cage
