// Tearing a skin along its cage's fracture (skin.h, "Tearing"): pieces from Pieces, vertices
// bound again inside their piece, triangles across a crack given copies of their corners.
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "pbdeform/skin.h"

namespace pbdeform {

namespace {

constexpr std::uint32_t none = UINT32_MAX;
// A particle left with fewer intact links than this (and than it had at rest) hangs by a
// thread: its frame is barely determined, so nothing moves with it but itself.
constexpr std::uint32_t min_framed_links = 4;

}  // namespace

struct Skin::Tear {
    Pieces pieces;
    std::size_t k = 0;
    std::vector<std::uint32_t> anchor;          // per rest vertex: its heaviest influence
    std::vector<std::uint32_t> orig_particle;   // the binding's influences, k per rest vertex
    std::vector<float> orig_weight;
    std::vector<Vec3> orig_offset;
    std::vector<std::uint32_t> rest_indices;    // the rest mesh's triangles
    std::vector<std::uint32_t> vt_begin, vt;    // rest vertex -> its triangles (CSR)
    std::vector<std::uint32_t> pv_begin, pv;    // particle -> rest vertices it weighs on (CSR)
    std::vector<std::uint32_t> link_entry;      // 2 per link: its entries in neighbour_ (none: self-link)
    std::vector<Float4> orig_direction;         // neighbour_direction_ before any break
    std::vector<std::uint32_t> rest_degree, degree;  // per particle: links at rest, intact now
    std::vector<std::uint32_t> sorted_neighbour, sorted_link;  // Pieces' CSR, each range sorted by neighbour
    // Per rest vertex: its influences, or its triangles' anchors, hold a pair the cage never
    // linked directly (they move together only while in one piece).
    std::vector<std::uint8_t> loose;
    // Copies: vertex rest_vertices + c is copy c of rest vertex copy_source[c], moving with
    // particle copy_side[c] (none: free).
    std::vector<std::uint32_t> copy_source, copy_side, copy_next, copy_uses;
    std::vector<std::uint8_t> copy_stale;       // its particles changed piece: bind again when used
    std::vector<std::uint32_t> first_copy;      // per rest vertex: its list of copies
    std::vector<std::uint32_t> rebound;         // rest vertices bound again since binding
    std::vector<std::uint8_t> is_rebound;
    std::vector<std::uint32_t> free_copies;
    // Scratch, sized at binding.
    std::vector<std::uint32_t> particle_mark, end_mark, vertex_mark, triangle_mark, touched_vertices, touched_triangles,
        released;
    std::uint32_t stamp = 0;
    std::size_t max_degree = 0;
    std::vector<std::uint32_t> candidates;
    std::vector<float> candidate_d2;
    std::vector<std::uint32_t> order;

    Tear(std::size_t np, std::span<const std::array<uint32_t, 2>> links) : pieces(np, links) {}
    std::uint32_t next_stamp() {
        if (stamp >= UINT32_MAX - 4) {
            std::fill(particle_mark.begin(), particle_mark.end(), 0u);
            std::fill(end_mark.begin(), end_mark.end(), 0u);
            std::fill(vertex_mark.begin(), vertex_mark.end(), 0u);
            std::fill(triangle_mark.begin(), triangle_mark.end(), 0u);
            stamp = 0;
        }
        return ++stamp;
    }
};

void Skin::TearDeleter::operator()(Tear* t) const { delete t; }

Skin::TearBox::TearBox(const TearBox& o) : p(o.p ? new Tear(*o.p) : nullptr) {}

Skin::TearBox& Skin::TearBox::operator=(const TearBox& o) {
    if (this != &o) p.reset(o.p ? new Tear(*o.p) : nullptr);
    return *this;
}

const Pieces* Skin::pieces() const { return tear_.p ? &tear_.p->pieces : nullptr; }

std::span<const PieceEvent> Skin::piece_events() const {
    return tear_.p ? tear_.p->pieces.events() : std::span<const PieceEvent>{};
}

std::uint32_t Skin::copy_source(std::size_t vertex) const {
    if (vertex >= vertex_count())
        throw std::invalid_argument("Skin::copy_source: vertex " + std::to_string(vertex) + " out of range (" +
                                    std::to_string(vertex_count()) + " vertices)");
    return vertex < rest_vertices_ ? std::uint32_t(vertex) : tear_.p->copy_source[vertex - rest_vertices_];
}

void Skin::init_tear(const Mesh& rest_mesh, std::span<const std::array<uint32_t, 2>> links) {
    const std::size_t np = rest_particles_.size(), nv = rest_vertices_, k = std::size_t(k_);
    const std::size_t nt = rest_mesh.indices.size() / 3;
    tear_.p.reset(new Tear(np, links));
    Tear& t = *tear_.p;
    t.k = k;
    t.orig_particle = influence_particle_.get();
    t.orig_weight = influence_weight_.get();
    t.orig_offset = influence_offset_.get();
    t.rest_indices = rest_mesh.indices;
    t.orig_direction = neighbour_direction_.get();
    t.anchor.resize(nv);
    for (std::size_t v = 0; v < nv; ++v) {
        std::size_t best = 0;
        for (std::size_t s = 1; s < k; ++s)
            if (influence_weight_[v * k + s] > influence_weight_[v * k + best]) best = s;
        t.anchor[v] = influence_particle_[v * k + best];
    }
    t.vt_begin.assign(nv + 1, 0);
    for (std::uint32_t i : rest_mesh.indices) ++t.vt_begin[i + 1];
    for (std::size_t v = 0; v < nv; ++v) t.vt_begin[v + 1] += t.vt_begin[v];
    t.vt.resize(t.vt_begin[nv]);
    {
        std::vector<std::uint32_t> fill(t.vt_begin.begin(), t.vt_begin.end() - 1);
        for (std::size_t i = 0; i < rest_mesh.indices.size(); ++i)
            t.vt[fill[rest_mesh.indices[i]]++] = std::uint32_t(i / 3);
    }
    t.pv_begin.assign(np + 1, 0);
    for (std::size_t e = 0; e < nv * k; ++e)
        if (influence_weight_[e] > 0) ++t.pv_begin[influence_particle_[e] + 1];
    for (std::size_t i = 0; i < np; ++i) t.pv_begin[i + 1] += t.pv_begin[i];
    t.pv.resize(t.pv_begin[np]);
    {
        std::vector<std::uint32_t> fill(t.pv_begin.begin(), t.pv_begin.end() - 1);
        for (std::size_t e = 0; e < nv * k; ++e)
            if (influence_weight_[e] > 0) t.pv[fill[influence_particle_[e]]++] = std::uint32_t(e / k);
    }
    // The entries the constructor gave each link, in the same order.
    t.link_entry.assign(2 * links.size(), none);
    {
        std::vector<std::uint32_t> fill(neighbour_begin_.begin(), neighbour_begin_.end() - 1);
        for (std::size_t l = 0; l < links.size(); ++l)
            if (links[l][0] != links[l][1]) {
                t.link_entry[2 * l] = fill[links[l][0]]++;
                t.link_entry[2 * l + 1] = fill[links[l][1]]++;
            }
    }
    {
        const auto nb = t.pieces.neighbour_particle();
        const auto nl = t.pieces.neighbour_link();
        std::vector<std::pair<std::uint32_t, std::uint32_t>> range;
        t.sorted_neighbour.resize(nb.size());
        t.sorted_link.resize(nb.size());
        for (std::uint32_t i = 0; i < np; ++i) {
            range.clear();
            for (std::uint32_t e = t.pieces.neighbour_begin(i); e < t.pieces.neighbour_begin(i + 1); ++e) range.push_back({nb[e], nl[e]});
            std::sort(range.begin(), range.end());
            for (std::size_t j = 0; j < range.size(); ++j) {
                t.sorted_neighbour[t.pieces.neighbour_begin(i) + j] = range[j].first;
                t.sorted_link[t.pieces.neighbour_begin(i) + j] = range[j].second;
            }
        }
    }
    {
        const auto linked = [&](std::uint32_t a, std::uint32_t b) {
            const std::uint32_t* first = t.sorted_neighbour.data() + t.pieces.neighbour_begin(a);
            const std::uint32_t* last = t.sorted_neighbour.data() + t.pieces.neighbour_begin(a + 1);
            return a == b || std::binary_search(first, last, b);
        };
        t.loose.assign(nv, 0);
        for (std::size_t v = 0; v < nv; ++v)
            for (std::size_t s = 0; s < k && !t.loose[v]; ++s)
                for (std::size_t r = 0; r < s; ++r)
                    if (influence_weight_[v * k + s] > 0 && influence_weight_[v * k + r] > 0 &&
                        !linked(influence_particle_[v * k + s], influence_particle_[v * k + r]))
                        t.loose[v] = 1;
        for (std::size_t i = 0; i + 2 < rest_mesh.indices.size(); i += 3) {
            const std::uint32_t* c = &rest_mesh.indices[i];
            if (!linked(t.anchor[c[0]], t.anchor[c[1]]) || !linked(t.anchor[c[0]], t.anchor[c[2]]) ||
                !linked(t.anchor[c[1]], t.anchor[c[2]]))
                t.loose[c[0]] = t.loose[c[1]] = t.loose[c[2]] = 1;
        }
    }
    t.rest_degree.resize(np);
    for (std::size_t i = 0; i < np; ++i) t.rest_degree[i] = neighbour_begin_[i + 1] - neighbour_begin_[i];
    t.degree = t.rest_degree;
    t.first_copy.assign(nv, none);
    t.is_rebound.assign(nv, 0);
    t.particle_mark.assign(np, 0);
    t.end_mark.assign(np, 0);
    t.vertex_mark.assign(nv, 0);
    t.triangle_mark.assign(nt, 0);
    // Candidates of a binding: a particle, its link neighbours and k influences.
    for (std::size_t i = 0; i < np; ++i) t.max_degree = std::max<std::size_t>(t.max_degree, neighbour_begin_[i + 1] - neighbour_begin_[i]);
    reserve_room();
}

// Room for nv / 2 + 64 copies; also at a copy's first break (copying a Skin keeps the sizes of
// its arrays, not their capacities).
void Skin::reserve_room() {
    Tear& t = *tear_.p;
    const std::size_t nv = rest_vertices_, k = t.k, nt = t.rest_indices.size() / 3;
    const std::size_t room = nv + nv / 2 + 64;
    if (influence_particle_.capacity() >= room * k && t.released.capacity() >= 3 * nt) return;
    t.copy_source.reserve(room - nv);
    t.copy_side.reserve(room - nv);
    t.copy_next.reserve(room - nv);
    t.copy_uses.reserve(room - nv);
    t.copy_stale.reserve(room - nv);
    t.free_copies.reserve(room - nv);
    t.released.reserve(3 * nt);
    t.touched_vertices.reserve(nv);
    t.touched_triangles.reserve(nt);
    t.rebound.reserve(nv);
    t.candidates.reserve(t.max_degree + k + 1);
    t.candidate_d2.reserve(t.max_degree + k + 1);
    t.order.reserve(t.max_degree + k + 1);
    influence_particle_.mut().reserve(room * k);
    influence_weight_.mut().reserve(room * k);
    influence_offset_.mut().reserve(room * k);
    rest_positions_.mut().reserve(room);
    rest_normals_.mut().reserve(room);
    deformed_.positions.reserve(room);
    deformed_.normals.reserve(room);
    if (!deformed_.uvs.empty()) deformed_.uvs.reserve(2 * room);
}

void Skin::tear(const World& world, BodyId body) {
    if (!tear_.p) return;
    if (world.particle_count(body) != rest_particles_.size())
        throw std::invalid_argument("Skin::tear: the body has " + std::to_string(world.particle_count(body)) +
                                    " particles, the skin was bound to " + std::to_string(rest_particles_.size()));
    Pieces& pieces = tear_.p->pieces;
    pieces.update(world, body);
    if (pieces.restarted() || !pieces.snapped().empty()) follow_pieces();
}

void Skin::break_links(std::span<const std::uint32_t> links) {
    if (!tear_.p) return;
    tear_.p->pieces.break_links(links);
    if (!tear_.p->pieces.snapped().empty()) follow_pieces();
}

// Back to the binding as made (a restart, before the pieces are followed again).
void Skin::restore_binding() {
    Tear& t = *tear_.p;
    const std::size_t nv = rest_vertices_;
    influence_particle_.mut().assign(t.orig_particle.begin(), t.orig_particle.end());
    influence_weight_.mut().assign(t.orig_weight.begin(), t.orig_weight.end());
    influence_offset_.mut().assign(t.orig_offset.begin(), t.orig_offset.end());
    rest_positions_.mut().resize(nv);
    rest_normals_.mut().resize(nv);
    deformed_.positions.resize(nv);
    deformed_.normals.resize(nv);
    if (!deformed_.uvs.empty()) deformed_.uvs.resize(2 * nv);
    deformed_.indices.assign(t.rest_indices.begin(), t.rest_indices.end());
    neighbour_direction_.mut().assign(t.orig_direction.begin(), t.orig_direction.end());
    t.copy_source.clear();
    t.copy_side.clear();
    t.copy_next.clear();
    t.copy_uses.clear();
    t.copy_stale.clear();
    t.free_copies.clear();
    std::fill(t.first_copy.begin(), t.first_copy.end(), none);
    std::fill(t.is_rebound.begin(), t.is_rebound.end(), std::uint8_t{0});
    t.rebound.clear();
    t.degree = t.rest_degree;
}

// Whether two particles move as one: the same, or both framed and joined by an intact link;
// particles the cage never linked directly, when both framed and in the same piece.
bool Skin::together(std::uint32_t a, std::uint32_t b) const {
    const Tear& t = *tear_.p;
    if (a == b) return true;
    const auto framed = [&](std::uint32_t p) { return t.degree[p] >= std::min(min_framed_links, t.rest_degree[p]); };
    if (!framed(a) || !framed(b)) return false;
    // a's neighbours sorted by index (with their links), searched by halving.
    const std::uint32_t* first = t.sorted_neighbour.data() + t.pieces.neighbour_begin(a);
    const std::uint32_t* last = t.sorted_neighbour.data() + t.pieces.neighbour_begin(a + 1);
    const std::uint32_t* e = std::lower_bound(first, last, b);
    bool linked = false;
    for (; e != last && *e == b; ++e) {
        if (!t.pieces.link_broken(t.sorted_link[std::size_t(e - t.sorted_neighbour.data())])) return true;
        linked = true;
    }
    return !linked && t.pieces.piece_of()[a] == t.pieces.piece_of()[b];
}

// Whether every particle vertex v weighs on moves with every one w weighs on.
bool Skin::consistent(std::size_t v, std::size_t w) const {
    const std::size_t k = tear_.p->k;
    if (v == w) return true;
    for (std::size_t s = 0; s < k; ++s) {
        if (!(influence_weight_[v * k + s] > 0)) continue;
        const std::uint32_t p = influence_particle_[v * k + s];
        for (std::size_t r = 0; r < k; ++r)
            if (influence_weight_[w * k + r] > 0 && influence_particle_[w * k + r] != p &&
                !together(p, influence_particle_[w * k + r]))
                return false;
    }
    return true;
}

// Binds `vertex` (rest vertex `source` or a copy of it) to the particles that move with
// particle `side`: it and its intact link neighbours, and the source's own influences that are
// together with it; the k nearest, weighted as at binding. Depends on (source, side) alone, so
// copies along a uv seam bind alike.
void Skin::bind_to_side(std::size_t vertex, std::uint32_t source, std::uint32_t side) {
    Tear& t = *tear_.p;
    const std::size_t k = t.k;
    const std::uint32_t mark = t.next_stamp();
    t.candidates.clear();
    const auto add = [&](std::uint32_t p) {
        if (t.particle_mark[p] != mark) t.particle_mark[p] = mark, t.candidates.push_back(p);
    };
    add(side);
    const auto nb = t.pieces.neighbour_particle();
    const auto nl = t.pieces.neighbour_link();
    for (std::uint32_t e = t.pieces.neighbour_begin(side); e < t.pieces.neighbour_begin(side + 1); ++e)
        if (!t.pieces.link_broken(nl[e]) && together(side, nb[e])) add(nb[e]);
    for (std::size_t s = 0; s < k; ++s)
        if (const std::uint32_t p = t.orig_particle[source * k + s]; together(side, p)) add(p);
    const Vec3 x = rest_positions_[source] + rest_centre_;
    t.candidate_d2.clear();
    t.order.clear();
    for (std::size_t c = 0; c < t.candidates.size(); ++c) {
        t.candidate_d2.push_back(length2(x - rest_particles_[t.candidates[c]]));
        t.order.push_back(std::uint32_t(c));
    }
    std::sort(t.order.begin(), t.order.end(), [&](std::uint32_t a, std::uint32_t b) {
        return t.candidate_d2[a] != t.candidate_d2[b] ? t.candidate_d2[a] < t.candidate_d2[b] : t.candidates[a] < t.candidates[b];
    });
    // Nearest first, each taken only when it moves with every one taken before.
    std::size_t found = 0;
    for (std::size_t c = 0; c < t.order.size() && found < k + 1; ++c) {
        bool with = true;
        for (std::size_t f = 0; f < found && with; ++f) with = together(t.candidates[t.order[f]], t.candidates[t.order[c]]);
        if (with) t.order[found++] = t.order[c];
    }
    float inv[8] = {};
    const std::size_t used = std::min(found, k);
    if (t.candidate_d2[t.order[0]] == 0) {
        inv[0] = 1;
    } else {
        const float cutoff = found > k ? 1.0f / std::sqrt(t.candidate_d2[t.order[k]]) : 0.0f;
        float sum = 0;
        for (std::size_t s = 0; s < used; ++s) sum += inv[s] = std::max(0.0f, 1.0f / std::sqrt(t.candidate_d2[t.order[s]]) - cutoff);
        if (!(sum > 0))
            for (std::size_t s = 0; s < used; ++s) inv[s] = 1.0f / std::sqrt(t.candidate_d2[t.order[s]]);
    }
    float sum = 0;
    for (std::size_t s = 0; s < used; ++s) sum += inv[s];
    for (std::size_t s = 0; s < k; ++s) {
        // Slots past the candidates: the nearest particle again, with no weight.
        const std::uint32_t p = t.candidates[t.order[s < used ? s : 0]];
        influence_particle_.mut()[vertex * k + s] = p;
        influence_weight_.mut()[vertex * k + s] = s < used ? inv[s] / sum : 0.0f;
        influence_offset_.mut()[vertex * k + s] = x - rest_particles_[p];
    }
}

// The copy of rest vertex `source` that moves with particle `side`, made (or bound again)
// when needed.
std::uint32_t Skin::copy_for(std::uint32_t source, std::uint32_t side) {
    Tear& t = *tear_.p;
    for (std::uint32_t c = t.first_copy[source]; c != none; c = t.copy_next[c])
        if (t.copy_side[c] == side) {
            if (t.copy_stale[c]) {
                bind_to_side(rest_vertices_ + c, source, side);
                t.copy_stale[c] = 0;
            }
            return std::uint32_t(rest_vertices_ + c);
        }
    std::uint32_t c;
    const std::size_t k = t.k;
    if (!t.free_copies.empty()) {
        c = t.free_copies.back();
        t.free_copies.pop_back();
        const std::size_t v = rest_vertices_ + c;
        rest_positions_.mut()[v] = rest_positions_[source];
        rest_normals_.mut()[v] = rest_normals_[source];
        deformed_.positions[v] = deformed_.positions[source];
        deformed_.normals[v] = deformed_.normals[source];
        if (!deformed_.uvs.empty()) deformed_.uvs[2 * v] = deformed_.uvs[2 * source], deformed_.uvs[2 * v + 1] = deformed_.uvs[2 * source + 1];
        t.copy_source[c] = source, t.copy_side[c] = side, t.copy_uses[c] = 0, t.copy_stale[c] = 0;
    } else {
        c = std::uint32_t(t.copy_source.size());
        rest_positions_.mut().push_back(rest_positions_[source]);
        rest_normals_.mut().push_back(rest_normals_[source]);
        deformed_.positions.push_back(deformed_.positions[source]);
        deformed_.normals.push_back(deformed_.normals[source]);
        if (!deformed_.uvs.empty()) {
            const float u = deformed_.uvs[2 * source], w = deformed_.uvs[2 * source + 1];
            deformed_.uvs.push_back(u);
            deformed_.uvs.push_back(w);
        }
        influence_particle_.mut().resize(influence_particle_.size() + k);
        influence_weight_.mut().resize(influence_weight_.size() + k);
        influence_offset_.mut().resize(influence_offset_.size() + k);
        t.copy_source.push_back(source);
        t.copy_side.push_back(side);
        t.copy_next.push_back(none);
        t.copy_uses.push_back(0);
        t.copy_stale.push_back(0);
    }
    t.copy_next[c] = t.first_copy[source];
    t.first_copy[source] = c;
    const std::size_t v = rest_vertices_ + c;
    bind_to_side(v, source, side);
    return std::uint32_t(v);
}

void Skin::follow_pieces() {
    // A copy that tears takes its own binding first (copies share theirs until then), so every
    // array below is this Skin's alone while it changes.
    (void)neighbour_direction_.mut(), (void)influence_particle_.mut(), (void)influence_weight_.mut();
    (void)influence_offset_.mut(), (void)rest_positions_.mut(), (void)rest_normals_.mut();
    reserve_room();
    Tear& t = *tear_.p;
    const Pieces& pieces = t.pieces;
    const std::size_t nv = rest_vertices_, k = t.k;
    if (pieces.restarted()) restore_binding();
    // A particle's frame leaves out its snapped links (zero direction: no contribution).
    for (std::uint32_t l : pieces.snapped())
        for (int end = 0; end < 2; ++end)
            if (const std::uint32_t e = t.link_entry[2 * l + std::size_t(end)]; e != none) {
                neighbour_direction_.mut()[e] = Float4{};
                --t.degree[pieces.links()[l][std::size_t(end)]];
            }

    // Touched: the ends of the links that snapped and the particles that changed piece; then the
    // vertices bound to them (as made, or as bound again since), and the sources of copies so
    // bound. Only the snapped links' ends count where the cage linked every pair directly.
    const std::uint32_t touched = t.next_stamp();
    const auto touch_particle = [&](std::uint32_t p) { t.particle_mark[p] = touched; };
    for (std::uint32_t l : pieces.snapped()) touch_particle(pieces.links()[l][0]), touch_particle(pieces.links()[l][1]);
    for (std::uint32_t p : pieces.moved()) touch_particle(p);
    const std::uint32_t vmark = t.next_stamp();
    t.touched_vertices.clear();
    const auto touch = [&](std::uint32_t v) {
        if (t.vertex_mark[v] != vmark) t.vertex_mark[v] = vmark, t.touched_vertices.push_back(v);
    };
    const auto touches = [&](std::size_t v) {
        for (std::size_t s = 0; s < k; ++s)
            if (influence_weight_[v * k + s] > 0 && t.particle_mark[influence_particle_[v * k + s]] == touched) return true;
        return false;
    };
    // Each end once (an end of several snapped links carries the same vertices).
    const std::uint32_t ends = t.next_stamp();
    for (std::uint32_t l : pieces.snapped())
        for (int end = 0; end < 2; ++end) {
            const std::uint32_t p = pieces.links()[l][std::size_t(end)];
            if (t.end_mark[p] == ends) continue;
            t.end_mark[p] = ends;
            for (std::uint32_t e = t.pv_begin[p]; e < t.pv_begin[p + 1]; ++e) touch(t.pv[e]);
        }
    // A particle that changed piece matters only where two particles move together for being in
    // one piece.
    for (std::uint32_t p : pieces.moved())
        for (std::uint32_t e = t.pv_begin[p]; e < t.pv_begin[p + 1]; ++e)
            if (t.loose[t.pv[e]] || pieces.restarted()) touch(t.pv[e]);
    for (std::uint32_t v : t.rebound)
        if (touches(v)) touch(v);
    for (std::size_t c = 0; c < t.copy_source.size(); ++c)
        if (t.copy_uses[c] != 0 && (touches(nv + c) || t.particle_mark[t.copy_side[c]] == touched)) {
            t.copy_stale[c] = 1;
            touch(t.copy_source[c]);
        }

    // Each touched rest vertex moves with its anchor, bound to what moves with it. Links only
    // snap, so a binding whole with its anchor now always was: it is the binding as made.
    for (std::uint32_t v : t.touched_vertices) {
        const std::uint32_t a = t.anchor[v];
        bool whole = true;
        for (std::size_t s = 0; s < k && whole; ++s) {
            if (!(t.orig_weight[v * k + s] > 0)) continue;
            whole = together(a, t.orig_particle[v * k + s]);
            for (std::size_t r = 0; r < s && whole; ++r)
                whole = !(t.orig_weight[v * k + r] > 0) || together(t.orig_particle[v * k + r], t.orig_particle[v * k + s]);
        }
        if (whole) continue;
        if (!t.is_rebound[v]) t.is_rebound[v] = 1, t.rebound.push_back(v);
        bind_to_side(v, v, a);
    }

    // Their triangles: one whose corners do not all move together goes with one corner (one
    // that moves with another, else the one in the largest piece), the others replaced by
    // copies that move with it.
    const std::uint32_t tmark = t.next_stamp();
    t.touched_triangles.clear();
    for (std::uint32_t v : t.touched_vertices)
        for (std::uint32_t e = t.vt_begin[v]; e < t.vt_begin[v + 1]; ++e)
            if (t.triangle_mark[t.vt[e]] != tmark) t.triangle_mark[t.vt[e]] = tmark, t.touched_triangles.push_back(t.vt[e]);
    t.released.clear();
    const auto label = pieces.piece_of();
    for (std::uint32_t tri : t.touched_triangles) {
        const std::uint32_t* corner = &t.rest_indices[3 * std::size_t(tri)];
        const std::uint32_t a[3] = {t.anchor[corner[0]], t.anchor[corner[1]], t.anchor[corner[2]]};
        const bool j01 = together(a[0], a[1]), j02 = together(a[0], a[2]), j12 = together(a[1], a[2]);
        int owner = 0;
        if (!j01 && !j02) {
            if (j12) owner = 1;
            else {
                if (pieces.particles_in(label[a[1]]) > pieces.particles_in(label[a[owner]])) owner = 1;
                if (pieces.particles_in(label[a[2]]) > pieces.particles_in(label[a[owner]])) owner = 2;
            }
        }
        const std::uint32_t side = a[owner];
        // The owner's corner, then each other one that moves with every corner kept so far.
        bool kept[3] = {false, false, false};
        kept[owner] = true;
        for (int c = 0; c < 3; ++c) {
            if (c == owner) continue;
            bool with = true;
            for (int d = 0; d < 3 && with; ++d)
                if (kept[d]) with = together(a[d], a[c]) && consistent(corner[d], corner[c]);
            kept[c] = with;
        }
        for (int c = 0; c < 3; ++c) {
            const bool with = kept[c];
            const std::uint32_t want = with ? corner[c] : copy_for(corner[c], side);
            std::uint32_t& slot = deformed_.indices[3 * std::size_t(tri) + std::size_t(c)];
            if (slot == want) continue;
            if (slot >= nv) {
                --t.copy_uses[slot - nv];
                t.released.push_back(slot - std::uint32_t(nv));
            }
            if (want >= nv) ++t.copy_uses[want - nv];
            slot = want;
        }
    }
    // Copies no triangle uses any more go back to the free list.
    for (std::uint32_t c : t.released) {
        if (t.copy_uses[c] != 0 || t.copy_side[c] == none) continue;
        std::uint32_t* link = &t.first_copy[t.copy_source[c]];
        while (*link != c) link = &t.copy_next[*link];
        *link = t.copy_next[c];
        t.copy_side[c] = none;
        t.free_copies.push_back(c);
    }
}

}  // namespace pbdeform
