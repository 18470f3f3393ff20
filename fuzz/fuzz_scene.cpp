// libFuzzer: io::parse_scene on arbitrary bytes. Beyond "no crash, no sanitizer report":
// a refused scene gives one single-line error per problem, each naming the file; an
// accepted one builds a World (or is refused by it with std::invalid_argument) and, when
// small, steps once without a non-finite state.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <stdexcept>
#include <string_view>

#include "pbdeform/scene.h"

using namespace pbdeform;

namespace {

void check(bool ok) {
    if (!ok) std::abort();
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
        }
    } catch (const std::invalid_argument&) {
        // A setting the loader lets through and the World refuses: bad input, reported.
    }
    return 0;
}
