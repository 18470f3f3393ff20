// Distance links (the thesis's mass-spring), XPBD: C = |x_a - x_b| - d.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "core/particles.h"
#include "pbdeform/executor.h"

namespace pbdeform::constraints {

// One array per field, sorted by colour so a colour range is contiguous.
struct LinkArrays {
    std::vector<std::uint32_t> a, b;
    std::vector<float> rest;        // rest length d (m)
    std::vector<float> compliance;  // alpha (m/N)
    std::vector<float> lambda;      // multiplier, reset each substep (used with iterations > 1)
    // 1 / (w_a + w_b + alpha / h^2), or 0 when both ends are pinned: derived from the fields
    // above and the substep by prepare_links (not saved in snapshots). Taken out of the
    // kernel, it saves a division per link and the two inverse-mass additions.
    std::vector<float> inv_denom;
    // Permanent deformation, read only by project_plasticity.
    std::vector<float> rest0;       // original rest length
    std::vector<float> yield;       // elastic strain limit; +inf: elastic
    std::vector<float> creep_keep;  // exp(-creep h) for this substep size; 0: instant flow
    std::vector<float> max_plastic; // bound of |rest / rest0 - 1|
    std::vector<float> break_at;    // strain against rest0 that snaps the link; +inf: never

    std::size_t size() const { return a.size(); }
    // Copies link `from` into slot `to` (compaction after links snapped).
    void move(std::size_t from, std::size_t to) {
        a[to] = a[from], b[to] = b[from], rest[to] = rest[from], compliance[to] = compliance[from];
        lambda[to] = lambda[from], inv_denom[to] = inv_denom[from], rest0[to] = rest0[from], yield[to] = yield[from];
        creep_keep[to] = creep_keep[from], max_plastic[to] = max_plastic[from], break_at[to] = break_at[from];
    }
    void resize(std::size_t n) {
        a.resize(n), b.resize(n), rest.resize(n), compliance.resize(n), lambda.resize(n), inv_denom.resize(n);
        rest0.resize(n), yield.resize(n), creep_keep.resize(n), max_plastic.resize(n), break_at.resize(n);
    }
};

// The order to give links [begin, end) of one colour (ends a[k], b[k]) so the kernel's
// contiguous path runs without a mispredicted branch per block: whole blocks of 8 links
// along a row of particles (a = a0 + i, b = b0 + i) first, in their order, then the rest in
// theirs. order[j] = the index (from begin) of the link that goes j-th.
void runs_first(const std::uint32_t* a, const std::uint32_t* b, std::size_t begin, std::size_t end,
                std::vector<std::uint32_t>& order);

// Fills inv_denom for a substep whose 1 / h^2 is inv_h2 (after the links, their compliances
// or the substep changed).
void prepare_links(const P4* x, LinkArrays& links, float inv_h2);

// After a substep's projection: plastic flow of links [begin, end) from their lengths now.
// Appends the index of every link past its break strain to `broken` (not yet removed).
void project_plasticity(const P4* x, LinkArrays& links, std::size_t begin, std::size_t end,
                        std::vector<std::uint32_t>& broken);

// Projects links [begin, end) once, Gauss-Seidel. With_lambda keeps the multiplier (needed
// when a substep sweeps more than once); without it lambda is taken as 0, exact for one sweep.
// [begin, end) must lie within one colour (no two links share a particle): the vector paths
// load and store a block of links' particles at once.
void project_links(P4* x, LinkArrays& links, float inv_h2, std::size_t begin, std::size_t end, bool with_lambda);

// The kernel's instruction-set paths. All give bit-identical results (the same IEEE
// operations in the same order); the best one the CPU supports is used.
enum class LinkKernel : std::uint8_t { scalar, avx2, avx512 };
LinkKernel best_link_kernel();
// The same with the path capped at `kernel` (for the test that the paths agree).
void project_links(P4* x, LinkArrays& links, float inv_h2, std::size_t begin, std::size_t end, bool with_lambda,
                   LinkKernel kernel);

}  // namespace pbdeform::constraints
