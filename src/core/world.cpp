#include "pbdeform/world.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <string>

#include "collision/colliders.h"
#include "collision/contacts.h"
#include "collision/particle_pairs.h"
#include "collision/rigid.h"
#include "constraints/links.h"
#include "constraints/pins.h"
#include "core/integrate.h"
#include "core/particles.h"
#include "core/schedule.h"
#include "core/world_state.h"
#include "pbdeform/cage.h"

namespace pbdeform {

namespace {

// splitmix64: a tiny, well-mixed generator; the colour order depends on nothing else.
std::uint64_t splitmix64(std::uint64_t& s) {
    std::uint64_t z = (s += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
}

[[noreturn]] void fail(const std::string& what) { throw std::invalid_argument(what); }

// The rigid-contact scratch at its largest, so step() never grows it (no
// allocation in step): a particle-rigid record per particle and rigid body, up to 8 corner
// records per rigid body and fixed collider, every particle a candidate.
void reserve_rigid_scratch(World::State& s) {
    s.rigid_scratch.candidates.reserve(s.x.size());
    s.rigid_scratch.staged.resize(s.x.size());
    s.rigid_scratch.staged_count.resize(collision::ContactBuffer::kMaxPieces, 0);
    if (s.rigid_scratch.slot.size() < s.x.size()) s.rigid_scratch.slot.resize(s.x.size(), -1);
    s.rigid_contacts.reserve(s.rigids.size() * (s.x.size() + 8 * s.fixed.size()));
    s.rigid_pair_contacts.reserve(32 * s.rigids.size());
}

}  // namespace

bool World::State::bodies_within_reach(float margin) {
    // Sized by add_bodies: no-ops here (body_near: on the first step after bodies were added).
    body_bounds.resize(2 * bodies.size());
    body_sweep.resize(bodies.size());
    body_near.assign(bodies.size(), 0);
    const auto all_near = [&] {
        std::fill(body_near.begin(), body_near.end(), std::uint8_t(1));
        return true;
    };
    std::size_t colliding = 0;
    for (std::size_t b = 0; b < bodies.size(); ++b) {
        const BodyRec& r = bodies[b];
        if (r.count == 0 || !body_collide[b]) continue;
        if (body_self_collide[b]) return all_near();
        Vec3 lo = xyz(x[r.first]), hi = lo;
        float reach = 0;
        for (std::uint32_t i = r.first; i < r.first + r.count; ++i) {
            const Vec3 p = xyz(x[i]);
            lo = vmin(lo, p), hi = vmax(hi, p), reach = std::max(reach, radius[i]);
        }
        if (!is_finite(lo) || !is_finite(hi)) return all_near();  // let find() meet what is wrong
        // Half the margin each side: two bodies are within reach when a pair could be.
        const float grow = reach + 0.5f * margin + 1e-4f;
        body_bounds[2 * b] = lo - Vec3{grow, grow, grow};
        body_bounds[2 * b + 1] = hi + Vec3{grow, grow, grow};
        body_sweep[colliding++] = std::uint32_t(b);
    }
    // Sweep and prune along x: each box against those starting before it ends. Every body
    // within reach of another is marked: find() hashes only their particles.
    const auto sweep = std::span<std::uint32_t>(body_sweep.data(), colliding);
    std::sort(sweep.begin(), sweep.end(), [&](std::uint32_t a, std::uint32_t b) { return body_bounds[2 * a].x < body_bounds[2 * b].x; });
    bool any = false;
    for (std::size_t k = 0; k < sweep.size(); ++k) {
        const Vec3 &alo = body_bounds[2 * sweep[k]], &ahi = body_bounds[2 * sweep[k] + 1];
        for (std::size_t o = k + 1; o < sweep.size() && body_bounds[2 * sweep[o]].x <= ahi.x; ++o) {
            const Vec3 &blo = body_bounds[2 * sweep[o]], &bhi = body_bounds[2 * sweep[o] + 1];
            if (alo.y <= bhi.y && blo.y <= ahi.y && alo.z <= bhi.z && blo.z <= ahi.z)
                body_near[sweep[k]] = body_near[sweep[o]] = 1, any = true;
        }
    }
    return any;
}

void World::State::rebuild_adjacency() {
    const std::size_t n = x.size();
    std::vector<std::uint32_t> degree(n + 1, 0);
    for (const auto& b : bodies)
        for (const Link& l : b.settings.cage.links) ++degree[b.first + l[0] + 1], ++degree[b.first + l[1] + 1];
    adj_begin.assign(n + 1, 0);
    for (std::size_t i = 0; i < n; ++i) adj_begin[i + 1] = adj_begin[i] + degree[i + 1];
    adj.assign(adj_begin.back(), 0);
    std::vector<std::uint32_t> fill(adj_begin.begin(), adj_begin.end() - 1);
    for (const auto& b : bodies)
        for (const Link& l : b.settings.cage.links) {
            const std::uint32_t u = b.first + l[0], w = b.first + l[1];
            adj[fill[u]++] = w;
            adj[fill[w]++] = u;
        }
    for (std::size_t i = 0; i < n; ++i) std::sort(adj.begin() + adj_begin[i], adj.begin() + adj_begin[i + 1]);
    std::size_t colliding = 0;
    bool self = false;
    for (std::size_t bi = 0; bi < bodies.size(); ++bi) colliding += body_collide[bi], self = self || body_self_collide[bi];
    any_pairs = self || colliding > 1;
}

// Domains: the particles are cut into `link_domains` contiguous index ranges and
// a link whose ends lie in one range belongs to that domain; the links joining two ranges
// are the cross links. Domains share no particle, so each sweeps all its colours with no
// hand-over between colours, and the sweep order (domains, then cross links, each colour
// by colour in the substep's order) is the same on any number of workers. Cage lattices
// number their points x fastest, so a range is a slab of grid layers and only the layers
// at a cut have cross links. Chosen from the layout alone (never from the worker count):
// the most domains, up to kMaxDomains, whose cross links stay under kMaxCrossShare of all
// links with at least kMinDomainLinks per domain. Cross links cost what other links cost;
// what grows with them is the cross stage, a hand-over more. So where halving the domains
// would leave each more positions than kLargeDomainBytes (an L2's worth, with the links
// streaming past), the share may go to kMaxCrossShareLarge: cube-48 takes 8 domains (10.3%
// cross links) and ran 1-12% faster on 2 threads in 6 alternating runs out of 6.
namespace {
constexpr std::uint32_t kMaxDomains = 8, kMinDomainLinks = 8192;
constexpr double kMaxCrossShare = 0.10, kMaxCrossShareLarge = 0.15;
constexpr std::size_t kLargeDomainBytes = 512 * 1024;
// The middle cut is split in two when it has this many links or more, at most 1 in
// kMaxCornerShare of them joining the halves. Measured on 2 threads, the two worlds' frames
// alternated in one process: cube-24 (4900 links in the cut) -2.5%, cube-48 (20000) -2%,
// cube-16 (2900) +5%: halves of 55 links a colour cost more than they save.
constexpr std::size_t kMinSplitLinks = 4096, kMaxCornerShare = 8;
static_assert(kMaxDomains <= core::kMaxTickets && collision::ContactBuffer::kMaxPieces <= core::kMaxTickets);
// The domain of particle p when n particles are cut into d ranges at n j / d.
std::uint32_t domain_of(std::uint32_t p, std::size_t n, std::uint32_t d) {
    return std::uint32_t(((std::uint64_t(p) + 1) * d + n - 1) / n - 1);
}
}  // namespace

// Lays every body's links out by group (domain, then cross links), then colour. Bodies
// never share particles, so colour c of one body and colour c of another can run in the
// same parallel batch.
void World::State::rebuild_links() {
    struct Rec {
        std::uint32_t segment;  // group * colours + colour
        std::uint32_t body, local;
    };
    std::vector<Rec> recs;
    std::size_t total = 0;
    for (auto& b : bodies) total += b.link_colours.size();
    recs.reserve(total);
    std::uint32_t colours = 0;
    std::vector<std::uint32_t> ends_a, ends_b, order;
    ends_a.reserve(total), ends_b.reserve(total);
    for (std::uint32_t bi = 0; bi < bodies.size(); ++bi)
        for (std::uint32_t k = 0; k < bodies[bi].link_colours.size(); ++k) {
            if (bodies[bi].link_broken[k]) continue;
            const Link& l = bodies[bi].settings.cage.links[k];
            recs.push_back({bodies[bi].link_colours[k], bi, k});
            ends_a.push_back(bodies[bi].first + l[0]), ends_b.push_back(bodies[bi].first + l[1]);
            colours = std::max<std::uint32_t>(colours, bodies[bi].link_colours[k] + 1u);
        }

    const std::size_t n = x.size(), m = recs.size();
    // Each particle's domain among kMaxDomains once: the cuts of d domains are every
    // (kMaxDomains / d)-th of those, so its domain among d is a shift of it (no division).
    std::vector<std::uint8_t> finest(n);
    for (std::uint32_t p = 0; p < n; ++p) finest[p] = std::uint8_t(domain_of(p, n, kMaxDomains));
    const auto domain = [&](std::uint32_t p, std::uint32_t d) { return std::uint32_t(finest[p]) / (kMaxDomains / d); };
    link_domains = 1, cross_tickets = 1;
    for (std::uint32_t d = kMaxDomains; d >= 2; d /= 2) {
        if (m < std::size_t(d) * kMinDomainLinks) continue;
        std::size_t cross = 0;
        for (std::size_t k = 0; k < m; ++k) cross += domain(ends_a[k], d) != domain(ends_b[k], d);
        const bool large = n / (d / 2) * sizeof(P4) > kLargeDomainBytes;
        if (double(cross) <= (large ? kMaxCrossShareLarge : kMaxCrossShare) * double(m)) {
            link_domains = std::uint16_t(d);
            break;
        }
    }
    const std::uint32_t domains = link_domains;
    domain_begin.resize(domains + 1);
    for (std::uint32_t g = 0; g <= domains; ++g) domain_begin[g] = std::uint32_t(core::piece_begin(n, g, domains));
    std::vector<std::uint32_t> group(m, 0);
    if (domains > 1) {
        // Cross links by the cut they span. The cuts run in parallel when no particle is on
        // links of two cuts (every cut joins neighbouring domains, each domain thicker than
        // the links' reach); else all cross links go in one group, swept by one worker.
        std::vector<std::uint32_t> cut_of(n, UINT32_MAX);
        bool independent = true;
        for (std::size_t k = 0; k < m; ++k) {
            const std::uint32_t da = domain(ends_a[k], domains), db = domain(ends_b[k], domains);
            if (da == db) {
                group[k] = da;
                continue;
            }
            const std::uint32_t cut = std::min(da, db);
            group[k] = domains + cut;
            independent = independent && std::max(da, db) == cut + 1;
            for (std::uint32_t p : {ends_a[k], ends_b[k]}) {
                independent = independent && (cut_of[p] == UINT32_MAX || cut_of[p] == cut);
                cut_of[p] = cut;
            }
        }
        if (independent) {
            cross_tickets = std::uint16_t(domains - 1);
            // Domains come in powers of two, so the cuts are odd in number and one worker of
            // two would sweep one cut more than the other (cube-24 on 2 threads: 2 cuts of 7 us
            // against 1). So the middle cut is cut again, across: a particle on one of its
            // sides is in the first half when it lies in the first half of the index range
            // that side's cut particles span (a lattice layer: half its rows). Links with both
            // ends in one half join that half; the few joining the halves, the corner, are
            // swept alone after the cuts. Not when the numbering leaves the corner large, nor
            // for a small cut.
            const std::uint32_t middle = (domains - 1) / 2, g_middle = domains + middle;
            std::uint32_t lo[2] = {UINT32_MAX, UINT32_MAX}, hi[2] = {0, 0};
            std::size_t in_middle = 0;
            for (std::size_t k = 0; k < m; ++k) {
                if (group[k] != g_middle) continue;
                ++in_middle;
                for (std::uint32_t p : {ends_a[k], ends_b[k]}) {
                    const int side = domain(p, domains) != middle;
                    lo[side] = std::min(lo[side], p), hi[side] = std::max(hi[side], p);
                }
            }
            const auto second_half = [&](std::uint32_t p) {
                const int side = domain(p, domains) != middle;
                return 2 * std::uint64_t(p - lo[side]) >= std::uint64_t(hi[side] - lo[side]) + 1;
            };
            std::size_t corner = 0;
            for (std::size_t k = 0; k < m; ++k)
                corner += group[k] == g_middle && second_half(ends_a[k]) != second_half(ends_b[k]);
            if (in_middle >= kMinSplitLinks && corner * kMaxCornerShare <= in_middle) {
                cross_tickets = std::uint16_t(domains);
                for (std::size_t k = 0; k < m; ++k) {
                    if (group[k] != g_middle) continue;
                    const bool a2 = second_half(ends_a[k]), b2 = second_half(ends_b[k]);
                    group[k] = a2 != b2 ? 2 * domains : a2 ? 2 * domains - 1 : g_middle;
                }
            }
        } else {
            for (std::size_t k = 0; k < m; ++k) group[k] = std::min(group[k], domains);
        }
    }
    for (std::size_t k = 0; k < m; ++k) recs[k].segment += group[k] * colours;
    {
        // By segment, keeping the order within one (a counting sort: segments are few).
        std::vector<std::uint32_t> at(link_groups() * colours + 1, 0);
        for (const Rec& r : recs) ++at[r.segment + 1];
        for (std::size_t c = 1; c < at.size(); ++c) at[c] += at[c - 1];
        std::vector<Rec> sorted(m);
        std::vector<std::uint32_t> sa(m), sb(m);
        for (std::size_t k = 0; k < m; ++k) {
            const std::uint32_t j = at[recs[k].segment]++;
            sorted[j] = recs[k], sa[j] = ends_a[k], sb[j] = ends_b[k];
        }
        recs = std::move(sorted), ends_a = std::move(sa), ends_b = std::move(sb);
    }
    // Within a segment: whole blocks of 8 links along a row of particles first (the kernel's
    // contiguous path), then blocks of 7 (in a domain, whose ticket alone touches its
    // particles), the rest after them (constraints::runs_first).
    {
        std::vector<Rec> by_segment = recs;
        for (std::size_t cb = 0; cb < m;) {
            std::size_t ce = cb;
            while (ce < m && recs[ce].segment == recs[cb].segment) ++ce;
            const auto [lo, hi] = seven_range(recs[cb].segment / colours);
            constraints::runs_first(ends_a.data(), ends_b.data(), cb, ce, order, lo, hi);
            for (std::size_t k = cb; k < ce; ++k) recs[k] = by_segment[cb + order[k - cb]];
            cb = ce;
        }
    }

    // Refilled in place (its pages are already the process's); the plastic rest lengths taken
    // on so far are read from a copy.
    const std::vector<float> old_rest = links.rest;
    links.resize(m);
    std::fill(links.lambda.begin(), links.lambda.end(), 0.0f);
    std::fill(links.inv_denom.begin(), links.inv_denom.end(), 0.0f);
    std::fill(links.creep_keep.begin(), links.creep_keep.end(), 0.0f);
    creep_rate.assign(m, 0.0f);
    creep_h = -1;
    segment_begin.assign(link_groups() * colours + 1, 0);
    for (std::size_t k = 0; k < m; ++k) {
        BodyRec& b = bodies[recs[k].body];
        const Link& l = b.settings.cage.links[recs[k].local];
        links.a[k] = b.first + l[0];
        links.b[k] = b.first + l[1];
        std::uint32_t old_slot = recs[k].local < b.link_slot.size() ? b.link_slot[recs[k].local] : UINT32_MAX;
        if (old_slot != UINT32_MAX) {
            links.rest[k] = old_rest[old_slot];
        } else {
            links.rest[k] = length(b.settings.cage.positions[l[0]] - b.settings.cage.positions[l[1]]);
        }
        links.compliance[k] = b.settings.link_compliance;
        const float inf = std::numeric_limits<float>::infinity();
        links.rest0[k] = length(b.settings.cage.positions[l[0]] - b.settings.cage.positions[l[1]]);
        const LinkPlasticity& pl = b.settings.plastic;
        links.yield[k] = pl.enabled ? pl.yield : inf;
        links.max_plastic[k] = pl.enabled ? pl.max : 0.0f;
        links.break_at[k] = b.settings.break_strain > 0 ? b.settings.break_strain : inf;
        creep_rate[k] = pl.enabled ? pl.creep : 0.0f;
        segment_begin[recs[k].segment + 1] = std::uint32_t(k + 1);
    }
    // Segments no link uses leave gaps: carry the running end forward.
    for (std::size_t c = 1; c < segment_begin.size(); ++c) segment_begin[c] = std::max(segment_begin[c], segment_begin[c - 1]);
    // Slot maps after the fill, so the loop above could read the previous layout.
    for (auto& b : bodies) b.link_slot.assign(b.link_colours.size(), UINT32_MAX);
    for (std::size_t k = 0; k < m; ++k) bodies[recs[k].body].link_slot[recs[k].local] = std::uint32_t(k);
    rebuild_slot_local();
    reserve_events();
    colour_order.resize(colours);
    colour_order_seeded = UINT64_MAX;
    if (links_prepared_h > 0) prepare_links(links_prepared_h);
    find_segment_tails();
}

std::pair<std::uint32_t, std::uint32_t> World::State::seven_range(std::size_t group) const {
    // Domain g's particles are [domain_begin[g], domain_begin[g + 1]); cross links and undivided colours
    // are swept by several threads at once: no blocks of 7 there.
    if (link_domains == 1 || group >= link_domains) return {0, 0};
    return {domain_begin[group], domain_begin[group + 1]};
}

void World::State::find_segment_tails() {
    const std::size_t segments = segment_begin.size() - 1;
    segment_tail.resize(segments);
    segment_sevens.resize(segments);
    segment_heads.resize(segments);
    // Every run block holds 7 links or more: with this capacity, re-deriving the heads after
    // links snapped (inside a step) never allocates.
    if (run_heads.capacity() < links.size() / 7 + 1) run_heads.reserve(links.size() / 7 + 1);
    run_heads.clear();
    const std::size_t colours = segments / link_groups();
    for (std::size_t g = 0; g < segments; ++g) {
        const auto [lo, hi] = seven_range(colours > 0 ? g / colours : 0);
        const constraints::LinkSpan span =
            constraints::link_span(links.a.data(), links.b.data(), segment_begin[g], segment_begin[g + 1], lo, hi);
        segment_tail[g] = std::uint32_t(span.sevens), segment_sevens[g] = std::uint32_t(span.sevens_end);
        segment_heads[g] = std::uint32_t(run_heads.size());
        run_heads.resize(run_heads.size() + constraints::run_blocks(span));
        constraints::run_heads(links.a.data(), links.b.data(), span, run_heads.data() + segment_heads[g]);
    }
}

void World::State::remove_links(double when) {
    // broken_scratch holds the snapped slots in ascending order (project_plasticity's scan).
    for (std::uint32_t slot : broken_scratch) {
        const std::uint32_t bi = body_of[links.a[slot]], local = slot_local[slot];
        BodyRec& b = bodies[bi];
        b.link_broken[local] = 1;
        b.link_slot[local] = UINT32_MAX;
        ++b.broken_count;
        events.push_back({when, {bi, b.generation}, local, LinkEvent::Kind::broke});  // reserved: see reserve_events
    }
    // Close the gaps in place, keeping the order: the layout is the one rebuild_links would
    // make without the snapped links, and nothing is allocated. Segments keep their number
    // (an emptied one is an empty range).
    std::size_t keep = 0, dead = 0;
    for (std::size_t k = 0; k < links.size(); ++k) {
        if (dead < broken_scratch.size() && broken_scratch[dead] == k) {
            ++dead;
            continue;
        }
        if (keep != k) {
            links.move(k, keep);
            creep_rate[keep] = creep_rate[k];
            slot_local[keep] = slot_local[k];
            bodies[body_of[links.a[keep]]].link_slot[slot_local[keep]] = std::uint32_t(keep);
        }
        ++keep;
    }
    dead = 0;
    for (std::uint32_t& begin : segment_begin) {
        while (dead < broken_scratch.size() && broken_scratch[dead] < begin) ++dead;
        begin -= std::uint32_t(dead);
    }
    links.resize(keep);  // shrinking: no allocation
    creep_rate.resize(keep);
    slot_local.resize(keep);
    find_segment_tails();
}

void World::State::rebuild_slot_local() {
    slot_local.assign(links.size(), 0);
    for (const BodyRec& b : bodies)
        for (std::size_t k = 0; k < b.link_slot.size(); ++k)
            if (b.link_slot[k] != UINT32_MAX) slot_local[b.link_slot[k]] = std::uint32_t(k);
}

void World::State::reserve_events() {
    // Each link snaps once: a step never records more events than there are breakable links.
    std::size_t breakable = 0;
    for (const BodyRec& b : bodies)
        if (b.settings.break_strain > 0) breakable += b.link_slot.size();
    events.reserve(breakable);
    broken_scratch.reserve(breakable);
}

void World::State::prepare_links(float h) {
    const float inv_h = 1.0f / h;
    constraints::prepare_links(x.data(), links, inv_h * inv_h);
    links_prepared_h = h;
}

namespace {

// The stages of a substep (see core/schedule.h), in the order they run.
enum Op : std::uint8_t {
    kPredict,        // parallel over particles: position Verlet prediction
    kBeginSubstep,   // serial: rigid bodies' prediction, colour order, contact bookkeeping
    kEnterLinks,     // parallel over particles: the link frame's positions (constraints/links.h)
    kColour,         // parallel over one colour's links; arg: position in the sweep | kReverse
    kDomains,        // one ticket per link domain, each through all colours; arg: kReverse or 0
    kCross,          // the cross links, one ticket per cut (or one); arg: kReverse or 0
    kCorner,         // serial: the split middle cut's corner (State::corner_group); arg: kReverse or 0
    kLeaveLinks,     // parallel over particles: the link sweep's corrections into the positions
    kMaterials,      // external: tets and shape matching; arg: 1 for the backward half
    kPairs,          // serial: particle-particle contacts
    kContacts,       // parallel over particles: fixed colliders; arg: iteration
    kRigidScan,      // parallel over particles: candidates of rigid body arg
    kRigidSolve,     // serial: particles against rigid body arg (| kFirstIteration), it against fixed colliders
    kAfterIteration, // serial: merge new contacts, attachments, pins; arg: iteration
    kPlasticity,     // serial: plastic flow and breaking
    kMaterialsAfter, // external: plastic tets, shape-matching rotations
    kContactVelocities,  // serial: contact particles' velocities, then the restitution passes
    kVelocities,         // parallel over particles: the others' velocities from positions, damping
    kVelocitiesPredict,  // kVelocities, then the next substep's kPredict, in one pass
};
enum Phase : std::uint8_t { kIntegrate, kConstraints, kCollision };
constexpr std::uint32_t kReverse = 1u << 31, kFirstIteration = 1u << 30;
// kContacts: take the link sweep's corrections first (its kLeaveLinks, in the same pieces).
constexpr std::uint32_t kLeaveLinksFirst = 1u << 29;
// kDomains: each ticket first takes its domain's particles through the previous substep's
// velocities and this one's prediction (kWithVelocities), or the prediction alone
// (kWithPredict), instead of a stage of their own: a domain is an index range of particles,
// so the ticket that sweeps it finds its positions in cache, and a hand-over is saved.
constexpr std::uint32_t kWithVelocities = 1u << 27, kWithPredict = 1u << 26;
// kContactVelocities: then the next substep's kBeginSubstep (serial both).
constexpr std::uint32_t kBeginNext = 1u << 25;
// kContacts: then rigid body 0's candidate scan (its kRigidScan, in the same pieces).
constexpr std::uint32_t kScanFirstRigid = 1u << 28;


}  // namespace

void World::State::build_schedule(int workers) {
    const std::size_t n = x.size(), colours = colour_order.size();
    // Pieces: one per worker, and none below the size where a hand-over costs more than the
    // piece (measured on cube-N, 2 workers: cube-10's 400 links a colour ran 0.85x, cube-16's
    // 1800 1.0x, cube-24's 6300 1.25x; cube-16's 4096 particles in 2 pieces 1.2x faster than
    // in one). Links in domains (rebuild_links) are cut by domain instead.
    const auto cap = [](int w) { return std::uint16_t(std::clamp(w, 1, int(collision::ContactBuffer::kMaxPieces))); };
    const std::uint16_t particle_pieces = n >= 2048 * std::size_t(workers) ? cap(workers) : 1;
    const std::uint16_t colour_pieces = links.size() >= colours * 1024 * std::size_t(workers) ? cap(workers) : 1;
    contact_pieces = particle_pieces;
    const std::uint16_t scan_pieces = rigids.size() <= 4 ? particle_pieces : 1;
    rigid_scan_pieces = scan_pieces;
    const bool symmetric = settings.sweep == Sweep::symmetric;
    const std::size_t per_iteration = (colours + 2) * (symmetric ? 2 : 1) + 5 + 2 * rigids.size();
    const std::size_t needed = std::size_t(settings.substeps) * (std::size_t(settings.iterations) * per_iteration + 6);
    if (schedule.capacity() < needed) schedule.reserve(needed);  // only when the world changed
    schedule.clear();
    const auto add = [&](Op op, Phase phase, std::uint16_t tickets, int sub, std::uint32_t arg = 0, bool external = false) {
        schedule.push_back({op, phase, tickets, arg, std::uint32_t(sub), external});
    };
    // With link domains, the domain tickets of a substep's first sweep run the particle
    // pass before it (kWithVelocities).
    const bool in_domains = link_domains > 1 && links.size() > 0;
    for (int sub = 0; sub < settings.substeps; ++sub) {
        // The first substep predicts alone; the others' prediction ran in the pass that
        // took the previous substep's velocities (one pass over the particles, not two).
        // With link domains both passes run in the domain tickets, and a substep after the
        // first opens in the last one's contact-velocity stage.
        if (sub == 0 && !in_domains) add(kPredict, kIntegrate, particle_pieces, sub);
        if (sub == 0 || !in_domains) add(kBeginSubstep, kIntegrate, 1, sub);
        for (int it = 0; it < settings.iterations; ++it) {
            // Tets and shape matching after the links; a symmetric sweep mirrors the whole pass.
            const auto sweep_links = [&](std::uint32_t direction) {
                if (links.size() == 0) return;
                // The substep's first sweep finds the frame's positions made by the prediction.
                if (it > 0 || direction != 0) add(kEnterLinks, kConstraints, particle_pieces, sub);
                if (link_domains == 1) {
                    for (std::size_t c = 0; c < colours; ++c) add(kColour, kConstraints, colour_pieces, sub, std::uint32_t(c) | direction);
                } else if (direction == 0) {
                    const std::uint32_t first = it > 0 ? 0 : sub == 0 ? kWithPredict : kWithVelocities;
                    add(kDomains, kConstraints, link_domains, sub, direction | first);
                    add(kCross, kConstraints, cross_tickets, sub, direction);
                    if (middle_cut_split()) add(kCorner, kConstraints, 1, sub, direction);
                } else {
                    if (middle_cut_split()) add(kCorner, kConstraints, 1, sub, direction);
                    add(kCross, kConstraints, cross_tickets, sub, direction);
                    add(kDomains, kConstraints, link_domains, sub, direction);
                }
                add(kLeaveLinks, kConstraints, particle_pieces, sub);
            };
            sweep_links(0);
            if (!materials.empty()) add(kMaterials, kConstraints, 1, sub, 0, true);
            if (symmetric) {
                if (!materials.empty()) add(kMaterials, kConstraints, 1, sub, 1, true);
                sweep_links(kReverse);
            }
            if (any_pairs) add(kPairs, kCollision, 1, sub);
            if (!fixed.empty()) {
                std::uint32_t arg = std::uint32_t(it);
                if (!schedule.empty() && schedule.back().op == kLeaveLinks) schedule.pop_back(), arg |= kLeaveLinksFirst;
                add(kContacts, kCollision, particle_pieces, sub, arg);
            }
            // Each rigid body's candidates scanned in parallel right before its (serial,
            // two-way) solve; with many bodies the hand-overs would cost more than the scans.
            for (std::size_t r = 0; r < rigids.size(); ++r) {
                // The first body's scan runs in the contact pass's pieces (the same ones)
                // right after it, in one stage: the positions are in cache and no hand-over.
                if (r == 0 && scan_pieces > 1 && schedule.back().op == kContacts && schedule.back().tickets == scan_pieces) {
                    schedule.back().arg |= kScanFirstRigid;
                } else if (scan_pieces > 1) {
                    add(kRigidScan, kCollision, scan_pieces, sub, std::uint32_t(r));
                }
                add(kRigidSolve, kCollision, 1, sub, std::uint32_t(r) | (it == 0 ? kFirstIteration : 0));
            }
            add(kAfterIteration, kCollision, 1, sub, std::uint32_t(it));
        }
        if (any_plasticity) add(kPlasticity, kConstraints, 1, sub);
        if (!materials.empty()) add(kMaterialsAfter, kConstraints, 1, sub, 0, true);
        const bool last = sub + 1 == settings.substeps;
        add(kContactVelocities, kIntegrate, 1, sub, in_domains && !last ? kBeginNext : 0);
        if (last || !in_domains) add(last ? kVelocities : kVelocitiesPredict, kIntegrate, particle_pieces, sub);
    }
}

void World::State::velocities_from_positions(std::size_t begin, std::size_t end) {
    core::velocities(x.data(), x_prev.data(), v.data(), velocity_final.data(), body_of.data(), body_velocity_factor.data(),
                     begin, end);
}

void World::State::predict(std::size_t begin, std::size_t end) {
    core::predict(x.data(), x_prev.data(), v.data(), settings.gravity * step_h, double(step_h), begin, end);
}

void World::State::size_link_frame() {
    // Sized only when particles or bodies were added or removed; the deltas start zero.
    const std::size_t n = x.size();
    const std::size_t at = constraints::link_frame_delta_at(n);
    if (link_delta_at != at || link_frame.size() != at + n) {
        link_delta_at = at;
        link_frame.assign(at + n, F4{});
    }
    body_origin.resize(bodies.size());
}

void World::State::set_link_origins() {
    // A middle particle of each body (a lattice's centre), so positions relative to it stay
    // small. Any point near the body would do; this one is the same for any thread count.
    for (std::size_t b = 0; b < bodies.size(); ++b)
        if (bodies[b].count > 0) body_origin[b] = x[bodies[b].first + bodies[b].count / 2];
}

void World::State::particle_pass(std::size_t begin, std::size_t end, bool velocities, bool predict_next) {
    if (velocities && predict_next && links.size() > 0) {
        const core::AdvanceArgs args{x.data(), x_prev.data(), v.data(), velocity_final.data(), body_of.data(),
                                     body_velocity_factor.data(), settings.gravity * step_h, double(step_h),
                                     body_origin.data(), link_base()};
        return core::advance(args, begin, end);
    }
    // In blocks that stay in L1 between the loops.
    for (std::size_t b = begin; b < end; b += 256) {
        const std::size_t e = std::min(b + 256, end);
        if (velocities) velocities_from_positions(b, e);
        if (!predict_next) continue;
        predict(b, e);
        if (links.size() > 0) constraints::enter_link_frame(x.data(), body_of.data(), body_origin.data(), link_base(), b, e);
    }
}

void World::State::scan_rigid(std::size_t r, std::size_t piece, std::size_t begin, std::size_t end) {
    rigid_scratch.staged_count[piece] =
        collision::rigid_candidates(x.data(), radius.data(), rigids[r], begin, end, rigid_scratch.staged.data() + begin);
}

void World::State::sweep_group(std::size_t g, bool backwards, float inv_h2, bool with_lambda) {
    const std::size_t colours = colour_order.size();
    const std::uint32_t* seg = segment_begin.data() + g * colours;
    for (std::size_t i = 0; i < colours; ++i) {
        const std::uint32_t c = colour_order[backwards ? colours - 1 - i : i];
        // One call: the whole blocks come first, so the kernel's blocks are the same.
        const std::size_t si = g * colours + c;
        constraints::project_links(link_base(), link_delta(), links, inv_h2,
                                   {seg[c], segment_tail[si], segment_sevens[si], seg[c + 1], run_heads.data() + segment_heads[si]},
                                   with_lambda);
    }
}

void World::State::begin_substep(std::uint32_t substep) {
    const float h = step_h;
    const std::size_t n = x.size();
    const double t_start = time + double(h) * substep;
    const bool symmetric = settings.sweep == Sweep::symmetric;
    const bool with_lambda = settings.iterations > 1;
    for (auto& b : rigids) {
        if (!b.active && t_start + 0.5 * double(h) >= double(b.spawn_time)) b.active = true;
        collision::predict(b, settings.gravity, h);
        // A fast body could cross a thin fixed collider within the substep: stop it where
        // its swept core first touches one (a box sweeps its inscribed sphere).
        const Vec3 from{float(b.ppx), float(b.ppy), float(b.ppz)}, to = b.position();
        const float core = b.shape.type == collision::ShapeType::box
                               ? std::min({b.shape.half_extents.x, b.shape.half_extents.y, b.shape.half_extents.z})
                               : b.shape.radius;
        if (b.active && b.motion == Motion::dynamic && length2(to - from) > 0.25f * core * core) {
            float first = 2;
            for (const auto& c : fixed) first = std::min(first, collision::sweep_fixed(c, from, to, core));
            if (first <= 1) {
                b.px = b.ppx + double(to.x - from.x) * first, b.py = b.ppy + double(to.y - from.y) * first,
                b.pz = b.ppz + double(to.z - from.z) * first;
                collision::refresh_shape(b);
            }
        }
    }
    // The colour sequence is reshuffled every substep from the seed and the substep
    // counter: a fixed structured order was measured to amplify rounding noise. Symmetric
    // sweeps keep one order, drawn once from the seed.
    if (!symmetric || colour_order_seeded != substep_counter_seed_key()) {
        std::iota(colour_order.begin(), colour_order.end(), 0u);
        std::uint64_t rng = settings.seed ^ (symmetric ? 0 : substep_counter * 0xd1b54a32d192ed03ull);
        for (std::size_t i = colour_order.size(); i > 1; --i)
            std::swap(colour_order[i - 1], colour_order[splitmix64(rng) % i]);
        colour_order_seeded = substep_counter_seed_key();
    }
    if (with_lambda) std::fill(links.lambda.begin(), links.lambda.end(), 0.0f);
    if (!materials.empty()) materials.begin_substep(settings.seed, substep_counter, symmetric, with_lambda, settings.iterations);
    contacts.begin_substep(n);
    rigid_contacts.clear();
}

void World::State::run_stage(const core::Stage& stage, std::size_t piece, std::size_t pieces) {
    const float h = step_h;
    const std::size_t n = x.size();
    const std::size_t pb = core::piece_begin(n, piece, pieces), pe = core::piece_begin(n, piece + 1, pieces);
    const double t_start = time + double(h) * stage.substep;
    const bool with_lambda = settings.iterations > 1;
    const float inv_h = 1.0f / h, inv_h2 = inv_h * inv_h;
    const collision::ParticleMaterial mat{radius.data(), body_of.data(), body_friction.data(), body_restitution.data()};
    switch (Op(stage.op)) {
    case kPredict:
        particle_pass(pb, pe, false, true);
        break;
    case kBeginSubstep:
        begin_substep(stage.substep);
        break;
    case kEnterLinks:
        constraints::enter_link_frame(x.data(), body_of.data(), body_origin.data(), link_base(), pb, pe);
        break;
    case kLeaveLinks:
        constraints::leave_link_frame(x.data(), link_delta(), pb, pe);
        break;
    case kColour: {
        const std::size_t colours = colour_order.size(), i = stage.arg & ~kReverse;
        if (i >= colours) break;  // a colour emptied by breaking links
        const std::uint32_t c = colour_order[(stage.arg & kReverse) ? colours - 1 - i : i];
        // The colour's whole row blocks, then the rest (rebuild_links), each in a-order: a
        // piece takes its share of both, so each worker keeps to its own particles from one
        // colour to the next instead of pulling the other's cache lines over. Cuts on
        // multiples of 8 keep the vector blocks whole. Results do not depend on the cuts.
        const auto part = [&](std::size_t b, std::size_t e) {
            const std::size_t len = e - b;
            const auto cut = [&](std::size_t j) { return j == pieces ? len : (len * j / pieces) & ~std::size_t(7); };
            constraints::project_links(link_base(), link_delta(), links, inv_h2, b + cut(piece),
                                       b + cut(piece + 1), with_lambda);
        };
        part(segment_begin[c], segment_tail[c]);
        part(segment_tail[c], segment_begin[c + 1]);
        break;
    }
    case kDomains:
        if (stage.arg & (kWithVelocities | kWithPredict))
            particle_pass(domain_begin[piece], domain_begin[piece + 1], (stage.arg & kWithVelocities) != 0, true);
        sweep_group(piece, (stage.arg & kReverse) != 0, inv_h2, with_lambda);
        break;
    case kCross:
        if (pieces > 1) {
            sweep_group(cross_group(piece), (stage.arg & kReverse) != 0, inv_h2, with_lambda);
        } else {
            for (std::size_t g = link_domains; g + 1 < 2 * std::size_t(link_domains); ++g)
                sweep_group(g, (stage.arg & kReverse) != 0, inv_h2, with_lambda);
        }
        break;
    case kCorner:
        sweep_group(corner_group(), (stage.arg & kReverse) != 0, inv_h2, with_lambda);
        break;
    case kMaterials:
        materials.project(x.data(), *exec, h, with_lambda, stage.arg != 0);
        break;
    case kPairs:
        pairs.solve(x.data(), x_prev.data(), radius.data(), mat);
        break;
    case kContacts:
        if (stage.arg & kLeaveLinksFirst) constraints::leave_link_frame(x.data(), link_delta(), pb, pe);
        collision::solve_contacts(x.data(), x_prev.data(), v.data(), mat, fixed, pb, pe, contacts, piece,
                                  (stage.arg & ~(kLeaveLinksFirst | kScanFirstRigid)) == 0);
        if (stage.arg & kScanFirstRigid) scan_rigid(0, piece, pb, pe);
        break;
    case kRigidScan:
        scan_rigid(stage.arg, piece, pb, pe);
        break;
    case kRigidSolve: {
        const std::uint32_t r = stage.arg & ~kFirstIteration;
        const bool first = (stage.arg & kFirstIteration) != 0;
        const bool scanned = rigid_scan_pieces > 1;
        if (scanned) {
            // The pieces' candidates in piece order: the serial scan's list.
            rigid_scratch.candidates.clear();
            for (std::size_t j = 0; j < rigid_scan_pieces; ++j) {
                const std::uint32_t* found = rigid_scratch.staged.data() + core::piece_begin(n, j, rigid_scan_pieces);
                rigid_scratch.candidates.insert(rigid_scratch.candidates.end(), found, found + rigid_scratch.staged_count[j]);
            }
        }
        solve_rigid_surface(r);  // the closed surfaces first, then the particles as spheres
        collision::solve_particles_rigid(x.data(), x_prev.data(), v.data(), mat, rigids[r], r, 0, n, min_radius,
                                         rigid_scratch, rigid_contacts, first, !scanned);
        take_tally(surface_tally, rigid_slot[r]);
        take_tally(rigid_scratch.tally, rigid_slot[r]);
        if (!collision::rigid_pairs_possible(rigids)) {
            collision::solve_rigid_fixed(rigids[r], r, fixed, h, rigid_contacts, first);
        } else if (r + 1 == rigids.size()) {
            // After the last body's particles: the bodies against each other, then each
            // against the fixed colliders, so the ground has the last word.
            collision::solve_rigid_pairs(rigids, rigid_pair_contacts, first);
            for (std::uint32_t k = 0; k < rigids.size(); ++k) collision::solve_rigid_fixed(rigids[k], k, fixed, h, rigid_contacts, first);
        }
        break;
    }
    case kAfterIteration: {
        if (!fixed.empty()) contacts.merge_staged(n, contact_pieces);
        if (!fixed.empty()) solve_fixed_surface();
        // Attachments: C = |x - target| with compliance, before the pins, which still win.
        for (const auto& a : attachments) {
            P4& p = x[a.particle];
            const Vec3 d{float(p.x - double(a.target.x)), float(p.y - double(a.target.y)), float(p.z - double(a.target.z))};
            const float len = length(d);
            const float denom = p.w + a.compliance * inv_h2;
            if (len > 1e-9f && denom > 0) add_xyz(p, d * (-p.w * len / denom / len));
        }
        constraints::apply_pins(x.data(), pins);
        break;
    }
    case kPlasticity: {
        // Permanent deformation from the lengths after the projection; snapped links leave.
        if (creep_h != h) {
            for (std::size_t k = 0; k < links.size(); ++k)
                links.creep_keep[k] = creep_rate[k] > 0 ? std::exp(-creep_rate[k] * h) : 0.0f;  // 0: instant flow
            creep_h = h;
        }
        broken_scratch.clear();
        // The lengths screened in the link frame (free until the next sweep enters it again),
        // segment by segment in index order (the snapped slots ascending), as the sweep's spans.
        const float slack = constraints::enter_plastic_frame(x.data(), body_of.data(), body_origin.data(), link_base(), 0, n);
        for (std::size_t g = 0; g + 1 < segment_begin.size(); ++g)
            constraints::project_plasticity(x.data(), link_base(), slack, links,
                                            {segment_begin[g], segment_tail[g], segment_sevens[g], segment_begin[g + 1],
                                             run_heads.data() + segment_heads[g]},
                                            broken_scratch);
        if (!broken_scratch.empty()) remove_links(t_start + double(h));
        break;
    }
    case kMaterialsAfter:
        materials.after_substep(x.data(), *exec, h);
        break;
    case kContactVelocities: {
        // Velocities of the particles the passes below change, first: the bulk pass then
        // leaves them alone (velocity_final).
        const auto take = [this](std::size_t i) {
            if (velocity_final[i]) return;
            velocity_from_positions(i);
            velocity_final[i] = 1;
        };
        for (const auto& c : contacts.list) take(c.particle);
        for (const auto& c : rigid_contacts)
            if (c.particle >= 0) take(std::size_t(c.particle));
        const float g = length(settings.gravity);
        for (auto& b : rigids) collision::update_velocity(b, h);
        tally_contacts(0);
        collision::contact_velocities(v.data(), contacts, h, g);
        tally_contacts(1);
        collision::rigid_contact_velocities(rigids, v.data(), x.data(), rigid_contacts, h, g);
        tally_contacts(2);
        collision::rigid_pair_velocities(rigids, rigid_pair_contacts, h, g);
        set_link_origins();  // for the next substep's prediction, which enters the link frame
        ++substep_counter;
        if (stage.arg & kBeginNext) begin_substep(stage.substep + 1);
        break;
    }
    case kVelocities:
    case kVelocitiesPredict:
        particle_pass(pb, pe, true, stage.op == kVelocitiesPredict);
        break;
    }
}

namespace {
// 65535 tags in turn: a foreign id is caught unless it comes from a World made 65535 Worlds
// earlier or later.
std::uint32_t next_id_tag() {
    static std::atomic<std::uint32_t> counter{0};
    std::uint32_t t = 0;
    while (t == 0) t = (counter.fetch_add(1, std::memory_order_relaxed) + 1) & 0xFFFFu;
    return t << 16;
}
}  // namespace

World::World(const WorldSettings& settings) : s_(std::make_unique<State>()) {
    if (settings.substeps < 1) fail("substeps must be >= 1");
    if (settings.iterations < 1) fail("iterations must be >= 1");
    if (!is_finite(settings.gravity)) fail("gravity must be finite");
    s_->settings = settings;
    s_->id_tag = next_id_tag();
}

World::~World() = default;
World::World(World&&) noexcept = default;
World& World::operator=(World&&) noexcept = default;

BodyId World::add_body(const BodySettings& body) {
    return add_bodies(std::span<const BodySettings>(&body, 1)).front();
}

namespace {
BodySettings posed(const BodySettings& body, const Transform& pose) {
    if (!is_finite(pose.translation) || !is_finite(pose.scale) || !(pose.scale.x > 0 && pose.scale.y > 0 && pose.scale.z > 0))
        fail("body '" + body.name + "': the spawn pose needs a finite translation and a scale > 0");
    const Quat& q = pose.rotation;
    const float q2 = q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z;
    if (!(q2 > 1e-12f) || !std::isfinite(q2)) fail("body '" + body.name + "': the spawn pose's rotation must be a non-zero quaternion");
    Transform t = pose;
    t.rotation = normalize(q);
    BodySettings placed = body;
    for (Vec3& p : placed.cage.positions) p = t.apply(p);
    placed.velocity = rotate(t.rotation, body.velocity);
    return placed;
}
}  // namespace


BodyId World::add_body(const BodySettings& body, const Transform& pose) {
    s_->not_while_stepping("add_body");
    return add_body(posed(body, pose));
}

namespace {

// Every check add_body makes, before anything changes; `before` particles are already in
// the world (or ahead of this body in the same add_bodies). Returns the links' colours.
std::vector<std::uint16_t> check_body(const BodySettings& body, std::size_t before) {
    const Cage& c = body.cage;
    const std::size_t n = c.positions.size();
    if (n == 0) fail("body '" + body.name + "' has no particles");
    if (before + n > (std::size_t(1) << 26)) fail("too many particles in the world");
    for (std::size_t i = 0; i < n; ++i)
        if (!is_finite(c.positions[i])) fail("body '" + body.name + "': particle " + std::to_string(i) + " is not finite");
    if (!c.masses.empty()) {
        if (c.masses.size() != n) fail("body '" + body.name + "': masses must have one entry per particle");
        for (float m : c.masses)
            if (!(m > 0) || !std::isfinite(m)) fail("body '" + body.name + "': particle masses must be > 0");
    } else if (!(body.mass > 0) || !std::isfinite(body.mass)) {
        fail("body '" + body.name + "': mass must be > 0");
    }
    if (!(body.radius >= 0) || !std::isfinite(body.radius)) fail("body '" + body.name + "': radius must be >= 0");
    if (!is_finite(body.velocity)) fail("body '" + body.name + "': velocity must be finite");
    if (!(body.friction >= 0) || !std::isfinite(body.friction)) fail("body '" + body.name + "': friction must be >= 0");
    if (!(body.restitution >= 0 && body.restitution <= 1)) fail("body '" + body.name + "': restitution must be in [0, 1]");
    if (!(body.damping >= 0) || !std::isfinite(body.damping)) fail("body '" + body.name + "': damping must be >= 0");
    if (!(body.link_compliance >= 0) || !std::isfinite(body.link_compliance))
        fail("body '" + body.name + "': link compliance must be >= 0");
    for (auto& l : c.links)
        if (l[0] >= n || l[1] >= n || l[0] == l[1])
            fail("body '" + body.name + "': link [" + std::to_string(l[0]) + ", " + std::to_string(l[1]) +
                 "] needs two different particles in [0, " + std::to_string(n) + ")");
    if (!c.link_colours.empty() && c.link_colours.size() != c.links.size())
        fail("body '" + body.name + "': link_colours must have one entry per link");
    for (auto f : body.fixed)
        if (f >= n) fail("body '" + body.name + "': fixed particle " + std::to_string(f) + " out of range");
    for (const Face& f : c.surface)
        if (f[0] >= n || f[1] >= n || f[2] >= n || f[0] == f[1] || f[1] == f[2] || f[0] == f[2])
            fail("body '" + body.name + "': a surface triangle needs three different particles in [0, " + std::to_string(n) + ")");
    if (body.plastic.enabled &&
        (!(body.plastic.yield > 0) || !std::isfinite(body.plastic.yield) || !(body.plastic.max >= 0) ||
         !std::isfinite(body.plastic.max) || !(body.plastic.creep >= 0) || !std::isfinite(body.plastic.creep)))
        fail("body '" + body.name + "': plasticity needs yield > 0, max >= 0 and creep >= 0");
    if (!(body.break_strain >= 0) || !std::isfinite(body.break_strain)) fail("body '" + body.name + "': break strain must be >= 0");
    for (std::size_t k = 0; k < c.links.size(); ++k)
        if (length(c.positions[c.links[k][0]] - c.positions[c.links[k][1]]) == 0 && (body.plastic.enabled || body.break_strain > 0))
            fail("body '" + body.name + "': link " + std::to_string(k) + " has zero rest length; strains are undefined");

    std::vector<std::uint16_t> colours = c.link_colours.empty() ? cage::colour_links(c.links, n) : c.link_colours;
    if (!c.link_colours.empty()) {
        // A given colouring must be valid: links of one colour share no particle.
        std::vector<std::uint32_t> seen(n, UINT32_MAX);
        std::vector<std::size_t> order(c.links.size());
        std::iota(order.begin(), order.end(), 0);
        std::stable_sort(order.begin(), order.end(), [&](auto a, auto b) { return colours[a] < colours[b]; });
        for (auto k : order)
            for (auto p : c.links[k]) {
                if (seen[p] == colours[k]) fail("body '" + body.name + "': link_colours puts two links of one particle in one colour");
                seen[p] = colours[k];
            }
    }

    MaterialState::validate(body);
    return colours;
}

}  // namespace

std::vector<BodyId> World::add_bodies(std::span<const BodySettings> bodies) {
    s_->not_while_stepping("add_body");
    std::vector<std::vector<std::uint16_t>> colours(bodies.size());
    std::size_t before = s_->x.size();
    for (std::size_t k = 0; k < bodies.size(); ++k) {
        colours[k] = check_body(bodies[k], before);
        before += bodies[k].cage.positions.size();
    }
    std::vector<BodySettings> copies(bodies.begin(), bodies.end());
    return s_->commit_bodies(copies, colours);
}

std::vector<BodyId> World::State::commit_bodies(std::span<BodySettings> added, std::vector<std::vector<std::uint16_t>>& colours) {
    // All checks passed: from here on nothing throws but allocation. Into a world without
    // links the layouts derived from every body (links, adjacency) are built once for the
    // whole batch, its domains cut evenly; into one with links each body is laid out beside
    // the others, which keep theirs (core/layout_update.cpp): a body spawned into a full
    // level costs about what the body costs.
    std::vector<BodyId> ids;
    ids.reserve(added.size());
    State& s = *this;
    const bool in_place = s.links.size() > 0;
    // The particle store grown once for the batch, not copied over as it doubles.
    std::size_t grown = x.size();
    for (const BodySettings& b : added) grown += b.cage.positions.size();
    const auto room = [grown](auto& field) {
        if (field.capacity() < grown) field.reserve(grown);
    };
    room(x), room(x_prev), room(v), room(mass), room(radius), room(body_of), room(velocity_final), room(rest_position);
    bodies.reserve(bodies.size() + added.size());
    for (std::size_t k = 0; k < added.size(); ++k) ids.push_back(s.commit_body(std::move(added[k]), std::move(colours[k])));
    if (added.empty()) return ids;
    if (in_place) {
        for (const BodyId id : ids) s.append_body_layout(id.index), s.append_surface(id.index);
    } else {
        s.rebuild_links();
        s.rebuild_adjacency();
        s.rebuild_surface();
        s.reserve_headroom();
    }
    s.contacts.list.reserve(s.x.size());
    s.body_bounds.resize(2 * s.bodies.size());
    s.body_sweep.resize(s.bodies.size());
    if (s.any_pairs) s.pairs.reserve(s.x.size());
    reserve_rigid_scratch(s);
#ifndef NDEBUG
    s.check_layout();
#endif
    return ids;
}

std::vector<BodyId> World::add_instances(const BodySettings& body, std::span<const Transform> poses) {
    s_->not_while_stepping("add_instances");
    // The body is checked (and its links coloured) once; each pose moves its particles.
    const std::size_t n = body.cage.positions.size();
    if (s_->x.size() + n * poses.size() > (std::size_t(1) << 26)) fail("too many particles in the world");
    const std::vector<std::uint16_t> colours = check_body(body, s_->x.size());
    std::vector<BodySettings> placed;
    placed.reserve(poses.size());
    for (const Transform& p : poses) {
        placed.push_back(posed(body, p));
        for (std::size_t i = 0; i < n; ++i)
            if (!is_finite(placed.back().cage.positions[i]))
                fail("body '" + body.name + "': particle " + std::to_string(i) + " is not finite at its spawn pose");
    }
    std::vector<std::vector<std::uint16_t>> all(poses.size(), colours);
    return s_->commit_bodies(placed, all);
}

BodyId World::State::commit_body(BodySettings&& body_settings, std::vector<std::uint16_t> colours) {
    const auto index = std::uint32_t(bodies.size());
    State& s = *this;
    State::BodyRec rec;
    rec.generation = first_generation();
    rec.settings = std::move(body_settings);
    const BodySettings& body = rec.settings;  // until rec moves into `bodies` below
    const Cage& c = body.cage;
    const std::size_t n = c.positions.size();
    rec.first = std::uint32_t(s.x.size());
    rec.count = std::uint32_t(n);
    rec.link_colours = std::move(colours);
    rec.link_broken.assign(c.links.size(), 0);
    std::vector<bool> pinned(n, false);
    for (auto f : body.fixed) pinned[f] = true;
    for (std::size_t i = 0; i < n; ++i) {
        float m = c.masses.empty() ? body.mass / float(n) : c.masses[i];
        rec.mass += m;
        Vec3 p = c.positions[i];
        s.x.push_back({p.x, p.y, p.z, pinned[i] ? 0.0f : 1.0f / m, 0.0f});
        s.x_prev.push_back(s.x.back());
        s.v.push_back(pinned[i] ? Vec3{} : body.velocity);
        s.mass.push_back(m);
        s.radius.push_back(body.radius);
        s.body_of.push_back(index);
        s.velocity_final.push_back(0);
        if (pinned[i]) {
            s.pins.particle.push_back(rec.first + std::uint32_t(i));
            s.pins.target.push_back(p);
        }
    }
    for (std::size_t i = 0; i < n; ++i) s.rest_position.push_back(c.positions[i]);
    s.body_self_collide.push_back(body.self_collision ? 1 : 0);
    s.body_collide.push_back(body.collide_with_bodies || body.self_collision ? 1 : 0);
    s.body_friction.push_back(body.friction);
    s.body_restitution.push_back(body.restitution);
    s.body_damping_factor.push_back(1.0f);
    s.bodies.push_back(std::move(rec));
    const BodySettings& kept = s.bodies.back().settings;
    s.any_plasticity = s.any_plasticity || kept.plastic.enabled || kept.break_strain > 0;
    s.materials.add_body(kept, s.bodies.back().first, {s.mass.end() - std::ptrdiff_t(n), s.mass.end()}, s.x.size());
    s.min_radius = s.bodies.size() == 1 ? kept.radius : std::min(s.min_radius, kept.radius);
    return {index, s.bodies.back().generation};
}

ColliderId World::add_collider(const ColliderSettings& collider) {
    s_->not_while_stepping("add_collider");
    if (const char* why = collision::validate_shape(collider.shape)) fail(why);
    if (!(collider.friction >= 0) || !std::isfinite(collider.friction)) fail("collider friction must be >= 0");
    if (!(collider.restitution >= 0 && collider.restitution <= 1)) fail("collider restitution must be in [0, 1]");
    const bool plane = std::holds_alternative<Plane>(collider.shape);
    if (plane && collider.motion != Motion::fixed) fail("a plane collider cannot move");
    if (std::holds_alternative<TriangleMesh>(collider.shape) && collider.motion != Motion::fixed)
        fail("a mesh collider cannot move");
    if (collider.motion == Motion::dynamic && (!(collider.mass > 0) || !std::isfinite(collider.mass)))
        fail("a dynamic collider needs a mass > 0");
    if (!is_finite(collider.velocity) || !is_finite(collider.angular_velocity)) fail("collider velocities must be finite");
    if (!(collider.spawn_time >= 0) || !std::isfinite(collider.spawn_time)) fail("collider spawn_time must be >= 0");
    State& s = *s_;
    s.collider_settings.push_back(collider);
    if (collider.motion == Motion::fixed) {
        s.collider_slot.push_back({false, std::uint32_t(s.fixed.size())});
        const collision::MeshBvh* bvh = nullptr;
        if (auto* m = std::get_if<TriangleMesh>(&collider.shape)) {
            s.meshes.push_back(std::make_unique<collision::MeshBvh>(*m));
            bvh = s.meshes.back().get();
        }
        s.fixed.push_back(collision::make_collider(collider, bvh));
    } else {
        s.collider_slot.push_back({true, std::uint32_t(s.rigids.size())});
        s.rigids.push_back(collision::make_rigid(collider));
    }
    s.collider_generation.push_back(s.first_generation());
    s.collider_removed.push_back(0);
    reserve_rigid_scratch(s);
    return {std::uint32_t(s.collider_settings.size() - 1), s.first_generation()};
}

void World::step(float dt) {
    s_->not_while_stepping("step");
    if (!(dt > 0) || !std::isfinite(dt)) fail("step: dt must be a finite number > 0, got " + std::to_string(dt));
    State& s = *s_;
    struct Stepping {  // cleared however step() ends
        bool& flag;
        explicit Stepping(bool& f) : flag(f) { flag = true; }
        ~Stepping() { flag = false; }
    } stepping{s.stepping};
    s.timings = {};
    s.events.clear();
    s.begin_contact_events();
    for (auto& b : s.rigids)
        for (double* a : {b.jp, b.ap, b.jv, b.av}) a[0] = a[1] = a[2] = 0;
    const float h = dt / float(s.settings.substeps);
    s.body_velocity_factor.resize(s.bodies.size());  // grows only when bodies are added
    for (std::size_t b = 0; b < s.bodies.size(); ++b) {
        s.body_damping_factor[b] = std::exp(-s.bodies[b].settings.damping * h);
        s.body_velocity_factor[b] = (1.0 / double(h)) * double(s.body_damping_factor[b]);
    }
    if (s.any_pairs) {
        // Candidate pairs for the whole step, with a margin for how far particles can close
        // in during it (capped: faster particles than that may pass each other). The cap is 8
        // radii: at 4, a rope's coil landing at 5 m/s on another (8 cm a frame) found its
        // pairs a frame late and sank 9-17 mm into it, depending on the colour seed; at 8,
        // 3-7 mm.
        float vmax = 0;
        for (const Vec3& u : s.v) vmax = std::max(vmax, length2(u));
        float margin = std::sqrt(vmax) * dt + 0.5f * length(s.settings.gravity) * dt * dt;
        margin = std::min(margin, 8 * std::max(s.min_radius, 1e-3f));
        // The filter after the bounds: bodies_within_reach sizes body_near when bodies were added.
        if (s.bodies_within_reach(margin)) {
            const collision::PairFilter f{s.body_of.data(), s.body_self_collide.data(), s.body_collide.data(),
                                          s.adj_begin.data(), s.adj.data(), s.rest_position.data(), s.body_near.data()};
            s.pairs.find(s.x.data(), s.radius.data(), s.x.size(), f, margin);
        } else {
            s.pairs.clear();  // what find would conclude, at the cost of the bodies' bounds
        }
    }
    // The whole step as one list of stages (core/schedule.h): one fork per step.
    s.step_h = h;
    if (s.links_prepared_h != h) s.prepare_links(h);
    // Sized only when particles or bodies were added or removed.
    s.size_link_frame();
    s.set_link_origins();
    s.build_schedule(s.exec->workers());
    if (s.step_interrupted) {
        // The last step ended in an exception (the executor's) between stages: clear the
        // scratch its stages hand to each other.
        std::fill(s.velocity_final.begin(), s.velocity_final.end(), std::uint8_t(0));
        std::fill(s.contacts.staged_count.begin(), s.contacts.staged_count.end(), 0u);
        std::fill(s.link_frame.begin(), s.link_frame.end(), F4{});
    }
    s.step_interrupted = true;
    const auto t0 = std::chrono::steady_clock::now();
    core::run_stages(*s.exec, s.schedule.data(), s.schedule.size(), s, t0, s.waits, s.settings.adaptive_threads);
    s.step_interrupted = false;
    s.end_contact_events();
    for (auto& b : s.rigids) collision::reach_target(b);
    double before = 0;
    for (const core::Stage& st : s.schedule) {
        const double ms = st.end_ms - before;
        before = st.end_ms;
        (st.phase == kIntegrate ? s.timings.integrate_ms : st.phase == kConstraints ? s.timings.constraints_ms
                                                                                   : s.timings.collision_ms) += ms;
    }
    s.time += double(dt);
}

void World::set_executor(TaskExecutor* executor) {
    s_->not_while_stepping("set_executor");
    s_->exec = executor ? executor : &s_->serial;
}
void World::set_substeps(int substeps) {
    s_->not_while_stepping("set_substeps");
    if (substeps < 1) fail("substeps must be >= 1");
    s_->settings.substeps = substeps;
}
void World::set_iterations(int iterations) {
    s_->not_while_stepping("set_iterations");
    if (iterations < 1) fail("iterations must be >= 1");
    s_->settings.iterations = iterations;
}
void World::set_attachment(BodyId id, std::uint32_t particle, Vec3 target, float compliance) {
    s_->not_while_stepping("set_attachment");
    const auto& b = s_->body(id);
    if (particle >= b.count) fail("set_attachment: particle index out of range");
    if (!is_finite(target)) fail("set_attachment: target must be finite");
    if (!(compliance >= 0) || !std::isfinite(compliance)) fail("set_attachment: compliance must be >= 0");
    const std::uint32_t global = b.first + particle;
    for (auto& a : s_->attachments)
        if (a.particle == global) {
            a.target = target, a.compliance = compliance;
            return;
        }
    s_->attachments.push_back({global, target, compliance});
}

void World::clear_attachments() {
    s_->not_while_stepping("clear_attachments");
    s_->attachments.clear();
}

void World::set_link_compliance(BodyId id, float compliance) {
    s_->not_while_stepping("set_link_compliance");
    if (!(compliance >= 0) || !std::isfinite(compliance)) fail("link compliance must be a finite number >= 0");
    auto& b = const_cast<State::BodyRec&>(s_->body(id));
    b.settings.link_compliance = compliance;
    for (std::uint32_t slot : b.link_slot)
        if (slot != UINT32_MAX) s_->links.compliance[slot] = compliance;
    s_->links_prepared_h = -1;
}

void World::set_link_yield(BodyId id, float yield) {
    s_->not_while_stepping("set_link_yield");
    if (!(yield >= 0) || !std::isfinite(yield)) fail("link yield must be a finite strain >= 0 (0: elastic)");
    auto& b = const_cast<State::BodyRec&>(s_->body(id));
    b.settings.plastic.enabled = yield > 0;
    if (yield > 0) b.settings.plastic.yield = yield;
    const float inf = std::numeric_limits<float>::infinity();
    for (std::uint32_t slot : b.link_slot) {
        if (slot == UINT32_MAX) continue;
        s_->links.yield[slot] = yield > 0 ? yield : inf;
        s_->links.max_plastic[slot] = yield > 0 ? b.settings.plastic.max : 0.0f;
    }
    s_->any_plasticity = s_->any_plasticity || yield > 0;
    s_->links_prepared_h = -1;  // the links' calm ranges follow the yield
}

void World::set_kinematic_target(ColliderId id, Vec3 position, Quat rotation, float dt) {
    s_->not_while_stepping("set_kinematic_target");
    const State::ColliderSlot slot = s_->collider_slot[s_->collider(id)];
    if (!slot.rigid || s_->rigids[slot.index].motion != Motion::kinematic)
        fail("set_kinematic_target: the collider is not kinematic (its motion must be \"kinematic\")");
    if (!(dt > 0) || !std::isfinite(dt)) fail("set_kinematic_target: dt must be a finite number > 0");
    if (!is_finite(position)) fail("set_kinematic_target: position must be finite");
    const float q2 = rotation.w * rotation.w + rotation.x * rotation.x + rotation.y * rotation.y + rotation.z * rotation.z;
    if (!(q2 > 1e-12f) || !std::isfinite(q2)) fail("set_kinematic_target: rotation must be a finite, non-zero quaternion");
    collision::set_target(s_->rigids[slot.index], position, rotation, dt);
}

const WorldSettings& World::settings() const { return s_->settings; }
double World::time() const { return s_->time; }
std::size_t World::body_count() const { return s_->bodies.size() - s_->removed_bodies; }
std::size_t World::collider_count() const { return s_->collider_settings.size() - s_->removed_colliders; }
std::size_t World::particle_count() const { return s_->x.size(); }
std::size_t World::link_count() const { return s_->links.size(); }
std::size_t World::tet_count() const { return s_->materials.tets.size(); }
std::size_t World::tet_count(BodyId id) const {
    s_->body(id);  // validates the id
    return s_->materials.bodies[id.index].tets.size();
}
std::vector<std::string> World::material_warnings(float dt) const {
    if (!(dt > 0) || !std::isfinite(dt)) fail("material_warnings: dt must be a finite number > 0");
    std::vector<std::string> names;
    std::vector<float> masses;
    for (const auto& b : s_->bodies) names.push_back(b.settings.name), masses.push_back(b.mass);
    return s_->materials.warnings(names, masses, dt / float(s_->settings.substeps));
}

BodyId World::body_at(std::size_t i) const {
    if (i >= body_count()) fail("body index out of range");
    const std::size_t k = s_->live_slot(i, false);
    return {std::uint32_t(k), s_->bodies[k].generation};
}
ColliderId World::collider_at(std::size_t i) const {
    if (i >= collider_count()) fail("collider index out of range");
    const std::size_t k = s_->live_slot(i, true);
    return {std::uint32_t(k), s_->collider_generation[k]};
}
const BodySettings& World::body_settings(BodyId id) const { return s_->body(id).settings; }
std::uint64_t World::user_data(BodyId id) const { return s_->body(id).settings.user_data; }
std::uint64_t World::user_data(ColliderId id) const { return s_->collider_settings[s_->collider(id)].user_data; }
void World::set_user_data(BodyId id, std::uint64_t value) {
    (void)s_->body(id);
    s_->bodies[id.index].settings.user_data = value;
}
void World::set_user_data(ColliderId id, std::uint64_t value) { s_->collider_settings[s_->collider(id)].user_data = value; }
const ColliderSettings& World::collider_settings(ColliderId id) const { return s_->collider_settings[s_->collider(id)]; }

ColliderState World::collider_state(ColliderId id) const {
    const State::ColliderSlot slot = s_->collider_slot[s_->collider(id)];
    ColliderState st;
    if (!slot.rigid) {
        const auto& c = s_->fixed[slot.index];
        st.position = c.type == collision::ShapeType::capsule ? c.a + c.ab * 0.5f : c.center;
        st.rotation = c.rotation;
        return st;
    }
    const auto& b = s_->rigids[slot.index];
    st.position = b.position();
    st.rotation = b.q;
    st.velocity = b.active ? b.v : Vec3{};
    st.angular_velocity = b.active ? b.w : Vec3{};
    st.active = b.active;
    return st;
}

Vec3 World::collider_linear_momentum(ColliderId id) const {
    const State::ColliderSlot slot = s_->collider_slot[s_->collider(id)];
    if (!slot.rigid) return {};
    const auto& b = s_->rigids[slot.index];
    if (!b.active || b.inv_mass == 0) return {};
    return b.v / b.inv_mass;
}

ColliderImpulse World::collider_impulse(ColliderId id) const {
    const State::ColliderSlot slot = s_->collider_slot[s_->collider(id)];
    if (!slot.rigid || s_->step_h <= 0) return {};
    const auto& b = s_->rigids[slot.index];
    const double inv_h = 1.0 / double(s_->step_h);
    const auto sum = [&](const double* p, const double* v) {
        return Vec3{float(p[0] * inv_h + v[0]), float(p[1] * inv_h + v[1]), float(p[2] * inv_h + v[2])};
    };
    return {sum(b.jp, b.jv), sum(b.ap, b.av)};
}

Vec3 World::collider_angular_momentum(ColliderId id, Vec3 about) const {
    const State::ColliderSlot slot = s_->collider_slot[s_->collider(id)];
    if (!slot.rigid) return {};
    const auto& b = s_->rigids[slot.index];
    if (!b.active || b.inv_mass == 0) return {};
    // L = r x m v + I w, with I = R diag(1 / inv_inertia) R^T.
    Mat3 r = to_matrix(b.q);
    Vec3 local = rotate(conjugate(b.q), b.w);
    Vec3 il{local.x / b.inv_inertia.x, local.y / b.inv_inertia.y, local.z / b.inv_inertia.z};
    return cross(b.position() - about, b.v / b.inv_mass) + r * il;
}

Vec3 World::angular_momentum(BodyId id, Vec3 about) const {
    const auto& b = s_->body(id);
    double lx = 0, ly = 0, lz = 0;
    for (std::uint32_t i = b.first; i < b.first + b.count; ++i) {
        const double m = s_->mass[i];
        const double rx = s_->x[i].x - about.x, ry = s_->x[i].y - about.y, rz = s_->x[i].z - about.z;
        const Vec3 u = s_->v[i];
        lx += m * (ry * u.z - rz * u.y), ly += m * (rz * u.x - rx * u.z), lz += m * (rx * u.y - ry * u.x);
    }
    return {float(lx), float(ly), float(lz)};
}

std::size_t World::particle_count(BodyId id) const { return s_->body(id).count; }

std::vector<Vec3> World::positions(BodyId id) const {
    const auto& b = s_->body(id);
    std::vector<Vec3> out(b.count);
    for (std::uint32_t i = 0; i < b.count; ++i) out[i] = xyz(s_->x[b.first + i]);
    return out;
}
void World::positions(BodyId id, std::span<Vec3> out) const {
    const auto& b = s_->body(id);
    if (out.size() != b.count) fail("positions: the buffer holds " + std::to_string(out.size()) + " entries, the body has " + std::to_string(b.count) + " particles");
    for (std::uint32_t i = 0; i < b.count; ++i) out[i] = xyz(s_->x[b.first + i]);
}
void World::velocities(BodyId id, std::span<Vec3> out) const {
    const auto& b = s_->body(id);
    if (out.size() != b.count) fail("velocities: the buffer holds " + std::to_string(out.size()) + " entries, the body has " + std::to_string(b.count) + " particles");
    std::copy(s_->v.begin() + b.first, s_->v.begin() + b.first + b.count, out.begin());
}
std::vector<Vec3> World::velocities(BodyId id) const {
    const auto& b = s_->body(id);
    return {s_->v.begin() + b.first, s_->v.begin() + b.first + b.count};
}
std::vector<Link> World::links(BodyId id) const {
    const auto& b = s_->body(id);
    std::vector<Link> out;
    out.reserve(b.link_slot.size() - b.broken_count);
    for (std::size_t k = 0; k < b.link_slot.size(); ++k)
        if (!b.link_broken[k]) out.push_back(b.settings.cage.links[k]);
    return out;
}
std::vector<float> World::link_strains(BodyId id) const {
    const auto& b = s_->body(id);
    std::vector<float> out;
    out.reserve(b.link_slot.size() - b.broken_count);
    for (std::size_t k = 0; k < b.link_slot.size(); ++k) {
        if (b.link_broken[k]) continue;
        std::uint32_t slot = b.link_slot[k];
        float d = s_->links.rest[slot];
        float len = length(diff(s_->x[s_->links.a[slot]], s_->x[s_->links.b[slot]]));
        out.push_back(d > 0 ? (len - d) / d : 0.0f);
    }
    return out;
}
std::vector<float> World::link_rest_lengths(BodyId id) const {
    const auto& b = s_->body(id);
    std::vector<float> out;
    for (std::size_t k = 0; k < b.link_slot.size(); ++k)
        if (!b.link_broken[k]) out.push_back(s_->links.rest[b.link_slot[k]]);
    return out;
}
std::size_t World::broken_link_count(BodyId id) const { return s_->body(id).broken_count; }
std::size_t World::broken_link_count() const {
    std::size_t n = 0;
    for (const auto& b : s_->bodies) n += b.broken_count;
    return n;
}
const std::vector<LinkEvent>& World::events() const { return s_->events; }

std::vector<ContactPoint> World::contacts() const {
    std::vector<ContactPoint> out;
    out.reserve(s_->contacts.list.size() + s_->rigid_contacts.size());
    for (const auto& c : s_->contacts.list) out.push_back({xyz(s_->x[c.particle]), c.normal, c.depth});
    for (const auto& c : s_->rigid_contacts)
        if (c.particle >= 0) out.push_back({xyz(s_->x[std::size_t(c.particle)]), c.normal, 0.0f});
    return out;
}
std::size_t World::contact_count() const {
    std::size_t n = s_->contacts.list.size();
    for (const auto& c : s_->rigid_contacts) n += c.particle >= 0;
    return n;
}
std::size_t World::contacts(std::span<ContactPoint> out) const {
    std::size_t n = 0;
    for (const auto& c : s_->contacts.list) {
        if (n == out.size()) return n;
        out[n++] = {xyz(s_->x[c.particle]), c.normal, c.depth};
    }
    for (const auto& c : s_->rigid_contacts) {
        if (n == out.size()) return n;
        if (c.particle >= 0) out[n++] = {xyz(s_->x[std::size_t(c.particle)]), c.normal, 0.0f};
    }
    return n;
}
Vec3 World::position(BodyId id, std::uint32_t particle) const {
    const auto& b = s_->body(id);
    if (particle >= b.count) fail("particle index out of range");
    return xyz(s_->x[b.first + particle]);
}
Vec3 World::center_of_mass(BodyId id) const {
    const auto& b = s_->body(id);
    double sx = 0, sy = 0, sz = 0, m = 0;
    for (std::uint32_t i = b.first; i < b.first + b.count; ++i) {
        double mi = s_->mass[i];
        sx += mi * s_->x[i].x, sy += mi * s_->x[i].y, sz += mi * s_->x[i].z, m += mi;
    }
    return {float(sx / m), float(sy / m), float(sz / m)};
}
Vec3 World::linear_momentum(BodyId id) const {
    const auto& b = s_->body(id);
    double sx = 0, sy = 0, sz = 0;
    for (std::uint32_t i = b.first; i < b.first + b.count; ++i) {
        double mi = s_->mass[i];
        sx += mi * s_->v[i].x, sy += mi * s_->v[i].y, sz += mi * s_->v[i].z;
    }
    return {float(sx), float(sy), float(sz)};
}
Vec3 World::mean_velocity(BodyId id) const { return linear_momentum(id) / s_->body(id).mass; }
float World::mass(BodyId id) const { return s_->body(id).mass; }
Aabb World::aabb(BodyId id) const {
    const auto& b = s_->body(id);
    Aabb box{xyz(s_->x[b.first]), xyz(s_->x[b.first])};
    for (std::uint32_t i = b.first; i < b.first + b.count; ++i) {
        box.min = vmin(box.min, xyz(s_->x[i]));
        box.max = vmax(box.max, xyz(s_->x[i]));
    }
    return box;
}
double World::kinetic_energy() const {
    double e = 0;
    for (std::size_t i = 0; i < s_->x.size(); ++i)
        if (s_->x[i].w > 0) e += 0.5 * double(s_->mass[i]) * double(length2(s_->v[i]));
    for (const auto& b : s_->rigids) {
        if (!b.active || b.inv_mass == 0) continue;
        Vec3 local = rotate(conjugate(b.q), b.w);
        e += 0.5 * double(length2(b.v)) / double(b.inv_mass);
        e += 0.5 * double(local.x * local.x / b.inv_inertia.x + local.y * local.y / b.inv_inertia.y +
                          local.z * local.z / b.inv_inertia.z);
    }
    return e;
}
float World::max_penetration() const {
    float worst = collision::max_penetration(s_->x.data(), s_->radius.data(), s_->fixed, 0, s_->x.size());
    std::vector<collision::ColliderRt> moving;
    for (const auto& b : s_->rigids)
        if (b.active) moving.push_back(b.shape);
    if (!moving.empty())
        worst = std::max(worst, collision::max_penetration(s_->x.data(), s_->radius.data(), moving, 0, s_->x.size()));
    return worst;
}
std::optional<NonFinite> World::find_non_finite() const {
    for (std::size_t i = 0; i < s_->x.size(); ++i)
        if (!is_finite(xyz(s_->x[i])) || !is_finite(s_->v[i])) {
            std::uint32_t b = s_->body_of[i];
            return NonFinite{{b, s_->bodies[b].generation}, std::uint32_t(i - s_->bodies[b].first)};
        }
    return std::nullopt;
}
const StepTimings& World::last_step_timings() const { return s_->timings; }

void World::set_position(BodyId id, std::uint32_t particle, Vec3 p, bool reset_velocity) {
    s_->not_while_stepping("set_position");
    const auto& b = s_->body(id);
    if (particle >= b.count) fail("particle index out of range");
    if (!is_finite(p)) fail("set_position: position must be finite");
    P4& q = s_->x[b.first + particle];
    set_xyz(q, p);
    s_->x_prev[b.first + particle] = q;
    if (reset_velocity) s_->v[b.first + particle] = {};
}

}  // namespace pbdeform
