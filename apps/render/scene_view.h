// A scene file made live for drawing: its World plus, per body, the skin of its render
// mesh (when the scene gives the body a "skin"), kept in step with the particles.
// Shared by `pbdeform render`, the viewer and the tests; no OpenGL.
#pragma once

#include <filesystem>
#include <memory>
#include <utility>
#include <vector>

#include "pbdeform/scene.h"
#include "pbdeform/skin.h"
#include "pbdeform/world.h"

namespace pbdeform::render {

class SceneView {
public:
    // Throws std::runtime_error with every problem of the scene, one per line.
    explicit SceneView(const std::filesystem::path& scene_file);
    SceneView(io::Scene scene);

    // Back to the scene's initial state (bodies added since are gone).
    void reset();
    void step(float dt);
    // Call after changing particles directly (World::set_position) so skins follow.
    void update_skins();
    // Call after a World::step made outside step() (step() does it), to keep broken().
    void collect_events();

    const io::Scene& scene() const { return scene_; }
    World& world() { return world_; }
    const World& world() const { return world_; }
    // One entry per body, null where the body has no skin.
    const std::vector<const Skin*>& skins() const { return skin_ptrs_; }
    // Links broken since the start or the last reset: (body index, the two particles).
    using BrokenLink = std::pair<std::size_t, Link>;
    const std::vector<BrokenLink>& broken() const { return broken_; }
    // Keeps skins() as long as the body list; call after World::add_body.
    void bodies_added();

private:
    void load_skins();

    io::Scene scene_;
    World world_;
    std::vector<std::unique_ptr<Skin>> skins_;
    std::vector<const Skin*> skin_ptrs_;
    std::vector<BrokenLink> broken_;
};

}  // namespace pbdeform::render
