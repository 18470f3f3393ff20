// Shape-matching clusters that follow a cage's parts (ShapeMatchingSettings::fitted).
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "pbdeform/math.h"
#include "pbdeform/settings.h"

namespace pbdeform::constraints {

// One cluster per connected piece (through `links`) of the particles in each cube of side
// `size` (cubes from the lowest corner of the positions); its centre is the piece's particle
// nearest the cube's middle, its members the particles reached from the centre through links
// while within 0.625 size of it (infinity norm). Particles no cluster reached join the cluster
// of a linked particle. Without links, members are all particles within that distance.
// Clusters of fewer than 4 particles, and repeats, are dropped. Members sorted.
std::vector<std::vector<std::uint32_t>> fitted_clusters(std::span<const Vec3> positions, std::span<const Link> links,
                                                        float size);

}  // namespace pbdeform::constraints
