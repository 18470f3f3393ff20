// The World owns the runtime state of every soft body and collider and advances it with
// XPBD substepping (Macklin et al. 2019): per substep predict, one Gauss-Seidel sweep of
// the internal constraints in a colour order reshuffled from the seed, contacts, pins last,
// then velocities from positions and a velocity pass for friction and restitution.
//
// Error policy: every misuse (a null, stale or foreign id, an out-of-range index, dt <= 0 or
// not finite, a NaN input, an out-of-range setting, a snapshot that does not fit) throws
// std::invalid_argument and leaves the World unchanged. Changing the World while it steps
// (add_body, add_collider, set_*, restore_snapshot or step from inside a TaskExecutor
// callback) throws std::logic_error and leaves the running step unharmed.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "pbdeform/debug_draw.h"
#include "pbdeform/executor.h"
#include "pbdeform/ids.h"
#include "pbdeform/settings.h"

namespace pbdeform {

struct Aabb {
    Vec3 min{}, max{};
};

// Where the state first stopped being finite.
struct NonFinite {
    BodyId body{};
    std::uint32_t particle = 0;  // index within the body
};

// Where a collider is and how it moves (fixed ones: position and zero velocities).
struct ColliderState {
    Vec3 position{};  // centre (sphere, box), segment midpoint (capsule), origin (plane)
    Quat rotation{};
    Vec3 velocity{}, angular_velocity{};
    bool active = true;  // false before its spawn_time
};

// Something a game may react to, reported by the step it happened in.
struct LinkEvent {
    enum class Kind : std::uint8_t { broke };
    double time{};         // s
    BodyId body{};
    std::uint32_t link{};  // index into the body's original links (BodySettings::cage.links)
    Kind kind{};
};

// A soft body and a collider in touch during the last step, one per pair: what a game plays an
// impact sound from, sparks, damage. began: touching now, not in the step before; persisted:
// in both; ended: in the step before, not now (point and impulse zero).
struct ContactEvent {
    enum class Kind : std::uint8_t { began, persisted, ended };
    Kind kind{};
    ColliderId collider{};
    BodyId body{};
    Vec3 point{};    // where the collider pushed, the contacts' points weighted by their impulses
    Vec3 impulse{};  // what the collider gave the body over the step (N s), bounces included
    float approach_speed = 0;  // the fastest a particle closed on the collider as it touched (m/s)
};

// A contact of the last substep, for drawing and debugging.
struct ContactPoint {
    Vec3 position{};  // the particle's centre
    Vec3 normal{};    // out of the collider, toward the particle
    float depth{};    // penetration corrected in that substep (m)
};

// What contacts gave a moving collider over the last step (soft bodies, and for a dynamic one
// the fixed colliders and other moving ones too): the linear impulse (N s) and its moment
// about the collider's centre (N m s). A host engine applies a kinematic collider's to its
// own copy of the body for two-way coupling.
struct ColliderImpulse {
    Vec3 linear{}, angular{};
};

// Where a ray first meets a soft body.
struct RayHit {
    BodyId body{};
    std::uint32_t particle = 0;   // body-local: the hit sphere's, or the triangle's nearest corner
    std::int32_t triangle = -1;   // index into the body's cage.surface, -1: a particle's sphere
    float distance = 0;           // along the normalised direction (m)
    Vec3 point{}, normal{};           // normal faces the ray's origin
};

// Per-frame timings, for benchmarks and the viewer (wall clock, ms).
struct StepTimings {
    double constraints_ms = 0, collision_ms = 0, integrate_ms = 0;
};

class World {
public:
    explicit World(const WorldSettings& settings = {});
    ~World();
    World(World&&) noexcept;
    World& operator=(World&&) noexcept;
    World(const World&) = delete;
    World& operator=(const World&) = delete;

    BodyId add_body(const BodySettings& body);
    // The body placed at a spawn pose: its particles (and with them its rest shape) moved by
    // pose, its velocity turned with it. Many instances of one BodySettings at many places.
    BodyId add_body(const BodySettings& body, const Transform& pose);
    // add_body for each, in order, with the link layout rebuilt once for the batch (a scene
    // of many bodies loads in time linear in their number, not quadratic). Every body is
    // checked first: on a throw the World is unchanged.
    std::vector<BodyId> add_bodies(std::span<const BodySettings> bodies);
    // Instances of one body (a BodyAsset's), one per pose, added as one batch.
    std::vector<BodyId> add_instances(const BodySettings& body, std::span<const Transform> poses);
    ColliderId add_collider(const ColliderSettings& collider);
    // Takes a body or collider out; the others step on exactly as in a World that never had
    // it (bit for bit), and its id, like every copy of it, is stale from now on. body_at and
    // collider_at count the ones left, in creation order. A body's removal costs about what
    // the body costs, except in a world with enough links to be cut into link domains (about
    // 16,000 and more), where every link left is laid out again.
    void remove_body(BodyId id);
    void remove_collider(ColliderId id);

    // Advances by dt (s) in settings().substeps substeps.
    void step(float dt);

    // Non-owning; nullptr restores the serial default. Results are bit-identical for
    // every executor and worker count.
    void set_executor(TaskExecutor* executor);
    void set_substeps(int substeps);
    void set_iterations(int iterations);
    // Change a body's material while it runs (the viewer's sliders): every link's compliance
    // (m/N), and the yield strain of link plasticity (0: purely elastic from now on; plastic
    // rest lengths taken on so far stay).
    void set_link_compliance(BodyId id, float compliance);
    // Pull a particle toward a target with an XPBD constraint of this compliance (m/N; 0 =
    // rigid), applied every substep until cleared: a mouse drag, a hook. Setting it again for
    // the same particle moves the target.
    void set_attachment(BodyId id, std::uint32_t particle, Vec3 target, float compliance);
    void clear_attachments();
    void set_link_yield(BodyId id, float yield);
    // Drives a kinematic collider (the host's rigid body, a hand, a car): over the next step
    // it moves with the velocities that take it from its pose now to (position, rotation) in
    // dt seconds, so contacts see its motion, and it ends the step on that pose. It keeps
    // those velocities afterwards until driven again. position is ColliderState::position
    // (centre, capsule midpoint); rotation need not be normalised but must not be zero.
    void set_kinematic_target(ColliderId id, Vec3 position, Quat rotation, float dt);
    const WorldSettings& settings() const;

    // Queries.
    double time() const;
    std::size_t body_count() const;
    std::size_t collider_count() const;
    std::size_t particle_count() const;
    std::size_t link_count() const;
    std::size_t tet_count() const;
    std::size_t tet_count(BodyId id) const;
    // One line per body whose material is outside the regime the solver handles at this
    // frame length (dt split into settings().substeps): Neo-Hookean tets whose stability
    // ratio mu h^2 / (rho s^2) passes 0.2 (docs/design.md). Empty when all is well.
    std::vector<std::string> material_warnings(float dt) const;
    BodyId body_at(std::size_t i) const;
    ColliderId collider_at(std::size_t i) const;
    const BodySettings& body_settings(BodyId id) const;
    // The host's value for a body or collider (BodySettings / ColliderSettings::user_data).
    std::uint64_t user_data(BodyId id) const;
    std::uint64_t user_data(ColliderId id) const;
    void set_user_data(BodyId id, std::uint64_t value);
    void set_user_data(ColliderId id, std::uint64_t value);
    const ColliderSettings& collider_settings(ColliderId id) const;
    ColliderState collider_state(ColliderId id) const;
    Vec3 collider_linear_momentum(ColliderId id) const;              // 0 unless dynamic
    Vec3 collider_angular_momentum(ColliderId id, Vec3 about) const;  // 0 unless dynamic
    // Moving (kinematic, dynamic) colliders; fixed ones, which nothing moves, report zero.
    ColliderImpulse collider_impulse(ColliderId id) const;
    std::size_t particle_count(BodyId id) const;
    std::vector<Vec3> positions(BodyId id) const;       // in the body's own order
    std::vector<Vec3> velocities(BodyId id) const;
    // The same into caller storage of exactly particle_count(id) entries; allocate nothing.
    void positions(BodyId id, std::span<Vec3> out) const;
    void velocities(BodyId id, std::span<Vec3> out) const;
    std::vector<Link> links(BodyId id) const;           // intact links, body-local indices
    std::vector<float> link_strains(BodyId id) const;   // (L - d) / d, same order as links()
    std::vector<float> link_rest_lengths(BodyId id) const;  // d now (plastic), same order
    std::size_t broken_link_count(BodyId id) const;
    // One flag per original link (BodySettings::cage.links order), 1 where it has snapped, into
    // caller storage of exactly cage.links.size() entries; allocates nothing.
    void broken_links(BodyId id, std::span<std::uint8_t> out) const;
    std::size_t broken_link_count() const;
    // Events of the last step() (cleared when the next one starts).
    const std::vector<LinkEvent>& events() const;
    // One per soft body and collider touching in the last step or the one before, in order of
    // collider then body creation (cleared when the next step starts).
    const std::vector<ContactEvent>& contact_events() const;
    // The particle contacts of the last substep (fixed and moving colliders).
    std::vector<ContactPoint> contacts() const;
    std::size_t contact_count() const;
    // Writes the first min(out.size(), contact_count()) of contacts() and returns how many.
    std::size_t contacts(std::span<ContactPoint> out) const;
    Vec3 position(BodyId id, std::uint32_t particle) const;
    Vec3 center_of_mass(BodyId id) const;
    Vec3 linear_momentum(BodyId id) const;
    Vec3 angular_momentum(BodyId id, Vec3 about) const;
    Vec3 mean_velocity(BodyId id) const;                // mass-weighted
    float mass(BodyId id) const;
    Aabb aabb(BodyId id) const;
    // Kinetic energy of the soft bodies and dynamic colliders (J).
    double kinetic_energy() const;
    // Deepest penetration of a particle's sphere into a collider (m), 0 when none.
    float max_penetration() const;
    std::optional<NonFinite> find_non_finite() const;
    const StepTimings& last_step_timings() const;

    // The nearest hit of the ray origin + t * direction, 0 <= t <= max_distance, against every
    // body: its surface triangles (cage.surface) where it has them, else its particles'
    // spheres (radius > 0), at their current, deformed positions. direction need not be
    // normalised (not zero). std::nullopt: nothing hit.
    std::optional<RayHit> ray_cast(Vec3 origin, Vec3 direction, float max_distance) const;
    // Changes a particle's velocity by impulse / mass (N s); a pinned particle ignores it.
    // With a RayHit: a bullet's push at the point it struck.
    void apply_impulse(BodyId id, std::uint32_t particle, Vec3 impulse);

    // Draws the World as it is now through the host's renderer (pbdeform/debug_draw.h).
    // Allocates nothing.
    void debug_draw(DebugRenderer& renderer, const DebugDrawSettings& settings = {}) const;

    // Moves a particle (e.g. a user drag); keeps its velocity unless reset_velocity.
    void set_position(BodyId id, std::uint32_t particle, Vec3 p, bool reset_velocity = true);

    // The complete runtime state (particles, link rest lengths and breaks, colour order,
    // contact memory, rigid bodies, events, time) as bytes: restoring it into a World built
    // the same way (same bodies and colliders, in the same order) and stepping on gives
    // bit-identical results to never having stopped. Settings are not saved beyond
    // substeps and iterations; the World must be made from the same scene.
    std::vector<std::byte> save_snapshot() const;
    // Throws std::invalid_argument, the World untouched, when the bytes are not a snapshot of
    // this build's format, are damaged, or do not fit (particle, link or collider counts).
    void restore_snapshot(std::span<const std::byte> snapshot);

    struct State;
    // The runtime state itself, for the library's own tests (the type is not installed).
    const State& internal_state() const { return *s_; }

private:
    std::unique_ptr<State> s_;
};

}  // namespace pbdeform
