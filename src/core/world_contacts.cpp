// The World's hooks into the rigid bodies' surface contacts (collision/surface_contacts.h).
#include "core/world_state.h"

namespace pbdeform {

namespace {
collision::SurfaceBody surface_of(const World::State::BodyRec& b) {
    return {b.first, b.settings.cage.surface, b.settings.cage.positions, b.settings.link_compliance,
            b.count > 0 ? b.mass / float(b.count) : 0.0f, b.settings.radius};
}
}  // namespace

void World::State::rebuild_surface() {
    std::vector<collision::SurfaceBody> list;
    list.reserve(bodies.size());
    for (const BodyRec& b : bodies) list.push_back(surface_of(b));
    collision::build_surface(surface, list, x.size());
}

void World::State::append_surface(std::uint32_t b) {
    collision::append_surface(surface, surface_of(bodies[b]), std::size_t(bodies[b].first) + bodies[b].count);
}

void World::State::solve_rigid_surface(std::size_t r) {
    if (surface.empty()) return;
    const collision::ParticleMaterial mat{radius.data(), body_of.data(), body_friction.data(), body_restitution.data()};
    const collision::SoftContext ctx{x.data(), x_prev.data(), mass.data(), mat, adj_begin.data(), adj.data(), step_h,
                                     (substep_counter & 1) != 0, &surface_tally};
    collision::solve_rigid_surface(ctx, rigids[r], surface, min_radius);
}

// Only bodies with holes between their particles' spheres: elsewhere the particles' own
// contacts leave a fixed collider nothing to sink into.
void World::State::solve_fixed_surface() {
    if (!surface.any_holes) return;
    const collision::ParticleMaterial mat{radius.data(), body_of.data(), body_friction.data(), body_restitution.data()};
    const collision::SoftContext ctx{x.data(), x_prev.data(), mass.data(), mat, adj_begin.data(), adj.data(), step_h,
                                     (substep_counter & 1) != 0, &surface_tally};
    bool measured = false;
    for (const collision::ColliderRt& c : fixed) {
        if (c.type != collision::ShapeType::sphere && c.type != collision::ShapeType::box && c.type != collision::ShapeType::capsule)
            continue;  // planes and meshes: the particles' own contacts leave no gap to slip through
        // A body that never moves, for the rigid bodies' surface contacts.
        collision::Rigid still;
        still.shape = c;
        still.motion = Motion::fixed;
        const Vec3 at = c.type == collision::ShapeType::capsule ? c.a + c.ab * 0.5f : c.center;
        still.px = still.ppx = at.x, still.py = still.ppy = at.y, still.pz = still.ppz = at.z;
        still.q = still.q_prev = c.type == collision::ShapeType::box ? c.rotation : Quat{};
        still.capsule_half = 0.5f * length(c.ab);
        // The bodies' bounds once for all the colliders: the positions move only where a
        // collider touches, and then by less than the reach the candidates are taken with.
        if (!measured) collision::measure_bodies(ctx, surface), measured = true;
        collision::solve_rigid_surface(ctx, still, surface, min_radius, true);
        take_tally(surface_tally, fixed_slot[std::size_t(&c - fixed.data())]);
    }
}

}  // namespace pbdeform
