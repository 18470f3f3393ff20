// The `--gltf` animation of `pbdeform run`: a binary glTF 2.0 file whose skinned meshes
// move by one morph target per written frame, stored small. Each target is a sparse
// accessor (only the vertices that moved from the rest mesh) of normalised 16-bit position
// and normal differences (KHR_mesh_quantization), scaled back by the animation's weight for
// that frame: 14 bytes per moved vertex and frame with up to 65535 vertices, 16 above,
// against 24 for float targets. Frames stream through a scratch file beside the output, so
// memory does not grow with the run.
#pragma once

#include <array>
#include <cstdio>
#include <filesystem>
#include <span>
#include <vector>

#include "pbdeform/mesh.h"

namespace pbdeform::cli {

class QuantisedGlbWriter {
public:
    static constexpr std::size_t kMaxFrames = GlbWriter::kMaxFrames;
    // Throws MeshError ("LABEL: what") on a mesh it cannot write or a scratch file it cannot open.
    QuantisedGlbWriter(const std::filesystem::path& label, const std::filesystem::path& scratch, const Mesh& rest, float fps);
    ~QuantisedGlbWriter();
    QuantisedGlbWriter(const QuantisedGlbWriter&) = delete;
    QuantisedGlbWriter& operator=(const QuantisedGlbWriter&) = delete;

    // The skinned positions of one frame, one per rest vertex.
    void add_frame(std::span<const Vec3> positions);
    std::size_t frames() const { return targets_.size(); }
    // Writes the whole .glb to path (any name: the caller renames it into place).
    void finish(const std::filesystem::path& path);

private:
    struct Target {
        std::size_t indices, positions, normals;  // offsets in the binary chunk
        std::size_t count;                        // vertices stored
        float weight;                             // the scale the weight restores
        std::array<float, 3> lo, hi;              // of the normalised position differences
    };
    void put(const void* data, std::size_t bytes);
    void pad();
    std::filesystem::path label_, scratch_;
    std::FILE* file_ = nullptr;
    Mesh rest_;
    float fps_;
    std::size_t bytes_ = 0;
    bool wide_indices_ = false;  // 32-bit sparse indices (more than 65535 vertices)
    std::vector<Target> targets_;
    Mesh frame_;
    std::vector<std::uint32_t> moved_;
    std::vector<std::int16_t> qpos_, qnrm_;
};

}  // namespace pbdeform::cli
