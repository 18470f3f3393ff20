// Contact events: per step, what each collider gave each soft body. The impulses are the
// contacts' own: a position correction dx of a particle of mass m in a substep h is the
// impulse m dx / h (XPBD's force estimate, lambda / h), the velocity pass's bounce m dv on
// top; against a moving collider the solves tally the impulses they apply to the body's
// particles and faces (collision::BodyTally). All in serial stages, into reserved storage.
#include <algorithm>
#include <cstdint>

#include "core/world_state.h"

namespace pbdeform {

namespace {
std::uint64_t key(std::uint32_t collider, std::uint32_t body) { return std::uint64_t(collider) << 32 | body; }
}  // namespace

void World::State::begin_contact_events() {
    pair_tally.clear();
    contact_events.clear();
    rigid_slot.resize(rigids.size()), fixed_slot.resize(fixed.size());
    for (std::uint32_t c = 0; c < collider_slot.size(); ++c)
        if (!collider_removed[c]) (collider_slot[c].rigid ? rigid_slot : fixed_slot)[collider_slot[c].index] = c;
    rigid_scratch.tally.resize(bodies.size()), surface_tally.resize(bodies.size());
    // Room for every pair (up to a bound) and for both contact lists: a step allocates only
    // after the world grew.
    const std::size_t most = std::min<std::size_t>(bodies.size() * collider_slot.size(), 4096);
    if (pair_tally.capacity() < most) pair_tally.reserve(most), contact_events.reserve(2 * most), touching.reserve(most);
    const std::size_t lists = contacts.list.capacity() + rigid_contacts.capacity();
    if (contact_v_before.capacity() < lists) contact_v_before.reserve(lists);
}

World::State::PairTally& World::State::pair(std::uint32_t collider, std::uint32_t body) {
    for (PairTally& p : pair_tally)
        if (p.collider == collider && p.body == body) return p;
    pair_tally.push_back({collider, body, {}, {}, 0, 0});
    return pair_tally.back();
}

void World::State::take_tally(collision::BodyTally& tally, std::uint32_t collider) {
    const float inv_h = 1 / step_h;
    for (std::uint32_t b = 0; b < tally.weight.size(); ++b) {
        if (!(tally.weight[b] > 0)) continue;
        PairTally& p = pair(collider, b);
        p.impulse += tally.impulse[b] * inv_h, p.point += tally.point[b] * inv_h, p.weight += tally.weight[b] * inv_h;
        p.approach = std::max(p.approach, tally.approach[b]);
        tally.impulse[b] = {}, tally.point[b] = {}, tally.weight[b] = 0, tally.approach[b] = 0;
    }
}

void World::State::tally_contacts(int phase) {
    const std::size_t nc = contacts.list.size(), nr = rigid_contacts.size();
    const auto add = [&](PairTally& p, Vec3 j, Vec3 at) {
        const float w = length(j);
        p.impulse += j, p.point += at * w, p.weight += w;
    };
    if (phase == 0) {
        // Before the bounces: the substep's position corrections against fixed colliders.
        contact_v_before.resize(std::max(nc, nr));
        const float inv_h = 1 / step_h;
        for (std::size_t k = 0; k < nc; ++k) {
            const collision::Contact& c = contacts.list[k];
            const std::uint32_t i = c.particle;
            contact_v_before[k] = v[i];
            PairTally& p = pair(fixed_slot[c.collider], body_of[i]);
            add(p, (c.normal * c.depth - c.friction_applied) * (mass[i] * inv_h), xyz(x[i]));
            p.approach = std::max(p.approach, -c.vn_before);
        }
    } else if (phase == 1) {
        // The fixed colliders' bounces; then the moving ones' are measured from here.
        for (std::size_t k = 0; k < nc; ++k) {
            const std::uint32_t i = contacts.list[k].particle;
            add(pair(fixed_slot[contacts.list[k].collider], body_of[i]), (v[i] - contact_v_before[k]) * mass[i], xyz(x[i]));
        }
        for (std::size_t k = 0; k < nr; ++k)
            if (rigid_contacts[k].particle >= 0) contact_v_before[k] = v[std::size_t(rigid_contacts[k].particle)];
    } else {
        for (std::size_t k = 0; k < nr; ++k) {
            const collision::RigidContact& c = rigid_contacts[k];
            if (c.particle < 0) continue;
            const auto i = std::size_t(c.particle);
            PairTally& p = pair(rigid_slot[c.rigid], body_of[i]);
            add(p, (v[i] - contact_v_before[k]) * mass[i], xyz(x[i]));
            p.approach = std::max(p.approach, -c.vn_before);
        }
    }
}

void World::State::end_contact_events() {
    std::sort(pair_tally.begin(), pair_tally.end(),
              [](const PairTally& a, const PairTally& b) { return key(a.collider, a.body) < key(b.collider, b.body); });
    const auto ids = [&](std::uint32_t collider, std::uint32_t body, ContactEvent& e) {
        e.collider = {collider, collider_generation[collider]};
        e.body = {body, bodies[body].generation};
    };
    std::size_t k = 0, t = 0;
    while (k < pair_tally.size() || t < touching.size()) {
        const std::uint64_t now = k < pair_tally.size() ? key(pair_tally[k].collider, pair_tally[k].body) : UINT64_MAX;
        const std::uint64_t before = t < touching.size() ? touching[t] : UINT64_MAX;
        ContactEvent e;
        if (before < now) {
            e.kind = ContactEvent::Kind::ended;
            ids(std::uint32_t(before >> 32), std::uint32_t(before), e);
            ++t;
        } else {
            const PairTally& p = pair_tally[k++];
            e.kind = before == now ? ContactEvent::Kind::persisted : ContactEvent::Kind::began;
            t += before == now;
            ids(p.collider, p.body, e);
            e.impulse = p.impulse;
            e.point = p.weight > 0 ? p.point / p.weight : Vec3{};
            e.approach_speed = std::max(p.approach, 0.0f);
        }
        contact_events.push_back(e);
    }
    touching.clear();
    for (const PairTally& p : pair_tally) touching.push_back(key(p.collider, p.body));
}

void World::State::forget_touching(bool collider, std::uint32_t slot) {
    std::erase_if(touching, [&](std::uint64_t k) { return (collider ? std::uint32_t(k >> 32) : std::uint32_t(k)) == slot; });
    std::erase_if(contact_events, [&](const ContactEvent& e) { return (collider ? e.collider.index : e.body.index) == slot; });
}

const std::vector<ContactEvent>& World::contact_events() const { return s_->contact_events; }

}  // namespace pbdeform
