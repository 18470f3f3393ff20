// Grid neighbour offsets shared by cage::lattice and cage::from_mesh.
#pragma once

namespace pbdeform::cage::detail {

// Half of the 26-neighbourhood: each unordered neighbour pair appears once. The first 3
// make the 6-neighbourhood, the first 9 the 18-neighbourhood.
constexpr int kOffsets[13][3] = {
    {1, 0, 0},  {0, 1, 0},  {0, 0, 1},                                        // axes
    {1, 1, 0},  {1, -1, 0}, {1, 0, 1}, {1, 0, -1}, {0, 1, 1}, {0, 1, -1},     // face diagonals
    {1, 1, 1},  {1, 1, -1}, {1, -1, 1}, {1, -1, -1},                          // body diagonals
};

constexpr int offset_count(int neighbourhood) {
    return neighbourhood == 6 ? 3 : neighbourhood == 18 ? 9 : neighbourhood == 26 ? 13 : 0;
}

}  // namespace pbdeform::cage::detail
