// The pieces of a body: connected components of its particles over the links still intact,
// followed as links snap. Pieces only split, so each update searches from the snapped links'
// ends alone (two breadth-first searches racing, the one that runs out first is a new piece),
// and costs about the smaller side's size, not the body's. Allocates nothing after
// construction (a copy: after its first break, which sizes its scratch again).
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "pbdeform/ids.h"
#include "pbdeform/settings.h"
#include "pbdeform/world.h"

namespace pbdeform {

// A piece that split off, for a game's debris logic.
struct PieceEvent {
    double time = 0;                          // World::time() of the update that found it (0 without a World)
    BodyId body{};                            // null without a World
    std::uint32_t piece = 0;                  // the new piece's id
    std::uint32_t particle_count = 0;         // its particles
    std::uint32_t parent = 0;                 // the piece it split from
    std::uint32_t parent_particle_count = 0;  // the particles left in the parent
};

class Pieces {
public:
    // particle_count particles joined by links (either direction; self-links join nothing).
    // The pieces at the start are the graph's components, numbered from 0 in the order of
    // their lowest particle. Throws std::invalid_argument for a link index out of range.
    Pieces(std::size_t particle_count, std::span<const Link> links);
    // A World body's particles and its original links (BodySettings::cage.links).
    Pieces(const World& world, BodyId body);

    // Follows the body's snapped links (World::broken_links) since the last update; true when
    // a piece split off (events() lists them). Nothing is read while the body's snapped-link
    // count is the one last seen. A World restored to a state with fewer snapped links starts
    // the pieces again from the intact graph. Throws std::invalid_argument for an
    // unknown id or a body of another particle or link count.
    bool update(const World& world, BodyId body);
    // Snaps these links (indices into the constructor's links; snapped ones are ignored) and
    // splits the pieces they separate; true when a piece split off. Throws
    // std::invalid_argument for an index out of range, before anything changes.
    bool break_links(std::span<const std::uint32_t> links);
    // Every link intact again, the pieces those at the start.
    void reset();

    std::size_t particle_count() const { return piece_.size(); }
    std::size_t link_count() const { return link_end_.size(); }
    std::size_t piece_count() const { return piece_count_; }
    // Piece id per particle; ids are below piece_count().
    std::span<const std::uint32_t> piece_of() const { return piece_; }
    std::uint32_t particles_in(std::uint32_t piece) const { return piece < piece_count_ ? size_[piece] : 0; }
    bool link_broken(std::uint32_t link) const { return link < broken_.size() && broken_[link] != 0; }
    std::span<const Link> links() const { return link_end_; }
    // Pieces split off by the last update or break_links, in the order found.
    std::span<const PieceEvent> events() const { return events_; }
    // Particles whose piece the last update or break_links changed (each once; every particle
    // after a restart).
    std::span<const std::uint32_t> moved() const { return moved_; }
    // Links the last update or break_links snapped (all snapped ones after a restart).
    std::span<const std::uint32_t> snapped() const { return snapped_; }
    // Whether the last update started again from the intact graph (a World restored to fewer
    // snapped links).
    bool restarted() const { return restarted_; }
    // Intact link neighbours of particle i: entries [neighbour_begin(i), neighbour_begin(i+1))
    // of neighbour_particle() whose neighbour_link() is not broken.
    std::uint32_t neighbour_begin(std::uint32_t i) const { return begin_[i]; }
    std::span<const std::uint32_t> neighbour_particle() const { return neighbour_; }
    std::span<const std::uint32_t> neighbour_link() const { return neighbour_link_; }

private:
    void label_from_scratch();
    void reserve_scratch();
    // Races searches from a and b over intact links; returns 0 when they meet, 1 when a's side
    // ran out first (its particles are queue_a_[0, visited)), 2 when b's did.
    int race(std::uint32_t a, std::uint32_t b, std::uint32_t& visited);
    void split_off(std::span<const std::uint32_t> particles, double time, BodyId body);
    std::uint32_t next_tag();

    std::vector<Link> link_end_;
    std::vector<std::uint8_t> broken_;
    std::vector<std::uint8_t> world_broken_;  // update()'s copy of World::broken_links
    std::vector<std::uint32_t> begin_, neighbour_, neighbour_link_;  // CSR, both directions
    std::vector<std::uint32_t> piece_, size_;
    std::size_t piece_count_ = 0;
    std::vector<std::uint32_t> mark_, queue_a_, queue_b_, seeds_, fresh_;
    std::uint32_t tag_ = 0;
    std::size_t broken_count_ = 0;
    double time_ = 0;  // what update() stamps the events of its break_links with
    BodyId body_{};
    std::vector<PieceEvent> events_;
    std::vector<std::uint32_t> moved_, snapped_;
    bool restarted_ = false;
};

}  // namespace pbdeform
