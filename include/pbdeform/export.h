// Writing a World's state out: OBJ frames and the JSON pieces of a run's summary.
#pragma once

#include <ostream>
#include <string>

#include "pbdeform/world.h"

namespace pbdeform::io {

// One object per body ("o NAME"): its particles as vertices in the body's own order and
// its links as "l" lines.
void write_particles_obj(std::ostream& out, const World& world);

// Shortest decimal text that reads back as the same float ("0.1", not 0.100000001).
std::string format_float(float v);

}  // namespace pbdeform::io
