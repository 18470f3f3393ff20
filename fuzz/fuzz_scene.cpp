// libFuzzer: io::parse_scene on arbitrary bytes. Beyond "no crash, no sanitizer report":
// a refused scene gives one single-line error per problem, each naming the file and valid
// UTF-8 (issue 19: bytes that are not are escaped); an accepted one builds a World (or is
// refused by it with std::invalid_argument) and, when small, steps once, and its output
// path holds: the OBJ frame the command writes has one "o" line per body and a "v" line per
// particle, whatever the names hold.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>

#include "pbdeform/export.h"
#include "pbdeform/scene.h"

using namespace pbdeform;

namespace {

void check(bool ok) {
    if (!ok) std::abort();
}

// Well-formed UTF-8 (RFC 3629: no overlong forms, no surrogates, nothing past U+10FFFF).
bool utf8(std::string_view s) {
    for (std::size_t i = 0; i < s.size();) {
        const auto b = [&](std::size_t k) { return static_cast<unsigned char>(s[k]); };
        const unsigned char c = b(i);
        const std::size_t n = c < 0x80 ? 1 : c >= 0xc2 && c <= 0xdf ? 2 : c >= 0xe0 && c <= 0xef ? 3 : c >= 0xf0 && c <= 0xf4 ? 4 : 0;
        if (n == 0 || i + n > s.size()) return false;
        for (std::size_t k = 1; k < n; ++k)
            if ((b(i + k) & 0xc0) != 0x80) return false;
        if (n > 1) {
            const unsigned char c1 = b(i + 1);
            if ((c == 0xe0 && c1 < 0xa0) || (c == 0xed && c1 > 0x9f) || (c == 0xf0 && c1 < 0x90) || (c == 0xf4 && c1 > 0x8f))
                return false;
        }
        i += n;
    }
    return true;
}

// The command's OBJ frame of the world: its lines are o, v and l, one "o" a body.
void check_obj_frame(const World& world) {
    std::ostringstream out;
    io::write_particles_obj(out, world);
    std::istringstream in(out.str());
    std::size_t objects = 0, vertices = 0;
    for (std::string line; std::getline(in, line);) {
        const std::string tag = line.substr(0, line.find(' '));
        check(tag == "o" || tag == "v" || tag == "l");
        objects += tag == "o", vertices += tag == "v";
    }
    check(objects == world.body_count());
    check(vertices == world.particle_count());
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    const std::string_view text(reinterpret_cast<const char*>(data), size);
    // Meshes named by the scene are looked up in a folder that does not exist, so inputs
    // do not depend on the files around; the particle limit keeps each input small.
    io::SceneLimits limits;
    limits.max_particles = 1 << 14;
    const io::SceneResult r = io::parse_scene(text, "fuzz.json", "/nonexistent-pbdeform-fuzz", limits);
    check(r.ok() == r.errors.empty());
    for (const std::string& e : r.errors) {
        check(e.rfind("fuzz.json: ", 0) == 0);
        check(e.find('\n') == std::string::npos && e.find('\r') == std::string::npos);
        check(utf8(e));
    }
    if (!r.ok()) return 0;
    try {
        World world = io::make_world(*r.scene);
        const auto& s = r.scene->solver;
        const double work = double(world.particle_count() + world.link_count() + 1) * s.substeps * s.iterations;
        if (work <= 2e5) {
            world.step(s.dt);
            (void)world.kinetic_energy();
            (void)world.max_penetration();
            check_obj_frame(world);
        }
    } catch (const std::invalid_argument&) {
        // A setting the loader lets through and the World refuses: bad input, reported.
    }
    return 0;
}
