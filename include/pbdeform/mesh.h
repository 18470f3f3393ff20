// Render meshes: loading (OBJ, glTF), generated shapes and export.
#pragma once

#include <cstdint>
#include <filesystem>
#include <iosfwd>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "pbdeform/math.h"

namespace pbdeform {

// An indexed triangle mesh; each vertex carries one normal and one uv.
struct Mesh {
    std::string name;
    std::vector<Vec3> positions;
    std::vector<Vec3> normals;   // one per vertex, unit length; may be empty
    std::vector<float> uvs;      // two per vertex (u, v with v up, as in OBJ); may be empty
    std::vector<uint32_t> indices;  // three per triangle, counter-clockwise seen from outside
};

// A file that cannot be read as a mesh; what() is "FILE: what was wrong".
class MeshError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

// Loads .obj (faces triangulated) or .gltf / .glb (every triangle primitive of the default
// scene, node transforms applied, merged into one mesh; without a scene, every mesh as
// is). Vertices are de-duplicated per (position, normal, uv) triple. Missing normals are
// computed (compute_normals); uvs stay empty when the file has none. glTF uvs are flipped
// to the OBJ convention (v up). Throws MeshError: missing file, parse error, no triangles,
// index out of range, non-finite coordinate, unsupported extension.
Mesh load_mesh(const std::filesystem::path& path);
// load_mesh on bytes in memory: format is the extension (".obj", ".gltf" or ".glb", any
// case), label names the source in errors; a .gltf's external buffers are looked up in
// label's folder. load_mesh reads the file and calls this.
Mesh load_mesh_from_memory(std::string_view data, std::string_view format, const std::filesystem::path& label);

// Area-weighted vertex normals. Vertices at the same position (uv seams) share one normal,
// so seams do not show in the shading; a vertex in no triangle of non-zero area gets +y.
void compute_normals(Mesh& mesh);

// The mesh's positions and normals placed by t (normals by its inverse transpose); a scale
// with an odd number of negative axes would turn the mesh inside out, so t's scale must be > 0.
void transform_mesh(Mesh& mesh, const Transform& t);

// Volume enclosed by a closed, outward-wound mesh (divergence theorem, in double); parts that
// overlap count twice.
double enclosed_volume(const Mesh& mesh);

// Bounds of the vertices the triangles use (lo > hi on every axis for a mesh without triangles).
void mesh_bounds(const Mesh& mesh, Vec3& lo, Vec3& hi);

// A box with rounded edges and corners, centred at the origin: outer half extents
// half_extents, edge radius radius (0 <= radius <= the smallest half extent), each
// quarter-round edge split into 2 * ceil(segments / 2) segments, flat parts split at about
// the same spacing. Six uv charts (one per face), so positions repeat along the face
// seams, bit for bit: closed, outward-wound, with normals and uvs.
Mesh make_rounded_box(Vec3 half_extents, float radius, int segments);

// A torus around the y axis: ring radius major, tube radius minor (< major). The uv seam
// repeats the first ring and the first tube vertex bit for bit; closed, outward-wound.
Mesh make_torus(float major, float minor, int major_segments, int minor_segments);

// Wavefront OBJ: "o name", v, vn, vt (when present), faces "f a/b/c" (1-based; the
// v/vt/vn indices are equal since every vertex has its own normal and uv). Floats are
// written with 9 significant digits so a load gives the same values back.
void write_obj(std::ostream& out, const Mesh& mesh, std::string_view object_name);

// The next 1-based v, vt and vn indices of an OBJ file that holds several objects.
struct ObjIndices {
    std::size_t v = 1, vt = 1, vn = 1;
};
// write_obj for one object of many: faces index from `next`, which is advanced past the
// vertices, uvs and normals written.
void write_obj(std::ostream& out, const Mesh& mesh, std::string_view object_name, ObjIndices& next);

// Binary glTF 2.0 of the rest mesh with one morph target per frame (position and normal
// differences from rest) and an animation that switches the targets' weights on in turn
// at fps frames per second (linear in between). Each frame must have one position per
// rest vertex. Throws MeshError when the file cannot be written or the sizes disagree.
void write_glb(const std::filesystem::path& path, const Mesh& rest,
               const std::vector<std::vector<Vec3>>& frame_positions, float fps);

}  // namespace pbdeform
