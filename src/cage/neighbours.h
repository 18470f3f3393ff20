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

// Visits the links of an nx x ny x nz grid, colour by colour: f(i, j, colour) with i and j
// the grid coordinates of the ends. Colour = offset x the parity of the start point along
// one axis where the offset is nonzero (z, else y, else x): two links of one offset whose
// starts share that parity share no particle, as the offset is odd along that axis. Taking
// the parity across rows, not along them, makes a colour's links run contiguously along x
// (for every offset but the x axis): the link kernel then loads neighbouring particles in
// whole blocks. 2 colours per offset, 26 for the 26-neighbourhood (the graph's degree).
template <class F>
void for_each_grid_link(int nx, int ny, int nz, int offsets, F&& f) {
    for (int o = 0; o < offsets; ++o) {
        const int d[3] = {kOffsets[o][0], kOffsets[o][1], kOffsets[o][2]};
        const int axis = d[2] != 0 ? 2 : d[1] != 0 ? 1 : 0;
        for (int parity = 0; parity < 2; ++parity)
            for (int iz = 0; iz < nz; ++iz)
                for (int iy = 0; iy < ny; ++iy)
                    for (int ix = 0; ix < nx; ++ix) {
                        const int i[3] = {ix, iy, iz};
                        if ((i[axis] & 1) != parity) continue;
                        const int j[3] = {ix + d[0], iy + d[1], iz + d[2]};
                        if (j[0] < 0 || j[0] >= nx || j[1] < 0 || j[1] >= ny || j[2] < 0 || j[2] >= nz) continue;
                        f(i, j, o * 2 + parity);
                    }
    }
}

}  // namespace pbdeform::cage::detail
