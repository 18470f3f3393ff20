// Skinning a render mesh to the particles of a soft body (docs/design.md, "Skinning").
// Binding once: each vertex to its nearest particles, as offsets in their rest frames.
// Every frame: one rotation per particle from the deformation of its link neighbourhood
// (Müller et al. 2016, warm-started), then linear blend or dual quaternion skinning.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "pbdeform/executor.h"
#include "pbdeform/math.h"
#include "pbdeform/mesh.h"
#include "pbdeform/pieces.h"
#include "pbdeform/world.h"

namespace pbdeform {

namespace detail {
// An array a Skin shares with its copies, so one binding skins every instance of an asset:
// reads cost nothing, and the first write to a shared one (a copy that tears) copies it.
template <class T>
class SharedArray {
public:
    SharedArray() : p_(std::make_shared<std::vector<T>>()) {}
    const std::vector<T>& get() const { return *p_; }
    std::vector<T>& mut() {
        if (p_.use_count() > 1) p_ = std::make_shared<std::vector<T>>(*p_);
        return *p_;
    }
    std::size_t size() const { return p_->size(); }
    bool empty() const { return p_->empty(); }
    std::size_t capacity() const { return p_->capacity(); }
    const T* data() const { return p_->data(); }
    const T& operator[](std::size_t i) const { return (*p_)[i]; }
    auto begin() const { return p_->cbegin(); }
    auto end() const { return p_->cend(); }
    operator std::span<const T>() const { return *p_; }
    bool shares_with(const SharedArray& o) const { return p_ == o.p_; }

private:
    std::shared_ptr<std::vector<T>> p_;
};
}  // namespace detail

struct SkinSettings {
    int max_influences = 4;  // 1..8 particles per vertex
    enum class Method { linear, dual_quaternion } method = Method::linear;
    int rotation_iterations = 4;  // per particle per update, >= 0
    // Follow the cage's fracture (see "Tearing" below): off, the skin stays one mesh
    // whatever breaks, exactly as an untorn one.
    bool tear = false;
};

class Skin {
public:
    // rest_particles: the particles' rest positions; links: the particle graph, whose
    // neighbourhoods define the particle frames (either direction; duplicates count twice).
    // Weights of a vertex: from the inverse distances of its k nearest particles minus that
    // of the (k+1)-th, normalised, so a particle's weight fades to 0 before it leaves the
    // set and the skin has no seams where the nearest set changes (plain inverse distance
    // when there is no (k+1)-th particle, or all k are as far as it); a vertex on a
    // particle gets weight 1 there. Every vertex is bound, inside the particles' hull or not.
    // exec parallelises the binding (nullptr: serial).
    // Throws std::invalid_argument: no particles, max_influences outside 1..8, negative
    // rotation_iterations, a link or mesh index out of range, a non-finite position,
    // normals or uvs of the wrong count.
    Skin(const Mesh& rest_mesh, std::span<const Vec3> rest_particles,
         std::span<const std::array<uint32_t, 2>> links, SkinSettings settings = {},
         TaskExecutor* exec = nullptr);

    // Binds to a body of a World: its rest particles and links as its settings describe them
    // (world.body_settings(body).cage), whatever the body has done since. Throws like the
    // constructor above, and std::invalid_argument for an id the World does not know.
    Skin(const Mesh& rest_mesh, const World& world, BodyId body, SkinSettings settings = {},
         TaskExecutor* exec = nullptr);

    // update() with the body's current particles, read into a buffer the Skin keeps (sized
    // at binding: allocates nothing). Throws std::invalid_argument for an id the World does
    // not know or a body of another particle count.
    void update(const World& world, BodyId body, TaskExecutor* exec = nullptr);

    // Deforms the mesh to the particles' current positions (one per rest particle; throws
    // std::invalid_argument otherwise). Particle frame: A_i = sum_j (x_j - x_i)(X_j - X_i)^T
    // / |X_j - X_i|^2 over i's link neighbours j (each direction weighs the same whatever
    // the link's length, and A is unitless), its rotation by extract_rotation from the
    // previous update's (the first update starts from quat_from_matrix(A_i)); particles
    // without neighbours keep the identity. Results do not depend on exec's worker count.
    // Allocates nothing.
    void update(std::span<const Vec3> particles, TaskExecutor* exec = nullptr);

    // Tearing (settings.tear). Two particles move together when they are joined by an intact
    // link and neither hangs by fewer than 4 intact links (fewer than it had at rest); a vertex
    // moves with its heaviest influence (its anchor). Where links snap, each vertex whose
    // influences no longer all move together is bound again to the nearest particles that do
    // (its anchor first), and a triangle whose corners do not all move together goes with one
    // corner (one that moves with another, else the one in the largest piece), its other
    // corners replaced by copies of their vertices bound to move with that corner. So each
    // piece (Pieces: connected components of the intact links) carries its own surface, and
    // partial cracks open too; cracks stay open (no caps). A particle's frame leaves out its
    // snapped links. Only the vertices bound to the snapped links' ends (and to particles that
    // changed piece), and their triangles, are visited; an untorn skin is bit for bit the skin
    // of settings.tear = false.
    // While tearing, vertex_count() grows (copies come after the rest mesh's vertices, with its
    // normals and uvs) and mesh().indices changes, keeping its size: spans and pointers into
    // positions(), normals(), mesh() and the influence arrays are valid until the next
    // update, tear or break_links. Room for half the rest mesh's vertices again is reserved at
    // binding (a copy of the Skin at its first break); past that a break allocates, updates
    // without new breaks never do.
    //
    // update(world, body) calls tear(world, body) first. tear follows World::broken_links;
    // break_links snaps links by index into the binding's links (for update(particles)). Both
    // do nothing unless settings.tear, and throw std::invalid_argument as Pieces does.
    void tear(const World& world, BodyId body);
    void break_links(std::span<const std::uint32_t> links);
    // The pieces (null unless settings.tear), and the pieces split off by the last tear or
    // break_links (empty unless settings.tear).
    const Pieces* pieces() const;
    std::span<const PieceEvent> piece_events() const;
    // Vertices of the rest mesh: the first rest_vertex_count() of positions(); the rest are
    // tearing's copies, copy_source() gives each one's rest vertex.
    std::size_t rest_vertex_count() const { return rest_vertices_; }
    std::uint32_t copy_source(std::size_t vertex) const;

    // The next update starts the rotations cold again (e.g. after a teleport).
    void reset_rotations();
    // The next update starts every particle's rotation from `start` (a placed instance's pose
    // rotation: its skin is right from the first update, without converging over frames).
    void reset_rotations(Quat start);

    std::span<const Vec3> positions() const { return deformed_.positions; }
    std::span<const Vec3> normals() const { return deformed_.normals; }
    // The deformed mesh: positions and normals from the last update (the rest mesh before
    // the first), indices, uvs and name from the rest mesh.
    const Mesh& mesh() const { return deformed_; }
    std::span<const Quat> rotations() const { return rotations_; }
    const SkinSettings& settings() const { return settings_; }

    std::size_t vertex_count() const { return deformed_.positions.size(); }
    std::size_t particle_count() const { return rest_particles_.size(); }
    // Influences of vertex v are entries [v * k, v * k + k) of the three arrays below, with
    // k = influences_per_vertex() = min(max_influences, particle count), nearest first.
    int influences_per_vertex() const { return k_; }
    std::span<const uint32_t> influence_particles() const { return influence_particle_; }
    std::span<const float> influence_weights() const { return influence_weight_; }
    std::span<const Vec3> influence_offsets() const { return influence_offset_; }  // v - X_j

private:
    // Per particle, once per update, in coordinates about the rest centre C (rest) and the
    // current position o of particle 0 (current), so that magnitudes are of the body's size
    // whatever its place in the world: the columns of R_j and t_j = (x_j - o) - R_j (X_j - C)
    // (u -> R_j u + t_j is the particle's motion for u = v - C), lane 3 zero; 64 bytes.
    struct alignas(16) Affine {
        float c0[4], c1[4], c2[4], t[4];
    };
    // The same motion as a unit dual quaternion (q_j, 0.5 (0, t_j) q_j), for dual quaternion
    // skinning; w, x, y, z each.
    struct alignas(16) Dual {
        float q[4], d[4];
    };

    void update_particles(std::size_t begin, std::size_t end);
    // Tearing (tear.cpp).
    struct Tear;
    struct TearDeleter {
        void operator()(Tear* t) const;
    };
    // Owns the tearing state and copies it with the Skin.
    struct TearBox {
        std::unique_ptr<Tear, TearDeleter> p;
        TearBox() = default;
        TearBox(const TearBox& o);
        TearBox& operator=(const TearBox& o);
        TearBox(TearBox&&) noexcept = default;
        TearBox& operator=(TearBox&&) noexcept = default;
        ~TearBox() = default;
    };
    void init_tear(const Mesh& rest_mesh, std::span<const std::array<uint32_t, 2>> links);
    void reserve_room();
    void follow_pieces();
    void restore_binding();
    bool together(std::uint32_t a, std::uint32_t b) const;
    bool consistent(std::size_t v, std::size_t w) const;
    void bind_to_side(std::size_t vertex, std::uint32_t source, std::uint32_t side);
    std::uint32_t copy_for(std::uint32_t source, std::uint32_t side);
    template <int K>
    void update_vertices_linear(std::size_t begin, std::size_t end);
    template <int K>
    void update_vertices_dual_quaternion(std::size_t begin, std::size_t end);

    SkinSettings settings_;
    int k_ = 0;
    std::vector<Vec3> read_buffer_;  // update(world, body)'s copy of the particles
    detail::SharedArray<Vec3> rest_particles_;
    // Link neighbourhoods (CSR): neighbours of i are [neighbour_begin_[i], neighbour_begin_[i+1]).
    detail::SharedArray<uint32_t> neighbour_begin_;
    detail::SharedArray<uint32_t> neighbour_;
    struct alignas(16) Float4 {
        float v[4];
    };
    // Per neighbour entry: (X_j - X_i) / |X_j - X_i| and, in lane 3, 1 / |X_j - X_i| (all 0
    // for coincident particles).
    detail::SharedArray<Float4> neighbour_direction_;

    detail::SharedArray<uint32_t> influence_particle_;
    detail::SharedArray<float> influence_weight_;
    detail::SharedArray<Vec3> influence_offset_;
    Vec3 rest_centre_;                  // C: the rest particles' mean
    detail::SharedArray<Vec3> rest_positions_;  // of the mesh, minus C
    detail::SharedArray<Vec3> rest_normals_;

    std::vector<Mat3> frames_;     // scratch: A_i
    std::vector<Quat> rotations_;  // per particle, kept between updates as the warm start
    std::vector<Affine> affine_;  // per particle, from this update
    std::vector<Dual> dual_;      // per particle, from this update (dual quaternion skinning only)
    Vec3 origin_;                 // o: the current position of particle 0
    bool cold_ = true;
    std::span<const Vec3> current_;  // the particles of the update in progress
    std::vector<Float4> current4_;   // the same, one 16-byte vector each (lane 3 zero)
    Mesh deformed_;
    std::size_t rest_vertices_ = 0;
    TearBox tear_;
};

}  // namespace pbdeform
