#include "scene_view.h"

#include <stdexcept>
#include <string>

namespace pbdeform::render {

namespace {

io::Scene load(const std::filesystem::path& file) {
    io::SceneResult r = io::load_scene(file);
    if (!r.ok()) {
        std::string all;
        for (const auto& e : r.errors) all += (all.empty() ? "" : "\n") + e;
        throw std::runtime_error(all.empty() ? file.string() + ": cannot load" : all);
    }
    return std::move(*r.scene);
}

}  // namespace

SceneView::SceneView(const std::filesystem::path& scene_file) : SceneView(load(scene_file)) {}

SceneView::SceneView(io::Scene scene) : scene_(std::move(scene)), world_(io::make_world(scene_)) { load_skins(); }

void SceneView::reset() {
    world_ = io::make_world(scene_);
    broken_.clear();
    load_skins();
}

void SceneView::step(float dt) {
    world_.step(dt);
    collect_events();
    update_skins();
}

void SceneView::collect_events() {
    for (const LinkEvent& e : world_.events()) {
        if (e.kind != LinkEvent::Kind::broke) continue;
        for (std::size_t i = 0; i < world_.body_count(); ++i)
            if (world_.body_at(i) == e.body) broken_.push_back({i, world_.body_settings(e.body).cage.links.at(e.link)});
    }
}

void SceneView::update_skins() {
    for (std::size_t i = 0; i < skins_.size(); ++i)
        if (skins_[i]) skins_[i]->update(world_, world_.body_at(i));
}

void SceneView::bodies_added() {
    skins_.resize(world_.body_count());
    skin_ptrs_.resize(world_.body_count(), nullptr);
}

// The loader has read and checked each body's render mesh (Scene::skins, parallel to the
// bodies); binding it to the particles is the app's part.
void SceneView::load_skins() {
    skins_.clear();
    skins_.resize(world_.body_count());
    for (std::size_t i = 0; i < scene_.skins.size() && i < world_.body_count(); ++i)
        if (const auto& desc = scene_.skins[i])
            skins_[i] = std::make_unique<Skin>(desc->mesh, world_, world_.body_at(i), desc->settings);
    skin_ptrs_.assign(skins_.size(), nullptr);
    for (std::size_t i = 0; i < skins_.size(); ++i) skin_ptrs_[i] = skins_[i].get();
    update_skins();
}

}  // namespace pbdeform::render
