// Scene files (docs/scene-format.md): JSON -> validated settings -> a World.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "pbdeform/cage.h"
#include "pbdeform/material.h"
#include "pbdeform/mesh.h"
#include "pbdeform/settings.h"
#include "pbdeform/skin.h"
#include "pbdeform/world.h"

namespace pbdeform::io {

struct SolverSettings {
    float dt = 1.0f / 60.0f;
    int substeps = 10;
    int iterations = 1;
    Vec3 gravity{0, -9.81f, 0};
    int threads = 1;  // 0: all cores
    Sweep sweep = Sweep::shuffled;  // added key "sweep": "shuffled" | "symmetric"
    std::uint64_t seed = WorldSettings{}.seed;  // added key "seed"
};

struct SceneCollider {
    std::string type;  // "plane", "sphere", "box", "capsule"
    ColliderSettings settings;
};

// A body's "skin": the render mesh (loaded and checked by the loader) and how to bind it.
// The World never sees it; the command binds a Skin after make_world.
struct SkinDesc {
    std::filesystem::path mesh_file;  // as resolved against the scene file's folder
    Mesh mesh;
    SkinSettings settings;
};

// A body made by "mesh_cage": which mesh, at what spacing, and what cage::from_mesh made.
struct MeshCageDesc {
    std::filesystem::path mesh_file;
    float spacing = 0;
    cage::MeshCageReport report;
};

struct Scene {
    std::filesystem::path file;
    double duration = 2.0;
    SolverSettings solver;
    std::vector<BodySettings> bodies;
    std::vector<std::optional<SkinDesc>> skins;            // parallel to bodies
    std::vector<std::optional<MeshCageDesc>> mesh_cages;   // parallel to bodies
    std::vector<std::optional<MaterialReport>> materials;  // parallel to bodies: what "material" chose
    std::vector<SceneCollider> colliders;
};

// Either a scene or, when anything is wrong, every problem found, one line each:
// "FILE: /json/pointer: what was expected, what was found".
struct SceneResult {
    std::optional<Scene> scene;
    std::vector<std::string> errors;
    bool ok() const { return scene.has_value(); }
};

// How large a scene may be. The default is the contract's; a fuzzer or a game that loads
// scenes from players lowers it to bound the memory and time a scene can ask for.
struct SceneLimits {
    std::int64_t max_particles = std::int64_t(1) << 24;  // per lattice, per body and in all
};

SceneResult load_scene(const std::filesystem::path& file);
// file_label names the source in errors; base_dir resolves relative paths inside the scene.
SceneResult parse_scene(std::string_view json_text, const std::string& file_label,
                        const std::filesystem::path& base_dir = {}, const SceneLimits& limits = {});

// Builds the World a scene describes (bodies and colliders in scene order).
World make_world(const Scene& scene);

}  // namespace pbdeform::io
