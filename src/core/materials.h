// The World's tetrahedral and shape-matching state: tets of every body laid out by colour,
// their plastic flow, and the shape-matching clusters. Kept apart from world.cpp so the
// solver loop only calls in at three places: project (in the sweep), after_substep (with the
// link plasticity) and add_body.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "constraints/shape_matching.h"
#include "constraints/tets.h"
#include "core/particles.h"
#include "pbdeform/executor.h"
#include "pbdeform/settings.h"

namespace pbdeform {

struct MaterialState {
    constraints::TetArrays tets;
    constraints::TetPlasticArrays tet_plastic;
    // Colour c: volume tets [colour_begin[c], colour_split[c]), Neo-Hookean [colour_split[c], colour_begin[c + 1]).
    std::vector<std::uint32_t> colour_begin{0}, colour_split;
    std::vector<std::uint32_t> colour_order;  // reshuffled every substep (DESIGN.md, sweep order)
    std::size_t colour_order_fixed = SIZE_MAX;  // symmetric sweeps: drawn once for this many colours
    float creep_h = -1;
    int passes = 1;  // shape-matching projections a substep (the iterations): each pulls its share
    int pass = 0;    // this substep's projections so far

    struct BodyTets {
        std::uint32_t first = 0;                  // the body's first particle
        std::vector<Tet> tets;                    // oriented, body-local
        std::vector<constraints::Mat3d> dm0;      // rest edge matrix inverses
        std::vector<double> v0;                   // rest volumes
        std::vector<std::uint16_t> colours;
        std::vector<std::uint32_t> slot;          // body-local tet -> slot in `tets`
        TetMaterial material;
    };
    std::vector<BodyTets> bodies;  // one per World body (empty for bodies without tets)

    constraints::ShapeMatchArrays sm;
    // The coarse level (ShapeMatchingSettings::coarse_size): elastic clusters whose rest shape
    // follows the fine clusters' plastic flow through each particle's plastic rest position.
    constraints::ShapeMatchArrays sm_coarse;
    std::vector<Vec3> plastic_rest;  // per world particle (the rest position until a fine cluster flows)

    // Throws std::invalid_argument (naming the body) for bad tet or shape-matching settings.
    static void validate(const BodySettings& body);
    // After the World placed the body's particles at [first, first + n) with `masses`.
    void add_body(const BodySettings& body, std::uint32_t first, const std::vector<float>& masses, std::size_t world_particles);

    // The World took particles [first, first + count) of body `body` out and moved the later
    // ones down by count (world_particles remain): its tets and clusters go, the rest keep
    // their runtime state.
    void remove_body(std::size_t body, std::uint32_t first, std::uint32_t count, std::size_t world_particles);

    bool empty() const { return tets.size() == 0 && sm.clusters() == 0 && sm_coarse.clusters() == 0; }
    // Draws this substep's colour order (from the seed and the substep counter, or once for
    // symmetric sweeps) and resets the multipliers.
    void begin_substep(std::uint64_t seed, std::uint64_t substep, bool symmetric, bool with_lambda, int iterations);
    // One pass over every tet colour (reversed for the backward half of a symmetric sweep),
    // then shape matching on the forward pass.
    void project(P4* x, TaskExecutor& exec, float h, bool with_lambda, bool backward);
    void after_substep(const P4* x, TaskExecutor& exec, float h);

    // Stability regime of the Neo-Hookean bodies for a substep h: mu h^2 / (rho s^2) with s
    // the shortest rest edge; above ~0.2-0.4 the solve diverges (DESIGN.md, measured). One
    // line per body past 0.2.
    std::vector<std::string> warnings(const std::vector<std::string>& names, const std::vector<float>& body_mass,
                                      float h) const;

private:
    void rebuild_tets();
    void append_clusters(constraints::ShapeMatchArrays& out, const std::vector<std::vector<std::uint32_t>>& clusters,
                         const BodySettings& b, std::uint32_t first, const std::vector<float>& masses, float omega2, bool exact,
                         float damping, const LinkPlasticity& plastic, bool free_flow, std::size_t world_particles);
    void index_members();
    void follow_plastic_flow();

    // Derived from the clusters (index_members), and scratch sized there: step() allocates nothing.
    std::vector<std::uint32_t> fine_begin, fine_slots, coarse_begin, coarse_slots, slot_cluster, coarse_slot_cluster;
    std::vector<std::uint32_t> flowed, moved_list, dirty_list;
    std::vector<std::uint8_t> moved, dirty;
};

}  // namespace pbdeform
