// Taking bodies and colliders out of a running World. A removed body's particles leave the
// store (the later bodies' ranges move down), its links, tets and clusters leave their
// layouts, so the others step on exactly as in a World built without it: its links are taken
// out in place (core/layout_update.cpp), or, where the world's links are cut into domains,
// the links left are laid out again as add_bodies lays them out. The slot stays, with a new
// generation: its old id is caught as stale.
#include <algorithm>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/world_state.h"
#include "pbdeform/world.h"

namespace pbdeform {

namespace {

template <class T>
void erase_span(std::vector<T>& v, std::size_t first, std::size_t count) {
    if (v.size() >= first + count) v.erase(v.begin() + std::ptrdiff_t(first), v.begin() + std::ptrdiff_t(first + count));
}

// A particle index after [first, first + count) left: UINT32_MAX for one of them.
struct Shift {
    std::uint32_t first, count;
    std::uint32_t operator()(std::uint32_t i) const { return i < first ? i : i < first + count ? UINT32_MAX : i - count; }
};

std::uint32_t next_generation(std::uint32_t g) {
    const std::uint32_t tag = g & World::State::kTagMask;
    std::uint32_t low = (g + 1) & ~World::State::kTagMask;
    if (low == 0) low = 1;
    return tag | low;
}

}  // namespace

void World::remove_body(BodyId id) {
    s_->not_while_stepping("remove_body");
    State& s = *s_;
    (void)s.body(id);  // throws for a null, stale or foreign id
    State::BodyRec& rec = s.bodies[id.index];
    const std::uint32_t first = rec.first, count = rec.count;
    const Shift shift{first, count};
    // Its links and adjacency out first, while the particle store still has it. Links cut into
    // domains are laid out again from the bodies left instead (the cuts are taken from every
    // body's links), so the others step on as in a world built without it.
    const bool relayout = s.link_domains > 1;
    s.drop_body_layout(id.index, !relayout);

    // The particle store and everything indexed by particle.
    erase_span(s.x, first, count), erase_span(s.x_prev, first, count), erase_span(s.v, first, count);
    erase_span(s.mass, first, count), erase_span(s.radius, first, count), erase_span(s.body_of, first, count);
    erase_span(s.velocity_final, first, count), erase_span(s.rest_position, first, count);
    erase_span(s.contacts.slot, first, count), erase_span(s.contacts.normal_memory, first, count);
    if (s.rigid_scratch.slot.size() > s.x.size()) s.rigid_scratch.slot.resize(s.x.size());
    const auto keep_shifted = [&](std::vector<std::uint32_t>& v) {
        std::size_t out = 0;
        for (std::uint32_t i : v)
            if (const std::uint32_t j = shift(i); j != UINT32_MAX) v[out++] = j;
        v.resize(out);
    };
    keep_shifted(s.contacts.previous);
    std::erase_if(s.contacts.list, [&](const collision::Contact& c) { return shift(c.particle) == UINT32_MAX; });
    for (auto& c : s.contacts.list) c.particle = shift(c.particle);
    s.rigid_contacts.clear();
    std::size_t pins = 0;
    for (std::size_t k = 0; k < s.pins.particle.size(); ++k)
        if (const std::uint32_t j = shift(s.pins.particle[k]); j != UINT32_MAX)
            s.pins.particle[pins] = j, s.pins.target[pins] = s.pins.target[k], ++pins;
    s.pins.particle.resize(pins), s.pins.target.resize(pins);
    std::erase_if(s.attachments, [&](const State::Attachment& a) { return shift(a.particle) == UINT32_MAX; });
    for (auto& a : s.attachments) a.particle = shift(a.particle);
    std::erase_if(s.events, [&](const LinkEvent& e) { return e.body.index == id.index; });
    s.forget_touching(false, id.index);
    s.materials.remove_body(id.index, first, count, s.x.size());

    // The slot stays as an empty record; later bodies move down.
    for (std::size_t b = id.index + 1; b < s.bodies.size(); ++b) s.bodies[b].first -= count;
    const std::uint32_t generation = next_generation(rec.generation);
    rec = State::BodyRec{};
    rec.first = first;
    rec.generation = generation;
    rec.removed = true;
    ++s.removed_bodies;
    s.body_self_collide[id.index] = 0, s.body_collide[id.index] = 0;

    s.any_plasticity = false;
    bool any = false;
    for (const auto& b : s.bodies) {
        if (b.removed) continue;
        s.any_plasticity = s.any_plasticity || b.settings.plastic.enabled || b.settings.break_strain > 0;
        s.min_radius = any ? std::min(s.min_radius, b.settings.radius) : b.settings.radius;
        any = true;
    }
    collision::drop_surface(s.surface, id.index, first, count);
    if (relayout) s.rebuild_links();
#ifndef NDEBUG
    s.check_layout();
#endif
}

void World::remove_collider(ColliderId id) {
    s_->not_while_stepping("remove_collider");
    State& s = *s_;
    const std::size_t c = s.collider(id);
    const State::ColliderSlot slot = s.collider_slot[c];
    if (slot.rigid) {
        s.rigids.erase(s.rigids.begin() + slot.index);
    } else {
        const collision::MeshBvh* bvh = s.fixed[slot.index].mesh;
        s.fixed.erase(s.fixed.begin() + slot.index);
        if (bvh) std::erase_if(s.meshes, [&](const auto& m) { return m.get() == bvh; });
    }
    for (std::size_t k = 0; k < s.collider_slot.size(); ++k)
        if (k != c && !s.collider_removed[k] && s.collider_slot[k].rigid == slot.rigid && s.collider_slot[k].index > slot.index)
            --s.collider_slot[k].index;
    s.forget_touching(true, std::uint32_t(c));
    s.collider_generation[c] = next_generation(s.collider_generation[c]);
    s.collider_removed[c] = 1;
    s.collider_settings[c] = ColliderSettings{};
    ++s.removed_colliders;
    s.rigid_contacts.clear();
}

}  // namespace pbdeform
