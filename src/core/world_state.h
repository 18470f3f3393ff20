// World::State: every piece of a World's runtime state, shared by world.cpp (the solver)
// and snapshot.cpp (save / restore). Internal: not installed, not part of the API.
// A field added here that outlives a step must also be saved in snapshot.cpp, or a restored
// world diverges from the original (SnapshotTest.* catch it).
#pragma once

#include <cstdint>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "collision/colliders.h"
#include "collision/contacts.h"
#include "collision/particle_pairs.h"
#include "collision/rigid.h"
#include "collision/rigid_pairs.h"
#include "collision/surface_contacts.h"
#include "constraints/links.h"
#include "constraints/pins.h"
#include "core/integrate.h"
#include "core/materials.h"
#include "core/particles.h"
#include "core/schedule.h"
#include "pbdeform/executor.h"
#include "pbdeform/world.h"

namespace pbdeform {

struct World::State {
    WorldSettings settings;
    // The high 16 bits of every generation this World hands out: an id from another World
    // fails the check below instead of naming one of ours.
    std::uint32_t id_tag = 1u << 16;
    static constexpr std::uint32_t kTagMask = 0xFFFF0000u;
    std::uint32_t first_generation() const { return id_tag | 1u; }
    SerialExecutor serial;
    TaskExecutor* exec = &serial;
    double time = 0;
    std::uint64_t substep_counter = 0;

    // Particles, all bodies in one store; a body owns a contiguous range.
    std::vector<P4> x, x_prev;
    std::vector<Vec3> v;
    std::vector<float> mass, radius;
    std::vector<std::uint32_t> body_of;

    // Links of every body, sorted by group (the domains, then the cross links: see
    // rebuild_links), then colour. Segment g * colours + c, colour c of group g, is
    // [segment_begin[s], segment_begin[s + 1]).
    constraints::LinkArrays links;
    std::vector<std::uint32_t> segment_begin;
    std::uint16_t link_domains = 1;   // 1: no domains, one group, colours cut between workers
    // Cross-link groups swept in parallel: one per cut, or one more when the middle cut is
    // split in two (link_domains of them), or 1 (all cross links in one group).
    std::uint16_t cross_tickets = 1;
    // Domain g's particles: [domain_begin[g], domain_begin[g + 1]), link_domains + 1 entries
    // from 0 to the particle count. rebuild_links cuts them evenly; a body added later joins
    // the last domain and a removed one leaves its domain shorter (core/layout_update.cpp).
    std::vector<std::uint32_t> domain_begin{0, 0};
    // Groups: the domains [0, D), the cuts [D, 2D - 1); with the middle cut split, its second
    // half (2D - 1) and its corner (2D), the links joining the two halves, swept alone after.
    bool middle_cut_split() const { return link_domains > 1 && cross_tickets == link_domains; }
    std::size_t link_groups() const {
        return link_domains == 1 ? 1 : 2 * std::size_t(link_domains) - 1 + (middle_cut_split() ? 2 : 0);
    }
    std::size_t corner_group() const { return 2 * std::size_t(link_domains); }
    // The group of the cross stage's ticket t: the cuts in order, the middle one's halves
    // side by side, so each worker's share of tickets is a run of neighbouring cuts.
    std::size_t cross_group(std::size_t t) const {
        const std::size_t d = link_domains, middle = (d - 1) / 2;
        if (!middle_cut_split() || t <= middle) return d + t;
        return t == middle + 1 ? 2 * d - 1 : d + t - 1;
    }
    // The link sweep's frame (constraints/links.h): positions relative to each body's origin,
    // the sweep's corrections (zero between sweeps), the origins (set each substep).
    // Both in one buffer (constraints::link_frame_delta_at).
    std::vector<F4> link_frame;
    std::size_t link_delta_at = 0;
    F4* link_base() { return link_frame.data(); }
    F4* link_delta() { return link_frame.data() + link_delta_at; }
    void size_link_frame();
    std::vector<P4> body_origin;
    void set_link_origins();
    // A substep's serial opening: rigid bodies' prediction, the colour order, contact
    // bookkeeping.
    void begin_substep(std::uint32_t substep);
    // Particles [begin, end), block by block: their velocities from the substep's
    // displacement (velocities), then the next substep's prediction and their link-frame
    // positions (predict_next).
    void particle_pass(std::size_t begin, std::size_t end, bool velocities, bool predict_next);
    std::vector<std::uint32_t> colour_order;  // scratch for the per-substep shuffle
    std::uint64_t colour_order_seeded = UINT64_MAX;  // which order colour_order holds
    std::uint64_t substep_counter_seed_key() const {
        return settings.sweep == Sweep::symmetric ? colour_order.size() : substep_counter;
    }

    constraints::PinArrays pins;
    // Attachments to moving targets (a user's drag): input set between steps, so not part of
    // snapshots.
    struct Attachment {
        std::uint32_t particle;  // global index
        Vec3 target;
        float compliance;
    };
    std::vector<Attachment> attachments;

    // Contact events (core/contact_events.cpp): per step, what each collider gave each body.
    struct PairTally {
        std::uint32_t collider, body;  // slots
        Vec3 impulse, point;           // N s; point: sum of |impulse| x contact point
        float weight, approach;
    };
    std::vector<PairTally> pair_tally;
    std::vector<std::uint64_t> touching;  // collider slot << 32 | body slot, ascending: last step's pairs
    std::vector<std::uint32_t> rigid_slot, fixed_slot;  // moving / fixed collider index -> collider slot
    std::vector<Vec3> contact_v_before;  // per contact of the substep's lists, for the bounces' impulses
    collision::BodyTally surface_tally;  // what surface contacts gave each body in one solve
    std::vector<ContactEvent> contact_events;
    void begin_contact_events();
    PairTally& pair(std::uint32_t collider, std::uint32_t body);
    void take_tally(collision::BodyTally& tally, std::uint32_t collider);
    // 0: before the bounces (position corrections against fixed colliders), 1: after the fixed
    // colliders' bounces, 2: after the moving ones'.
    void tally_contacts(int phase);
    void end_contact_events();
    void forget_touching(bool collider, std::uint32_t slot);  // a removed collider's or body's pairs

    // Permanent deformation: creep rates per link slot and exp(-rate h) cached for one h.
    bool any_plasticity = false;
    std::vector<float> creep_rate;
    float creep_h = -1;
    std::vector<std::uint32_t> broken_scratch;
    std::vector<LinkEvent> events;

    struct BodyRec {
        BodySettings settings;
        std::uint32_t first = 0, count = 0;
        std::uint32_t generation = 1;
        float mass = 0;
        std::vector<std::uint16_t> link_colours;  // body-local link -> colour
        std::vector<std::uint32_t> link_slot;     // body-local link -> index in `links`, UINT32_MAX: broken
        std::vector<std::uint8_t> link_broken;    // body-local link -> snapped
        std::uint32_t broken_count = 0;
        bool removed = false;  // an empty slot left by remove_body
    };
    std::size_t removed_bodies = 0;
    std::vector<BodyRec> bodies;
    std::vector<float> body_friction, body_restitution, body_damping_factor;

    // Colliders in creation order; each is fixed (in `fixed`) or moving (in `rigids`).
    std::vector<ColliderSettings> collider_settings;
    struct ColliderSlot {
        bool rigid;
        std::uint32_t index;
    };
    std::vector<ColliderSlot> collider_slot;
    std::vector<std::uint32_t> collider_generation;
    std::vector<std::uint8_t> collider_removed;  // 1: a slot left by remove_collider
    std::size_t removed_colliders = 0;
    // The i-th live body or collider, in creation order (slot i while nothing was removed).
    std::size_t live_slot(std::size_t i, bool colliders) const {
        const std::size_t removed = colliders ? removed_colliders : removed_bodies;
        if (removed == 0) return i;
        const std::size_t slots = colliders ? collider_settings.size() : bodies.size();
        for (std::size_t k = 0; k < slots; ++k)
            if (!(colliders ? collider_removed[k] != 0 : bodies[k].removed) && i-- == 0) return k;
        return slots;
    }
    std::vector<collision::ColliderRt> fixed;
    std::vector<std::unique_ptr<collision::MeshBvh>> meshes;  // hierarchies of mesh colliders
    std::vector<collision::Rigid> rigids;
    collision::ContactBuffer contacts;
    std::vector<collision::RigidContact> rigid_contacts;
    collision::ParticleRigidScratch rigid_scratch;
    float min_radius = 0;  // smallest particle radius, for marching fast rigid bodies
    // The soft bodies' surfaces that rigid bodies meet (core/world_contacts.cpp).
    collision::SoftSurface surface;
    void rebuild_surface();
    void append_surface(std::uint32_t b);  // body b's, after the others' (its particles are the last)
    void solve_rigid_surface(std::size_t r);
    void solve_fixed_surface();  // the fixed spheres, boxes and capsules against the surfaces
    // Rigid bodies against each other (collision/rigid_pairs.h), this substep's contacts.
    std::vector<collision::RigidPairContact> rigid_pair_contacts;

    // Particle-particle contacts.
    collision::ParticlePairs pairs;
    bool any_pairs = false;
    std::vector<std::uint8_t> body_self_collide, body_collide;
    std::vector<std::uint32_t> adj_begin{0}, adj;  // CSR of every particle's linked neighbours
    std::vector<Vec3> rest_position;
    void rebuild_adjacency();
    std::size_t colliding_bodies() const {
        std::size_t k = 0;
        for (std::uint8_t c : body_collide) k += c;
        return k;
    }
    // Whether two colliding bodies' bounds come within reach of each other (or some body
    // collides with itself): far-apart bodies skip the pair search.
    bool bodies_within_reach(float margin);
    std::vector<Vec3> body_bounds;         // scratch of bodies_within_reach
    std::vector<std::uint32_t> body_sweep;  // the same: boxes in order of their lowest x
    std::vector<std::uint8_t> body_near;    // the same: 1 for a body another is within reach of
    // add_bodies' commit of one checked body (the layouts are rebuilt after the batch).
    BodyId commit_body(BodySettings&& body, std::vector<std::uint16_t> colours);
    // add_bodies after its checks: commits the bodies (moved in) and lays them out.
    std::vector<BodyId> commit_bodies(std::span<BodySettings> bodies, std::vector<std::vector<std::uint16_t>>& colours);

    // Tetrahedra and shape matching (core/materials.h). Plastic rest shapes (tets.dm_inv,
    // tet_plastic.fp, sm.sp and sm.q) and sm.rot outlive a step.
    MaterialState materials;

    StepTimings timings;

    // True while step() runs: a TaskExecutor callback that changes the World would resize
    // the arrays the running loops hold pointers into.
    bool stepping = false;
    void not_while_stepping(const char* what) const {
        if (stepping) throw std::logic_error(std::string(what) + ": the World is stepping (called from a TaskExecutor callback)");
    }

    // What is wrong with an id whose slot is `current` (0: no such slot), or nullptr.
    const char* id_problem(std::uint32_t generation, std::uint32_t current) const {
        if (generation == 0) return "is null";
        if ((generation & kTagMask) != id_tag) return "belongs to another World";
        if (current != generation) return "is stale (what it named was removed)";
        return nullptr;
    }
    const BodyRec& body(BodyId id) const {
        const std::uint32_t current = id.index < bodies.size() ? bodies[id.index].generation : 0;
        if (const char* why = id_problem(id.generation, current)) throw std::invalid_argument(std::string("body id ") + why);
        return bodies[id.index];
    }

    std::size_t collider(ColliderId id) const {
        const std::uint32_t current = id.index < collider_settings.size() ? collider_generation[id.index] : 0;
        if (const char* why = id_problem(id.generation, current)) throw std::invalid_argument(std::string("collider id ") + why);
        return id.index;
    }

    void rebuild_links();
    // The layouts after commit_body of body `b` into a world that already has a layout, or
    // before remove_body takes body `b` out: only its own links and adjacency are laid out or
    // taken out, the other bodies' links keep their groups and order (core/layout_update.cpp).
    void append_body_layout(std::uint32_t b);
    // links_too false: the adjacency only (the links are laid out again after the removal).
    void drop_body_layout(std::uint32_t b, bool links_too);
    void drop_body_links(std::uint32_t b);
    // Debug check of the layout's invariants (slot maps inverse, a colour's links disjoint,
    // domain links inside their domain, segment sections valid); throws std::logic_error.
    void check_layout() const;
    // Spare capacity in the per-link and per-particle arrays after a batch.
    void reserve_headroom();
    // Slot -> body-local index of the link it holds (the inverse of BodyRec::link_slot).
    std::vector<std::uint32_t> slot_local;
    void rebuild_slot_local();
    // Per segment: where its whole row blocks end (the kernel's contiguous path; a hint for
    // cutting a colour between workers), and where its blocks of 7 end (constraints::LinkSpan),
    // both derived from the layout.
    std::vector<std::uint32_t> segment_tail, segment_sevens;
    // The run blocks' heads (constraints::run_heads), segment by segment from segment_heads[g].
    std::vector<constraints::RunHead> run_heads;
    std::vector<std::uint32_t> segment_heads;
    void find_segment_tails();
    // The particles the blocks of 7 of segment group `group` may load and store back: its
    // domain's, or none (an empty range).
    std::pair<std::uint32_t, std::uint32_t> seven_range(std::size_t group) const;
    // Sweeps colours of segment group g in the substep's order (backwards: reversed).
    void sweep_group(std::size_t g, bool backwards, float inv_h2, bool with_lambda);
    // Takes the slots in broken_scratch out of the layout, in place; records their events.
    void remove_links(double when);
    void reserve_events();
    // links.inv_denom is valid for this substep (-1: for none).
    float links_prepared_h = -1;
    void prepare_links(float h);

    // The step as stages (core/schedule.h), rebuilt by every step() in reserved storage.
    std::vector<core::Stage> schedule;
    float step_h = 0;                   // this step's substep
    std::uint16_t contact_pieces = 1;   // pieces of the parallel contact pass
    core::WaitState waits;  // see core::run_stages
    std::uint16_t rigid_scan_pieces = 1;  // pieces of the rigid candidate scans (1: in the solve)
    // Rigid body r's candidates among particles [begin, end), piece `piece` of the scan.
    void scan_rigid(std::size_t r, std::size_t piece, std::size_t begin, std::size_t end);
    void build_schedule(int workers);
    // Particles [begin, end): x_prev = x, then the prediction of a substep of step_h.
    void predict(std::size_t begin, std::size_t end);
    // v from the substep's displacement, with the body's damping (pinned: left at 0).
    void velocity_from_positions(std::size_t i) {
        if (x[i].w != 0) v[i] = core::displacement_velocity(x[i], x_prev[i], body_velocity_factor[body_of[i]]);
    }
    void velocities_from_positions(std::size_t begin, std::size_t end);
    std::vector<double> body_velocity_factor;  // per body, this step: (1 / h) * damping factor
    // Per particle: its velocity was already taken this substep (a contact particle).
    std::vector<std::uint8_t> velocity_final;
    bool step_interrupted = false;  // a step's stages did not all run
    // Piece `piece` of `pieces` of a stage (run_stages calls it from the workers).
    void run_stage(const core::Stage& stage, std::size_t piece, std::size_t pieces);
    void operator()(const core::Stage& stage, std::size_t piece, std::size_t pieces) { run_stage(stage, piece, pieces); }
};

}  // namespace pbdeform
