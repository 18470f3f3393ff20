// libFuzzer: the glTF loader on arbitrary bytes, as .glb when they start with the binary
// magic "glTF", else as .gltf JSON. Either MeshError or a mesh that keeps load_mesh's
// promises (see mesh_invariants.h). External buffers point into a folder that does not exist.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "mesh_invariants.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    const std::string_view bytes(reinterpret_cast<const char*>(data), size);
    const bool binary = bytes.substr(0, 4) == "glTF";
    try {
        pbdeform::fuzz::check_mesh(pbdeform::load_mesh_from_memory(bytes, binary ? ".glb" : ".gltf",
                                                                    binary ? "/nonexistent-pbdeform-fuzz/fuzz.glb"
                                                                           : "/nonexistent-pbdeform-fuzz/fuzz.gltf"));
    } catch (const pbdeform::MeshError&) {
    }
    return 0;
}
