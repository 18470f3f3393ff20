// The 5-tetrahedra split of a grid cell, shared by cage::lattice_tets and cage::from_mesh.
#pragma once

#include <array>
#include <cstdint>

namespace pbdeform::cage::detail {

// Corners are numbered by their offsets, c = dx + 2 dy + 4 dz. A cell whose grid coordinates
// sum to an even number keeps its even corners (0, 3, 5, 6) as corner tets around the
// central tet {1, 2, 4, 7}; an odd cell is its mirror image (corner tets at 1, 2, 4, 7 around
// {0, 3, 5, 6}). Neighbouring cells differ in parity, so the diagonal each one draws on a
// shared face is the same and the tets form a conforming mesh. Every tet is listed with
// positive volume for a grid with positive spacing.
constexpr std::array<std::array<std::array<std::uint8_t, 4>, 5>, 2> kCellTets = {{
    {{{0, 1, 2, 4}, {3, 2, 1, 7}, {5, 1, 4, 7}, {6, 4, 2, 7}, {1, 2, 4, 7}}},
    {{{1, 0, 5, 3}, {2, 0, 3, 6}, {4, 0, 6, 5}, {7, 3, 5, 6}, {0, 3, 6, 5}}},
}};

}  // namespace pbdeform::cage::detail
