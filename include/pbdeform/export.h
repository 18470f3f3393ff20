// Writing a World's state out: OBJ frames and the JSON pieces of a run's summary.
#pragma once

#include <ostream>
#include <span>
#include <string>

#include "pbdeform/mesh.h"
#include "pbdeform/world.h"

namespace pbdeform::io {

// One object per body ("o NAME"): its particles as vertices in the body's own order and
// its links as "l" lines.
void write_particles_obj(std::ostream& out, const World& world);

// One object per body in body order: meshes[i], where given and not null, as a render mesh
// (v, vt, vn and "f a/b/c" faces, e.g. a Skin's deformed mesh), else body i's particles and
// links as above. The v, vt and vn indices run on from object to object, as OBJ wants.
void write_frame_obj(std::ostream& out, const World& world, std::span<const Mesh* const> meshes);

// Shortest decimal text that reads back as the same float ("0.1", not 0.100000001).
std::string format_float(float v);

}  // namespace pbdeform::io
