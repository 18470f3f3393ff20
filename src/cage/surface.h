// Boundary triangles of a grid cage, for the contacts of rigid bodies against a closed
// surface (docs/design.md, "Contacts against the surface").
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include "pbdeform/settings.h"

namespace pbdeform::cage::detail {

// The faces of the kept grid cells (all 8 corners kept) that no other kept cell shares, two
// triangles each, counter-clockwise seen from outside. A grid one point thick along one axis
// has no cells: its quads (4 corners kept) are given once, facing +axis (a two-sided sheet).
// index(ix, iy, iz): the particle at that grid point, or -1.
std::vector<Face> grid_surface(int nx, int ny, int nz, const std::function<std::int32_t(int, int, int)>& index);

}  // namespace pbdeform::cage::detail
