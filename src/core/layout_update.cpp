// Adding a body to, or taking one out of, a World that already has a link layout, in time of
// the order of that body's links: its links are laid into the last link domain (each colour's
// whole row blocks, blocks of 7 and the rest beside the others'), or taken out of theirs, and
// every other link keeps its group and its order in its colour. A colour's links share no
// particle, so the other bodies sweep exactly as before: their results do not change unless
// the number of colours does (the colour order is shuffled over all of them).
//
// The domains stay where rebuild_links cut them: a body added later lengthens the last one. A
// world filled body by body therefore sweeps most of its links in one domain, which costs its
// second thread; add_bodies of the whole batch at once cuts them evenly again.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "constraints/links.h"
#include "core/world_state.h"

namespace pbdeform {

namespace {

[[noreturn]] void broken_layout(const std::string& what) { throw std::logic_error("link layout: " + what); }

// The used colours of the bodies' intact links, as rebuild_links counts them.
std::size_t colours_in_use(const std::vector<World::State::BodyRec>& bodies) {
    std::size_t colours = 0;
    for (const auto& b : bodies)
        for (std::size_t k = 0; k < b.link_colours.size(); ++k)
            if (!b.link_broken[k]) colours = std::max<std::size_t>(colours, b.link_colours[k] + 1u);
    return colours;
}

}  // namespace

void World::State::append_body_layout(std::uint32_t bi) {
    BodyRec& body = bodies[bi];
    const std::vector<Link>& body_links = body.settings.cage.links;
    const std::size_t m_old = links.size(), m_new = body_links.size();
    if (m_old == 0) broken_layout("append_body_layout needs a laid-out world (rebuild_links otherwise)");
    const std::size_t colours = colour_order.size(), groups = link_groups();
    std::size_t body_colours = 0;
    for (std::uint16_t c : body.link_colours) body_colours = std::max<std::size_t>(body_colours, c + 1u);
    const std::size_t colours2 = std::max(colours, body_colours);
    const std::size_t target = link_domains - 1u;  // the last domain, or the only group
    domain_begin.back() = std::uint32_t(x.size());
    const auto [lo, hi] = seven_range(target);

    // The body's links by colour (counting sort, local order kept), each colour in the
    // order runs_first gives it and cut into its three sections.
    std::vector<std::uint32_t> colour_begin(body_colours + 1, 0);
    for (std::uint16_t c : body.link_colours) ++colour_begin[c + 1u];
    for (std::size_t c = 0; c < body_colours; ++c) colour_begin[c + 1] += colour_begin[c];
    std::vector<std::uint32_t> local(m_new), ea(m_new), eb(m_new), fill(colour_begin.begin(), colour_begin.end() - 1);
    for (std::uint32_t k = 0; k < m_new; ++k) {
        const std::uint32_t j = fill[body.link_colours[k]]++;
        local[j] = k, ea[j] = body.first + body_links[k][0], eb[j] = body.first + body_links[k][1];
    }
    std::vector<std::uint32_t> order, sevens(body_colours), sevens_end(body_colours);
    {
        std::vector<std::uint32_t> tmp;
        for (std::size_t c = 0; c < body_colours; ++c) {
            const std::size_t cb = colour_begin[c], ce = colour_begin[c + 1];
            constraints::runs_first(ea.data(), eb.data(), cb, ce, order, lo, hi);
            for (std::vector<std::uint32_t>* field : {&local, &ea, &eb}) {
                tmp.assign(field->begin() + std::ptrdiff_t(cb), field->begin() + std::ptrdiff_t(ce));
                for (std::size_t j = 0; j < ce - cb; ++j) (*field)[cb + j] = tmp[order[j]];
            }
            const constraints::LinkSpan span = constraints::link_span(ea.data(), eb.data(), cb, ce, lo, hi);
            sevens[c] = std::uint32_t(span.sevens), sevens_end[c] = std::uint32_t(span.sevens_end);
        }
    }

    // The merged segments: old sections, each followed by the body's of the same colour.
    std::vector<std::uint32_t> begin2(groups * colours2 + 1, 0);
    for (std::size_t g = 0; g < groups; ++g)
        for (std::size_t c = 0; c < colours2; ++c) {
            const std::size_t s = g * colours + c;
            std::uint32_t count = c < colours ? segment_begin[s + 1] - segment_begin[s] : 0;
            if (g == target && c < body_colours) count += colour_begin[c + 1] - colour_begin[c];
            begin2[g * colours2 + c + 1] = begin2[g * colours2 + c] + count;
        }
    const std::size_t m2 = m_old + m_new;
    links.resize(m2), creep_rate.resize(m2), slot_local.resize(m2);
    body.link_slot.assign(m_new, UINT32_MAX);
    const float inf = std::numeric_limits<float>::infinity();
    const LinkPlasticity& pl = body.settings.plastic;
    std::size_t first_moved = m2;
    // From the back: every old link moves to the same index or a later one, so each is read
    // before anything is written over it.
    std::size_t d = m2;
    const auto move_old = [&](std::size_t from, std::size_t to) {
        for (std::size_t k = to; k-- > from;) {
            if (--d == k) continue;
            links.move(k, d);
            creep_rate[d] = creep_rate[k], slot_local[d] = slot_local[k];
            first_moved = d;
        }
    };
    const auto put_new = [&](std::size_t from, std::size_t to) {
        for (std::size_t j = to; j-- > from;) {
            const std::size_t k = --d;
            const Link& l = body_links[local[j]];
            links.a[k] = ea[j], links.b[k] = eb[j];
            links.rest[k] = links.rest0[k] = length(body.settings.cage.positions[l[0]] - body.settings.cage.positions[l[1]]);
            links.compliance[k] = body.settings.link_compliance;
            links.lambda[k] = 0;
            links.yield[k] = pl.enabled ? pl.yield : inf;
            links.max_plastic[k] = pl.enabled ? pl.max : 0.0f;
            links.break_at[k] = body.settings.break_strain > 0 ? body.settings.break_strain : inf;
            creep_rate[k] = pl.enabled ? pl.creep : 0.0f;
            links.creep_keep[k] = creep_h > 0 && creep_rate[k] > 0 ? std::exp(-creep_rate[k] * creep_h) : 0.0f;
            slot_local[k] = local[j];
            body.link_slot[local[j]] = std::uint32_t(k);
            first_moved = k;
        }
    };
    for (std::size_t g = groups; g-- > 0;)
        for (std::size_t c = colours2; c-- > 0;) {
            const std::size_t s = g * colours + c;
            const bool old = c < colours, mine = g == target && c < body_colours;
            if (mine) put_new(sevens_end[c], colour_begin[c + 1]);
            if (old) move_old(segment_sevens[s], segment_begin[s + 1]);
            if (mine) put_new(sevens[c], sevens_end[c]);
            if (old) move_old(segment_tail[s], segment_sevens[s]);
            if (mine) put_new(colour_begin[c], sevens[c]);
            if (old) move_old(segment_begin[s], segment_tail[s]);
        }
    for (std::size_t k = first_moved; k < m2; ++k) bodies[body_of[links.a[k]]].link_slot[slot_local[k]] = std::uint32_t(k);
    segment_begin = std::move(begin2);
    links_prepared_h = -1;  // the derived fields (constraints::prepare_links) of the new links
    if (colours2 != colours) colour_order.resize(colours2), colour_order_seeded = UINT64_MAX;
    reserve_events();
    find_segment_tails();

    // Adjacency: the body's rows after the others' (its particles are the last ones so far).
    if (adj_begin.size() != std::size_t(body.first) + 1) broken_layout("bodies appended out of order");
    std::vector<std::uint32_t> degree(body.count, 0);
    for (const Link& l : body_links) ++degree[l[0]], ++degree[l[1]];
    adj_begin.resize(std::size_t(body.first) + body.count + 1);
    for (std::uint32_t i = 0; i < body.count; ++i) adj_begin[body.first + i + 1] = adj_begin[body.first + i] + degree[i];
    adj.resize(adj_begin.back());
    std::vector<std::uint32_t> at(adj_begin.begin() + body.first, adj_begin.end() - 1);
    for (const Link& l : body_links) {
        adj[at[l[0]]++] = body.first + l[1];
        adj[at[l[1]]++] = body.first + l[0];
    }
    for (std::uint32_t i = 0; i < body.count; ++i)
        std::sort(adj.begin() + adj_begin[body.first + i], adj.begin() + adj_begin[body.first + i + 1]);
    any_pairs = any_pairs || body_self_collide[bi] || (body_collide[bi] && colliding_bodies() > 1);
}

void World::State::drop_body_layout(std::uint32_t bi, bool links_too) {
    BodyRec& body = bodies[bi];
    const std::uint32_t first = body.first, count = body.count, end = first + count;
    if (links_too) drop_body_links(bi);
    // Adjacency: the body's rows out, the later rows' entries down.
    const std::uint32_t at = adj_begin[first], after = adj_begin[end], removed = after - at;
    for (std::size_t j = after; j < adj.size(); ++j) adj[j - removed] = adj[j] - count;
    adj.resize(adj.size() - removed);
    for (std::size_t i = end; i < adj_begin.size(); ++i) adj_begin[i - count] = adj_begin[i] - removed;
    adj_begin.resize(adj_begin.size() - count);
    bool self = false;
    for (std::size_t b = 0; b < bodies.size(); ++b) self = self || (b != bi && body_self_collide[b]);
    any_pairs = self || colliding_bodies() - (body_collide[bi] ? 1 : 0) > 1;
}

void World::State::drop_body_links(std::uint32_t bi) {
    BodyRec& body = bodies[bi];
    const std::uint32_t first = body.first, count = body.count, end = first + count;
    const std::size_t m = links.size();
    // Links: the body's slots out, the later particles' indices down, in place.
    std::vector<std::uint32_t> dead;
    dead.reserve(body.link_slot.size());
    for (std::uint32_t slot : body.link_slot)
        if (slot != UINT32_MAX) dead.push_back(slot);
    std::sort(dead.begin(), dead.end());
    std::size_t keep = 0, gone = 0;
    for (std::size_t k = 0; k < m; ++k) {
        if (gone < dead.size() && dead[gone] == k) {
            ++gone;
            continue;
        }
        if (keep != k) {
            bodies[body_of[links.a[k]]].link_slot[slot_local[k]] = std::uint32_t(keep);
            links.move(k, keep);
            creep_rate[keep] = creep_rate[k], slot_local[keep] = slot_local[k];
        }
        if (links.a[keep] >= end) links.a[keep] -= count, links.b[keep] -= count;  // a link lies in one body
        ++keep;
    }
    links.resize(keep), creep_rate.resize(keep), slot_local.resize(keep);
    body.link_slot.assign(body.link_slot.size(), UINT32_MAX);
    gone = 0;
    for (std::uint32_t& b : segment_begin) {
        while (gone < dead.size() && dead[gone] < b) ++gone;
        b -= std::uint32_t(gone);
    }
    for (std::uint32_t& b : domain_begin) b = b <= first ? b : b >= end ? b - count : first;
    // Colours no link uses any more go, as rebuild_links would leave them.
    body.link_broken.assign(body.link_broken.size(), 1);
    const std::size_t colours = colour_order.size(), colours2 = colours_in_use(bodies);
    if (colours2 < colours) {
        const std::size_t groups = link_groups();
        std::vector<std::uint32_t> begin2(groups * colours2 + 1, 0);
        for (std::size_t g = 0; g < groups; ++g)
            for (std::size_t c = 0; c < colours2; ++c) begin2[g * colours2 + c + 1] = segment_begin[g * colours + c + 1];
        begin2.back() = std::uint32_t(keep);
        segment_begin = std::move(begin2);
        colour_order.resize(colours2), colour_order_seeded = UINT64_MAX;
    }
    find_segment_tails();
}

void World::State::reserve_headroom() {
    // Capacity is address space until written: a body spawned later then grows the arrays in
    // place, where copying every body's links into new pages cost it several times its own
    // layout.
    const auto room = [](auto& field) {
        if (field.capacity() < field.size() + field.size() / 4) field.reserve(field.size() + field.size() / 2);
    };
    for (auto* field : {&links.rest, &links.compliance, &links.lambda, &links.inv_denom, &links.rest0, &links.yield,
                        &links.creep_keep, &links.max_plastic, &links.break_at, &creep_rate})
        room(*field);
    room(links.a), room(links.b), room(slot_local), room(adj);
    room(x), room(x_prev), room(v), room(mass), room(radius), room(body_of), room(velocity_final), room(rest_position);
}

void World::State::check_layout() const {
    const std::size_t m = links.size(), n = x.size();
    if (slot_local.size() != m || creep_rate.size() != m) broken_layout("slot maps of the wrong size");
    std::size_t intact = 0;
    for (std::size_t bi = 0; bi < bodies.size(); ++bi) {
        const BodyRec& b = bodies[bi];
        for (std::size_t k = 0; k < b.link_slot.size(); ++k) {
            const std::uint32_t slot = b.link_slot[k];
            if (b.removed || b.link_broken[k]) {
                if (slot != UINT32_MAX) broken_layout("a broken or removed link holds a slot");
                continue;
            }
            ++intact;
            if (slot >= m || slot_local[slot] != k) broken_layout("link_slot and slot_local are not inverse");
            const Link& l = b.settings.cage.links[k];
            if (links.a[slot] != b.first + l[0] || links.b[slot] != b.first + l[1] || body_of[links.a[slot]] != bi)
                broken_layout("a slot joins other particles than its link's");
        }
    }
    if (intact != m) broken_layout("slots without a link");
    const std::size_t groups = link_groups(), colours = colour_order.size();
    if (segment_begin.size() != groups * colours + 1 || segment_begin.front() != 0 || segment_begin.back() != m)
        broken_layout("segments do not cover the links");
    if (domain_begin.size() != std::size_t(link_domains) + 1 || domain_begin.front() != 0 || domain_begin.back() != n)
        broken_layout("domains do not cover the particles");
    std::vector<std::uint32_t> stamp(n, UINT32_MAX);
    for (std::size_t s = 0; s + 1 < segment_begin.size(); ++s) {
        const std::uint32_t b = segment_begin[s], e = segment_begin[s + 1];
        if (e < b || segment_tail[s] < b || segment_sevens[s] < segment_tail[s] || e < segment_sevens[s] ||
            (segment_tail[s] - b) % 8 != 0 || (segment_sevens[s] - segment_tail[s]) % 7 != 0)
            broken_layout("segment " + std::to_string(s) + "'s sections are invalid");
        const std::size_t g = s / std::max<std::size_t>(colours, 1);
        for (std::uint32_t k = b; k < e; ++k) {
            for (std::uint32_t p : {links.a[k], links.b[k]}) {
                if (p >= n) broken_layout("a link past the particles");
                if (stamp[p] == s) broken_layout("two links of segment " + std::to_string(s) + " share particle " + std::to_string(p));
                stamp[p] = std::uint32_t(s);
                if (link_domains > 1 && g < link_domains && (p < domain_begin[g] || p >= domain_begin[g + 1]))
                    broken_layout("a link of domain " + std::to_string(g) + " leaves it");
            }
        }
    }
    if (adj_begin.size() != n + 1 || adj_begin.back() != adj.size()) broken_layout("adjacency does not cover the particles");
}

}  // namespace pbdeform
