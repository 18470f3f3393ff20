#include "pbdeform/skin.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>

#include <nanoflann.hpp>

#include "pbdeform/rotation.h"
#include "skinning/skin_kernel.h"

#if defined(__x86_64__) && defined(__GNUC__)
#define PBDEFORM_SKIN_X86 1
#endif

namespace pbdeform {

namespace {

constexpr int max_supported_influences = 8;
constexpr std::size_t particle_grain = 64;
constexpr std::size_t vertex_grain = 1024;
// The skinning loops: 2048 vertices are about 10 us of work, so a fork costs little beside them.
constexpr std::size_t skin_grain = 2048;

// Four floats in one SSE/NEON register (GCC and Clang vector extension); arithmetic is
// lane-wise IEEE, scalar operands are broadcast. With -ffp-contract=off nothing is fused,
// so every lane rounds as the scalar expression would.
typedef float V4 __attribute__((vector_size(16)));

// Below this squared length a blended normal counts as cancelled (1 / its length would
// overflow).
constexpr float min_normal_length2 = std::numeric_limits<float>::min();

// Lane-wise correctly rounded square root, as std::sqrt.
inline V4 sqrt4(V4 a) {
#if defined(__SSE__)
    return __builtin_ia32_sqrtps(a);
#else
    return V4{std::sqrt(a[0]), std::sqrt(a[1]), std::sqrt(a[2]), std::sqrt(a[3])};
#endif
}

inline V4 load4(const float* p) {
    V4 v;
    std::memcpy(&v, p, sizeof v);
    return v;
}

struct ParticleCloud {
    std::span<const Vec3> points;
    std::size_t kdtree_get_point_count() const { return points.size(); }
    float kdtree_get_pt(std::size_t i, std::size_t dim) const { return points[i][int(dim)]; }
    template <class Box>
    bool kdtree_get_bbox(Box&) const {
        return false;  // let nanoflann compute it
    }
};

using KdTree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, ParticleCloud>,
                                                   ParticleCloud, 3, uint32_t>;

[[noreturn]] void invalid(const std::string& what) { throw std::invalid_argument("Skin: " + what); }

// Rotation matrix of a unit quaternion; the same expansion as extract_rotation uses.
Mat3 matrix_of(Quat q) {
    const float xx = q.x * q.x, yy = q.y * q.y, zz = q.z * q.z;
    const float xy = q.x * q.y, xz = q.x * q.z, yz = q.y * q.z;
    const float wx = q.w * q.x, wy = q.w * q.y, wz = q.w * q.z;
    return {{{1 - 2 * (yy + zz), 2 * (xy - wz), 2 * (xz + wy)},
             {2 * (xy + wz), 1 - 2 * (xx + zz), 2 * (yz - wx)},
             {2 * (xz - wy), 2 * (yz + wx), 1 - 2 * (xx + yy)}}};
}

// Linear blend: the vertex's affine map is M = sum_s w_s [R_s | t_s], then pos = o + M (v - C, 1)
// and the normal M's rotation part times n0, the same as sum_s w_s (R_s (v - X_s) + x_s) and
// sum_s w_s R_s n0. Per vertex: K loads of one 64-byte particle record and 16 lane-wise
// multiply-adds each, from contiguous particle indices and weights.
struct LinearBlend {
    const uint32_t* __restrict particle;  // k per vertex
    const float* __restrict weight;       // k per vertex
    const float* __restrict affine;       // 16 per particle: columns of R, t (lane 3 zero)
    const Vec3* __restrict rest_position;
    const Vec3* __restrict rest_normal;
    Vec3* __restrict out_position;
    Vec3* __restrict out_normal;
    float origin[4];  // o, lane 3 zero
};

// Squared lengths of four vectors, lane g: ((x x + y y) + z z) + w w of a[g].
inline V4 squared_lengths(const V4 (&a)[4]) {
    const V4 t0 = __builtin_shufflevector(a[0], a[1], 0, 4, 1, 5);  // x0 x1 y0 y1
    const V4 t1 = __builtin_shufflevector(a[2], a[3], 0, 4, 1, 5);  // x2 x3 y2 y3
    const V4 t2 = __builtin_shufflevector(a[0], a[1], 2, 6, 3, 7);  // z0 z1 w0 w1
    const V4 t3 = __builtin_shufflevector(a[2], a[3], 2, 6, 3, 7);  // z2 z3 w2 w3
    const V4 x = __builtin_shufflevector(t0, t1, 0, 1, 4, 5);
    const V4 y = __builtin_shufflevector(t0, t1, 2, 3, 6, 7);
    const V4 z = __builtin_shufflevector(t2, t3, 0, 1, 4, 5);
    const V4 w = __builtin_shufflevector(t2, t3, 2, 3, 6, 7);
    return ((x * x + y * y) + z * z) + w * w;
}

// Normals of four vertices from their blended (unnormalised) normals; lanes past n unused.
// One vector square root and division for all four; every lane rounds as the scalar
// operations would, so a vertex's result does not depend on the group (nor the range) it
// falls in.
inline void finish_normals(const LinearBlend& b, int k, std::size_t v0, std::size_t n, const V4 (&nrm)[4]) {
    const V4 len2 = squared_lengths(nrm);  // lane 3 of each is zero: adds nothing
    const V4 inv = 1.0f / sqrt4(len2);
    for (std::size_t g = 0; g < n; ++g) {
        const std::size_t v = v0 + g;
        if (len2[g] >= min_normal_length2) {
            const V4 u = nrm[g] * inv[g];
            b.out_normal[v] = {u[0], u[1], u[2]};
        } else {
            // Opposed rotations cancelled the blend: the nearest particle's rotation alone.
            const float* a0 = b.affine + 16 * std::size_t(b.particle[v * std::size_t(k)]);
            const Vec3 n0 = b.rest_normal[v];
            const V4 r = (load4(a0) * n0.x + load4(a0 + 4) * n0.y) + load4(a0 + 8) * n0.z;
            b.out_normal[v] = normalize(Vec3{r[0], r[1], r[2]});
        }
    }
}

template <int K>
void blend_linear(const LinearBlend& b, std::size_t begin, std::size_t end) {
    for (std::size_t v0 = begin; v0 < end; v0 += 4) {
        const std::size_t n = std::min<std::size_t>(4, end - v0);
        V4 nrm[4] = {{1, 0, 0, 0}, {1, 0, 0, 0}, {1, 0, 0, 0}, {1, 0, 0, 0}};  // lanes past end: unit
        for (std::size_t g = 0; g < n; ++g) {
            const std::size_t v = v0 + g;
            const uint32_t* p = b.particle + v * K;
            const float* w = b.weight + v * K;
            const float* a = b.affine + 16 * std::size_t(p[0]);
            V4 m0 = load4(a) * w[0], m1 = load4(a + 4) * w[0], m2 = load4(a + 8) * w[0], m3 = load4(a + 12) * w[0];
            for (int s = 1; s < K; ++s) {
                a = b.affine + 16 * std::size_t(p[s]);
                m0 += load4(a) * w[s];
                m1 += load4(a + 4) * w[s];
                m2 += load4(a + 8) * w[s];
                m3 += load4(a + 12) * w[s];
            }
            const Vec3 x0 = b.rest_position[v], n0 = b.rest_normal[v];
            const V4 pos = load4(b.origin) + (((m0 * x0.x + m1 * x0.y) + m2 * x0.z) + m3);
            b.out_position[v] = {pos[0], pos[1], pos[2]};
            nrm[g] = (m0 * n0.x + m1 * n0.y) + m2 * n0.z;
        }
        finish_normals(b, K, v0, n, nrm);
    }
}

#ifdef PBDEFORM_SKIN_X86
typedef float V8 __attribute__((vector_size(32)));

// G vertices from v0 of blend_linear with the columns paired in 8-wide AVX registers,
// (c0 | c1) and (c2 | t), the same operations lane by lane; the G vertices go through each
// influence together, so their load-multiply-add chains overlap (one at a time, the blend
// of 100k vertices took 2.1-2.2 ms on the Zen 2 measured; four together 1.6-1.9).
template <int K, int G>
__attribute__((target("avx"), always_inline)) inline void blend_group_avx(const LinearBlend& b, std::size_t v0, V4 (&nrm)[4]) {
    V8 m01[G], m23[G];
#pragma GCC unroll 8
    for (int s = 0; s < K; ++s)
#pragma GCC unroll 4
        for (int g = 0; g < G; ++g) {
            const std::size_t v = v0 + std::size_t(g);
            const float* a = b.affine + 16 * std::size_t(b.particle[v * K + std::size_t(s)]);
            const float w = b.weight[v * K + std::size_t(s)];
            V8 c01, c2t;
            std::memcpy(&c01, a, sizeof c01);
            std::memcpy(&c2t, a + 8, sizeof c2t);
            if (s == 0) {
                m01[g] = c01 * w, m23[g] = c2t * w;
            } else {
                m01[g] += c01 * w;
                m23[g] += c2t * w;
            }
        }
#pragma GCC unroll 4
    for (int g = 0; g < G; ++g) {
        const std::size_t v = v0 + std::size_t(g);
        const V4 m0 = __builtin_shufflevector(m01[g], m01[g], 0, 1, 2, 3);
        const V4 m1 = __builtin_shufflevector(m01[g], m01[g], 4, 5, 6, 7);
        const V4 m2 = __builtin_shufflevector(m23[g], m23[g], 0, 1, 2, 3);
        const V4 m3 = __builtin_shufflevector(m23[g], m23[g], 4, 5, 6, 7);
        const Vec3 x0 = b.rest_position[v], n0 = b.rest_normal[v];
        const V4 pos = load4(b.origin) + (((m0 * x0.x + m1 * x0.y) + m2 * x0.z) + m3);
        b.out_position[v] = {pos[0], pos[1], pos[2]};
        nrm[g] = (m0 * n0.x + m1 * n0.y) + m2 * n0.z;
    }
}

template <int K>
__attribute__((target("avx"))) void blend_linear_avx(const LinearBlend& b, std::size_t begin, std::size_t end) {
    for (std::size_t v0 = begin; v0 < end; v0 += 4) {
        const std::size_t n = std::min<std::size_t>(4, end - v0);
        V4 nrm[4] = {{1, 0, 0, 0}, {1, 0, 0, 0}, {1, 0, 0, 0}, {1, 0, 0, 0}};
        if (n == 4) {
            blend_group_avx<K, 4>(b, v0, nrm);
        } else {
            for (std::size_t g = 0; g < n; ++g) {
                V4 one[4];
                blend_group_avx<K, 1>(b, v0 + g, one);
                nrm[g] = one[0];
            }
        }
        finish_normals(b, K, v0, n, nrm);
    }
    __builtin_ia32_vzeroupper();  // not emitted by GCC for target functions (see links.cpp)
}

skinning::SkinKernel detect_kernel() {
    __builtin_cpu_init();
    return __builtin_cpu_supports("avx") ? skinning::SkinKernel::avx : skinning::SkinKernel::portable;
}
#else
skinning::SkinKernel detect_kernel() { return skinning::SkinKernel::portable; }
#endif

const skinning::SkinKernel g_best = detect_kernel();
std::atomic<skinning::SkinKernel> g_kernel{g_best};

TaskExecutor& executor_or_serial(TaskExecutor* exec, SerialExecutor& serial) { return exec ? *exec : serial; }

}  // namespace

Skin::Skin(const Mesh& rest_mesh, std::span<const Vec3> rest_particles,
           std::span<const std::array<uint32_t, 2>> links, SkinSettings settings, TaskExecutor* exec)
    : settings_(settings) {
    const std::size_t np = rest_particles.size();
    const std::size_t nv = rest_mesh.positions.size();
    if (np == 0) invalid("no particles to bind to");
    if (np > UINT32_MAX) invalid("too many particles");
    if (settings.max_influences < 1 || settings.max_influences > max_supported_influences)
        invalid("max_influences must be in 1.." + std::to_string(max_supported_influences) + ", got " +
                std::to_string(settings.max_influences));
    if (settings.rotation_iterations < 0) invalid("rotation_iterations must be >= 0");
    for (std::size_t i = 0; i < np; ++i)
        if (!is_finite(rest_particles[i])) invalid("non-finite rest position of particle " + std::to_string(i));
    for (std::size_t i = 0; i < nv; ++i)
        if (!is_finite(rest_mesh.positions[i])) invalid("non-finite position of mesh vertex " + std::to_string(i));
    // The binding's squared distances are floats: a coordinate past 1e18 m could make one
    // overflow to inf, and the nearest-particle search then found no particle at all and
    // indexed past its result (a vertex at 2e19 crashed the command).
    constexpr float kMaxCoordinate = 1e18f;
    const auto too_far = [&](Vec3 p) {
        return std::fabs(p.x) > kMaxCoordinate || std::fabs(p.y) > kMaxCoordinate || std::fabs(p.z) > kMaxCoordinate;
    };
    for (std::size_t i = 0; i < np; ++i)
        if (too_far(rest_particles[i])) invalid("particle " + std::to_string(i) + " lies more than 1e18 m from the origin");
    for (std::size_t i = 0; i < nv; ++i)
        if (too_far(rest_mesh.positions[i])) {
            char at[96];
            std::snprintf(at, sizeof at, "[%g, %g, %g]", double(rest_mesh.positions[i].x), double(rest_mesh.positions[i].y),
                          double(rest_mesh.positions[i].z));
            invalid("mesh vertex " + std::to_string(i) + " lies more than 1e18 m from the origin (at " + at + ")");
        }
    for (std::size_t l = 0; l < links.size(); ++l)
        for (uint32_t p : links[l])
            if (p >= np)
                invalid("link " + std::to_string(l) + " names particle " + std::to_string(p) + " of " +
                        std::to_string(np));
    if (rest_mesh.indices.size() % 3 != 0) invalid("mesh index count is not a multiple of 3");
    for (uint32_t i : rest_mesh.indices)
        if (i >= nv) invalid("mesh index " + std::to_string(i) + " out of range (" + std::to_string(nv) + " vertices)");
    if (!rest_mesh.normals.empty() && rest_mesh.normals.size() != nv) invalid("mesh normals: one per vertex or none");
    if (!rest_mesh.uvs.empty() && rest_mesh.uvs.size() != 2 * nv) invalid("mesh uvs: two per vertex or none");
    for (const Vec3& n : rest_mesh.normals)
        if (!is_finite(n)) invalid("non-finite mesh normal");

    // The binding, built in place: a new Skin's arrays are its own (copies share them).
    auto &rp = rest_particles_.mut(), &rpos = rest_positions_.mut(), &rnor = rest_normals_.mut();
    auto &nb = neighbour_begin_.mut(), &nbr = neighbour_.mut(), &ip = influence_particle_.mut();
    auto& nd = neighbour_direction_.mut();
    auto& iw = influence_weight_.mut();
    auto& io = influence_offset_.mut();
    rp.assign(rest_particles.begin(), rest_particles.end());
    read_buffer_.resize(rp.size());

    // Neighbourhoods, both directions of every link; a self-link carries no direction.
    nb.assign(np + 1, 0);
    for (const auto& l : links)
        if (l[0] != l[1]) {
            ++nb[l[0] + 1];
            ++nb[l[1] + 1];
        }
    for (std::size_t i = 0; i < np; ++i) nb[i + 1] += nb[i];
    nbr.resize(nb[np]);
    std::vector<uint32_t> fill(nb.begin(), nb.end() - 1);
    for (const auto& l : links)
        if (l[0] != l[1]) {
            nbr[fill[l[0]]++] = l[1];
            nbr[fill[l[1]]++] = l[0];
        }
    nd.resize(nbr.size());
    for (std::size_t i = 0; i < np; ++i)
        for (uint32_t e = nb[i]; e < nb[i + 1]; ++e) {
            const Vec3 d = rp[nbr[e]] - rp[i];
            const float len = length(d);
            const float inv = len > 0 ? 1.0f / len : 0.0f;
            const Vec3 n = d * inv;
            nd[e] = {{n.x, n.y, n.z, inv}};
        }

    // Binding.
    k_ = int(std::min<std::size_t>(std::size_t(settings.max_influences), np));
    const std::size_t k = std::size_t(k_);
    const std::size_t query = std::min(k + 1, np);  // the (k+1)-th sets where weights reach 0
    ip.resize(nv * k);
    iw.resize(nv * k);
    io.resize(nv * k);
    const ParticleCloud cloud{rp};
    const KdTree tree(3, cloud, nanoflann::KDTreeSingleIndexAdaptorParams(10));
    SerialExecutor serial;
    executor_or_serial(exec, serial).parallel_for(nv, vertex_grain, [&](std::size_t begin, std::size_t end) {
        uint32_t idx[max_supported_influences + 1];
        float dist2[max_supported_influences + 1];
        for (std::size_t v = begin; v < end; ++v) {
            const Vec3 p = rest_mesh.positions[v];
            const float q[3] = {p.x, p.y, p.z};
            std::size_t found = tree.knnSearch(q, query, idx, dist2);
            if (found == 0) {  // cannot happen within the bounds checked above; never index past
                idx[0] = 0;
                dist2[0] = length2(p - rp[0]);
                found = 1;
            }
            uint32_t* out_p = &ip[v * k];
            float* out_w = &iw[v * k];
            Vec3* out_o = &io[v * k];
            for (std::size_t s = 0; s < k; ++s) {
                // found >= k since k <= np; the guard only keeps the indexing safe.
                out_p[s] = idx[std::min(s, found - 1)];
                out_o[s] = p - rp[out_p[s]];
            }
            float inv[max_supported_influences];
            float sum = 0;
            if (dist2[0] == 0) {
                std::fill(inv, inv + k, 0.0f);
                inv[0] = 1;
            } else {
                const float cutoff = found > k ? 1.0f / std::sqrt(dist2[k]) : 0.0f;
                for (std::size_t s = 0; s < k; ++s) {
                    inv[s] = std::max(0.0f, 1.0f / std::sqrt(dist2[s]) - cutoff);
                    sum += inv[s];
                }
                if (!(sum > 0))  // all k tie with the (k+1)-th: plain inverse distance
                    for (std::size_t s = 0; s < k; ++s) inv[s] = 1.0f / std::sqrt(dist2[s]);
            }
            sum = 0;
            for (std::size_t s = 0; s < k; ++s) sum += inv[s];
            for (std::size_t s = 0; s < k; ++s) out_w[s] = inv[s] / sum;
        }
    });

    double centre[3] = {0, 0, 0};
    for (const Vec3& p : rp)
        for (int c = 0; c < 3; ++c) centre[c] += double(p[c]);
    rest_centre_ = {float(centre[0] / double(np)), float(centre[1] / double(np)), float(centre[2] / double(np))};
    rpos.resize(nv);
    for (std::size_t v = 0; v < nv; ++v) rpos[v] = rest_mesh.positions[v] - rest_centre_;
    rnor = rest_mesh.normals;
    if (rnor.empty() && nv > 0) {
        Mesh copy = rest_mesh;
        compute_normals(copy);
        rnor = std::move(copy.normals);
    }
    for (Vec3& n : rnor) {
        n = normalize(n);
        if (n == Vec3{}) n = {0, 1, 0};
    }

    frames_.assign(np, Mat3::zero());
    rotations_.assign(np, Quat{});
    affine_.assign(np, Affine{{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}, {0, 0, 0, 0}});
    dual_.assign(np, Dual{{1, 0, 0, 0}, {0, 0, 0, 0}});
    current4_.assign(np, Float4{});
    deformed_.name = rest_mesh.name;
    deformed_.positions = rest_mesh.positions;
    deformed_.normals = rnor;
    deformed_.uvs = rest_mesh.uvs;
    deformed_.indices = rest_mesh.indices;
    rest_vertices_ = nv;
    if (settings.tear) init_tear(rest_mesh, links);
}

Skin::Skin(const Mesh& rest_mesh, const World& world, BodyId body, SkinSettings settings, TaskExecutor* exec)
    : Skin(rest_mesh, world.body_settings(body).cage.positions, world.body_settings(body).cage.links, settings,
           exec) {}

void Skin::update(const World& world, BodyId body, TaskExecutor* exec) {
    if (world.particle_count(body) != rest_particles_.size())
        throw std::invalid_argument("Skin::update: the body has " + std::to_string(world.particle_count(body)) +
                                    " particles, the skin was bound to " + std::to_string(rest_particles_.size()));
    if (tear_.p) tear(world, body);
    read_buffer_.resize(rest_particles_.size());  // sized at binding: a no-op
    world.positions(body, std::span<Vec3>(read_buffer_));
    update(std::span<const Vec3>(read_buffer_), exec);
}

void Skin::reset_rotations(Quat start) {
    std::fill(rotations_.begin(), rotations_.end(), normalize(start));
    cold_ = false;
}

void Skin::reset_rotations() {
    std::fill(rotations_.begin(), rotations_.end(), Quat{});
    cold_ = true;
}

void Skin::update(std::span<const Vec3> particles, TaskExecutor* exec) {
    if (particles.size() != rest_particles_.size())
        invalid("update with " + std::to_string(particles.size()) + " particles, bound to " +
                std::to_string(rest_particles_.size()));
    SerialExecutor serial;
    TaskExecutor& ex = executor_or_serial(exec, serial);
    current_ = particles;
    origin_ = particles[0];
    for (std::size_t i = 0; i < particles.size(); ++i) current4_[i] = {{particles[i].x, particles[i].y, particles[i].z, 0}};
    // The bodies capture only this, so std::function stores them without allocating.
    ex.parallel_for(rest_particles_.size(), particle_grain,
                    [this](std::size_t begin, std::size_t end) { update_particles(begin, end); });
    cold_ = false;
    if (settings_.method == SkinSettings::Method::linear) {
        // One loop per influence count, so the blend below is unrolled.
        switch (k_) {
#define PBDEFORM_SKIN_LINEAR(K)                                                                            \
    case K:                                                                                                \
        ex.parallel_for(vertex_count(), skin_grain,                                                        \
                        [this](std::size_t begin, std::size_t end) { update_vertices_linear<K>(begin, end); }); \
        break;
            PBDEFORM_SKIN_LINEAR(1)
            PBDEFORM_SKIN_LINEAR(2)
            PBDEFORM_SKIN_LINEAR(3)
            PBDEFORM_SKIN_LINEAR(4)
            PBDEFORM_SKIN_LINEAR(5)
            PBDEFORM_SKIN_LINEAR(6)
            PBDEFORM_SKIN_LINEAR(7)
            PBDEFORM_SKIN_LINEAR(8)
#undef PBDEFORM_SKIN_LINEAR
            default: break;  // k_ is 1..max_supported_influences
        }
    } else {
        switch (k_) {
#define PBDEFORM_SKIN_DUAL(K)                                                                                     \
    case K:                                                                                                       \
        ex.parallel_for(vertex_count(), skin_grain,                                                               \
                        [this](std::size_t begin, std::size_t end) { update_vertices_dual_quaternion<K>(begin, end); }); \
        break;
            PBDEFORM_SKIN_DUAL(1)
            PBDEFORM_SKIN_DUAL(2)
            PBDEFORM_SKIN_DUAL(3)
            PBDEFORM_SKIN_DUAL(4)
            PBDEFORM_SKIN_DUAL(5)
            PBDEFORM_SKIN_DUAL(6)
            PBDEFORM_SKIN_DUAL(7)
            PBDEFORM_SKIN_DUAL(8)
#undef PBDEFORM_SKIN_DUAL
            default: break;
        }
    }
    current_ = {};
}

void Skin::update_particles(std::size_t begin, std::size_t end) {
    const std::span<const Vec3> x = current_;
    for (std::size_t i = begin; i < end; ++i) {
        // A = sum_j (x_j - x_i) / |D| (D / |D|)^T with D = X_j - X_i; the product of the two
        // scaled vectors keeps the rest A exactly symmetric, so the rest rotation is exactly
        // the identity.
        // Column c of A accumulates d * n_c, lane r: d_r * n_c, as the scalar form would.
        const Float4* __restrict x4 = current4_.data();
        const V4 xi = load4(x4[i].v);
        V4 a0{}, a1{}, a2{};
        for (uint32_t e = neighbour_begin_[i]; e < neighbour_begin_[i + 1]; ++e) {
            const V4 n = load4(neighbour_direction_[e].v);
            const V4 d = (load4(x4[neighbour_[e]].v) - xi) * n[3];
            a0 += d * n[0];
            a1 += d * n[1];
            a2 += d * n[2];
        }
        Mat3& f = frames_[i];
        for (int r = 0; r < 3; ++r) {
            f.m[r][0] = a0[r];
            f.m[r][1] = a1[r];
            f.m[r][2] = a2[r];
        }
        if (cold_) rotations_[i] = quat_from_matrix(f);
    }
    extract_rotations(std::span<const Mat3>(frames_).subspan(begin, end - begin),
                      std::span<Quat>(rotations_).subspan(begin, end - begin), settings_.rotation_iterations);
    for (std::size_t i = begin; i < end; ++i) {
        const Mat3 r = matrix_of(rotations_[i]);
        const Vec3 t = (x[i] - origin_) - r * (rest_particles_[i] - rest_centre_);
        affine_[i] = {{r.m[0][0], r.m[1][0], r.m[2][0], 0},
                      {r.m[0][1], r.m[1][1], r.m[2][1], 0},
                      {r.m[0][2], r.m[1][2], r.m[2][2], 0},
                      {t.x, t.y, t.z, 0}};
        if (settings_.method == SkinSettings::Method::dual_quaternion) {
            const Quat q = rotations_[i];
            const Quat d = Quat{0, 0.5f * t.x, 0.5f * t.y, 0.5f * t.z} * q;
            dual_[i] = {{q.w, q.x, q.y, q.z}, {d.w, d.x, d.y, d.z}};
        }
    }
}

template <int K>
void Skin::update_vertices_linear(std::size_t begin, std::size_t end) {
    const LinearBlend b{influence_particle_.data(), influence_weight_.data(), &affine_.data()->c0[0],
                        rest_positions_.data(),     rest_normals_.data(),     deformed_.positions.data(),
                        deformed_.normals.data(),   {origin_.x, origin_.y, origin_.z, 0}};
#ifdef PBDEFORM_SKIN_X86
    if (g_kernel.load(std::memory_order_relaxed) == skinning::SkinKernel::avx) return blend_linear_avx<K>(b, begin, end);
#endif
    blend_linear<K>(b, begin, end);
}

// Dual quaternion blend of the particles' motions u -> R_j u + t_j (u = v - C, as for the
// linear blend); antipodal quaternions are flipped to the nearest particle's hemisphere.
// The blend is coordinate invariant, so this is the same skin as blending about any other
// centre; C and o only keep the translations of the body's size.
template <int K>
void Skin::update_vertices_dual_quaternion(std::size_t begin, std::size_t end) {
    const uint32_t* __restrict particle = influence_particle_.data();
    const float* __restrict weight = influence_weight_.data();
    const Dual* __restrict dual = dual_.data();
    const Vec3* __restrict rest_position = rest_positions_.data();
    const Vec3* __restrict rest_normal = rest_normals_.data();
    Vec3* __restrict out_position = deformed_.positions.data();
    Vec3* __restrict out_normal = deformed_.normals.data();
    const Vec3 o = origin_;
    // Groups of four vertices share the vector square roots and divisions, lane by lane
    // the scalar operations (as in the linear blend).
    for (std::size_t v0 = begin; v0 < end; v0 += 4) {
        const std::size_t n = std::min<std::size_t>(4, end - v0);
        V4 br[4] = {{1, 0, 0, 0}, {1, 0, 0, 0}, {1, 0, 0, 0}, {1, 0, 0, 0}}, bd[4] = {};
        for (std::size_t g = 0; g < n; ++g) {
            const uint32_t* p = particle + (v0 + g) * K;
            const float* w = weight + (v0 + g) * K;
            const V4 q0 = load4(dual[p[0]].q);
            V4 r = q0 * w[0], d = load4(dual[p[0]].d) * w[0];
            for (int s = 1; s < K; ++s) {
                const Dual& j = dual[p[s]];
                const V4 q = load4(j.q);
                const V4 c = q * q0;
                const float sw = (((c[0] + c[1]) + c[2]) + c[3]) < 0 ? -w[s] : w[s];
                r += q * sw;
                d += load4(j.d) * sw;
            }
            br[g] = r;
            bd[g] = d;
        }
        // |br| >= w_0 > 0: the nearest particle's term is aligned with itself.
        const V4 inv = 1.0f / sqrt4(squared_lengths(br));
        V4 nrm[4] = {{1, 0, 0, 0}, {1, 0, 0, 0}, {1, 0, 0, 0}, {1, 0, 0, 0}};
        for (std::size_t g = 0; g < n; ++g) {
            const std::size_t v = v0 + g;
            const V4 rq = br[g] * inv[g], dq = bd[g] * inv[g];
            const Quat r{rq[0], rq[1], rq[2], rq[3]};
            // Translation 2 (d r*).xyz = 2 (r_w d - d_w r + r x d).
            const Vec3 rv{r.x, r.y, r.z}, dv{dq[1], dq[2], dq[3]};
            const Vec3 t = 2.0f * (r.w * dv - dq[0] * rv + cross(rv, dv));
            const Mat3 m = matrix_of(r);
            out_position[v] = o + (m * rest_position[v] + t);
            const Vec3 mn = m * rest_normal[v];
            nrm[g] = V4{mn.x, mn.y, mn.z, 0};
        }
        const V4 len2 = squared_lengths(nrm);
        const V4 inv_len = 1.0f / sqrt4(len2);
        for (std::size_t g = 0; g < n; ++g) {
            const V4 u = nrm[g] * inv_len[g];
            out_normal[v0 + g] = len2[g] >= min_normal_length2 ? Vec3{u[0], u[1], u[2]} : Vec3{0, 1, 0};
        }
    }
}

namespace skinning {

SkinKernel best_skin_kernel() { return g_best; }
void set_skin_kernel(SkinKernel kernel) { g_kernel.store(std::min(kernel, g_best), std::memory_order_relaxed); }
SkinKernel skin_kernel() { return g_kernel.load(std::memory_order_relaxed); }

}  // namespace skinning

}  // namespace pbdeform
