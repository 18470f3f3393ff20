// World::save_snapshot / restore_snapshot: the runtime state as bytes.
//
// Layout (native byte order; a snapshot is for this build, not an archive format):
//   magic "PBDSNAP\0", version, the sizes of the records copied as raw bytes (so a
//   snapshot from a build whose records differ is refused, not misread), the shape of the
//   world (bodies with particle and link counts, colliders with their kind), the state
//   arrays, and an FNV-1a checksum of everything before it.
// Restore decodes and checks everything into temporaries first and commits with moves that
// cannot throw, so a refused snapshot leaves the World as it was.
#include <cstring>
#include <stdexcept>
#include <string>
#include <type_traits>

#include "core/world_state.h"

namespace pbdeform {

namespace {

constexpr char kMagic[8] = {'P', 'B', 'D', 'S', 'N', 'A', 'P', '\0'};
constexpr std::uint32_t kVersion = 3;  // 3: domains' particle ranges saved

[[noreturn]] void refuse(const std::string& what) { throw std::invalid_argument("restore_snapshot: " + what); }

std::uint64_t fnv1a(const std::byte* p, std::size_t n) {
    std::uint64_t h = 0xcbf29ce484222325ull;
    for (std::size_t i = 0; i < n; ++i) h = (h ^ std::uint64_t(p[i])) * 0x100000001b3ull;
    return h;
}

class Writer {
public:
    template <class T>
    void put(const T& v) {
        static_assert(std::is_trivially_copyable_v<T>);
        const auto* p = reinterpret_cast<const std::byte*>(&v);
        out.insert(out.end(), p, p + sizeof(T));
    }
    template <class T>
    void put_vec(const std::vector<T>& v) {
        static_assert(std::is_trivially_copyable_v<T>);
        put(std::uint64_t(v.size()));
        const auto* p = reinterpret_cast<const std::byte*>(v.data());
        out.insert(out.end(), p, p + v.size() * sizeof(T));
    }
    std::vector<std::byte> out;
};

class Reader {
public:
    explicit Reader(std::span<const std::byte> s) : s_(s) {}
    template <class T>
    T get() {
        static_assert(std::is_trivially_copyable_v<T>);
        need(sizeof(T));
        T v;
        std::memcpy(&v, s_.data() + pos_, sizeof(T));
        pos_ += sizeof(T);
        return v;
    }
    template <class T>
    std::vector<T> get_vec(std::size_t expected = SIZE_MAX) {
        const auto n = get<std::uint64_t>();
        if (expected != SIZE_MAX && n != expected)
            refuse("an array holds " + std::to_string(n) + " entries, this world needs " + std::to_string(expected));
        if (n > (s_.size() - pos_) / sizeof(T)) refuse("truncated");
        std::vector<T> v(static_cast<std::size_t>(n));
        if (n) std::memcpy(v.data(), s_.data() + pos_, v.size() * sizeof(T));
        pos_ += v.size() * sizeof(T);
        return v;
    }
    std::size_t pos() const { return pos_; }

private:
    void need(std::size_t n) const {
        if (n > s_.size() - pos_) refuse("truncated");
    }
    std::span<const std::byte> s_;
    std::size_t pos_ = 0;
};

// Everything a snapshot holds, decoded and checked before the World takes it.
struct Decoded {
    int substeps = 1, iterations = 1;
    Vec3 gravity;
    Sweep sweep = Sweep::shuffled;
    std::uint64_t seed = 0;
    double time = 0;
    std::uint64_t substep_counter = 0;
    std::vector<P4> x, x_prev;
    std::vector<Vec3> v;
    constraints::LinkArrays links;
    std::vector<std::uint32_t> segment_begin, colour_order;
    std::uint16_t link_domains = 1, cross_tickets = 1;
    std::vector<std::uint32_t> domain_begin;
    std::uint64_t colour_order_seeded = 0;
    std::vector<Vec3> pin_target;
    std::vector<float> creep_rate;
    float creep_h = -1;
    std::vector<LinkEvent> events;
    std::vector<ContactEvent> contact_events;
    std::vector<std::uint64_t> touching;
    struct Body {
        std::vector<std::uint32_t> link_slot;
        std::vector<std::uint8_t> link_broken;
        std::uint32_t broken_count = 0;
    };
    std::vector<Body> bodies;
    std::vector<float> body_damping_factor;
    std::vector<collision::ColliderRt> fixed;
    std::vector<collision::Rigid> rigids;
    std::vector<collision::Contact> contact_list;
    std::vector<std::int32_t> contact_slot;
    std::vector<float> normal_memory;
    // Tets and shape matching: the layout is fixed by the bodies, these change as it runs.
    std::vector<constraints::Mat3d> tet_dm_inv, tet_fp;
    std::vector<float> tet_lambda, tet_lambda_h, tet_creep_keep;
    std::vector<std::uint32_t> tet_colour_order;
    std::uint64_t tet_colour_order_fixed = 0;
    float tet_creep_h = -1;
    std::vector<Vec3> sm_q;
    std::vector<Quat> sm_rot;
    std::vector<Mat3> sm_sp;
    std::vector<Vec3> smc_q, plastic_rest, sm_offset, smc_offset, sm_rest_centre;
    std::vector<Quat> smc_rot;
};

// The link arrays in one fixed order, for both directions.
template <class L, class F>
void for_link_fields(L& l, F&& f) {
    f(l.a), f(l.b), f(l.rest), f(l.compliance), f(l.lambda), f(l.rest0), f(l.yield), f(l.creep_keep),
        f(l.max_plastic), f(l.break_at);
}

}  // namespace

std::vector<std::byte> World::save_snapshot() const {
    const State& s = *s_;
    s.not_while_stepping("save_snapshot");
    Writer w;
    for (char c : kMagic) w.put(c);
    w.put(kVersion);
    for (std::uint32_t size : {std::uint32_t(sizeof(P4)), std::uint32_t(sizeof(LinkEvent)),
                               std::uint32_t(sizeof(collision::ColliderRt)), std::uint32_t(sizeof(collision::Rigid)),
                               std::uint32_t(sizeof(collision::Contact))})
        w.put(size);
    // The world's shape, checked against the one restored into.
    w.put(std::uint64_t(s.x.size()));
    w.put(std::uint64_t(s.bodies.size()));
    for (const auto& b : s.bodies) {
        w.put(b.first), w.put(b.count), w.put(std::uint64_t(b.settings.cage.links.size()));
    }
    w.put(std::uint64_t(s.collider_slot.size()));
    for (const auto& c : s.collider_slot) w.put(std::uint8_t(c.rigid)), w.put(c.index);
    w.put(std::uint64_t(s.pins.particle.size()));

    w.put(s.settings.substeps), w.put(s.settings.iterations), w.put(s.settings.gravity), w.put(s.settings.sweep),
        w.put(s.settings.seed);
    w.put(s.time), w.put(s.substep_counter);
    w.put_vec(s.x), w.put_vec(s.x_prev), w.put_vec(s.v);
    for_link_fields(s.links, [&](const auto& field) { w.put_vec(field); });
    w.put(s.link_domains), w.put(s.cross_tickets), w.put_vec(s.domain_begin);
    w.put_vec(s.segment_begin), w.put_vec(s.colour_order), w.put(s.colour_order_seeded);
    w.put_vec(s.pins.target);
    w.put_vec(s.creep_rate), w.put(s.creep_h);
    w.put_vec(s.events);
    w.put_vec(s.contact_events), w.put_vec(s.touching);
    for (const auto& b : s.bodies) w.put_vec(b.link_slot), w.put_vec(b.link_broken), w.put(b.broken_count);
    w.put_vec(s.body_damping_factor);
    w.put_vec(s.fixed), w.put_vec(s.rigids);
    w.put_vec(s.contacts.list), w.put_vec(s.contacts.slot), w.put_vec(s.contacts.normal_memory);
    const MaterialState& m = s.materials;
    w.put_vec(m.tets.dm_inv), w.put_vec(m.tets.lambda), w.put_vec(m.tets.lambda_h);
    w.put_vec(m.tet_plastic.fp), w.put_vec(m.tet_plastic.creep_keep);
    w.put_vec(m.colour_order), w.put(std::uint64_t(m.colour_order_fixed)), w.put(m.creep_h);
    w.put_vec(m.sm.q), w.put_vec(m.sm.rot), w.put_vec(m.sm.sp);
    w.put_vec(m.sm_coarse.q), w.put_vec(m.sm_coarse.rot), w.put_vec(m.plastic_rest);
    w.put_vec(m.sm.offset), w.put_vec(m.sm_coarse.offset), w.put_vec(m.sm.rest_centre);
    w.put(fnv1a(w.out.data(), w.out.size()));
    return std::move(w.out);
}

void World::restore_snapshot(std::span<const std::byte> snapshot) {
    State& s = *s_;
    s.not_while_stepping("restore_snapshot");
    if (snapshot.size() < sizeof(kMagic) + sizeof(std::uint32_t) + sizeof(std::uint64_t) ||
        std::memcmp(snapshot.data(), kMagic, sizeof(kMagic)) != 0)
        refuse("not a pbdeform snapshot");
    Reader r(snapshot);
    for (std::size_t i = 0; i < sizeof(kMagic); ++i) r.get<char>();
    if (const auto version = r.get<std::uint32_t>(); version != kVersion)
        refuse("snapshot version " + std::to_string(version) + ", this build reads version " + std::to_string(kVersion));
    {
        // The checksum before anything else is believed: a damaged file is caught here.
        const std::size_t body = snapshot.size() - sizeof(std::uint64_t);
        std::uint64_t stored;
        std::memcpy(&stored, snapshot.data() + body, sizeof stored);
        if (stored != fnv1a(snapshot.data(), body)) refuse("checksum mismatch (a damaged or truncated snapshot)");
        snapshot = snapshot.first(body);
    }
    Reader rd(snapshot);
    for (std::size_t i = 0; i < sizeof(kMagic); ++i) rd.get<char>();
    rd.get<std::uint32_t>();
    for (std::uint32_t size : {std::uint32_t(sizeof(P4)), std::uint32_t(sizeof(LinkEvent)),
                               std::uint32_t(sizeof(collision::ColliderRt)), std::uint32_t(sizeof(collision::Rigid)),
                               std::uint32_t(sizeof(collision::Contact))})
        if (rd.get<std::uint32_t>() != size) refuse("written by a build with a different state layout");

    const std::size_t n = s.x.size();
    if (const auto sn = rd.get<std::uint64_t>(); sn != n)
        refuse("the snapshot has " + std::to_string(sn) + " particles, this world " + std::to_string(n));
    if (const auto sb = rd.get<std::uint64_t>(); sb != s.bodies.size())
        refuse("the snapshot has " + std::to_string(sb) + " bodies, this world " + std::to_string(s.bodies.size()));
    std::size_t total_links = 0;
    for (std::size_t bi = 0; bi < s.bodies.size(); ++bi) {
        const auto& b = s.bodies[bi];
        const auto first = rd.get<std::uint32_t>(), count = rd.get<std::uint32_t>();
        const auto links = rd.get<std::uint64_t>();
        if (first != b.first || count != b.count || links != b.settings.cage.links.size())
            refuse("body " + std::to_string(bi) + " ('" + b.settings.name + "') has " + std::to_string(count) +
                   " particles and " + std::to_string(links) + " links in the snapshot, " + std::to_string(b.count) +
                   " and " + std::to_string(b.settings.cage.links.size()) + " in this world");
        total_links += b.settings.cage.links.size();
    }
    if (const auto sc = rd.get<std::uint64_t>(); sc != s.collider_slot.size())
        refuse("the snapshot has " + std::to_string(sc) + " colliders, this world " + std::to_string(s.collider_slot.size()));
    for (std::size_t c = 0; c < s.collider_slot.size(); ++c) {
        const bool rigid = rd.get<std::uint8_t>() != 0;
        const auto index = rd.get<std::uint32_t>();
        if (rigid != s.collider_slot[c].rigid || index != s.collider_slot[c].index)
            refuse("collider " + std::to_string(c) + " is " + (rigid ? "moving" : "fixed") + " in the snapshot, " +
                   (s.collider_slot[c].rigid ? "moving" : "fixed") + " in this world");
    }
    if (rd.get<std::uint64_t>() != s.pins.particle.size()) refuse("the pinned particles differ");

    Decoded d;
    d.substeps = rd.get<int>(), d.iterations = rd.get<int>(), d.gravity = rd.get<Vec3>();
    d.sweep = rd.get<Sweep>(), d.seed = rd.get<std::uint64_t>();
    if (d.substeps < 1 || d.iterations < 1 || !is_finite(d.gravity) ||
        (d.sweep != Sweep::shuffled && d.sweep != Sweep::symmetric))
        refuse("invalid solver settings");
    d.time = rd.get<double>(), d.substep_counter = rd.get<std::uint64_t>();
    if (!std::isfinite(d.time) || d.time < 0) refuse("invalid time");
    d.x = rd.get_vec<P4>(n), d.x_prev = rd.get_vec<P4>(n), d.v = rd.get_vec<Vec3>(n);
    for (std::size_t i = 0; i < n; ++i)
        if (d.x[i].w != s.x[i].w) refuse("particle " + std::to_string(i) + " has another inverse mass than in this world");
    bool first_field = true;
    std::size_t link_slots = 0;
    for_link_fields(d.links, [&](auto& field) {
        field = rd.get_vec<typename std::decay_t<decltype(field)>::value_type>(first_field ? SIZE_MAX : link_slots);
        if (first_field) link_slots = field.size(), first_field = false;
    });
    if (link_slots > total_links) refuse("more link slots than links");
    for (std::size_t k = 0; k < link_slots; ++k)
        if (d.links.a[k] >= n || d.links.b[k] >= n) refuse("a link joins a particle out of range");
    d.link_domains = rd.get<std::uint16_t>(), d.cross_tickets = rd.get<std::uint16_t>();
    d.domain_begin = rd.get_vec<std::uint32_t>();
    d.segment_begin = rd.get_vec<std::uint32_t>();
    d.colour_order = rd.get_vec<std::uint32_t>();
    d.colour_order_seeded = rd.get<std::uint64_t>();
    const bool split = d.link_domains > 1 && d.cross_tickets == d.link_domains;  // State::middle_cut_split
    const std::size_t groups = d.link_domains == 1 ? 1 : 2 * std::size_t(d.link_domains) - 1 + (split ? 2 : 0);
    if (d.link_domains < 1 || (d.cross_tickets != 1 && d.cross_tickets + 1 != d.link_domains && !split) || d.segment_begin.empty() ||
        d.segment_begin.front() != 0 || d.segment_begin.back() != link_slots ||
        groups * d.colour_order.size() + 1 != d.segment_begin.size())
        refuse("invalid link layout");
    for (std::size_t c = 1; c < d.segment_begin.size(); ++c)
        if (d.segment_begin[c] < d.segment_begin[c - 1]) refuse("invalid link layout");
    if (d.domain_begin.size() != std::size_t(d.link_domains) + 1 || d.domain_begin.front() != 0 || d.domain_begin.back() != n)
        refuse("invalid link domains");
    for (std::size_t g = 1; g < d.domain_begin.size(); ++g)
        if (d.domain_begin[g] < d.domain_begin[g - 1]) refuse("invalid link domains");
    // A domain's links stay inside it: its ticket alone touches its particles.
    for (std::size_t g = 0; d.link_domains > 1 && g < d.link_domains; ++g)
        for (std::size_t k = d.segment_begin[g * d.colour_order.size()]; k < d.segment_begin[(g + 1) * d.colour_order.size()]; ++k)
            for (std::uint32_t p : {d.links.a[k], d.links.b[k]})
                if (p < d.domain_begin[g] || p >= d.domain_begin[g + 1]) refuse("a link leaves its domain");
    for (std::uint32_t c : d.colour_order)
        if (c >= d.colour_order.size()) refuse("invalid colour order");
    d.pin_target = rd.get_vec<Vec3>(s.pins.particle.size());
    d.creep_rate = rd.get_vec<float>(link_slots), d.creep_h = rd.get<float>();
    d.events = rd.get_vec<LinkEvent>();
    for (const LinkEvent& e : d.events)
        if (e.body.index >= s.bodies.size() || e.kind != LinkEvent::Kind::broke) refuse("invalid event");
    d.contact_events = rd.get_vec<ContactEvent>(), d.touching = rd.get_vec<std::uint64_t>();
    const auto live_pair = [&](std::uint32_t collider, std::uint32_t body) {
        return collider < s.collider_settings.size() && !s.collider_removed[collider] && body < s.bodies.size() &&
               !s.bodies[body].removed;
    };
    for (const ContactEvent& e : d.contact_events)
        if (!live_pair(e.collider.index, e.body.index) || std::uint8_t(e.kind) > std::uint8_t(ContactEvent::Kind::ended))
            refuse("invalid contact event");
    for (std::size_t k = 0; k < d.touching.size(); ++k)
        if (!live_pair(std::uint32_t(d.touching[k] >> 32), std::uint32_t(d.touching[k])) || (k > 0 && d.touching[k] <= d.touching[k - 1]))
            refuse("invalid contact pairs");
    d.bodies.resize(s.bodies.size());
    std::vector<std::uint8_t> slot_used(link_slots, 0);
    std::size_t intact = 0;
    for (std::size_t bi = 0; bi < s.bodies.size(); ++bi) {
        const auto& b = s.bodies[bi];
        const std::size_t links = b.settings.cage.links.size();
        auto& db = d.bodies[bi];
        db.link_slot = rd.get_vec<std::uint32_t>(links);
        db.link_broken = rd.get_vec<std::uint8_t>(links);
        db.broken_count = rd.get<std::uint32_t>();
        std::uint32_t broken = 0;
        for (std::size_t k = 0; k < links; ++k) {
            if (db.link_broken[k] > 1) refuse("invalid link state");
            const std::uint32_t slot = db.link_slot[k];
            if (db.link_broken[k]) {
                ++broken;
                if (slot != UINT32_MAX) refuse("a broken link holds a slot");
                continue;
            }
            // An intact link must sit in a slot of its own that joins its own two particles.
            const Link& l = b.settings.cage.links[k];
            if (slot >= link_slots || slot_used[slot] || d.links.a[slot] != b.first + l[0] || d.links.b[slot] != b.first + l[1])
                refuse("body " + std::to_string(bi) + ": link " + std::to_string(k) + " does not match this world");
            slot_used[slot] = 1;
            ++intact;
        }
        if (broken != db.broken_count) refuse("invalid broken link count");
    }
    if (intact != link_slots) refuse("link slots without a link");
    d.body_damping_factor = rd.get_vec<float>(s.bodies.size());
    d.fixed = rd.get_vec<collision::ColliderRt>(s.fixed.size());
    d.rigids = rd.get_vec<collision::Rigid>(s.rigids.size());
    for (std::size_t i = 0; i < d.fixed.size(); ++i) {
        if (d.fixed[i].type != s.fixed[i].type) refuse("a fixed collider has another shape than in this world");
        d.fixed[i].mesh = s.fixed[i].mesh;  // this world's own mesh hierarchy, not the saved address
    }
    for (std::size_t i = 0; i < d.rigids.size(); ++i)
        if (d.rigids[i].shape.type != s.rigids[i].shape.type || d.rigids[i].motion != s.rigids[i].motion)
            refuse("a moving collider has another shape or motion than in this world");
    d.contact_list = rd.get_vec<collision::Contact>();
    d.contact_slot = rd.get_vec<std::int32_t>();
    d.normal_memory = rd.get_vec<float>();
    if (d.contact_slot.size() > n || d.normal_memory.size() > n || d.contact_list.size() > n)
        refuse("invalid contact state");
    for (const auto& c : d.contact_list)
        if (c.particle >= d.contact_slot.size()) refuse("invalid contact state");
    for (std::int32_t slot : d.contact_slot)
        if (slot < -1 || slot >= std::int32_t(d.contact_list.size())) refuse("invalid contact state");
    const MaterialState& m = s.materials;
    d.tet_dm_inv = rd.get_vec<constraints::Mat3d>(m.tets.size());
    d.tet_lambda = rd.get_vec<float>(m.tets.lambda.size()), d.tet_lambda_h = rd.get_vec<float>(m.tets.lambda_h.size());
    d.tet_fp = rd.get_vec<constraints::Mat3d>(m.tet_plastic.size());
    d.tet_creep_keep = rd.get_vec<float>(m.tet_plastic.creep_keep.size());
    d.tet_colour_order = rd.get_vec<std::uint32_t>(m.colour_order.size());
    d.tet_colour_order_fixed = rd.get<std::uint64_t>(), d.tet_creep_h = rd.get<float>();
    for (std::uint32_t c : d.tet_colour_order)
        if (c >= d.tet_colour_order.size()) refuse("invalid tet colour order");
    d.sm_q = rd.get_vec<Vec3>(m.sm.q.size()), d.sm_rot = rd.get_vec<Quat>(m.sm.rot.size());
    d.sm_sp = rd.get_vec<Mat3>(m.sm.sp.size());
    d.smc_q = rd.get_vec<Vec3>(m.sm_coarse.q.size()), d.smc_rot = rd.get_vec<Quat>(m.sm_coarse.rot.size());
    d.plastic_rest = rd.get_vec<Vec3>(m.plastic_rest.size());
    d.sm_offset = rd.get_vec<Vec3>(m.sm.offset.size()), d.smc_offset = rd.get_vec<Vec3>(m.sm_coarse.offset.size());
    d.sm_rest_centre = rd.get_vec<Vec3>(m.sm.rest_centre.size());
    if (rd.pos() != snapshot.size()) refuse("trailing bytes after the state");

    // Commit: nothing below throws.
    s.settings.substeps = d.substeps, s.settings.iterations = d.iterations, s.settings.gravity = d.gravity;
    s.settings.sweep = d.sweep, s.settings.seed = d.seed;
    s.time = d.time, s.substep_counter = d.substep_counter;
    s.x = std::move(d.x), s.x_prev = std::move(d.x_prev), s.v = std::move(d.v);
    s.links = std::move(d.links);
    s.links_prepared_h = -1;  // inv_denom is derived, not saved
    s.segment_begin = std::move(d.segment_begin), s.colour_order = std::move(d.colour_order);
    s.link_domains = d.link_domains, s.cross_tickets = d.cross_tickets, s.domain_begin = std::move(d.domain_begin);
    s.colour_order_seeded = d.colour_order_seeded;
    s.pins.target = std::move(d.pin_target);
    s.creep_rate = std::move(d.creep_rate), s.creep_h = d.creep_h;
    s.events = std::move(d.events);
    s.contact_events = std::move(d.contact_events), s.touching = std::move(d.touching);
    for (ContactEvent& e : s.contact_events)
        e.body.generation = s.bodies[e.body.index].generation, e.collider.generation = s.collider_generation[e.collider.index];
    for (std::size_t bi = 0; bi < s.bodies.size(); ++bi) {
        s.bodies[bi].link_slot = std::move(d.bodies[bi].link_slot);
        s.bodies[bi].link_broken = std::move(d.bodies[bi].link_broken);
        s.bodies[bi].broken_count = d.bodies[bi].broken_count;
    }
    // Events name bodies by this world's ids.
    for (LinkEvent& e : s.events) e.body.generation = s.bodies[e.body.index].generation;
    s.rebuild_slot_local();  // derived from the slots
    s.find_segment_tails();
    s.reserve_events();
    s.body_damping_factor = std::move(d.body_damping_factor);
    s.fixed = std::move(d.fixed), s.rigids = std::move(d.rigids);
    s.contacts.list = std::move(d.contact_list), s.contacts.slot = std::move(d.contact_slot);
    s.contacts.normal_memory = std::move(d.normal_memory);
    s.contacts.previous.clear(), s.contacts.previous_known = false;  // derived: rebuilt next substep
    s.rigid_contacts.clear();
    MaterialState& ms = s.materials;
    ms.tets.dm_inv = std::move(d.tet_dm_inv), ms.tets.lambda = std::move(d.tet_lambda);
    ms.tets.lambda_h = std::move(d.tet_lambda_h);
    ms.tet_plastic.fp = std::move(d.tet_fp), ms.tet_plastic.creep_keep = std::move(d.tet_creep_keep);
    ms.colour_order = std::move(d.tet_colour_order);
    ms.colour_order_fixed = static_cast<std::size_t>(d.tet_colour_order_fixed), ms.creep_h = d.tet_creep_h;
    ms.sm.q = std::move(d.sm_q), ms.sm.rot = std::move(d.sm_rot), ms.sm.sp = std::move(d.sm_sp);
    ms.sm_coarse.q = std::move(d.smc_q), ms.sm_coarse.rot = std::move(d.smc_rot), ms.plastic_rest = std::move(d.plastic_rest);
    ms.sm.offset = std::move(d.sm_offset), ms.sm_coarse.offset = std::move(d.smc_offset);
    ms.sm.rest_centre = std::move(d.sm_rest_centre);
}

}  // namespace pbdeform
