// Building a body's particle graph from a shape.
#pragma once

#include <cstddef>

#include "pbdeform/mesh.h"
#include "pbdeform/settings.h"

namespace pbdeform::cage {

// Particles on the grid points from min to max (count per axis round((max-min)/spacing)+1),
// x fastest: index = ix + nx * (iy + ny * iz). neighbourhood 6, 18 or 26 links each grid
// neighbour pair once (axes, + face diagonals, + body diagonals), grouped in colour classes
// (offset x the start point's parity along one axis the offset crosses: 2 per offset, 26
// for the 26-neighbourhood), each sorted by particle index, so a class runs along the
// grid's rows. 0: no links. Cage::surface gets the box's boundary triangles (a lattice one
// point thick: its quads once, a two-sided sheet).
// Throws std::invalid_argument on a bad spacing, box or neighbourhood.
Cage lattice(Vec3 min, Vec3 max, float spacing, int neighbourhood = 26);

// Grid counts for a lattice without building it (throws like lattice()).
std::array<std::int64_t, 3> lattice_counts(Vec3 min, Vec3 max, float spacing);

// The cells of a lattice with these grid counts split into 5 tetrahedra each, alternating
// with the cell's parity so neighbouring cells share their face diagonals (a conforming mesh);
// every tet has positive volume on a lattice (indices as cage::lattice numbers its points).
// Throws std::invalid_argument when a count is negative or the grid exceeds 2^24 points.
std::vector<Tet> lattice_tets(std::array<int, 3> dims);

// Particle masses lumped by tet volume: each tet gives a quarter of its share of total_mass
// to each of its corners; a particle in no tet gets nothing (so give every particle a tet).
// Throws std::invalid_argument when an index is out of range or the tets have no volume.
std::vector<float> lumped_masses(const std::vector<Vec3>& positions, const std::vector<Tet>& tets, float total_mass);

// Greedy colouring of links (links of one colour share no particle), in link order.
std::vector<std::uint16_t> colour_links(const std::vector<Link>& links, std::size_t particle_count);

// What from_mesh made, for the command to print.
struct MeshCageReport {
    std::array<int, 3> grid{0, 0, 0};  // grid points per axis over the mesh bounds
    std::size_t grid_points = 0;       // grid[0] * grid[1] * grid[2], each tested
    std::size_t particles = 0;         // grid points kept (inside or on the surface)
    std::size_t links = 0;
    std::size_t flipped_faces = 0;     // triangles turned to agree with their neighbours
    std::size_t open_edges = 0;        // edges with one triangle: holes or cracks
    std::size_t covered = 0;           // particles `cover` added around the surface
    std::size_t thin_cells = 0;        // cells `cover` kept with no inside corner: parts thinner than the spacing
};

struct MeshCage {
    Cage cage{};
    MeshCageReport report{};
};

// Particles on the grid points inside a closed mesh. The grid has spacing `spacing` and is
// centred in the mesh bounds (round-off aside, floor(extent / spacing) + 1 points per
// axis), so a box mesh whose sides are multiples of the spacing gives cage::lattice's
// points. A point is kept when its generalised winding number is >= 1/2 (robust to small
// holes; isolated flipped triangles are turned first), or when it lies on the surface
// (within 1e-4 spacing) and is not outside an open sheet. Particles keep the grid's
// x-fastest order; links join kept grid neighbours (6, 18, 26; 0: none) in the offset x
// parity colour classes of cage::lattice. lattice_dims is filled only when every grid point
// is kept. Throws std::invalid_argument: a bad spacing or neighbourhood, a mesh without
// triangles or with an index out of range, a non-finite vertex, more than 2^24 grid
// points, or no grid point inside the mesh (a mesh too thin for the spacing).
// With `tets`, every grid cell whose 8 corners are all kept is split as lattice_tets does.
// Cage::surface gets the faces of those whole cells that no other whole cell shares.
// With `cover`, also every corner of each grid cell whose centre is inside or within half the
// cell's diagonal of the surface: parts thinner than the spacing get whole cells instead of
// chains of particles (which are hinges); the cage then reaches up to a spacing beyond the mesh.
MeshCage from_mesh(const Mesh& mesh, float spacing, int neighbourhood = 26, bool tets = false, bool cover = false);

}  // namespace pbdeform::cage
