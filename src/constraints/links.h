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
    // The lengths between which project_plasticity leaves a link alone (it neither flows nor
    // snaps there), a margin inside the exact tests; derived by prepare_links from the fields
    // above (not saved in snapshots). Why: the scan then reads two floats a link and tests 8
    // links at once, and only the few links outside take the exact formula.
    std::vector<float> calm_lo, calm_hi;

    std::size_t size() const { return a.size(); }
    // Copies link `from` into slot `to` (compaction after links snapped).
    void move(std::size_t from, std::size_t to) {
        a[to] = a[from], b[to] = b[from], rest[to] = rest[from], compliance[to] = compliance[from];
        lambda[to] = lambda[from], inv_denom[to] = inv_denom[from], rest0[to] = rest0[from], yield[to] = yield[from];
        creep_keep[to] = creep_keep[from], max_plastic[to] = max_plastic[from], break_at[to] = break_at[from];
        calm_lo[to] = calm_lo[from], calm_hi[to] = calm_hi[from];
    }
    void resize(std::size_t n) {
        a.resize(n), b.resize(n), rest.resize(n), compliance.resize(n), lambda.resize(n), inv_denom.resize(n);
        rest0.resize(n), yield.resize(n), creep_keep.resize(n), max_plastic.resize(n), break_at.resize(n);
        calm_lo.resize(n), calm_hi.resize(n);
    }
};

// The order to give links [begin, end) of one colour (ends a[k], b[k]) so the kernel's
// contiguous path runs without a mispredicted branch per block: whole blocks of 8 links
// along a row of particles (a = a0 + i, b = b0 + i) first, in their order; then the runs'
// remainders of exactly 7 links whose block of 7 fits (seven_block_fits with [seven_lo,
// seven_hi); an empty range: none), then the rest in their order. order[j] = the index
// (from begin) of the link that goes j-th.
void runs_first(const std::uint32_t* a, const std::uint32_t* b, std::size_t begin, std::size_t end,
                std::vector<std::uint32_t>& order, std::uint32_t seven_lo = 0, std::uint32_t seven_hi = 0);

// Whether 7 links along rows from particles a0 and b0 may be swept as a block of 7 (LinkSpan):
// a0 + 7 and b0 + 7 lie in [lo, hi), a range of particles that no other thread touches while
// the block is swept, and the block's a-ends lie 8 or more apart from its b-ends.
bool seven_block_fits(std::uint32_t a0, std::uint32_t b0, std::uint32_t lo, std::uint32_t hi);

// One colour's links as the layout orders them (runs_first): [begin, sevens) whole blocks of
// 8 along rows; [sevens, sevens_end) blocks of 7 along rows; [sevens_end, end) the rest. The
// kernels take those sections on trust: make spans with link_span, again after the links
// changed. The
// AVX-512 path sweeps a block of 7 as a block of 8 whose eighth link (particles a0 + 7 and
// b0 + 7) changes nothing: it loads and stores those records back unchanged, so the layout
// must keep them in a range no other thread touches (seven_block_fits). Why: a lattice row
// of N - 1 links ends in 7 links when N is a multiple of 8 (28% of cube-16's links, 18% of
// cube-24's), and those went through the gathered path at about twice a row block's cost.
// heads, when given: the first particles (a0, b0) of its run blocks, whole blocks then blocks
// of 7 (run_heads), so the kernels read two indices a block instead of the link arrays' 16
// (cube-N's link stream 25% smaller: the run blocks are 90% of its links).
struct RunHead {
    std::uint32_t a, b;
};
struct LinkSpan {
    std::size_t begin, sevens, sevens_end, end;
    const RunHead* heads = nullptr;
};
// How many run blocks a span has, and their heads into out[0, run_blocks(span)).
inline std::size_t run_blocks(const LinkSpan& s) { return (s.sevens - s.begin) / 8 + (s.sevens_end - s.sevens) / 7; }
void run_heads(const std::uint32_t* a, const std::uint32_t* b, const LinkSpan& span, RunHead* out);

// The span of links [begin, end) of one colour as runs_first laid them out: its whole row
// blocks, then its blocks of 7 that fit [seven_lo, seven_hi) (seven_block_fits), checked
// against the ends, so a layout that changed since (links snapped) gives a valid span.
LinkSpan link_span(const std::uint32_t* a, const std::uint32_t* b, std::size_t begin, std::size_t end,
                   std::uint32_t seven_lo, std::uint32_t seven_hi);

// Fills inv_denom for a substep whose 1 / h^2 is inv_h2, and calm_lo / calm_hi (after the
// links, their compliances, plastic settings or the substep changed).
void prepare_links(const P4* x, LinkArrays& links, float inv_h2);

// After a substep's projection: plastic flow of links [begin, end) from their lengths now.
// Appends the index of every link past its break strain to `broken` (not yet removed), in
// ascending order. Needs calm_lo / calm_hi (prepare_links). Only links whose length leaves
// their calm range go through the formula; the others provably would not change, so the
// result is the same bits as the formula applied to every link.
void project_plasticity(const P4* x, LinkArrays& links, std::size_t begin, std::size_t end,
                        std::vector<std::uint32_t>& broken);
// The same over one colour's span as the layout made it (link_span), its lengths screened
// in float on `frame` (enter_plastic_frame of the same positions, `slack` what it returned):
// the run blocks then read 16-byte records in rows, 8 links at once. Why: the scan over the
// double positions cost 0.8 ns a link, half the elastic step.
void project_plasticity(const P4* x, const F4* frame, float slack, LinkArrays& links, const LinkSpan& span,
                        std::vector<std::uint32_t>& broken);

// The sweep's frame. Links are projected in float on F4 records: `base`, each particle's
// position relative to its body's origin with its inverse mass (read only during the sweep),
// and `delta`, the correction the sweep has added to it (zero before). A link's vector is
// (base_a - base_b) + (delta_a - delta_b); its corrections go into delta. The double
// positions take the deltas once the sweep ends. Why: the kernel then moves 16-byte float
// records with no double <-> float conversions (about 1.3x faster than on P4 records), and
// the corrections, small numbers, still add up with float's relative precision (momentum is
// kept as with double accumulation). The price: a link's length is measured to float
// precision of its body's size (1e-7 of it), not of its own length.
//
// enter_link_frame: base[i] for particles [begin, end), body b's origin being origin[b]
// (body_of[i] = b). leave_link_frame: x[i] += delta[i], then delta[i] = 0.
void enter_link_frame(const P4* x, const std::uint32_t* body_of, const P4* origin, F4* base, std::size_t begin,
                      std::size_t end);
void leave_link_frame(P4* x, F4* delta, std::size_t begin, std::size_t end);

// Where the deltas of n particles start when bases and deltas share one buffer: 2 KB (mod
// 4 KB) after the bases. Two arrays whose size is a multiple of 4 KB (cube-24's 216 KB) start
// at the same offset in a page, and each delta store then falsely aliased the base load
// beside it: 1.1-1.5x slower, depending on where the allocator put them.
inline std::size_t link_frame_delta_at(std::size_t n) { return n + (128 + 256 - n % 256) % 256; }

// Projects links [begin, end) once, Gauss-Seidel, in the link frame. With_lambda keeps the
// multiplier (needed when a substep sweeps more than once); without it lambda is taken as 0,
// exact for one sweep. [begin, end) must lie within one colour (no two links share a
// particle): the vector paths load and store a block of links' particles at once.
void project_links(const F4* base, F4* delta, LinkArrays& links, float inv_h2, std::size_t begin, std::size_t end,
                   bool with_lambda);
// The same over one colour's span (its blocks of 7 included).
void project_links(const F4* base, F4* delta, LinkArrays& links, float inv_h2, const LinkSpan& span, bool with_lambda);

// The kernel's instruction-set paths. All give bit-identical results (the same IEEE
// operations in the same order); the best one the CPU supports is used.
enum class LinkKernel : std::uint8_t { scalar, avx2, avx512 };
LinkKernel best_link_kernel();
// The same with the path capped at `kernel` (for the tests that the paths agree).
void project_links(const F4* base, F4* delta, LinkArrays& links, float inv_h2, std::size_t begin, std::size_t end,
                   bool with_lambda, LinkKernel kernel);
void project_links(const F4* base, F4* delta, LinkArrays& links, float inv_h2, const LinkSpan& span, bool with_lambda,
                   LinkKernel kernel);
void enter_link_frame(const P4* x, const std::uint32_t* body_of, const P4* origin, F4* base, std::size_t begin,
                      std::size_t end, LinkKernel kernel);
void leave_link_frame(P4* x, F4* delta, std::size_t begin, std::size_t end, LinkKernel kernel);
void project_plasticity(const P4* x, const F4* frame, float slack, LinkArrays& links, const LinkSpan& span,
                        std::vector<std::uint32_t>& broken, LinkKernel kernel);
// enter_link_frame of particles [begin, end) into `frame` for project_plasticity, and the
// slack to give it: the most that frame's rounding moves a link's length from the formula's.
float enter_plastic_frame(const P4* x, const std::uint32_t* body_of, const P4* origin, F4* frame, std::size_t begin,
                          std::size_t end, LinkKernel kernel = LinkKernel::avx512);

}  // namespace pbdeform::constraints
