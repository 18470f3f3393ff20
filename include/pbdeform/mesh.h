// Render meshes: loading (OBJ, glTF), generated shapes and export.
#pragma once

#include <array>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <iosfwd>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "pbdeform/abi.h"
#include "pbdeform/math.h"

namespace pbdeform {

// An indexed triangle mesh; each vertex carries one normal and one uv.
struct Mesh {
    std::string name{};
    std::vector<Vec3> positions{};
    std::vector<Vec3> normals{};   // one per vertex, unit length; may be empty
    std::vector<float> uvs{};      // two per vertex (u, v with v up, as in OBJ); may be empty
    std::vector<uint32_t> indices{};  // three per triangle, counter-clockwise seen from outside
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
// index out of range, non-finite coordinate, unsupported extension. With `node`, only that
// node of a glTF's default scene and its children (by name, or "node<index>" for an unnamed
// one), placed by their transforms from the root; a name no node has is a MeshError listing
// the nodes that hold meshes.
Mesh load_mesh(const std::filesystem::path& path, std::string_view node = {});
// The nodes of a glTF's default scene that hold a mesh, by the names `node` takes, depth first;
// empty for an OBJ file. Throws MeshError as load_mesh.
std::vector<std::string> mesh_node_names(const std::filesystem::path& path);

// What load_mesh may read. With roots, every file it opens (the mesh itself and a glTF's
// external buffers; image URIs are never read but must point inside too) must resolve,
// symlinks followed, inside one of them; data: URIs are always allowed. Every file must be
// a regular file (no FIFO or device, which block or never end) of at most max_file_bytes,
// refused before anything is read.
struct MeshReadPolicy {
    std::vector<std::filesystem::path> roots{};  // empty: anywhere
    std::uintmax_t max_file_bytes = std::uintmax_t(1) << 30;
    std::string hint{};  // appended to the message that refuses a file outside the roots
};
// The policy load_mesh and load_mesh_from_memory follow on this thread while the guard
// lives (load_scene sets one for the scene's folder); nested guards restore the outer one.
class ScopedMeshReadPolicy {
public:
    explicit ScopedMeshReadPolicy(MeshReadPolicy policy);
    ~ScopedMeshReadPolicy();
    ScopedMeshReadPolicy(const ScopedMeshReadPolicy&) = delete;
    ScopedMeshReadPolicy& operator=(const ScopedMeshReadPolicy&) = delete;

private:
    MeshReadPolicy policy_;
    const MeshReadPolicy* previous_;
};
// Whether `path` (which must exist) resolves, symlinks followed, inside one of `roots`.
bool path_inside(const std::filesystem::path& path, const std::vector<std::filesystem::path>& roots);
// load_mesh on bytes in memory: format is the extension (".obj", ".gltf" or ".glb", any
// case), label names the source in errors; a .gltf's external buffers are looked up in
// label's folder. load_mesh reads the file and calls this.
Mesh load_mesh_from_memory(std::string_view data, std::string_view format, const std::filesystem::path& label,
                           std::string_view node = {});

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
// written with 9 significant digits so a load gives the same values back. The name is
// written as obj_name makes it: one line, whatever it holds.
void write_obj(std::ostream& out, const Mesh& mesh, std::string_view object_name);

// An object name as one OBJ line: control characters (a newline would start a line of
// its own, read as more vertices) and backslashes escaped as `\n`, `\t`, `\xNN`, `\\`; empty
// gives "mesh".
std::string obj_name(std::string_view name);

// The next 1-based v, vt and vn indices of an OBJ file that holds several objects.
struct ObjIndices {
    std::size_t v = 1, vt = 1, vn = 1;
};
// write_obj for one object of many: faces index from `next`, which is advanced past the
// vertices, uvs and normals written.
void write_obj(std::ostream& out, const Mesh& mesh, std::string_view object_name, ObjIndices& next);

// Binary glTF 2.0 of the rest mesh with one morph target per frame (position and normal
// differences from rest) and an animation that switches the targets' weights on in turn
// at fps frames per second (linear in between; the weights are a sparse accessor, one
// value a key, so the file grows linearly with the frames). Each frame must have one
// position per rest vertex. Throws MeshError when the file cannot be written or the sizes
// disagree. Written through GlbWriter.
void write_glb(const std::filesystem::path& path, const Mesh& rest,
               const std::vector<std::vector<Vec3>>& frame_positions, float fps);

// write_glb a frame at a time: the frames' bytes go to `scratch` as they come (memory stays
// that of one frame however long the run), and finish() writes the file `path`: the
// header, the JSON and the binary chunk copied from the scratch file. Every write is
// checked; failures throw MeshError naming the file (`label` in messages about the mesh
// and the frames). The scratch file is removed by finish() and by the destructor. At most
// kMaxFrames frames (the sparse weights' indices are 32-bit).
class GlbWriter {
public:
    static constexpr std::size_t kMaxFrames = 65535;
    GlbWriter(const std::filesystem::path& label, const std::filesystem::path& scratch, const Mesh& rest, float fps);
    ~GlbWriter();
    GlbWriter(const GlbWriter&) = delete;
    GlbWriter& operator=(const GlbWriter&) = delete;
    void add_frame(std::span<const Vec3> positions);
    std::size_t frames() const { return targets_.size(); }
    // Writes the whole .glb to path (any name: the caller renames it into place).
    void finish(const std::filesystem::path& path);

private:
    struct Target {
        std::size_t offset;  // of the position deltas in the binary chunk; normals follow
        std::array<float, 3> lo, hi;
    };
    void put(const void* data, std::size_t bytes);
    std::filesystem::path label_, scratch_;
    std::FILE* file_ = nullptr;
    Mesh rest_;
    float fps_;
    std::size_t bytes_ = 0;  // of the binary chunk so far
    std::size_t rest_bytes_ = 0;
    std::vector<Target> targets_;
    std::vector<Vec3> delta_;
    Mesh frame_;
};

}  // namespace pbdeform
