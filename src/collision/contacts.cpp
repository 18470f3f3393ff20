#include "collision/contacts.h"

#include <algorithm>
#include <cmath>

#include "core/p4_simd.h"

namespace pbdeform::collision {

namespace {

// The normal correction a friction cone uses: this substep's, averaged with the recent
// ones while the contact lasts (see ContactBuffer::normal_memory).
float filtered_normal(float memory, float depth) { return memory > 0 ? 0.5f * (memory + depth) : depth; }

// The particles of [begin, end) (not pinned) within their radius of one of `planes` planes,
// into out; returns how many.
template <std::size_t kPlanes>
std::size_t planes_in_reach_n(const P4* __restrict x, const float* __restrict radius, const ColliderRt* planes,
                              std::size_t begin, std::size_t end, std::uint32_t* __restrict out) {
    double pn[kPlanes][4];
    for (std::size_t c = 0; c < kPlanes; ++c)
        pn[c][0] = planes[c].normal.x, pn[c][1] = planes[c].normal.y, pn[c][2] = planes[c].normal.z,
        pn[c][3] = planes[c].offset;
    std::size_t found = 0;
    for (std::size_t i = begin; i < end; ++i) {
        const P4& p = x[i];
        bool in_reach = false;
        for (std::size_t c = 0; c < kPlanes; ++c)
            in_reach |= float(pn[c][0] * p.x + pn[c][1] * p.y + pn[c][2] * p.z - pn[c][3]) < radius[i];
        out[found] = std::uint32_t(i);
        found += in_reach & (p.w != 0);
    }
    return found;
}

std::size_t planes_in_reach_scalar(const P4* x, const float* radius, const std::vector<ColliderRt>& planes,
                                   std::size_t begin, std::size_t end, std::uint32_t* out) {
    switch (planes.size()) {
    case 0: return 0;
    case 1: return planes_in_reach_n<1>(x, radius, planes.data(), begin, end, out);
    case 2: return planes_in_reach_n<2>(x, radius, planes.data(), begin, end, out);
    case 3: return planes_in_reach_n<3>(x, radius, planes.data(), begin, end, out);
    default: return planes_in_reach_n<4>(x, radius, planes.data(), begin, end, out);
    }
}

#ifdef PBDEFORM_P4_SIMD
// The same, 8 records at a time: the same operations in the same order (no fused
// multiply-add), so the same particles.
__attribute__((target("avx512f,avx512vl,avx512dq"))) std::size_t planes_in_reach_avx512(
    const P4* x, const float* radius, const std::vector<ColliderRt>& planes, std::size_t begin, std::size_t end,
    std::uint32_t* out) {
    const std::size_t count = std::min<std::size_t>(planes.size(), 4);
    __m512d nx[4], ny[4], nz[4], off[4];
    for (std::size_t c = 0; c < count; ++c)
        nx[c] = _mm512_set1_pd(planes[c].normal.x), ny[c] = _mm512_set1_pd(planes[c].normal.y),
        nz[c] = _mm512_set1_pd(planes[c].normal.z), off[c] = _mm512_set1_pd(planes[c].offset);
    const __m256i lanes = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    std::size_t found = 0, i = begin;
    for (; i + 8 <= end; i += 8) {
        simd::Rows8 r;
        simd::load8_run(x + i, r);
        const __m256 rad = _mm256_loadu_ps(radius + i);
        __mmask8 in_reach = 0;
        for (std::size_t c = 0; c < count; ++c) {
            const __m512d d = _mm512_sub_pd(
                _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(nx[c], r.x), _mm512_mul_pd(ny[c], r.y)), _mm512_mul_pd(nz[c], r.z)),
                off[c]);
            in_reach |= _mm256_cmp_ps_mask(_mm512_cvtpd_ps(d), rad, _CMP_LT_OQ);
        }
        // The inverse mass is the low half of each record's fourth double; != 0 holds for NaN too.
        const __m256 w = _mm256_castsi256_ps(_mm512_cvtepi64_epi32(_mm512_castpd_si512(r.w)));
        const __mmask8 keep = in_reach & _mm256_cmp_ps_mask(w, _mm256_setzero_ps(), _CMP_NEQ_UQ);
        _mm256_mask_compressstoreu_epi32(out + found, keep, _mm256_add_epi32(_mm256_set1_epi32(int(i)), lanes));
        found += std::size_t(__builtin_popcount(keep));
    }
    _mm256_zeroupper();  // GCC emits none for target functions (constraints/links.cpp)
    return found + planes_in_reach_scalar(x, radius, planes, i, end, out + found);  // the last few
}

// The same with AVX2, 4 records at a time.
__attribute__((target("avx2"))) std::size_t planes_in_reach_avx2(const P4* x, const float* radius,
                                                                   const std::vector<ColliderRt>& planes,
                                                                   std::size_t begin, std::size_t end,
                                                                   std::uint32_t* out) {
    const std::size_t count = std::min<std::size_t>(planes.size(), 4);
    __m256d nx[4], ny[4], nz[4], off[4];
    for (std::size_t c = 0; c < count; ++c)
        nx[c] = _mm256_set1_pd(planes[c].normal.x), ny[c] = _mm256_set1_pd(planes[c].normal.y),
        nz[c] = _mm256_set1_pd(planes[c].normal.z), off[c] = _mm256_set1_pd(planes[c].offset);
    std::size_t found = 0, i = begin;
    for (; i + 4 <= end; i += 4) {
        simd::Rows4 r;
        simd::load4_run(x + i, r);
        const __m128 rad = _mm_loadu_ps(radius + i);
        __m128 in_reach = _mm_setzero_ps();
        for (std::size_t c = 0; c < count; ++c) {
            const __m256d d = _mm256_sub_pd(
                _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(nx[c], r.x), _mm256_mul_pd(ny[c], r.y)), _mm256_mul_pd(nz[c], r.z)),
                off[c]);
            in_reach = _mm_or_ps(in_reach, _mm_cmp_ps(_mm256_cvtpd_ps(d), rad, _CMP_LT_OQ));
        }
        const __m128 moving = _mm_cmp_ps(simd::inverse_masses4(r.w), _mm_setzero_ps(), _CMP_NEQ_UQ);
        const int keep = _mm_movemask_ps(_mm_and_ps(in_reach, moving));
        for (int j = 0; j < 4; ++j) {  // branch-free, as the portable loop
            out[found] = std::uint32_t(i + std::size_t(j));
            found += std::size_t((keep >> j) & 1);
        }
    }
    _mm256_zeroupper();
    return found + planes_in_reach_scalar(x, radius, planes, i, end, out + found);
}
#endif

}  // namespace

std::size_t planes_in_reach(const P4* x, const float* radius, const std::vector<ColliderRt>& planes, std::size_t begin,
                            std::size_t end, std::uint32_t* out, simd::Path path) {
#ifdef PBDEFORM_P4_SIMD
    const simd::Path use = planes.empty() ? simd::Path::portable : simd::path_for(path);
    if (use == simd::Path::avx512) return planes_in_reach_avx512(x, radius, planes, begin, end, out);
    if (use == simd::Path::avx2) return planes_in_reach_avx2(x, radius, planes, begin, end, out);
#else
    (void)path;
#endif
    return planes_in_reach_scalar(x, radius, planes, begin, end, out);
}

void solve_contacts(P4* x, const P4* x_prev, const Vec3* v, const ParticleMaterial& mat,
                    const std::vector<ColliderRt>& colliders, std::size_t begin, std::size_t end,
                    ContactBuffer& contacts, std::size_t piece, bool ccd) {
    Contact* const staged = contacts.staged.data() + begin;
    std::uint32_t& staged_n = contacts.staged_count[piece];
    // Only non-plane colliders can be crossed within a substep.
    bool thin = false;
    for (const ColliderRt& c : colliders) thin = thin || c.type != ShapeType::plane;
    // Planes only (a ground, walls): most particles are clear of all of them. A first pass
    // lists the particles within reach of one, branch-free and with the planes in registers
    // (no store into x to make the compiler reload them); the full contact code then runs
    // on those only. Cube-24 resting on the ground: 1.8 ns a particle for the portable
    // pass, 0.5 for the 8-wide one.
    constexpr std::size_t kQuickPlanes = 4;
    const bool quick = !thin && colliders.size() <= kQuickPlanes;
    std::size_t candidates = end - begin;
    std::uint32_t* const near = contacts.near.data() + begin;
    if (quick) candidates = planes_in_reach(x, mat.radius, colliders, begin, end, near);
    for (std::size_t j = 0; j < candidates; ++j) {
        const std::size_t i = quick ? near[j] : begin + j;
        P4& p = x[i];
        if (p.w == 0) continue;
        const float r = mat.radius[i];
        // This particle's contact: in the list from an earlier pass, staged in this one, or none yet.
        Contact* k = contacts.slot[i] >= 0 ? &contacts.list[std::size_t(contacts.slot[i])] : nullptr;
        // A particle that moved more than half its radius could have crossed a thin
        // collider: stop it where its swept sphere first enters one.
        if (ccd && thin) {
            const Vec3 from = xyz(x_prev[i]), step = diff(p, x_prev[i]);
            if (length2(step) > 0.25f * r * r) {
                float first = 2;
                const Vec3 lo = vmin(from, from + step), hi = vmax(from, from + step);
                for (const ColliderRt& c : colliders) {
                    if (c.type == ShapeType::plane) continue;
                    if (hi.x + r < c.bounds_min.x || lo.x - r > c.bounds_max.x || hi.y + r < c.bounds_min.y ||
                        lo.y - r > c.bounds_max.y || hi.z + r < c.bounds_min.z || lo.z - r > c.bounds_max.z)
                        continue;
                    first = std::min(first, sweep_fixed(c, from, from + step, r));
                }
                if (first <= 1) {
                    const double t = first;
                    p.x = x_prev[i].x + double(step.x) * t, p.y = x_prev[i].y + double(step.y) * t,
                    p.z = x_prev[i].z + double(step.z) * t;
                }
            }
        }
        for (const ColliderRt& c : colliders) {
            SurfacePoint s{0, {}};
            if (c.type == ShapeType::plane) {
                // The common case, inline and in double: most particles are far above it.
                const float dist = float(double(c.normal.x) * p.x + double(c.normal.y) * p.y + double(c.normal.z) * p.z -
                                         double(c.offset));
                if (!(dist < r)) continue;
                s = {dist, c.normal};
            } else {
                const Vec3 pos = xyz(p);
                if (!may_touch(c, pos, r)) continue;
                s = closest_surface(c, pos);
            }
            if (s.distance < 0 && c.type != ShapeType::plane) {
                // The centre is inside: leave through the face it came in by, found from where
                // it was at the substep's start. The nearest face sends a particle pressed past
                // a thin wall's mid-plane out of the far side (bodies squeezed through walls).
                const Vec3 from = xyz(x_prev[i]);
                const SurfacePoint entry = closest_surface(c, from);
                if (entry.distance >= 0) {
                    const Vec3 surface = from - entry.normal * entry.distance;
                    s = {dot(xyz(p) - surface, entry.normal), entry.normal};
                }
            }
            // An open mesh has a front only: a particle well behind it is just elsewhere.
            if (c.type == ShapeType::mesh && !c.mesh->closed() && s.distance < -2 * r) continue;
            float depth = r - s.distance;
            if (!(depth > 0)) continue;
            if (!k) {
                const std::uint32_t body = mat.body[i];
                k = &staged[staged_n++];
                *k = {std::uint32_t(i), s.normal, 0.0f, dot(v[i], s.normal), mix_friction(mat.friction[body], c.friction),
                      mix_restitution(mat.restitution[body], c.restitution), {}};
            }
            k->normal = s.normal;
            k->collider = std::uint32_t(&c - colliders.data());
            k->depth += depth;
            Vec3 correction = s.normal * depth;
            // Coulomb friction at position level (Macklin et al. 2014): undo this substep's
            // tangential motion while it stays inside the friction cone of the substep's
            // normal correction (static), else take off the cone's worth (kinetic). All or
            // nothing, as in Mueller et al. 2020, let a stiff cube creep down a 20 degree
            // slope at mu 0.5: where a particle's share of the load leaves the cone, the
            // whole tangential step slipped, not just its excess.
            // Friction is measured against the tangential motion friction has not yet taken
            // away this substep, so more iterations do not take the cone off more than once.
            Vec3 dp = diff(p, x_prev[i]) + correction;
            Vec3 dt = dp - s.normal * dot(dp, s.normal);
            Vec3 free = dt + k->friction_applied;
            const float free_len = length(free);
            const float cone = k->friction * filtered_normal(contacts.normal_memory[i], k->depth);
            Vec3 keep = free_len > cone ? free * (1 - cone / free_len) : Vec3{};
            correction += keep - dt;
            k->friction_applied = free - keep;
            add_xyz(p, correction);
        }
    }
}

void contact_velocities(Vec3* v, ContactBuffer& buffer, float h, float gravity_length) {
    // Friction was applied at position level; this pass only sets the bounce.
    for (const Contact& c : buffer.list) {
        float& memory = buffer.normal_memory[c.particle];
        memory = filtered_normal(memory, c.depth);
        Vec3 vel = v[c.particle];
        float vn = dot(vel, c.normal);
        // Below the speed gravity adds in two substeps a bounce would be jitter: e = 0 there.
        float e = std::fabs(c.vn_before) > 2 * gravity_length * h ? c.restitution : 0.0f;
        vel += c.normal * (-vn + std::max(-e * c.vn_before, 0.0f));
        v[c.particle] = vel;
    }
}

float max_penetration(const P4* x, const float* radius, const std::vector<ColliderRt>& colliders,
                      std::size_t begin, std::size_t end) {
    float worst = 0;
    for (std::size_t i = begin; i < end; ++i) {
        Vec3 pos = xyz(x[i]);
        for (const ColliderRt& c : colliders) {
            if (!may_touch(c, pos, radius[i])) continue;
            const float distance = closest_surface(c, pos).distance;
            if (c.type == ShapeType::mesh && !c.mesh->closed() && distance < -2 * radius[i]) continue;
            worst = std::max(worst, radius[i] - distance);
        }
    }
    return worst;
}

}  // namespace pbdeform::collision
