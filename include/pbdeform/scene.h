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
    std::string type{};  // "plane", "sphere", "box", "capsule"
    ColliderSettings settings{};
};

// A body's "skin": the render mesh (loaded and checked by the loader) and how to bind it.
// The World never sees it; the command binds a Skin after make_world.
struct SkinDesc {
    std::filesystem::path mesh_file{};  // as resolved against the scene file's folder
    Mesh mesh{};
    SkinSettings settings{};
};

// A body made by "mesh_cage": which mesh, at what spacing, and what cage::from_mesh made.
struct MeshCageDesc {
    std::filesystem::path mesh_file{};
    float spacing = 0;
    cage::MeshCageReport report{};
};

struct Scene {
    std::filesystem::path file{};
    double duration = 2.0;
    SolverSettings solver{};
    std::vector<BodySettings> bodies{};
    std::vector<std::optional<SkinDesc>> skins{};            // parallel to bodies
    std::vector<std::optional<MeshCageDesc>> mesh_cages{};   // parallel to bodies
    std::vector<std::optional<MaterialReport>> materials{};  // parallel to bodies: what "material" chose
    std::vector<SceneCollider> colliders{};
    // FNV-1a of what decides a run from this scene: the JSON as parsed (without "duration",
    // "solver/threads" and "_" comments, whose changes leave a run's results as they are),
    // every body's particles, masses, links and tets, and every mesh collider's triangles.
    // The command stores it beside a snapshot and refuses one of another scene.
    std::uint64_t settings_hash = 0;
};

// Either a scene or, when anything is wrong, every problem found, one line each:
// "FILE: /json/pointer: what was expected, what was found".
struct SceneResult {
    std::optional<Scene> scene{};
    std::vector<std::string> errors{};
    bool ok() const { return scene.has_value(); }
};

// How large a scene may be. The default is the contract's; a fuzzer or a game that loads
// scenes from players lowers it to bound the memory and time a scene can ask for.
struct SceneLimits {
    std::int64_t max_particles = std::int64_t(1) << 24;  // per lattice, per body and in all
    // solver substeps x iterations: the World schedules every sweep of a frame ahead
    // (memory grows with the product; 10000 x 1000 asked for gigabytes).
    std::int64_t max_sweeps = 100000;
    // The scene file itself (load_scene), refused before it is read.
    std::uintmax_t max_file_bytes = std::uintmax_t(1) << 30;
    // Where the mesh files a scene names, and the buffers and images a glTF of them names,
    // may be (symlinks followed; data: URIs always allowed): empty (the default) anywhere.
    // The command passes the scene's folder and its --allow-outside paths.
    std::vector<std::filesystem::path> read_roots{};
    std::string outside_hint{};  // appended to the message that refuses a file outside them
};

// A message part as one line of valid UTF-8: control characters written as escapes (`\n`,
// `\t`, `\u00XX`) and bytes that are not well-formed UTF-8 as `\xNN`, as the loader writes its
// messages.
std::string printable(std::string_view s);

// Reads and parses a scene file; a file that is not a regular file (a FIFO, a device, a
// folder) or is larger than limits.max_file_bytes is refused before it is read.
SceneResult load_scene(const std::filesystem::path& file, const SceneLimits& limits = {});
// file_label names the source in errors; base_dir resolves relative paths inside the scene.
SceneResult parse_scene(std::string_view json_text, const std::string& file_label,
                        const std::filesystem::path& base_dir = {}, const SceneLimits& limits = {});

// Builds the World a scene describes (bodies and colliders in scene order).
World make_world(const Scene& scene);

// How well each body's cage covers its meshes, one line each, and warnings (lines that start
// with "warning: "): particles, the largest distance from a render vertex to its nearest bound
// particle against the spacing, particles added to cover parts thinner than the spacing, and a
// suggested spacing where it is too coarse (a vertex over a spacing from every particle) or too
// fine (beyond 200k particles). skins: parallel to the bodies, nullptr where a body has none.
std::vector<std::string> coverage_report(const Scene& scene, const World& world, const std::vector<const Skin*>& skins);

}  // namespace pbdeform::io
