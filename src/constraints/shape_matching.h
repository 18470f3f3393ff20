// Shape matching (Müller, Heidelberger, Teschner, Gross 2005): every cluster finds the rigid
// motion that best fits its rest shape to its particles now, and pulls them toward it, with
// the plastic flow of the rest shape the paper describes. Overlapping clusters are averaged
// per particle (a Jacobi step), so the result does not depend on the cluster order, and each
// cluster weighs a particle by its mass over its cluster count, which makes the average
// conserve linear momentum exactly.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "core/particles.h"
#include "pbdeform/executor.h"
#include "pbdeform/math.h"

namespace pbdeform::constraints {

struct ShapeMatchArrays {
    // Members: cluster c holds [begin[c], begin[c + 1]).
    std::vector<std::uint32_t> begin{0};
    std::vector<std::uint32_t> member;  // particle index
    std::vector<float> weight;          // m_i / (number of clusters holding i)
    std::vector<float> share;           // 1 / (number of clusters holding i)
    std::vector<Vec3> q0, q;            // rest offset from the cluster's rest centre: original, now
    // Per cluster.
    std::vector<Vec3> rest_centre;      // the members' weighted centre at rest
    std::vector<Quat> rot;              // the last fit's rotation (warm start)
    std::vector<Mat3> aqq_inv;          // (sum w q q^T)^-1; zero when the cluster is flat
    std::vector<Mat3> sp;               // plastic strain S_p
    std::vector<float> yield, max_plastic, creep_rate;  // yield +inf: elastic
    std::vector<std::uint8_t> free_flow;  // 1: the rest offsets flow member by member (empty: none)
    // Particles that some cluster holds, once each, with their pull omega^2 (1/s^2; +inf rigid).
    std::vector<std::uint32_t> particle;
    // Per entry of `particle`: its member slots [slot_begin[k], slot_begin[k + 1]) in `slots`, in
    // cluster order (index_shape_matching); each slot's goal (3 doubles) written by its cluster.
    std::vector<std::uint32_t> slot_begin{0}, slots;
    std::vector<double> slot_goal;
    std::vector<std::uint8_t> flowed_flag;  // per cluster, scratch of the plasticity pass
    std::vector<float> omega2;
    std::vector<std::uint8_t> exact;  // 1: pull min(1, omega^2 h^2) (a frequency), 0: implicit
    std::vector<float> damping;       // damping ratio of the pull (exact only; 0: none)
    std::vector<Vec3> offset;         // goal - position after the last substep's first pass (state)
    std::vector<float> damping_z;     // derived: the damping's share a substep of length damping_h
    float damping_h = -1;

    std::size_t clusters() const { return begin.size() - 1; }
};

// omega^2 of a stiffness in [0, 1]: the fraction of the way to the goal one substep of 1/60 s
// goes with an implicit spring of that frequency, s = w2 h^2 / (1 + w2 h^2).
float shape_matching_omega2(float stiffness);

// Recomputes a cluster's rest offsets q = (I + S_p) q0, volume-normalised, and aqq_inv.
void shape_matching_rest(ShapeMatchArrays& s, std::size_t cluster);

// One projection of every cluster, substep length h, one of `passes` in the substep: each pass
// pulls 1 - (1 - f)^(1 / passes) of the way, so the substep pulls f whatever the iterations.
// The first pass of a substep also damps the motion relative to the goal (ShapeMatchArrays::damping).
// Clusters in parallel, then particles in parallel (exec; nullptr: serial): the same result for
// any worker count.
void project_shape_matching(P4* x, ShapeMatchArrays& s, float h, int passes = 1, bool first_pass = true,
                            TaskExecutor* exec = nullptr);

// Rebuilds the particle -> slot index and the scratch after clusters were appended.
void index_shape_matching(ShapeMatchArrays& s, std::size_t world_particles);

// After a substep's projection: plastic flow of the clusters' rest shapes; the clusters that
// flowed are listed in `flowed` (cleared first; reserved by the caller) when it is given.
void shape_matching_plasticity(const P4* x, ShapeMatchArrays& s, float h, std::vector<std::uint32_t>* flowed = nullptr,
                               TaskExecutor* exec = nullptr);

}  // namespace pbdeform::constraints
