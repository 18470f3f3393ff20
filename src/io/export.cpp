#include "pbdeform/export.h"

#include <charconv>

namespace pbdeform::io {

std::string format_float(float v) {
    char buf[32];
    auto r = std::to_chars(buf, buf + sizeof buf, v);
    return std::string(buf, r.ptr);
}

void write_particles_obj(std::ostream& out, const World& world) { write_frame_obj(out, world, {}); }

void write_frame_obj(std::ostream& out, const World& world, std::span<const Mesh* const> meshes) {
    ObjIndices next;  // OBJ indices are 1-based and global to the file
    for (std::size_t bi = 0; bi < world.body_count(); ++bi) {
        BodyId id = world.body_at(bi);
        const std::string& name = world.body_settings(id).name;
        if (bi < meshes.size() && meshes[bi]) {
            write_obj(out, *meshes[bi], name, next);
            continue;
        }
        out << "o " << obj_name(name) << '\n';  // one line, whatever the name holds
        auto ps = world.positions(id);
        for (const Vec3& p : ps) out << "v " << format_float(p.x) << ' ' << format_float(p.y) << ' ' << format_float(p.z) << '\n';
        for (const Link& l : world.links(id)) out << "l " << next.v + l[0] << ' ' << next.v + l[1] << '\n';
        next.v += ps.size();
    }
}

}  // namespace pbdeform::io
