#include "collision/rigid.h"

#include <algorithm>
#include <cmath>

#include "core/p4_simd.h"

namespace pbdeform::collision {

namespace {

constexpr float kPi = 3.14159265358979f;

Quat quat_from_y_to(Vec3 dir) {
    Vec3 y{0, 1, 0};
    float c = dot(y, dir);
    if (c < -0.999999f) return {0, 1, 0, 0};  // half turn about x
    Vec3 axis = cross(y, dir);
    // Half-angle form without trig: q = (1 + c, axis) normalised.
    return normalize(Quat{1 + c, axis.x, axis.y, axis.z});
}

// q turned by the rotation vector theta (rad), exactly: with the first-order update
// q + 0.5 [theta, 0] q and its inverse, a free body lost 0.5% of its spin a second.
Quat turn(Quat q, Vec3 theta) {
    const float angle = length(theta);
    if (angle < 1e-12f) return q;
    return normalize(quat_from_axis_angle(theta / angle, angle) * q);
}

Vec3 bounds_extent(const Rigid& b) {
    const ColliderRt& s = b.shape;
    switch (s.type) {
        case ShapeType::sphere: return {s.radius, s.radius, s.radius};
        case ShapeType::box: {
            Mat3 r = to_matrix(s.rotation);
            Vec3 e;
            for (int i = 0; i < 3; ++i)
                e[i] = std::fabs(r.m[i][0]) * s.half_extents.x + std::fabs(r.m[i][1]) * s.half_extents.y +
                       std::fabs(r.m[i][2]) * s.half_extents.z;
            return e;
        }
        case ShapeType::capsule: {
            Vec3 h = rotate(b.q, {0, b.capsule_half, 0});
            return Vec3{std::fabs(h.x), std::fabs(h.y), std::fabs(h.z)} + Vec3{s.radius, s.radius, s.radius};
        }
        case ShapeType::plane:
        case ShapeType::mesh: break;
    }
    return {};
}

}  // namespace

Rigid make_rigid(const ColliderSettings& s) {
    Rigid b;
    b.shape = make_collider(s);
    b.motion = s.motion;
    b.spawn_time = s.spawn_time;
    b.active = s.spawn_time <= 0;
    b.v = b.v_set = s.velocity;
    b.w = b.w_set = s.angular_velocity;
    const float m = s.mass;
    Vec3 inertia{1, 1, 1};
    Vec3 centre;
    if (auto* sp = std::get_if<Sphere>(&s.shape)) {
        centre = sp->center;
        float i = 0.4f * m * sp->radius * sp->radius;
        inertia = {i, i, i};
    } else if (auto* bx = std::get_if<Box>(&s.shape)) {
        centre = bx->center;
        b.q = normalize(bx->rotation);
        Vec3 e = bx->half_extents * 2.0f;
        inertia = {m / 12 * (e.y * e.y + e.z * e.z), m / 12 * (e.x * e.x + e.z * e.z), m / 12 * (e.x * e.x + e.y * e.y)};
    } else if (auto* cp = std::get_if<Capsule>(&s.shape)) {
        centre = (cp->a + cp->b) * 0.5f;
        Vec3 axis = cp->b - cp->a;
        float len = length(axis);
        b.capsule_half = len / 2;
        b.q = len > 0 ? quat_from_y_to(axis / len) : Quat{};
        // A cylinder plus two hemispheres, mass shared by volume.
        const float r = cp->radius;
        const float vc = kPi * r * r * len, vs = 4.0f / 3 * kPi * r * r * r;
        const float mc = m * vc / (vc + vs), ms = m * vs / (vc + vs);
        const float axial = mc * r * r / 2 + ms * 0.4f * r * r;
        const float perp = mc * (len * len / 12 + r * r / 4) + ms * (0.4f * r * r + len * len / 4 + 3 * r * len / 8);
        inertia = {perp, axial, perp};
    }
    b.px = centre.x, b.py = centre.y, b.pz = centre.z;
    b.ppx = b.px, b.ppy = b.py, b.ppz = b.pz;
    b.q_prev = b.q;
    if (s.motion == Motion::dynamic && m > 0) {
        b.inv_mass = 1 / m;
        b.inv_inertia = {1 / inertia.x, 1 / inertia.y, 1 / inertia.z};
    }
    refresh_shape(b);
    return b;
}

void refresh_shape(Rigid& b) {
    ColliderRt& s = b.shape;
    const Vec3 p = b.position();
    switch (s.type) {
        case ShapeType::sphere: s.center = p; break;
        case ShapeType::box: s.center = p, s.rotation = b.q; break;
        case ShapeType::capsule: {
            Vec3 h = rotate(b.q, {0, b.capsule_half, 0});
            s.a = p - h;
            s.ab = h * 2.0f;
            break;
        }
        case ShapeType::plane:
        case ShapeType::mesh: return;
    }
    Vec3 e = bounds_extent(b);
    s.bounds_min = p - e;
    s.bounds_max = p + e;
}

void predict(Rigid& b, Vec3 g, float h) {
    if (!b.active) return;
    b.ppx = b.px, b.ppy = b.py, b.ppz = b.pz;
    b.q_prev = b.q;
    if (b.motion == Motion::dynamic) b.v += g * h;
    else b.v = b.v_set, b.w = b.w_set;
    const double hd = h;
    b.px += double(b.v.x) * hd, b.py += double(b.v.y) * hd, b.pz += double(b.v.z) * hd;
    b.q = turn(b.q, b.w * h);
    refresh_shape(b);
}

void update_velocity(Rigid& b, float h) {
    if (!b.active || b.motion != Motion::dynamic) return;
    const double inv_h = 1.0 / double(h);
    b.v = {float((b.px - b.ppx) * inv_h), float((b.py - b.ppy) * inv_h), float((b.pz - b.ppz) * inv_h)};
    b.w = angular_velocity_between(b.q_prev, b.q, inv_h);
}

Vec3 angular_velocity_between(Quat from, Quat to, double inv_h) {
    Quat d = to * conjugate(from);
    if (d.w < 0) d = {-d.w, -d.x, -d.y, -d.z};
    Vec3 axis{d.x, d.y, d.z};
    const float s = length(axis);
    // The exact angle of the turn, the inverse of turn() above.
    return s > 1e-12f ? axis * (2 * std::atan2(s, d.w) / s * float(inv_h)) : axis * float(2 * inv_h);
}

void set_target(Rigid& b, Vec3 position, Quat rotation, float dt) {
    const double inv_dt = 1.0 / double(dt);
    b.tx = position.x, b.ty = position.y, b.tz = position.z;
    b.tq = normalize(rotation);
    b.v_set = {float((b.tx - b.px) * inv_dt), float((b.ty - b.py) * inv_dt), float((b.tz - b.pz) * inv_dt)};
    b.w_set = angular_velocity_between(b.q, b.tq, inv_dt);
    b.v = b.v_set, b.w = b.w_set;
    b.has_target = true;
}

void reach_target(Rigid& b) {
    if (!b.has_target) return;
    b.px = b.tx, b.py = b.ty, b.pz = b.tz;
    b.q = b.tq;
    b.has_target = false;
    refresh_shape(b);
}

Mat3 inv_inertia_world(const Rigid& b) {
    Mat3 r = to_matrix(b.q);
    Mat3 d = Mat3::zero();
    d.m[0][0] = b.inv_inertia.x, d.m[1][1] = b.inv_inertia.y, d.m[2][2] = b.inv_inertia.z;
    return r * d * transpose(r);
}

float inv_mass_at(const Rigid& b, Vec3 r, Vec3 n) {
    if (b.inv_mass == 0) return 0;
    Vec3 rn = cross(r, n);
    return b.inv_mass + dot(rn, inv_inertia_world(b) * rn);
}

namespace {
// Every contact impulse passes here, so the step's total is the body's whatever the contact.
void take_impulse(double* linear, double* angular, Vec3 p, Vec3 arm) {
    const Vec3 m = cross(arm, p);
    linear[0] += p.x, linear[1] += p.y, linear[2] += p.z;
    angular[0] += m.x, angular[1] += m.y, angular[2] += m.z;
}
}  // namespace

void apply_position_impulse(Rigid& b, Vec3 p, Vec3 r) {
    take_impulse(b.jp, b.ap, p, r);
    if (b.inv_mass == 0) return;
    b.px += double(p.x * b.inv_mass), b.py += double(p.y * b.inv_mass), b.pz += double(p.z * b.inv_mass);
    b.q = turn(b.q, inv_inertia_world(b) * cross(r, p));
    refresh_shape(b);
}

void apply_velocity_impulse(Rigid& b, Vec3 p, Vec3 r) {
    take_impulse(b.jv, b.av, p, r);
    if (b.inv_mass == 0) return;
    b.v += p * b.inv_mass;
    b.w += inv_inertia_world(b) * cross(r, p);
}

namespace {

// Where the body-fixed point now at arm r (from the centre) was at the substep's start.
Vec3 point_displacement(const Rigid& b, Vec3 r) {
    Vec3 local = rotate(conjugate(b.q), r);
    Vec3 prev = Vec3{float(b.ppx), float(b.ppy), float(b.ppz)} + rotate(b.q_prev, local);
    Vec3 now{float(b.px - b.ppx), float(b.py - b.ppy), float(b.pz - b.ppz)};
    // (centre_now + r) - prev, with the centre difference taken in double.
    return now + r - (prev - Vec3{float(b.ppx), float(b.ppy), float(b.ppz)});
}

}  // namespace

void solve_rigid_fixed(Rigid& b, std::uint32_t index, const std::vector<ColliderRt>& fixed, float,
                       std::vector<RigidContact>& out, bool record) {
    if (!b.active || b.motion != Motion::dynamic) return;
    for (const ColliderRt& c : fixed) {
        // Sample points of the body's surface, in its own frame, with the radius around
        // them; re-placed from the pose each time, since every push moves the body.
        Vec3 local[8];
        int count = 0;
        float rad = 0;
        const ColliderRt& s = b.shape;
        if (s.type == ShapeType::sphere) local[count++] = {}, rad = s.radius;
        else if (s.type == ShapeType::capsule)
            local[count++] = {0, -b.capsule_half, 0}, local[count++] = {0, b.capsule_half, 0}, rad = s.radius;
        else
            for (int k = 0; k < 8; ++k)
                local[count++] = {(k & 1) ? s.half_extents.x : -s.half_extents.x, (k & 2) ? s.half_extents.y : -s.half_extents.y,
                                  (k & 4) ? s.half_extents.z : -s.half_extents.z};
        struct Touch {
            int k;
            Vec3 n;
            float lambda;
        } touched[8];
        int touching = 0;
        for (int k = 0; k < count; ++k) {
            const Vec3 pt = b.position() + rotate(b.q, local[k]);
            if (!may_touch(c, pt, rad)) continue;
            SurfacePoint sp = closest_surface(c, pt);
            const float depth = rad - sp.distance;
            if (!(depth > 0)) continue;
            const Vec3 n = sp.normal;
            const Vec3 arm = pt - n * rad - b.position();
            const float w = inv_mass_at(b, arm, n);
            if (!(w > 0)) continue;
            const float vn_before = dot(n, b.v + cross(b.w, arm));
            const float lambda = depth / w;
            apply_position_impulse(b, n * lambda, arm);
            touched[touching++] = {k, n, lambda};
            if (record) out.push_back({index, -1, n, arm, vn_before, mix_restitution(b.shape.restitution, c.restitution), 0});
        }
        // Coulomb friction on each contact point's tangential motion this substep, once every
        // normal push is in: taken point by point between the pushes, the tilts the pushes
        // gave the other points read as sliding, and a box resting on the ground crept and
        // turned.
        for (int j = 0; j < touching; ++j) {
            const Vec3 n = touched[j].n;
            const Vec3 arm = rotate(b.q, local[touched[j].k]) - n * rad;
            Vec3 d = point_displacement(b, arm);
            Vec3 dt = d - n * dot(n, d);
            float len = length(dt);
            if (len > 0) {
                Vec3 t = dt / len;
                float wt = inv_mass_at(b, arm, t);
                float mu = mix_friction(b.shape.friction, c.friction);
                float lt = std::min(len / wt, mu * touched[j].lambda);
                apply_position_impulse(b, t * -lt, arm);
            }
        }
    }
}

namespace {

std::uint32_t candidates_portable(const P4* x, const float* radius, Vec3 lo, Vec3 hi, std::size_t begin, std::size_t end,
                                  std::uint32_t* out) {
    std::uint32_t n = 0;
    for (std::size_t i = begin; i < end; ++i) {
        const float r = radius[i];
        const P4& p = x[i];
        if (p.x + r < lo.x || p.x - r > hi.x || p.y + r < lo.y || p.y - r > hi.y || p.z + r < lo.z || p.z - r > hi.z) continue;
        out[n++] = std::uint32_t(i);
    }
    return n;
}

#ifdef PBDEFORM_P4_SIMD
// The same tests, 8 records at a time, in double as above (the float radius and bounds
// widened first): the same particles, NaN ones included.
__attribute__((target("avx512f,avx512vl,avx512dq"))) std::uint32_t candidates_avx512(
    const P4* x, const float* radius, Vec3 lo, Vec3 hi, std::size_t begin, std::size_t end, std::uint32_t* out) {
    const __m512d lx = _mm512_set1_pd(lo.x), ly = _mm512_set1_pd(lo.y), lz = _mm512_set1_pd(lo.z);
    const __m512d hx = _mm512_set1_pd(hi.x), hy = _mm512_set1_pd(hi.y), hz = _mm512_set1_pd(hi.z);
    const __m256i lanes = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    std::uint32_t n = 0;
    std::size_t i = begin;
    for (; i + 8 <= end; i += 8) {
        simd::Rows8 p;
        simd::load8_run(x + i, p);
        const __m512d r = _mm512_cvtps_pd(_mm256_loadu_ps(radius + i));
        const __mmask8 out_of_reach =
            _mm512_cmp_pd_mask(_mm512_add_pd(p.x, r), lx, _CMP_LT_OQ) | _mm512_cmp_pd_mask(_mm512_sub_pd(p.x, r), hx, _CMP_GT_OQ) |
            _mm512_cmp_pd_mask(_mm512_add_pd(p.y, r), ly, _CMP_LT_OQ) | _mm512_cmp_pd_mask(_mm512_sub_pd(p.y, r), hy, _CMP_GT_OQ) |
            _mm512_cmp_pd_mask(_mm512_add_pd(p.z, r), lz, _CMP_LT_OQ) | _mm512_cmp_pd_mask(_mm512_sub_pd(p.z, r), hz, _CMP_GT_OQ);
        const __mmask8 keep = __mmask8(~out_of_reach);
        _mm256_mask_compressstoreu_epi32(out + n, keep, _mm256_add_epi32(_mm256_set1_epi32(int(i)), lanes));
        n += std::uint32_t(__builtin_popcount(keep));
    }
    _mm256_zeroupper();  // GCC emits none for target functions (constraints/links.cpp)
    return n + candidates_portable(x, radius, lo, hi, i, end, out + n);
}

// The same with AVX2, 4 records at a time.
__attribute__((target("avx2"))) std::uint32_t candidates_avx2(const P4* x, const float* radius, Vec3 lo, Vec3 hi,
                                                               std::size_t begin, std::size_t end, std::uint32_t* out) {
    const __m256d lx = _mm256_set1_pd(lo.x), ly = _mm256_set1_pd(lo.y), lz = _mm256_set1_pd(lo.z);
    const __m256d hx = _mm256_set1_pd(hi.x), hy = _mm256_set1_pd(hi.y), hz = _mm256_set1_pd(hi.z);
    std::uint32_t n = 0;
    std::size_t i = begin;
    for (; i + 4 <= end; i += 4) {
        simd::Rows4 p;
        simd::load4_run(x + i, p);
        const __m256d r = _mm256_cvtps_pd(_mm_loadu_ps(radius + i));
        const __m256d out_of_reach = _mm256_or_pd(
            _mm256_or_pd(_mm256_or_pd(_mm256_cmp_pd(_mm256_add_pd(p.x, r), lx, _CMP_LT_OQ), _mm256_cmp_pd(_mm256_sub_pd(p.x, r), hx, _CMP_GT_OQ)),
                         _mm256_or_pd(_mm256_cmp_pd(_mm256_add_pd(p.y, r), ly, _CMP_LT_OQ), _mm256_cmp_pd(_mm256_sub_pd(p.y, r), hy, _CMP_GT_OQ))),
            _mm256_or_pd(_mm256_cmp_pd(_mm256_add_pd(p.z, r), lz, _CMP_LT_OQ), _mm256_cmp_pd(_mm256_sub_pd(p.z, r), hz, _CMP_GT_OQ)));
        const int keep = ~_mm256_movemask_pd(out_of_reach);
        for (int j = 0; j < 4; ++j) {  // branch-free
            out[n] = std::uint32_t(i + std::size_t(j));
            n += std::uint32_t((keep >> j) & 1);
        }
    }
    _mm256_zeroupper();
    return n + candidates_portable(x, radius, lo, hi, i, end, out + n);
}
#endif

}  // namespace

std::uint32_t rigid_candidates(const P4* x, const float* radius, const Rigid& b, std::size_t begin, std::size_t end,
                               std::uint32_t* out, simd::Path path) {
    if (!b.active) return 0;
    const Vec3 travel{float(b.px - b.ppx), float(b.py - b.ppy), float(b.pz - b.ppz)};
    const Vec3 lo = vmin(b.shape.bounds_min, b.shape.bounds_min - travel), hi = vmax(b.shape.bounds_max, b.shape.bounds_max - travel);
#ifdef PBDEFORM_P4_SIMD
    const simd::Path use = simd::path_for(path);
    if (use == simd::Path::avx512) return candidates_avx512(x, radius, lo, hi, begin, end, out);
    if (use == simd::Path::avx2) return candidates_avx2(x, radius, lo, hi, begin, end, out);
#endif
    (void)path;
    return candidates_portable(x, radius, lo, hi, begin, end, out);
}

void solve_particles_rigid(P4* x, const P4* x_prev, const Vec3* v, const ParticleMaterial& mat, Rigid& b,
                           std::uint32_t index, std::size_t begin, std::size_t end, float min_radius,
                           ParticleRigidScratch& scratch, std::vector<RigidContact>& out, bool record, bool scan) {
    if (!b.active) return;
    const Vec3 travel{float(b.px - b.ppx), float(b.py - b.ppy), float(b.pz - b.ppz)};
    if (scan) {
        // Both sized for every particle when bodies are added: no allocation here.
        if (scratch.staged.size() < end) scratch.staged.resize(end);
        std::uint32_t* found = scratch.staged.data() + begin;
        scratch.candidates.assign(found, found + rigid_candidates(x, mat.radius, b, begin, end, found));
    }
    if (scratch.slot.size() < end) scratch.slot.resize(end, -1);
    if (scratch.candidates.empty()) return;

    const float step_len = 0.5f * std::max(min_radius, 1e-3f);
    // Clamped in float first: a non-finite or huge travel must not reach the int conversion.
    const float wanted = std::ceil(length(travel) / step_len);
    const int steps = wanted >= 1 && wanted <= 256 ? int(wanted) : (wanted > 256 ? 256 : 1);
    const Vec3 step = travel / float(steps);
    if (steps > 1) {
        b.px -= double(travel.x) - double(step.x), b.py -= double(travel.y) - double(step.y), b.pz -= double(travel.z) - double(step.z);
        refresh_shape(b);
    }
    const std::size_t first_contact = out.size();
    for (int k = 0; k < steps; ++k) {
        if (k > 0) {
            b.px += double(step.x), b.py += double(step.y), b.pz += double(step.z);
            refresh_shape(b);
        }
        for (std::uint32_t i : scratch.candidates) {
            P4& p = x[i];
            const float r = mat.radius[i];
            const Vec3 pos = xyz(p);
            if (!may_touch(b.shape, pos, r)) continue;
            SurfacePoint sp = closest_surface(b.shape, pos);
            const float depth = r - sp.distance;
            if (!(depth > 0)) continue;
            const Vec3 n = sp.normal;  // out of the rigid, toward the particle
            // The impulses act on the line through the particle's centre: a particle has no
            // spin to take the moment of a force at its rim, so an arm to the surface point
            // lost angular momentum to friction (4e-3 of it in a glancing hit).
            const Vec3 arm = pos - b.position();
            const float wp = p.w, wb = inv_mass_at(b, arm, n);
            if (!(wp + wb > 0)) continue;
            const Vec3 vb = b.v + cross(b.w, arm);
            const float vn_before = dot(n, v[i] - vb);
            const float lambda = depth / (wp + wb);
            add_xyz(p, n * (wp * lambda));
            apply_position_impulse(b, n * -lambda, arm);
            scratch.tally.add(mat.body[i], n * lambda, pos);
            const float mu = mix_friction(mat.friction[mat.body[i]], b.shape.friction);
            if (steps == 1 && mu > 0) {
                Vec3 rel = diff(p, x_prev[i]) - point_displacement(b, arm);
                Vec3 rt = rel - n * dot(n, rel);
                float len = length(rt);
                if (len > 0) {
                    Vec3 t = rt / len;
                    float wt = wp + inv_mass_at(b, arm, t);
                    float lt = std::min(len / wt, mu * lambda);
                    add_xyz(p, t * -(wp * lt));
                    apply_position_impulse(b, t * lt, arm);
                    scratch.tally.add(mat.body[i], t * -lt, pos);
                }
            }
            if (record && scratch.slot[i] < 0) {
                scratch.slot[i] = std::int32_t(out.size());
                out.push_back({index, std::int32_t(i), n, arm, vn_before,
                               mix_restitution(mat.restitution[mat.body[i]], b.shape.restitution), r});
            }
        }
    }
    for (std::size_t c = first_contact; c < out.size(); ++c) scratch.slot[std::size_t(out[c].particle)] = -1;
}

void rigid_contact_velocities(std::vector<Rigid>& rigids, Vec3* v, const P4* x, const std::vector<RigidContact>& contacts,
                              float h, float gravity_length) {
    for (const RigidContact& c : contacts) {
        Rigid& b = rigids[c.rigid];
        const float e = std::fabs(c.vn_before) > 2 * gravity_length * h ? c.restitution : 0.0f;
        const float target = std::max(-e * c.vn_before, 0.0f);
        // Against a particle, the arm is re-taken from where both are now, so the
        // impulse's line still passes through the particle's centre.
        const Vec3 arm = c.particle < 0 ? c.arm : diff(x[std::size_t(c.particle)], P4{b.px, b.py, b.pz, 0, 0});
        const float wb = inv_mass_at(b, arm, c.normal);
        const Vec3 vb = b.v + cross(b.w, arm);
        if (c.particle < 0) {
            if (!(wb > 0)) continue;
            const float dvn = target - dot(c.normal, vb);
            apply_velocity_impulse(b, c.normal * (dvn / wb), c.arm);
        } else {
            const auto i = std::size_t(c.particle);
            const float wp = x[i].w;
            if (!(wp + wb > 0)) continue;
            const float dvn = target - dot(c.normal, v[i] - vb);
            const float lambda = dvn / (wp + wb);
            v[i] += c.normal * (lambda * wp);
            apply_velocity_impulse(b, c.normal * -lambda, arm);
        }
    }
}

}  // namespace pbdeform::collision
