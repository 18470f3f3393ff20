// The stopping-power slab of the heavy-impact tests and sweep: a rim-pinned square slab of
// `layers` particle layers with unbreakable, nearly rigid links, and a 1 kg ball of 5 cm
// radius thrown at its middle, 10 substeps.
#pragma once

#include <algorithm>
#include <cmath>

#include "pbdeform/cage.h"
#include "pbdeform/world.h"

namespace test {

struct SlabHit {
    float spacing = 0.05f;     // m
    int layers = 3;
    float mass_ratio = 265;    // ball mass / particle mass
    int iterations = 4;
    float speed = 20;          // m/s
    float width = 1.0f;        // m
    float ball_radius = 0.05f;
    float compliance = 1e-6f;
    bool surface = true;       // false: the particles as spheres only
};

struct SlabResult {
    bool held = false;        // the ball never passed the slab's back layer, and came back or stopped in front
    bool through = false;     // the ball's centre got past the back layer's particle on its line
    float deepest = 0;        // the ball centre's furthest z (the slab's front face at z = 0)
    float final_z = 0, final_vz = 0;
    float slab_energy = 0;    // what the ball lost (J): the slab's kinetic energy and what it dissipated
    float slab_travel = 0;    // the slab's furthest particle z past its back face at rest
};

inline SlabResult run_slab_hit(const SlabHit& c, int frames = 24) {
    using namespace pbdeform;
    World w({.substeps = 10, .iterations = c.iterations});
    const float thick = c.spacing * float(c.layers - 1), half = c.width / 2;
    BodySettings b;
    b.name = "slab";
    b.cage = cage::lattice({-half, -half, 0}, {half, half, thick}, c.spacing, 26);
    if (!c.surface) b.cage.surface.clear();
    const float ball_mass = 1.0f;
    b.mass = ball_mass / c.mass_ratio * float(b.cage.positions.size());
    b.radius = c.spacing / 2;
    b.link_compliance = c.compliance;
    for (std::uint32_t i = 0; i < b.cage.positions.size(); ++i) {
        const Vec3 p = b.cage.positions[i];
        if (std::fabs(p.x) > half - 0.25f * c.spacing || std::fabs(p.y) > half - 0.25f * c.spacing) b.fixed.push_back(i);
    }
    const auto& dims = b.cage.lattice_dims;
    const std::uint32_t back_centre = std::uint32_t(dims[0] / 2 + dims[0] * (dims[1] / 2 + dims[1] * (dims[2] - 1)));
    auto slab = w.add_body(b);
    ColliderSettings s;
    const float z0 = -b.radius - c.ball_radius - 0.02f;
    s.shape = Sphere{{0, 0, z0}, c.ball_radius};
    s.motion = Motion::dynamic;
    s.mass = ball_mass;
    s.velocity = {0, 0, c.speed};
    auto ball = w.add_collider(s);
    SlabResult r;
    r.deepest = z0;
    const float e0 = 0.5f * ball_mass * c.speed * c.speed;
    for (int f = 0; f < frames; ++f) {
        w.step(1.0f / 60);
        const ColliderState st = w.collider_state(ball);
        r.deepest = std::max(r.deepest, st.position.z);
        r.through = r.through || !(st.position.z < w.position(slab, back_centre).z);
        r.slab_travel = std::max(r.slab_travel, w.aabb(slab).max.z - thick);
    }
    const ColliderState st = w.collider_state(ball);
    r.final_z = st.position.z, r.final_vz = st.velocity.z;
    r.slab_energy = e0 - 0.5f * ball_mass * length2(st.velocity);
    r.held = !r.through && r.final_z < 0 && r.final_vz <= 0.5f;
    return r;
}

}  // namespace test
