#include "pbdeform/pieces.h"

#include <algorithm>
#include <stdexcept>
#include <string>

namespace pbdeform {

namespace {

[[noreturn]] void invalid(const std::string& what) { throw std::invalid_argument("Pieces: " + what); }

}  // namespace

Pieces::Pieces(std::size_t particle_count, std::span<const Link> links) : link_end_(links.begin(), links.end()) {
    if (particle_count >= UINT32_MAX) invalid("too many particles");
    const auto np = std::uint32_t(particle_count);
    for (std::size_t l = 0; l < links.size(); ++l)
        if (links[l][0] >= np || links[l][1] >= np)
            invalid("link " + std::to_string(l) + " joins a particle out of range (" + std::to_string(np) + " particles)");
    begin_.assign(np + 1, 0);
    for (const Link& l : links)
        if (l[0] != l[1]) ++begin_[l[0] + 1], ++begin_[l[1] + 1];
    for (std::uint32_t i = 0; i < np; ++i) begin_[i + 1] += begin_[i];
    neighbour_.resize(begin_[np]);
    neighbour_link_.resize(begin_[np]);
    std::vector<std::uint32_t> fill(begin_.begin(), begin_.end() - 1);
    for (std::size_t k = 0; k < links.size(); ++k) {
        const Link& l = links[k];
        if (l[0] == l[1]) continue;
        neighbour_[fill[l[0]]] = l[1], neighbour_link_[fill[l[0]]++] = std::uint32_t(k);
        neighbour_[fill[l[1]]] = l[0], neighbour_link_[fill[l[1]]++] = std::uint32_t(k);
    }
    broken_.assign(links.size(), 0);
    world_broken_.assign(links.size(), 0);
    piece_.assign(np, 0);
    size_.assign(np, 0);
    mark_.assign(np, 0);
    queue_a_.resize(np);
    queue_b_.resize(np);
    reserve_scratch();
    label_from_scratch();
}

// Also at a copy's first break (a copy keeps sizes, not capacities).
void Pieces::reserve_scratch() {
    if (seeds_.capacity() >= 2 * link_end_.size() && moved_.capacity() >= piece_.size()) return;
    seeds_.reserve(2 * link_end_.size());
    fresh_.reserve(link_end_.size());
    events_.reserve(piece_.size());
    moved_.reserve(piece_.size());
    snapped_.reserve(link_end_.size());
}

Pieces::Pieces(const World& world, BodyId body)
    : Pieces(world.particle_count(body), world.body_settings(body).cage.links) {}

void Pieces::label_from_scratch() {
    std::fill(size_.begin(), size_.end(), 0u);
    const std::uint32_t tag = next_tag();
    piece_count_ = 0;
    for (std::uint32_t s = 0; s < piece_.size(); ++s) {
        if (mark_[s] == tag) continue;
        const auto id = std::uint32_t(piece_count_++);
        std::uint32_t head = 0, tail = 0;
        queue_a_[tail++] = s;
        mark_[s] = tag;
        while (head < tail) {
            const std::uint32_t u = queue_a_[head++];
            piece_[u] = id;
            for (std::uint32_t e = begin_[u]; e < begin_[u + 1]; ++e) {
                const std::uint32_t w = neighbour_[e];
                if (broken_[neighbour_link_[e]] || mark_[w] == tag) continue;
                mark_[w] = tag;
                queue_a_[tail++] = w;
            }
        }
        size_[id] = tail;
    }
}

// Two tags per race (one per side); the marks are cleared when the counter would wrap.
std::uint32_t Pieces::next_tag() {
    if (tag_ >= UINT32_MAX - 4) {
        std::fill(mark_.begin(), mark_.end(), 0u);
        tag_ = 0;
    }
    tag_ += 2;
    return tag_;
}

void Pieces::reset() {
    std::fill(broken_.begin(), broken_.end(), std::uint8_t{0});
    broken_count_ = 0;
    events_.clear();
    moved_.clear();
    snapped_.clear();
    label_from_scratch();
}

int Pieces::race(std::uint32_t a, std::uint32_t b, std::uint32_t& visited) {
    const std::uint32_t ta = next_tag(), tb = ta + 1;
    std::uint32_t ha = 0, ea = 0, hb = 0, eb = 0;
    queue_a_[ea++] = a, mark_[a] = ta;
    queue_b_[eb++] = b, mark_[b] = tb;
    // One particle of each side in turn, so the work is about twice the side that runs out.
    for (;;) {
        if (ha == ea) return visited = ea, 1;
        const std::uint32_t u = queue_a_[ha++];
        for (std::uint32_t e = begin_[u]; e < begin_[u + 1]; ++e) {
            if (broken_[neighbour_link_[e]]) continue;
            const std::uint32_t w = neighbour_[e];
            if (mark_[w] == tb) return 0;
            if (mark_[w] != ta) mark_[w] = ta, queue_a_[ea++] = w;
        }
        if (hb == eb) return visited = eb, 2;
        const std::uint32_t v = queue_b_[hb++];
        for (std::uint32_t e = begin_[v]; e < begin_[v + 1]; ++e) {
            if (broken_[neighbour_link_[e]]) continue;
            const std::uint32_t w = neighbour_[e];
            if (mark_[w] == ta) return 0;
            if (mark_[w] != tb) mark_[w] = tb, queue_b_[eb++] = w;
        }
    }
}

void Pieces::split_off(std::span<const std::uint32_t> particles, double time, BodyId body) {
    const std::uint32_t parent = piece_[particles[0]];
    const auto id = std::uint32_t(piece_count_++);
    for (std::uint32_t p : particles) piece_[p] = id;
    moved_.insert(moved_.end(), particles.begin(), particles.end());
    size_[id] = std::uint32_t(particles.size());
    size_[parent] -= std::uint32_t(particles.size());
    events_.push_back({time, body, id, size_[id], parent, size_[parent]});
}

bool Pieces::break_links(std::span<const std::uint32_t> links) {
    for (std::uint32_t l : links)
        if (l >= link_end_.size())
            invalid("break_links: link " + std::to_string(l) + " out of range (" + std::to_string(link_end_.size()) + " links)");
    reserve_scratch();
    events_.clear();
    moved_.clear();
    seeds_.clear();
    snapped_.clear();
    restarted_ = false;
    for (std::uint32_t l : links) {
        if (broken_[l]) continue;
        broken_[l] = 1;
        ++broken_count_;
        snapped_.push_back(l);
        if (link_end_[l][0] != link_end_[l][1]) seeds_.push_back(link_end_[l][0]), seeds_.push_back(link_end_[l][1]);
    }
    if (seeds_.empty()) return false;
    // By piece, then particle: each piece's seeds are settled against one reference seed.
    std::sort(seeds_.begin(), seeds_.end(), [&](std::uint32_t x, std::uint32_t y) {
        return piece_[x] != piece_[y] ? piece_[x] < piece_[y] : x < y;
    });
    seeds_.erase(std::unique(seeds_.begin(), seeds_.end()), seeds_.end());
    // Every part a piece splits into holds a seed (its links to the rest all broke now); each
    // seed still in the old piece is raced against the reference: a side that runs out is a
    // part of its own, so at the end the seeds left in the old piece are all connected.
    std::size_t g = 0;
    while (g < seeds_.size()) {
        const std::uint32_t old = piece_[seeds_[g]];
        std::size_t end = g;
        while (end < seeds_.size() && piece_[seeds_[end]] == old) ++end;
        std::uint32_t ref = seeds_[g];
        for (std::size_t s = g + 1; s < end; ++s) {
            const std::uint32_t p = seeds_[s];
            if (piece_[p] != old || piece_[ref] != old) continue;
            std::uint32_t visited = 0;
            const int r = race(ref, p, visited);
            if (r == 1) {
                split_off(std::span<const std::uint32_t>(queue_a_).first(visited), time_, body_);
                ref = p;
            } else if (r == 2) {
                split_off(std::span<const std::uint32_t>(queue_b_).first(visited), time_, body_);
            }
        }
        g = end;
    }
    return !events_.empty();
}

bool Pieces::update(const World& world, BodyId body) {
    const std::size_t np = world.particle_count(body);
    const std::size_t nl = world.body_settings(body).cage.links.size();
    if (np != piece_.size() || nl != link_end_.size())
        invalid("update: the body has " + std::to_string(np) + " particles and " + std::to_string(nl) +
                " links, the pieces were made for " + std::to_string(piece_.size()) + " and " +
                std::to_string(link_end_.size()));
    const std::size_t broken = world.broken_link_count(body);
    if (broken == broken_count_ && events_.empty() && snapped_.empty() && !restarted_) return false;
    reserve_scratch();
    events_.clear();
    moved_.clear();
    snapped_.clear();
    restarted_ = false;
    if (broken == broken_count_) return false;
    world.broken_links(body, world_broken_);
    bool healed = false;
    for (std::size_t l = 0; l < nl && !healed; ++l) healed = broken_[l] && !world_broken_[l];
    if (healed) {
        // A restore went back before some breaks: start again from the intact graph.
        reset();
    }
    fresh_.clear();
    for (std::size_t l = 0; l < nl; ++l)
        if (world_broken_[l] && !broken_[l]) fresh_.push_back(std::uint32_t(l));
    time_ = world.time();
    body_ = body;
    const bool split = break_links(fresh_);
    time_ = 0;
    body_ = {};
    if (healed) {
        moved_.clear();
        for (std::uint32_t i = 0; i < piece_.size(); ++i) moved_.push_back(i);
        restarted_ = true;
    }
    return split || healed;
}

}  // namespace pbdeform
