#include "collision/surface_contacts.h"

#include <algorithm>
#include <cmath>

namespace pbdeform::collision {

namespace {

// More rings cost more per contact than they add: the patch's mass grows with the rings'
// area while one sweep keeps only the inner rings together.
constexpr int kMaxRings = 2;
// Patch entries one solve may hold; past it a contact falls back to its triangle alone.
constexpr std::size_t kArena = std::size_t(1) << 16;

struct Bary {
    Vec3 q;
    float u, v, w;  // weights of a, b, c
};

// Closest point on triangle abc to p, with its barycentric weights (Ericson 5.1.5).
Bary closest_on_triangle(Vec3 p, Vec3 a, Vec3 b, Vec3 c) {
    const Vec3 ab = b - a, ac = c - a, ap = p - a;
    const float d1 = dot(ab, ap), d2 = dot(ac, ap);
    if (d1 <= 0 && d2 <= 0) return {a, 1, 0, 0};
    const Vec3 bp = p - b;
    const float d3 = dot(ab, bp), d4 = dot(ac, bp);
    if (d3 >= 0 && d4 <= d3) return {b, 0, 1, 0};
    const float vc = d1 * d4 - d3 * d2;
    if (vc <= 0 && d1 >= 0 && d3 <= 0) {
        const float t = d1 / (d1 - d3);
        return {a + ab * t, 1 - t, t, 0};
    }
    const Vec3 cp = p - c;
    const float d5 = dot(ab, cp), d6 = dot(ac, cp);
    if (d6 >= 0 && d5 <= d6) return {c, 0, 0, 1};
    const float vb = d5 * d2 - d1 * d6;
    if (vb <= 0 && d2 >= 0 && d6 <= 0) {
        const float t = d2 / (d2 - d6);
        return {a + ac * t, 1 - t, 0, t};
    }
    const float va = d3 * d6 - d5 * d4;
    if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
        const float t = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return {b + (c - b) * t, 0, 1 - t, t};
    }
    const float denom = 1 / (va + vb + vc);
    const float v = vb * denom, w = vc * denom;
    return {a + ab * v + ac * w, 1 - v - w, v, w};
}

// The parameter on segment p0 + t d (t in [0, 1]) closest to segment q0 + s e.
float segment_parameter(Vec3 p0, Vec3 d, Vec3 q0, Vec3 e) {
    const Vec3 r = p0 - q0;
    const float a = dot(d, d), b = dot(d, e), c = dot(e, e), f = dot(d, r), g = dot(e, r);
    const float den = a * c - b * b;
    float t = den > 1e-12f * a * c ? std::clamp((b * g - f * c) / den, 0.0f, 1.0f) : 0.0f;
    const float s = c > 0 ? std::clamp((b * t + g) / c, 0.0f, 1.0f) : 0.0f;
    return a > 0 ? std::clamp((b * s - f) / a, 0.0f, 1.0f) : 0.0f;
}

Vec3 point_moved(const Rigid& b, Vec3 r) {
    // Where the body-fixed point now at arm r was at the substep's start, as a displacement.
    const Vec3 local = rotate(conjugate(b.q), r);
    const Vec3 now{float(b.px - b.ppx), float(b.py - b.ppy), float(b.pz - b.ppz)};
    return now + r - rotate(b.q_prev, local);
}

struct Solver {
    const SoftContext& ctx;
    Rigid& b;
    SoftSurface& s;
    bool friction, spread;

    P4 centre() const { return {b.px, b.py, b.pz, 0, 0}; }

    // The patch of face f at `rings` rings: header index into the arena, or UINT32_MAX when
    // it does not fit (the contact then takes the triangle alone).
    std::uint32_t patch(std::uint32_t f, int rings) {
        if (s.patch_at[f] != UINT32_MAX - 1) return s.patch_at[f];
        const std::size_t at = s.patch_particle.size();
        s.patch_at[f] = UINT32_MAX;
        if (at + 4 > kArena) return UINT32_MAX;
        if (++s.bfs_stamp == 0) {
            std::fill(s.particle_stamp.begin(), s.particle_stamp.end(), 0u);
            s.bfs_stamp = 1;
        }
        const std::uint32_t mark = s.bfs_stamp;
        s.patch_particle.push_back(0), s.patch_phi.push_back(0);  // header: count, mass sum
        std::size_t ring_begin = at + 1;
        for (std::uint32_t p : {s.a[f], s.b[f], s.c[f]}) {
            s.particle_stamp[p] = mark;
            s.patch_particle.push_back(p), s.patch_phi.push_back(1.0f);
        }
        for (int k = 1; k <= rings; ++k) {
            const std::size_t ring_end = s.patch_particle.size();
            const float phi = float(rings + 1 - k) / float(rings + 1);
            for (std::size_t e = ring_begin; e < ring_end; ++e) {
                const std::uint32_t p = s.patch_particle[e];
                for (std::uint32_t j = ctx.adj_begin[p]; j < ctx.adj_begin[p + 1]; ++j) {
                    const std::uint32_t q = ctx.adj[j];
                    if (s.particle_stamp[q] == mark) continue;
                    if (s.patch_particle.size() >= kArena) {
                        s.patch_particle.resize(at), s.patch_phi.resize(at);
                        return UINT32_MAX;
                    }
                    s.particle_stamp[q] = mark;
                    s.patch_particle.push_back(q), s.patch_phi.push_back(phi);
                }
            }
            ring_begin = ring_end;
        }
        double m = 0;
        for (std::size_t e = at + 1; e < s.patch_particle.size(); ++e)
            if (ctx.x[s.patch_particle[e]].w > 0) m += double(ctx.mass[s.patch_particle[e]]) * double(s.patch_phi[e]);
        s.patch_particle[at] = std::uint32_t(s.patch_particle.size() - at - 1);
        s.patch_phi[at] = float(m);
        s.patch_at[f] = std::uint32_t(at);
        return s.patch_at[f];
    }

    // A contact of depth `depth` along n (out of the face, into the rigid) at q (barycentric
    // u, v, w on face f), positions relative to the rigid's centre.
    void resolve(std::uint32_t f, const Bary& q, Vec3 n, float depth) {
        const std::uint32_t ia = s.a[f], ib = s.b[f], ic = s.c[f];
        P4* x = ctx.x;
        const int rings = spread ? patch_rings(s.body_wave[s.body[f]], ctx.h) : 0;
        const std::uint32_t at = rings > 0 ? patch(f, rings) : UINT32_MAX;
        float w_eff;
        // The body takes the impulse at the contact point. Through the patch's centre instead
        // (which keeps angular momentum exact), a ball resting on the surface was turned about
        // a point beside its contact and spun up.
        const Vec3 arm = q.q;
        float inv_m = 0;
        if (at == UINT32_MAX) {
            w_eff = q.u * q.u * x[ia].w + q.v * q.v * x[ib].w + q.w * q.w * x[ic].w;
        } else {
            const float m = s.patch_phi[at];
            inv_m = m > 0 ? 1 / m : 0;
            w_eff = inv_m;
        }
        const float wb = inv_mass_at(b, arm, n);
        if (!(w_eff + wb > 0)) return;
        const float lambda = depth / (w_eff + wb);
        const auto push = [&](Vec3 dir, float amount) {
            if (at == UINT32_MAX) {
                add_xyz(x[ia], dir * (x[ia].w * q.u * amount));
                add_xyz(x[ib], dir * (x[ib].w * q.v * amount));
                add_xyz(x[ic], dir * (x[ic].w * q.w * amount));
                return;
            }
            const std::uint32_t count = s.patch_particle[at];
            const float scale = amount * inv_m;
            for (std::uint32_t e = at + 1; e <= at + count; ++e) {
                const std::uint32_t p = s.patch_particle[e];
                if (x[p].w > 0) add_xyz(x[p], dir * (s.patch_phi[e] * scale));
            }
        };
        if (ctx.tally) {
            const P4* xp = ctx.x_prev;
            const Vec3 moved = diff(x[ia], xp[ia]) * q.u + diff(x[ib], xp[ib]) * q.v + diff(x[ic], xp[ic]) * q.w;
            ctx.tally->closing(s.body[f], dot(moved - point_moved(b, arm), n) / ctx.h);
        }
        push(n, -lambda);  // n points out of the face, toward the rigid
        apply_position_impulse(b, n * lambda, arm);
        if (ctx.tally) ctx.tally->add(s.body[f], n * -lambda, b.position() + arm);
        const ParticleMaterial& mat = ctx.mat;
        const float mu = mix_friction(mat.friction[mat.body[ia]], b.shape.friction);
        if (!friction || !(mu > 0)) return;
        const P4* xp = ctx.x_prev;
        const Vec3 moved = diff(x[ia], xp[ia]) * q.u + diff(x[ib], xp[ib]) * q.v + diff(x[ic], xp[ic]) * q.w;
        const Vec3 rel = moved - point_moved(b, arm);
        const Vec3 rt = rel - n * dot(n, rel);
        const float len = length(rt);
        if (!(len > 0)) return;
        const Vec3 t = rt / len;
        const float wt = w_eff + inv_mass_at(b, arm, t);
        if (!(wt > 0)) return;
        const float lt = std::min(len / wt, mu * lambda);
        push(t, -lt);
        apply_position_impulse(b, t * lt, arm);
        if (ctx.tally) ctx.tally->add(s.body[f], t * -lt, b.position() + arm);
    }

    // Point feature p (relative to the centre) of radius rad against face f: its deepest
    // contact, with the face's normal nf (toward the outside the rigid is on). crossed: the
    // face swept over the rigid's centre during this substep; a feature behind the face then
    // takes a contact back out along nf, to the side it was on.
    void point(std::uint32_t f, Vec3 p, float rad, Vec3 A, Vec3 B, Vec3 C, Vec3 nf, float r, bool crossed) {
        const float sd = dot(p - A, nf);
        if (crossed) {
            if (sd < 0) resolve(f, closest_on_triangle(p, A, B, C), nf, rad + r - sd);
            return;
        }
        if (sd < -r) return;  // behind the face: the other side of a thin part
        const Bary q = closest_on_triangle(p, A, B, C);
        Vec3 n = nf;
        const float dist = signed_distance(p, q, sd, n);
        const float depth = rad + r - dist;
        if (!(depth > 0)) return;
        resolve(f, q, n, depth);
    }

    // Barycentric weights of the centre's projection onto the plane of triangle abc (positions
    // relative to the centre).
    static Vec3 plane_weights(Vec3 a, Vec3 b, Vec3 c) {
        const Vec3 e0 = b - a, e1 = c - a, e2 = -a;
        const float d00 = dot(e0, e0), d01 = dot(e0, e1), d11 = dot(e1, e1), d20 = dot(e2, e0), d21 = dot(e2, e1);
        const float den = d00 * d11 - d01 * d01;
        if (!(den > 0)) return {-1e31f, 0, 0};
        const float v = (d11 * d20 - d01 * d21) / den, w = (d00 * d21 - d01 * d20) / den;
        return {1 - v - w, v, w};
    }

    // From the face to p: negative only behind the face's interior (then along nf, else n
    // is from the nearest point to p).
    static float signed_distance(Vec3 p, const Bary& q, float sd, Vec3& n) {
        if (sd < 0 && q.u > 0 && q.v > 0 && q.w > 0) return sd;
        const Vec3 d = p - q.q;
        const float dist = length(d);
        if (dist > 1e-7f) n = d / dist;
        return dist;
    }

    // A sheet's particles whose centres a link sweep pulled into the ball this substep, faster
    // than their radius: out the way they came in (where their paths relative to the ball
    // entered it), before the faces, which would read them as crossed.
    void entered_vertices() {
        const P4 c_start{b.ppx, b.ppy, b.ppz, 0, 0}, c_now = centre();
        for (std::uint32_t f : s.faces) {
            if (!s.two_sided[f]) continue;
            for (std::uint32_t i : {s.a[f], s.b[f], s.c[f]}) {
                P4& p = ctx.x[i];
                if (!(p.w > 0)) continue;
                const Vec3 s1 = diff(p, c_now);
                if (!(length2(s1) < b.shape.radius * b.shape.radius)) continue;
                const float reach = b.shape.radius + ctx.mat.radius[i];
                const Vec3 s0 = diff(ctx.x_prev[i], c_start), d = s1 - s0;
                const float qa = dot(d, d), qb = dot(s0, d), qc = dot(s0, s0) - reach * reach;
                const float disc = qb * qb - qa * qc;
                if (!(qc > 0 && qa > 0 && disc >= 0)) continue;
                const float t = std::clamp((-qb - std::sqrt(disc)) / qa, 0.0f, 1.0f);
                const Vec3 e = s0 + d * t;
                const float el = length(e);
                if (!(el > 1e-9f)) continue;
                const Vec3 n = e / el;
                const float depth = reach - dot(s1, n);
                const float wb = inv_mass_at(b, n * b.shape.radius, n);
                if (!(depth > 0) || !(p.w + wb > 0)) continue;
                const float lambda = depth / (p.w + wb);
                add_xyz(p, n * (p.w * lambda));
                apply_position_impulse(b, n * -lambda, n * b.shape.radius);
                if (ctx.tally) ctx.tally->add(s.body[f], n * lambda, b.position() + s1);
            }
        }
    }

    void face(std::uint32_t f) {
        const P4 c0 = centre();
        P4* x = ctx.x;
        const std::uint32_t ia = s.a[f], ib = s.b[f], ic = s.c[f];
        const Vec3 A = diff(x[ia], c0), B = diff(x[ib], c0), C = diff(x[ic], c0);
        const float r = ctx.mat.radius[ia];
        const ColliderRt& sh = b.shape;
        // A cheap reach test first: the face's bounding sphere against the shape's.
        const Vec3 mid = (A + B + C) * (1.0f / 3);
        const float tri = std::sqrt(std::max({length2(A - mid), length2(B - mid), length2(C - mid)}));
        const float reach = sh.type == ShapeType::sphere    ? sh.radius
                            : sh.type == ShapeType::capsule ? sh.radius + b.capsule_half
                                                            : length(sh.half_extents);
        if (length2(mid) > (reach + r + tri) * (reach + r + tri)) return;
        if (sh.type == ShapeType::box) {
            // Near the box at all, and for a fixed box near one of its edges: a fixed box's flat
            // side cannot pass between particles (their own contacts hold it), its edges can.
            const Vec3 local = rotate(conjugate(sh.rotation), mid);
            const float near = r + tri;
            int edges = 0;
            for (int k = 0; k < 3; ++k) {
                if (std::fabs(local[k]) > sh.half_extents[k] + near) return;
                edges += std::fabs(local[k]) > sh.half_extents[k] - near;
            }
            if (!spread && edges < 2) return;
        }
        Vec3 nf = cross(B - A, C - A);
        const float nl = length(nf);
        if (!(nl > 1e-12f)) return;
        nf = nf / nl;
        // A sheet faces the side the rigid's centre was on at the substep's start.
        Vec3 A0, B0, C0, n0;
        if (s.two_sided[f]) {
            const P4 c_start{b.ppx, b.ppy, b.ppz, 0, 0};
            const P4* xp = ctx.x_prev;
            A0 = diff(xp[ia], c_start), B0 = diff(xp[ib], c_start), C0 = diff(xp[ic], c_start);
            n0 = cross(B0 - A0, C0 - A0);
            if (dot(A0, n0) > 0) nf = -nf;
        }
        // The centre behind the face: on a closed surface, the far side of a thin part. A
        // sheet's face crossed it in this substep (recoiling faster than the rigid's radius a
        // substep) when the centre's path in the face's frame met its plane within the rigid's
        // radius of it (along a crease both faces' crossings fall just beside them): pushed back.
        bool crossed = false;
        if (dot(A, nf) > 0) {
            if (!s.two_sided[f]) return;
            const float l0 = length(n0);
            if (!(l0 > 1e-12f)) return;
            const float h0 = std::fabs(dot(A0, n0)) / l0, h1 = -dot(A, nf);  // above the face: then, now (< 0)
            const Vec3 w0 = plane_weights(A0, B0, C0), w1 = plane_weights(A, B, C);
            if (!(w0.x > -1e30f) || !(w1.x > -1e30f)) return;
            const float t = h0 / (h0 - h1);
            const Vec3 at = w0 + (w1 - w0) * t;
            const Vec3 X = A * at.x + B * at.y + C * at.z;  // where it crossed, on the face's plane now
            const float near = (sh.type == ShapeType::box ? 0.0f : sh.radius) + r;
            if (!(length2(closest_on_triangle(X, A, B, C).q - X) < near * near)) return;  // passed beside it
            crossed = true;
        }
        switch (sh.type) {
            case ShapeType::sphere: point(f, {}, sh.radius, A, B, C, nf, r, crossed); break;
            case ShapeType::capsule: {
                const Vec3 p0 = sh.a - b.position(), d = sh.ab;
                // The segment's point nearest the face is at an end, nearest an edge, or
                // where the segment meets the face's plane.
                float best_t = 0, best = 1e30f;
                const auto consider = [&](float t) {
                    const Vec3 p = p0 + d * t;
                    const Bary q = closest_on_triangle(p, A, B, C);
                    Vec3 n = nf;
                    const float dist = signed_distance(p, q, dot(p - A, nf), n);
                    if (dist < best) best = dist, best_t = t;
                };
                consider(0), consider(1);
                consider(segment_parameter(p0, d, A, B - A));
                consider(segment_parameter(p0, d, B, C - B));
                consider(segment_parameter(p0, d, C, A - C));
                const float dn = dot(d, nf);
                if (std::fabs(dn) > 1e-9f) consider(std::clamp(dot(A - p0, nf) / dn, 0.0f, 1.0f));
                point(f, p0 + d * best_t, sh.radius, A, B, C, nf, r, crossed);
                break;
            }
            case ShapeType::box: {
                const Vec3 h = sh.half_extents;
                for (int k = 0; k < 8; ++k) {
                    const Vec3 local{(k & 1) ? h.x : -h.x, (k & 2) ? h.y : -h.y, (k & 4) ? h.z : -h.z};
                    // Re-read: every contact moves the body and the face.
                    const P4 cn = centre();
                    const Vec3 a2 = diff(x[ia], cn), b2 = diff(x[ib], cn), c2 = diff(x[ic], cn);
                    point(f, rotate(b.q, local), 0, a2, b2, c2, nf, r, crossed);
                }
                break;
            }
            case ShapeType::plane:
            case ShapeType::mesh: break;
        }
    }
};

}  // namespace

int patch_rings(float wave, float h) {
    if (!(wave > 0)) return kMaxRings;
    // A ring for each link a wave crosses in one substep beyond the first: near the regime
    // where one sweep converges (docs/design.md), the triangle alone.
    const float rings = h / wave - 1;
    return rings >= float(kMaxRings) ? kMaxRings : rings >= 1 ? int(rings) : 0;
}

void build_surface(SoftSurface& s, std::span<const SurfaceBody> bodies, std::size_t particles) {
    s = SoftSurface{};
    s.vert_begin.assign(1, 0);
    s.body_vert.assign(1, 0);
    for (std::size_t bi = 0; bi < bodies.size(); ++bi) {
        const std::size_t end = bi + 1 < bodies.size() ? bodies[bi + 1].first : particles;
        append_surface(s, bodies[bi], end);
    }
}

void append_surface(SoftSurface& s, const SurfaceBody& sb, std::size_t particles) {
    if (s.vert_begin.empty()) s.vert_begin.assign(1, 0), s.body_vert.assign(1, 0);
    const auto bi = std::uint32_t(s.body_wave.size());
    s.body_wave.push_back(std::sqrt(std::max(sb.compliance, 0.0f) * sb.mean_mass));
    std::vector<std::uint64_t> edges;
    edges.reserve(3 * sb.faces.size());
    float longest = 0;
    for (const Face& f : sb.faces)
        for (int k = 0; k < 3; ++k) {
            const std::uint32_t p = f[std::size_t(k)], q = f[std::size_t((k + 1) % 3)];
            edges.push_back(std::uint64_t(std::min(p, q)) << 32 | std::max(p, q));
            longest = std::max(longest, length(sb.rest[p] - sb.rest[q]));
        }
    s.reach = std::max(s.reach, longest);
    s.body_holes.push_back(0.5f * longest - sb.radius > 0.5f * sb.radius ? 1 : 0);
    s.any_holes = s.any_holes || s.body_holes.back();
    std::sort(edges.begin(), edges.end());
    bool open = false;
    for (std::size_t i = 0; i < edges.size();) {
        std::size_t j = i;
        while (j < edges.size() && edges[j] == edges[i]) ++j;
        open = open || (j - i) % 2 == 1;
        i = j;
    }
    const std::size_t f0 = s.a.size();
    for (const Face& f : sb.faces) {
        s.a.push_back(sb.first + f[0]), s.b.push_back(sb.first + f[1]), s.c.push_back(sb.first + f[2]);
        s.body.push_back(bi);
        s.two_sided.push_back(open ? 1 : 0);
    }
    const std::size_t nf = s.a.size();
    s.body_lo.push_back({}), s.body_hi.push_back({});
    // The particles from the last body's end to `particles` are this body's (bodies own
    // contiguous ranges in order): its rows of the particle -> faces map come last.
    const std::size_t p0 = s.vert_begin.size() - 1;
    s.vert_begin.resize(particles + 1, 0);
    for (std::size_t f = f0; f < nf; ++f)
        for (std::uint32_t p : {s.a[f], s.b[f], s.c[f]}) ++s.vert_begin[p + 1];
    for (std::size_t i = p0; i < particles; ++i) {
        if (s.vert_begin[i + 1] > 0) s.vertices.push_back(std::uint32_t(i));
        s.vert_begin[i + 1] += s.vert_begin[i];
    }
    s.body_vert.push_back(std::uint32_t(s.vertices.size()));
    s.vert_face.resize(s.vert_begin.back(), 0);
    std::vector<std::uint32_t> fill(s.vert_begin.begin() + std::ptrdiff_t(p0), s.vert_begin.end() - 1);
    for (std::size_t f = f0; f < nf; ++f)
        for (std::uint32_t p : {s.a[f], s.b[f], s.c[f]}) s.vert_face[fill[p - p0]++] = std::uint32_t(f);
    s.face_stamp.resize(nf, 0);
    s.patch_at.resize(nf, UINT32_MAX);
    if (nf > 0) s.particle_stamp.resize(particles, 0);
    s.faces.reserve(nf);
    if (nf > 0) s.patch_particle.reserve(kArena), s.patch_phi.reserve(kArena);
}

void drop_surface(SoftSurface& s, std::uint32_t body, std::uint32_t first, std::uint32_t count) {
    if (body + 1 >= s.body_vert.size()) return;
    const std::uint32_t end = first + count;
    // The body's faces are one run (bodies append theirs in order).
    const std::size_t nf = s.a.size();
    std::size_t f0 = 0;
    while (f0 < nf && s.body[f0] < body) ++f0;
    std::size_t f1 = f0;
    while (f1 < nf && s.body[f1] == body) ++f1;
    const auto faces_out = [&](auto& v) { v.erase(v.begin() + std::ptrdiff_t(f0), v.begin() + std::ptrdiff_t(f1)); };
    faces_out(s.a), faces_out(s.b), faces_out(s.c), faces_out(s.body), faces_out(s.two_sided);
    faces_out(s.face_stamp), faces_out(s.patch_at);
    for (std::size_t f = f0; f < s.a.size(); ++f) s.a[f] -= count, s.b[f] -= count, s.c[f] -= count;
    // Its surface particles, and their rows of the particle -> faces map.
    const std::uint32_t v0 = s.body_vert[body], v1 = s.body_vert[body + 1];
    s.vertices.erase(s.vertices.begin() + v0, s.vertices.begin() + v1);
    for (std::size_t k = v0; k < s.vertices.size(); ++k) s.vertices[k] -= count;
    for (std::size_t b = body + 1; b < s.body_vert.size(); ++b) s.body_vert[b] -= v1 - v0;
    const std::uint32_t e0 = s.vert_begin[first], e1 = s.vert_begin[end];
    s.vert_face.erase(s.vert_face.begin() + e0, s.vert_face.begin() + e1);
    const auto faces_gone = std::uint32_t(f1 - f0);
    for (std::size_t k = e0; k < s.vert_face.size(); ++k) s.vert_face[k] -= faces_gone;
    for (std::size_t i = end; i < s.vert_begin.size(); ++i) s.vert_begin[i] -= e1 - e0;
    s.vert_begin.erase(s.vert_begin.begin() + first + 1, s.vert_begin.begin() + end + 1);
    if (s.particle_stamp.size() >= end) s.particle_stamp.erase(s.particle_stamp.begin() + first, s.particle_stamp.begin() + end);
    if (s.a.empty()) s.particle_stamp.clear();
    s.body_wave[body] = 0, s.body_holes[body] = 0, s.body_lo[body] = s.body_hi[body] = {};
    s.any_holes = std::find(s.body_holes.begin(), s.body_holes.end(), std::uint8_t(1)) != s.body_holes.end();
}

void measure_bodies(const SoftContext& ctx, SoftSurface& s) {
    for (std::size_t bi = 0; bi + 1 < s.body_vert.size(); ++bi) {
        if (!s.body_holes[bi]) continue;
        Vec3 lo{1e30f, 1e30f, 1e30f}, hi{-1e30f, -1e30f, -1e30f};
        for (std::uint32_t k = s.body_vert[bi]; k < s.body_vert[bi + 1]; ++k) {
            const std::uint32_t i = s.vertices[k];
            const Vec3 p = xyz(ctx.x[i]);
            const float r = ctx.mat.radius[i];
            lo = vmin(lo, p - Vec3{r, r, r}), hi = vmax(hi, p + Vec3{r, r, r});
        }
        s.body_lo[bi] = lo, s.body_hi[bi] = hi;
    }
}

void solve_rigid_surface(const SoftContext& ctx, Rigid& b, SoftSurface& s, float min_radius, bool bodies_measured) {
    if (!b.active || s.empty()) return;
    if (++s.stamp == 0) {
        std::fill(s.face_stamp.begin(), s.face_stamp.end(), 0u);
        s.stamp = 1;
    }
    const Vec3 travel{float(b.px - b.ppx), float(b.py - b.ppy), float(b.pz - b.ppz)};
    const Vec3 grow{s.reach, s.reach, s.reach};
    const Vec3 lo = vmin(b.shape.bounds_min, b.shape.bounds_min - travel) - grow;
    const Vec3 hi = vmax(b.shape.bounds_max, b.shape.bounds_max - travel) + grow;
    s.faces.clear();
    for (std::size_t bi = 0; bi + 1 < s.body_vert.size(); ++bi) {
        if (bodies_measured) {
            if (!s.body_holes[bi]) continue;
            const Vec3 blo = s.body_lo[bi], bhi = s.body_hi[bi];
            if (bhi.x < lo.x || blo.x > hi.x || bhi.y < lo.y || blo.y > hi.y || bhi.z < lo.z || blo.z > hi.z) continue;
        }
        for (std::uint32_t v = s.body_vert[bi]; v < s.body_vert[bi + 1]; ++v) {
            const std::uint32_t i = s.vertices[v];
            const P4& p = ctx.x[i];
            const float r = ctx.mat.radius[i];
            if (p.x + r < lo.x || p.x - r > hi.x || p.y + r < lo.y || p.y - r > hi.y || p.z + r < lo.z || p.z - r > hi.z) continue;
            for (std::uint32_t k = s.vert_begin[i]; k < s.vert_begin[i + 1]; ++k) {
                const std::uint32_t f = s.vert_face[k];
                if (s.face_stamp[f] == s.stamp) continue;
                s.face_stamp[f] = s.stamp;
                s.patch_at[f] = UINT32_MAX - 1;  // not built yet
                s.faces.push_back(f);
            }
        }
    }
    if (s.faces.empty()) return;
    s.patch_particle.clear(), s.patch_phi.clear();

    const float step_len = 0.5f * std::max(min_radius, 1e-3f);
    const float wanted = std::ceil(length(travel) / step_len);
    const int steps = wanted >= 1 && wanted <= 256 ? int(wanted) : (wanted > 256 ? 256 : 1);
    const Vec3 step = travel / float(steps);
    if (steps > 1) {
        b.px -= double(travel.x) - double(step.x), b.py -= double(travel.y) - double(step.y), b.pz -= double(travel.z) - double(step.z);
        refresh_shape(b);
    }
    Solver solver{ctx, b, s, steps == 1, b.motion != Motion::fixed};
    if (b.shape.type == ShapeType::sphere) solver.entered_vertices();
    for (int k = 0; k < steps; ++k) {
        if (k > 0) {
            b.px += double(step.x), b.py += double(step.y), b.pz += double(step.z);
            refresh_shape(b);
        }
        // Every other substep backwards: in one fixed order the first faces of a dent win, and
        // a ball resting in it was pushed along until it rolled off.
        if (ctx.reverse) for (std::size_t j = s.faces.size(); j-- > 0;) solver.face(s.faces[j]);
        else for (std::uint32_t f : s.faces) solver.face(f);
    }
}

}  // namespace pbdeform::collision
