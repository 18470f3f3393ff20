#include "pbdeform/export.h"

#include <charconv>

namespace pbdeform::io {

std::string format_float(float v) {
    char buf[32];
    auto r = std::to_chars(buf, buf + sizeof buf, v);
    return std::string(buf, r.ptr);
}

void write_particles_obj(std::ostream& out, const World& world) {
    std::size_t base = 1;  // OBJ indices are 1-based and global to the file
    for (std::size_t bi = 0; bi < world.body_count(); ++bi) {
        BodyId id = world.body_at(bi);
        out << "o " << world.body_settings(id).name << '\n';
        auto ps = world.positions(id);
        for (const Vec3& p : ps) out << "v " << format_float(p.x) << ' ' << format_float(p.y) << ' ' << format_float(p.z) << '\n';
        for (const Link& l : world.links(id)) out << "l " << base + l[0] << ' ' << base + l[1] << '\n';
        base += ps.size();
    }
}

}  // namespace pbdeform::io
