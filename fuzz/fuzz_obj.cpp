// libFuzzer: the OBJ loader on arbitrary bytes. Either MeshError or a mesh that keeps
// load_mesh's promises: whole triangles, indices in range, finite values, one unit normal
// per vertex, uvs two per vertex or none.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include "mesh_invariants.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    const std::string_view bytes(reinterpret_cast<const char*>(data), size);
    try {
        pbdeform::fuzz::check_mesh(pbdeform::load_mesh_from_memory(bytes, ".obj", "/nonexistent-pbdeform-fuzz/fuzz.obj"));
    } catch (const pbdeform::MeshError&) {
    }
    return 0;
}
