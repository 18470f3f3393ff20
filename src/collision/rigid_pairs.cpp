#include "collision/rigid_pairs.h"

#include <algorithm>
#include <cmath>

namespace pbdeform::collision {

namespace {

constexpr int kMaxMarch = 64;

// The displacement this substep of the body-fixed point now at arm r.
Vec3 point_moved(const Rigid& b, Vec3 r) {
    const Vec3 local = rotate(conjugate(b.q), r);
    const Vec3 now{float(b.px - b.ppx), float(b.py - b.ppy), float(b.pz - b.ppz)};
    return now + r - rotate(b.q_prev, local);
}

Vec3 travel_of(const Rigid& b) { return {float(b.px - b.ppx), float(b.py - b.ppy), float(b.pz - b.ppz)}; }

// The radius of the shape's core: what a step may cross without passing through it.
float core_of(const Rigid& b) {
    const ColliderRt& s = b.shape;
    if (s.type == ShapeType::box) return std::min({s.half_extents.x, s.half_extents.y, s.half_extents.z});
    return s.radius;
}

void shift(Rigid& b, Vec3 d) {
    b.px += double(d.x), b.py += double(d.y), b.pz += double(d.z);
    refresh_shape(b);
}

// The point of segment a -> a + ab nearest p.
Vec3 on_segment(Vec3 a, Vec3 ab, Vec3 p) {
    const float l2 = length2(ab);
    const float t = l2 > 0 ? std::clamp(dot(p - a, ab) / l2, 0.0f, 1.0f) : 0.0f;
    return a + ab * t;
}

struct Pair {
    Rigid& a;
    Rigid& b;
    std::uint32_t ia, ib;
    float mu, restitution;
    bool friction, record, once;
    std::vector<RigidPairContact>& out;
    // The normal pushes of one pass, for the friction pass after them (as against the fixed
    // colliders: friction between the pushes reads their tilts as sliding).
    static constexpr int kMaxTouch = 16;
    struct Touch {
        Vec3 local_a, n;
        float lambda;
    } touched[kMaxTouch];
    int touching = 0;

    void friction_pass() {
        for (int j = 0; j < touching; ++j) {
            const Vec3 n = touched[j].n;
            const Vec3 arm_a = rotate(a.q, touched[j].local_a), arm_b = a.position() + arm_a - b.position();
            const Vec3 d = point_moved(a, arm_a) - point_moved(b, arm_b);
            const Vec3 dt = d - n * dot(n, d);
            const float len = length(dt);
            if (!(len > 0)) continue;
            const Vec3 t = dt / len;
            const float wt = inv_mass_at(a, arm_a, t) + inv_mass_at(b, arm_b, t);
            if (!(wt > 0)) continue;
            const float lt = std::min(len / wt, mu * touched[j].lambda);
            apply_position_impulse(a, t * -lt, arm_a);
            apply_position_impulse(b, t * lt, arm_b);
        }
        touching = 0;
    }

    // A contact of depth `depth` along n (from b toward a) at world point p.
    void resolve(Vec3 p, Vec3 n, float depth) {
        const Vec3 arm_a = p - a.position(), arm_b = p - b.position();
        const float wa = inv_mass_at(a, arm_a, n), wb = inv_mass_at(b, arm_b, n);
        if (!(wa + wb > 0)) return;
        const float vn_before = dot(n, (a.v + cross(a.w, arm_a)) - (b.v + cross(b.w, arm_b)));
        const float lambda = depth / (wa + wb);
        apply_position_impulse(a, n * lambda, arm_a);
        apply_position_impulse(b, n * -lambda, arm_b);
        if (friction && mu > 0 && touching < kMaxTouch) touched[touching++] = {rotate(conjugate(a.q), arm_a), n, lambda};
        if (record) {
            out.push_back({ia, ib, n, arm_a, arm_b, vn_before, restitution});
            record = !once;  // a marched pair keeps its first contact only
        }
    }

    // A sphere of radius r at p, part of a (on_a) or of b, against the other body's shape.
    void sphere(Vec3 p, float r, bool on_a) {
        const Rigid& other = on_a ? b : a;
        if (!may_touch(other.shape, p, r)) return;
        const SurfacePoint sp = closest_surface(other.shape, p);
        const float depth = r - sp.distance;
        if (!(depth > 0)) return;
        // Half way between the two surfaces.
        const Vec3 at = p - sp.normal * (r - 0.5f * depth);
        resolve(at, on_a ? sp.normal : -sp.normal, depth);
    }

    // The features of body `self` (a when on_a) as spheres against the other body.
    void features(bool on_a) {
        const Rigid& self = on_a ? a : b;
        const Rigid& other = on_a ? b : a;
        const ColliderRt& s = self.shape;
        switch (s.type) {
            case ShapeType::sphere: sphere(self.position(), s.radius, on_a); break;
            case ShapeType::capsule: {
                // Its ends, and the point of its axis nearest the other's centre; each read
                // from the pose after the corrections before it.
                sphere(on_a ? a.shape.a : b.shape.a, s.radius, on_a);
                sphere((on_a ? a.shape.a : b.shape.a) + (on_a ? a.shape.ab : b.shape.ab), s.radius, on_a);
                const ColliderRt& now = on_a ? a.shape : b.shape;
                sphere(on_segment(now.a, now.ab, other.position()), s.radius, on_a);
                break;
            }
            case ShapeType::box:
                for (int k = 0; k < 8; ++k) {
                    const Rigid& cur = on_a ? a : b;
                    const Vec3 h = cur.shape.half_extents;
                    const Vec3 local{(k & 1) ? h.x : -h.x, (k & 2) ? h.y : -h.y, (k & 4) ? h.z : -h.z};
                    sphere(cur.position() + rotate(cur.q, local), 0, on_a);
                }
                break;
            case ShapeType::plane:
            case ShapeType::mesh: break;
        }
    }

    void capsules() {
        // The axes' nearest points, then each body's ends against the other (parallel axes).
        const ColliderRt &sa = a.shape, &sb = b.shape;
        Vec3 pa = on_segment(sa.a, sa.ab, sb.a + sb.ab * 0.5f);
        const Vec3 pb = on_segment(sb.a, sb.ab, pa);
        pa = on_segment(sa.a, sa.ab, pb);
        const Vec3 pb2 = on_segment(sb.a, sb.ab, pa);
        const Vec3 d = pa - pb2;
        const float dist = length(d);
        const float depth = sa.radius + sb.radius - dist;
        if (depth > 0 && dist > 1e-9f) {
            const Vec3 n = d / dist;
            resolve(pa - n * (sa.radius - 0.5f * depth), n, depth);
        }
        sphere(a.shape.a, a.shape.radius, true);
        sphere(a.shape.a + a.shape.ab, a.shape.radius, true);
        sphere(b.shape.a, b.shape.radius, false);
        sphere(b.shape.a + b.shape.ab, b.shape.radius, false);
    }

    static Vec3 axis(const Rigid& r, int k) { return rotate(r.q, Vec3{k == 0 ? 1.0f : 0.0f, k == 1 ? 1.0f : 0.0f, k == 2 ? 1.0f : 0.0f}); }
    static float extent(const Rigid& r, Vec3 n) {
        const Vec3 h = r.shape.half_extents;
        return h.x * std::fabs(dot(axis(r, 0), n)) + h.y * std::fabs(dot(axis(r, 1), n)) + h.z * std::fabs(dot(axis(r, 2), n));
    }
    static Vec3 corner(const Rigid& r, int k) {
        const Vec3 h = r.shape.half_extents;
        return r.position() + rotate(r.q, Vec3{(k & 1) ? h.x : -h.x, (k & 2) ? h.y : -h.y, (k & 4) ? h.z : -h.z});
    }

    // Two boxes: the separating axis of least overlap (faces, then edge pairs), then the
    // corners of each box inside the other's face along it, or the two nearest edges.
    void boxes() {
        const Vec3 d = a.position() - b.position();
        float best = 1e30f;
        Vec3 n{};
        const auto test = [&](Vec3 l) {
            const float o = extent(a, l) + extent(b, l) - std::fabs(dot(d, l));
            if (o < best) best = o, n = dot(d, l) >= 0 ? l : -l;
            return o;
        };
        for (int k = 0; k < 3; ++k)
            if (test(axis(a, k)) < 0 || test(axis(b, k)) < 0) return;
        const float face_best = best;
        int edge_i = -1, edge_j = -1;
        for (int i = 0; i < 3; ++i)
            for (int j = 0; j < 3; ++j) {
                Vec3 l = cross(axis(a, i), axis(b, j));
                const float len = length(l);
                if (len < 0.1f) continue;  // near-parallel edges: their cross product is noise
                l = l / len;
                const float o = extent(a, l) + extent(b, l) - std::fabs(dot(d, l));
                if (o < 0) return;
                // Edges only when clearly shallower: face contacts give the stable manifold.
                if (o < 0.9f * face_best && o < best) best = o, n = dot(d, l) >= 0 ? l : -l, edge_i = i, edge_j = j;
            }
        if (edge_i >= 0) {
            Vec3 pa = a.position(), pb = b.position();
            for (int k = 0; k < 3; ++k) {
                if (k != edge_i) pa = pa - axis(a, k) * (std::copysign(a.shape.half_extents[k], dot(axis(a, k), n)));
                if (k != edge_j) pb = pb + axis(b, k) * (std::copysign(b.shape.half_extents[k], dot(axis(b, k), n)));
            }
            const Vec3 ea = axis(a, edge_i) * a.shape.half_extents[edge_i], eb = axis(b, edge_j) * b.shape.half_extents[edge_j];
            const Vec3 qa = on_segment(pa - ea, ea * 2.0f, pb);
            const Vec3 qb = on_segment(pb - eb, eb * 2.0f, qa);
            resolve((on_segment(pa - ea, ea * 2.0f, qb) + qb) * 0.5f, n, best);
            return;
        }
        // Corners of `self` within the face of `ref` that n crosses, re-read after each push.
        const auto corners = [&](bool a_corners) {
            const Rigid& self = a_corners ? a : b;
            const Rigid& ref = a_corners ? b : a;
            const Vec3 dir = a_corners ? n : -n;  // from ref toward self
            int k_ref = 0;
            for (int k = 1; k < 3; ++k)
                if (std::fabs(dot(axis(ref, k), dir)) > std::fabs(dot(axis(ref, k_ref), dir))) k_ref = k;
            for (int k = 0; k < 8; ++k) {
                const Vec3 p = corner(self, k);
                const float depth = extent(ref, dir) - dot(p - ref.position(), dir);
                if (!(depth > 0)) continue;
                const Vec3 local = rotate(conjugate(ref.q), p - ref.position());
                bool inside = true;
                for (int j = 0; j < 3; ++j)
                    if (j != k_ref && std::fabs(local[j]) > ref.shape.half_extents[j] * 1.001f + 1e-5f) inside = false;
                if (inside) resolve(p + dir * (0.5f * depth), n, depth);
            }
        };
        corners(true);
        corners(false);
    }

    void solve() {
        const ShapeType ta = a.shape.type, tb = b.shape.type;
        if (ta == ShapeType::sphere) return sphere(a.position(), a.shape.radius, true);
        if (tb == ShapeType::sphere) return sphere(b.position(), b.shape.radius, false);
        if (ta == ShapeType::capsule && tb == ShapeType::capsule) return capsules();
        if (ta == ShapeType::box && tb == ShapeType::box) return boxes();
        features(true);
        features(false);
    }
};

bool overlap(const Rigid& a, Vec3 ta, const Rigid& b, Vec3 tb) {
    const Vec3 alo = vmin(a.shape.bounds_min, a.shape.bounds_min - ta), ahi = vmax(a.shape.bounds_max, a.shape.bounds_max - ta);
    const Vec3 blo = vmin(b.shape.bounds_min, b.shape.bounds_min - tb), bhi = vmax(b.shape.bounds_max, b.shape.bounds_max - tb);
    return alo.x <= bhi.x && blo.x <= ahi.x && alo.y <= bhi.y && blo.y <= ahi.y && alo.z <= bhi.z && blo.z <= ahi.z;
}

bool moving(const Rigid& b) {
    return b.active && (b.shape.type == ShapeType::sphere || b.shape.type == ShapeType::box || b.shape.type == ShapeType::capsule);
}

}  // namespace

bool rigid_pairs_possible(const std::vector<Rigid>& rigids) {
    if (rigids.size() < 2) return false;
    for (const Rigid& b : rigids)
        if (b.motion == Motion::dynamic) return true;
    return false;
}

void solve_rigid_pairs(std::vector<Rigid>& rigids, std::vector<RigidPairContact>& out, bool record) {
    if (record) out.clear();
    for (std::uint32_t i = 0; i < rigids.size(); ++i) {
        Rigid& a = rigids[i];
        if (!moving(a)) continue;
        for (std::uint32_t j = i + 1; j < rigids.size(); ++j) {
            Rigid& b = rigids[j];
            if (!moving(b) || !(a.inv_mass > 0 || b.inv_mass > 0)) continue;
            const Vec3 ta = travel_of(a), tb = travel_of(b);
            if (!overlap(a, ta, b, tb)) continue;
            Pair pair{a, b, i, j, mix_friction(a.shape.friction, b.shape.friction), mix_restitution(a.shape.restitution, b.shape.restitution),
                      false, false, false, out, {}, 0};
            // Marched when the pair closes more than half the smaller core in the substep.
            const float step_len = 0.5f * std::max(std::min(core_of(a), core_of(b)), 1e-4f);
            const float wanted = std::ceil(length(ta - tb) / step_len);
            const int steps = wanted >= 1 && wanted <= float(kMaxMarch) ? int(wanted) : (wanted > float(kMaxMarch) ? kMaxMarch : 1);
            if (steps > 1) {
                shift(a, ta * (1.0f / float(steps) - 1)), shift(b, tb * (1.0f / float(steps) - 1));
            }
            pair.record = record, pair.once = steps > 1;
            for (int k = 0; k < steps; ++k) {
                if (k > 0) shift(a, ta * (1.0f / float(steps))), shift(b, tb * (1.0f / float(steps)));
                pair.friction = k + 1 == steps;
                pair.solve();
                pair.friction_pass();
            }
        }
    }
}

void rigid_pair_velocities(std::vector<Rigid>& rigids, std::vector<RigidPairContact>& contacts, float h,
                           float gravity_length) {
    for (const RigidPairContact& c : contacts) {
        Rigid &a = rigids[c.a], &b = rigids[c.b];
        const float wa = inv_mass_at(a, c.arm_a, c.normal), wb = inv_mass_at(b, c.arm_b, c.normal);
        if (!(wa + wb > 0)) continue;
        // Slow contacts (resting under gravity) do not bounce, as against the fixed colliders.
        const float e = std::fabs(c.vn_before) > 2 * gravity_length * h ? c.restitution : 0.0f;
        const float target = std::max(-e * c.vn_before, 0.0f);
        const float vn = dot(c.normal, (a.v + cross(a.w, c.arm_a)) - (b.v + cross(b.w, c.arm_b)));
        const float dvn = target - vn;
        if (!(dvn > 0)) continue;  // already parting at least as fast
        const float p = dvn / (wa + wb);
        apply_velocity_impulse(a, c.normal * p, c.arm_a);
        apply_velocity_impulse(b, c.normal * -p, c.arm_b);
    }
    contacts.clear();
}

}  // namespace pbdeform::collision
