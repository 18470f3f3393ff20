// Procedural "real" models for tests and benchmarks: everyday objects built as unions of
// closed, outward-wound primitives appended into one mesh. The parts overlap and are not
// merged (no CSG): inside-of-union is what a generalised-winding-number voxeliser sees.
// Sizes in metres, y up; each model stands on y = 0 (its lowest vertex at y = 0 exactly)
// with its bounding box centred on x = z = 0. Triangle counts grow as detail^2; detail 1
// gives 5k to 40k triangles per model.
#pragma once

#include <array>
#include <string>
#include <string_view>
#include <vector>

#include "pbdeform/math.h"
#include "pbdeform/mesh.h"

namespace pbdeform::models {

// One closed, outward-wound primitive: every edge is used by exactly two of its triangles,
// in opposite directions (seams and poles share vertices). `volume` is that of the ideal
// shape; the mesh's vertices lie on its surface, so the mesh encloses a little less.
struct Part {
    Mesh mesh;
    double volume = 0;
};

// ---- primitives (all throw std::invalid_argument on bad sizes or too few segments) ----

// Ellipsoid with semi-axes `radii` along its local x, y, z, turned by `rotation`:
// `segments` (>= 3) around its local y axis, segments / 2 (>= 2) steps pole to pole.
Part make_ellipsoid(Vec3 centre, Vec3 radii, int segments, Quat rotation = {});
// Cylinder from a to b (a != b) with hemispherical ends: all points within radius of segment ab.
Part make_capsule(Vec3 a, Vec3 b, float radius, int segments);
// A cone frustum from radius_a at a to radius_b at b, closed by a hemisphere of radius_a
// at a and one of radius_b at b.
Part make_tapered_capsule(Vec3 a, Vec3 b, float radius_a, float radius_b, int segments);
// Box with faces split into cells of about `spacing`, turned by `rotation` about its centre.
Part make_box(Vec3 centre, Vec3 half_extents, float spacing, Quat rotation = {});
// The closed profile (r, y) revolved about the y axis, with `segments` around. The first
// and last points lie on the axis (r == 0), the others off it (r > 0). The profile must
// run with the solid on its left (r to the right, y up): out along the bottom, up the
// outside, then back in over the top, or down an inner wall and in across a floor for a
// cavity; the other way round throws.
Part make_lathe(const std::vector<std::array<float, 2>>& profile, int segments);
// A torus section with flat end caps: tube radius minor (< major) around the arc of
// radius major about `centre`, from direction `start` (made perpendicular to `axis`)
// turning by `angle` (0 < angle < 2 pi) right-handedly about `axis`.
Part make_torus_section(Vec3 centre, Vec3 axis, Vec3 start, float major, float minor, float angle,
                        int major_segments, int minor_segments);

// part's vertices and triangles added to `into` (normals and uvs are not carried).
void append(Mesh& into, const Mesh& part);

// ---- models ----

// Mug of outer radius 0.4 height, wall 0.06 height, a cavity open at the top, and a
// C-shaped handle (tube radius 0.05 height) whose ends are buried in the wall.
Mesh make_mug(float height = 0.12f, int detail = 1);
// Four-legged animal (a cow): torso `length` long, legs 0.45 length, neck, head, curved
// horns, ears, udder and tail; about `length` tall.
Mesh make_animal(float length = 1.0f, int detail = 1);
// Flat panel width x 0.6 width x 0.04 width with five ribs (0.02 width wide, 0.04 width
// above the panel) running along z.
Mesh make_ribbed_panel(float width = 1.0f, int detail = 1);
// Standing humanoid facing +z: head, neck, torso, arms hanging, five fingers per hand
// (radius 0.008 height, about 0.045 height long), legs and feet.
Mesh make_figure(float height = 1.8f, int detail = 1);
// Rubber duck: body, raised tail, head and a flattened beak; about `length` long.
Mesh make_duck(float length = 0.3f, int detail = 1);

// "mug", "animal", "ribbed_panel", "figure", "duck".
std::vector<std::string> model_names();
// The named model at its default size; throws std::invalid_argument for another name.
Mesh make_model(std::string_view name, int detail = 1);
// The named model's primitives, placed exactly as in make_model (make_model appends them
// in this order and computes normals), so each can be checked on its own.
std::vector<Part> model_parts(std::string_view name, int detail = 1);

}  // namespace pbdeform::models
