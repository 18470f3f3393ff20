#include "models.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <unordered_map>
#include <utility>

namespace pbdeform::models {

namespace {

constexpr double pi = 3.14159265358979323846;

// (r, h): distance from the axis and height along it, in double so that the sizes of the
// parts do not lose digits before the one conversion to float.
using Profile = std::vector<std::array<double, 2>>;

void require(bool ok, const char* what) {
    if (!ok) throw std::invalid_argument(what);
}

bool positive(float v) { return v > 0 && std::isfinite(v); }

// Rings joined in order into one closed surface. The first and last rings are single
// points (poles), every ring between has the same number of points. The triangles face
// outward when the rings advance along some direction w and each ring's points turn
// counter-clockwise about w, that is p = c + r (cos t u + sin t v) with u x v = w.
Mesh sweep(const std::vector<std::vector<Vec3>>& rings) {
    Mesh m;
    for (const auto& ring : rings) m.positions.insert(m.positions.end(), ring.begin(), ring.end());
    const uint32_t n = static_cast<uint32_t>(rings[1].size());
    const uint32_t last = static_cast<uint32_t>(m.positions.size() - 1);
    auto at = [n](std::size_t ring, uint32_t j) { return static_cast<uint32_t>(1 + (ring - 1) * n + j % n); };
    for (uint32_t j = 0; j < n; ++j) m.indices.insert(m.indices.end(), {0u, at(1, j + 1), at(1, j)});
    for (std::size_t i = 1; i + 2 < rings.size(); ++i)
        for (uint32_t j = 0; j < n; ++j) {
            const uint32_t a = at(i, j), b = at(i, j + 1), c = at(i + 1, j + 1), d = at(i + 1, j);
            m.indices.insert(m.indices.end(), {a, b, c, a, c, d});
        }
    const std::size_t k = rings.size() - 2;
    for (uint32_t j = 0; j < n; ++j) m.indices.insert(m.indices.end(), {at(k, j), at(k, j + 1), last});
    return m;
}

// The profile turned about the axis origin + h w; (u, v, w) must be right-handed and
// orthonormal. Points with r == 0 become poles; only the first and last may have it.
Mesh revolve(const Profile& profile, Vec3 origin, Vec3 u, Vec3 v, Vec3 w, int segments) {
    std::vector<std::vector<Vec3>> rings;
    rings.reserve(profile.size());
    for (const auto& rh : profile) {
        const double r = rh[0], h = rh[1];
        auto point = [&](double c, double s) {
            const double x = double(origin.x) + h * w.x + r * (c * u.x + s * v.x);
            const double y = double(origin.y) + h * w.y + r * (c * u.y + s * v.y);
            const double z = double(origin.z) + h * w.z + r * (c * u.z + s * v.z);
            return Vec3{float(x), float(y), float(z)};
        };
        std::vector<Vec3> ring;
        if (r == 0) {
            ring.push_back(point(0, 0));
        } else {
            for (int j = 0; j < segments; ++j) {
                const double t = 2 * pi * j / segments;
                ring.push_back(point(std::cos(t), std::sin(t)));
            }
        }
        rings.push_back(std::move(ring));
    }
    return sweep(rings);
}

bool valid_profile(const Profile& p) {
    if (p.size() < 3 || p.front()[0] != 0 || p.back()[0] != 0) return false;
    for (std::size_t i = 0; i < p.size(); ++i)
        if (!std::isfinite(p[i][0]) || !std::isfinite(p[i][1])) return false;
    for (std::size_t i = 1; i + 1 < p.size(); ++i)
        if (!(p[i][0] > 0)) return false;
    return true;
}

// Exact volume of the profile's polyline turned about the axis (each segment sweeps a
// cone frustum): what the mesh tends to as the segments around grow.
double revolved_volume(const Profile& p) {
    double v = 0;
    for (std::size_t i = 0; i + 1 < p.size(); ++i) {
        const double r1 = p[i][0], r2 = p[i + 1][0];
        v += pi / 3 * (r1 * r1 + r1 * r2 + r2 * r2) * (p[i + 1][1] - p[i][1]);
    }
    return v;
}

// Completes (u, v) to a right-handed orthonormal frame with the unit vector w.
void frame(Vec3 w, Vec3& u, Vec3& v) {
    const float ax = std::fabs(w.x), ay = std::fabs(w.y), az = std::fabs(w.z);
    const Vec3 least = ax <= ay && ax <= az ? Vec3{1, 0, 0} : (ay <= az ? Vec3{0, 1, 0} : Vec3{0, 0, 1});
    u = normalize(cross(w, least));
    v = cross(w, u);
}

Part finish(Mesh mesh, double volume) {
    compute_normals(mesh);
    return {std::move(mesh), volume};
}

// Builds a lathe profile from lines and arcs at about `spacing` between points.
struct ProfileBuilder {
    double spacing;
    Profile points;

    void line_to(double r, double h) {
        const auto [r0, h0] = points.back();
        const int steps = std::max(1, int(std::ceil(std::hypot(r - r0, h - h0) / spacing)));
        for (int k = 1; k <= steps; ++k) {
            const double t = double(k) / steps;
            points.push_back({k == steps ? r : r0 + (r - r0) * t, k == steps ? h : h0 + (h - h0) * t});
        }
    }
    // From the current point (which must lie at angle a0) to angle a1 about (cr, ch);
    // at most 15 degrees a step so that small fillets stay round.
    void arc(double cr, double ch, double radius, double a0, double a1) {
        const double sweep_angle = std::fabs(a1 - a0);
        const int steps = std::max({1, int(std::ceil(sweep_angle / (pi / 12))),
                                    int(std::ceil(radius * sweep_angle / spacing))});
        for (int k = 1; k <= steps; ++k) {
            const double a = a0 + (a1 - a0) * k / steps;
            points.push_back({cr + radius * std::cos(a), ch + radius * std::sin(a)});
        }
    }
};

void check_model(float size, int detail, const char* what) {
    require(positive(size), what);
    require(detail >= 1 && detail <= 64, "models: detail must be in [1, 64]");
}

// Bounding box centred on x = z = 0, lowest vertex at y = 0 (exactly: that vertex's y
// minus itself).
void place(std::vector<Part>& parts) {
    Vec3 lo{INFINITY, INFINITY, INFINITY}, hi{-INFINITY, -INFINITY, -INFINITY};
    for (const Part& p : parts)
        for (const Vec3& x : p.mesh.positions) {
            lo = vmin(lo, x);
            hi = vmax(hi, x);
        }
    const float dx = -0.5f * (lo.x + hi.x), dz = -0.5f * (lo.z + hi.z);
    for (Part& p : parts)
        for (Vec3& x : p.mesh.positions) x = Vec3{x.x + dx, x.y - lo.y, x.z + dz};
}

Mesh merge(const std::vector<Part>& parts, const char* name) {
    Mesh m;
    m.name = name;
    std::size_t vertices = 0, indices = 0;
    for (const Part& p : parts) {
        vertices += p.mesh.positions.size();
        indices += p.mesh.indices.size();
    }
    m.positions.reserve(vertices);
    m.indices.reserve(indices);
    for (const Part& p : parts) append(m, p.mesh);
    compute_normals(m);
    return m;
}

// ---- the models, in units of their size s, then placed ----

std::vector<Part> mug_parts(float height, int detail) {
    check_model(height, detail, "make_mug: height must be positive and finite");
    const double H = height, R = 0.4 * H, t = 0.06 * H, floor_h = 0.08 * H, bevel = 0.02 * H,
                 fillet = 0.06 * H;
    const int around = 48 * detail;
    // One closed thin solid: out along the bottom, up the outside, over the rounded rim,
    // down the inside and in across the cavity's floor.
    ProfileBuilder pb{2 * pi * R / around, {{0, 0}}};
    pb.line_to(R - bevel, 0);
    pb.arc(R - bevel, bevel, bevel, -pi / 2, 0);
    pb.line_to(R, H - t / 2);
    pb.arc(R - t / 2, H - t / 2, t / 2, 0, pi);
    pb.line_to(R - t, floor_h + fillet);
    pb.arc(R - t - fillet, floor_h + fillet, fillet, 0, -pi / 2);
    pb.line_to(0, floor_h);
    std::vector<std::array<float, 2>> profile;
    for (const auto& [r, h] : pb.points) profile.push_back({float(r), float(h)});

    std::vector<Part> parts;
    parts.push_back(make_lathe(profile, around));
    // A half circle bulging out in +x whose ends meet the wall's mid-surface head on, so
    // the end caps lie inside the wall and the tube never reaches into the cavity.
    parts.push_back(make_torus_section({float(R - t / 2), float(0.55 * H), 0}, {0, 0, 1}, {0, -1, 0},
                                       float(0.28 * H), float(0.05 * H), float(pi), 32 * detail, 24 * detail));
    place(parts);
    return parts;
}

std::vector<Part> animal_parts(float length, int detail) {
    check_model(length, detail, "make_animal: length must be positive and finite");
    const float s = length;
    auto P = [s](double x, double y, double z) { return Vec3{float(x * s), float(y * s), float(z * s)}; };
    auto seg = [detail](int base) { return base * detail; };
    std::vector<Part> parts;
    parts.push_back(make_ellipsoid(P(0, 0.53, 0), P(0.5, 0.2, 0.2), seg(64)));  // torso
    // Legs 0.45 long from the ground, their tops inside the torso.
    for (double x : {-0.30, 0.30})
        for (double z : {-0.10, 0.10}) parts.push_back(make_capsule(P(x, 0.05, z), P(x, 0.40, z), 0.05f * s, seg(32)));
    parts.push_back(make_ellipsoid(P(-0.2, 0.36, 0), P(0.07, 0.055, 0.07), seg(32)));  // udder
    parts.push_back(make_capsule(P(0.38, 0.60, 0), P(0.58, 0.75, 0), 0.09f * s, seg(40)));  // neck
    const Vec3 head_c = P(0.66, 0.78, 0), head_r = P(0.15, 0.09, 0.085);
    const Quat head_q = quat_from_axis_angle({0, 0, 1}, float(-35 * pi / 180));  // snout down
    parts.push_back(make_ellipsoid(head_c, head_r, seg(48), head_q));
    // Points given in the head's unit ellipsoid (inside when |p| < 1) follow its tilt.
    auto on_head = [&](double x, double y, double z) {
        return head_c + rotate(head_q, cmul(head_r, Vec3{float(x), float(y), float(z)}));
    };
    for (double side : {-1.0, 1.0}) {
        parts.push_back(make_ellipsoid(on_head(-0.35, 0.35, 0.9 * side), P(0.025, 0.012, 0.05), seg(32), head_q));  // ear
        // A horn curving out, up and forward: three tapered pieces meeting in spheres of
        // the same radius, 0.155 long along its centre line, radius 0.025 down to 0.01.
        const Vec3 p0 = on_head(-0.25, 0.75, 0.45 * side);
        const Vec3 p1 = p0 + P(0.0, 0.03, 0.04 * side), p2 = p0 + P(0.015, 0.075, 0.065 * side),
                   p3 = p0 + P(0.04, 0.12, 0.072 * side);
        parts.push_back(make_tapered_capsule(p0, p1, 0.025f * s, 0.02f * s, seg(24)));
        parts.push_back(make_tapered_capsule(p1, p2, 0.02f * s, 0.015f * s, seg(24)));
        parts.push_back(make_tapered_capsule(p2, p3, 0.015f * s, 0.01f * s, seg(24)));
    }
    parts.push_back(make_capsule(P(-0.46, 0.60, 0), P(-0.54, 0.28, 0), 0.015f * s, seg(24)));  // tail
    parts.push_back(make_ellipsoid(P(-0.545, 0.25, 0), P(0.025, 0.05, 0.025), seg(32)));       // its tuft
    place(parts);
    return parts;
}

std::vector<Part> ribbed_panel_parts(float width, int detail) {
    check_model(width, detail, "make_ribbed_panel: width must be positive and finite");
    const float s = width;
    std::vector<Part> parts;
    parts.push_back(make_box({0, 0.02f * s, 0}, {0.5f * s, 0.02f * s, 0.3f * s}, 0.02f * s / float(detail)));
    // Ribs 0.04 above the panel; they reach down to its mid-plane and stop 0.02 short of
    // its ends so that no rib face lies in a panel face.
    for (int i = -2; i <= 2; ++i)
        parts.push_back(make_box({0.2f * s * float(i), 0.05f * s, 0}, {0.01f * s, 0.03f * s, 0.28f * s},
                                 0.01f * s / float(detail)));
    place(parts);
    return parts;
}

std::vector<Part> figure_parts(float height, int detail) {
    check_model(height, detail, "make_figure: height must be positive and finite");
    const float s = height;
    auto P = [s](double x, double y, double z) { return Vec3{float(x * s), float(y * s), float(z * s)}; };
    auto seg = [detail](int base) { return base * detail; };
    std::vector<Part> parts;
    parts.push_back(make_ellipsoid(P(0, 0.935, 0.005), P(0.05, 0.065, 0.06), seg(48)));  // head
    parts.push_back(make_capsule(P(0, 0.80, 0), P(0, 0.89, 0), 0.03f * s, seg(32)));     // neck
    parts.push_back(make_ellipsoid(P(0, 0.70, 0), P(0.11, 0.13, 0.065), seg(48)));       // chest
    parts.push_back(make_ellipsoid(P(0, 0.54, 0), P(0.10, 0.09, 0.062), seg(40)));       // pelvis
    parts.push_back(make_capsule(P(-0.14, 0.79, 0), P(0.14, 0.79, 0), 0.04f * s, seg(32)));  // shoulders
    const float finger_r = 0.008f * s;
    for (double x : {-1.0, 1.0}) {
        // Limbs taper towards the hands and feet, so the body is about 0.07 m^3 at 1.8 m.
        parts.push_back(make_tapered_capsule(P(0.17 * x, 0.785, 0), P(0.185 * x, 0.615, 0), 0.027f * s, 0.023f * s,
                                             seg(32)));  // upper arm
        parts.push_back(make_tapered_capsule(P(0.185 * x, 0.615, 0), P(0.195 * x, 0.465, 0), 0.022f * s, 0.017f * s,
                                             seg(32)));  // forearm
        parts.push_back(make_ellipsoid(P(0.197 * x, 0.43, 0), P(0.014, 0.04, 0.035), seg(32)));  // palm, facing the thigh
        // Index to little finger from front (+z) to back, 0.038 to 0.047 long tip to
        // tip, their tops inside the palm.
        const double z[4] = {0.027, 0.009, -0.009, -0.027}, len[4] = {0.042, 0.047, 0.045, 0.038};
        for (int f = 0; f < 4; ++f) {
            const double top = 0.415, bottom = top - (len[f] - 0.016);
            parts.push_back(make_capsule(P(0.197 * x, top, z[f]), P(0.197 * x, bottom, z[f]), finger_r, seg(24)));
        }
        // Thumb, 0.04 long, pointing forward and down from the palm's front.
        const Vec3 thumb = P(0.195 * x, 0.43, 0.028);
        parts.push_back(make_capsule(thumb, thumb + P(0, -0.017, 0.017), finger_r, seg(24)));
        parts.push_back(make_tapered_capsule(P(0.06 * x, 0.52, 0), P(0.065 * x, 0.29, 0), 0.05f * s, 0.035f * s,
                                             seg(40)));  // thigh
        parts.push_back(make_tapered_capsule(P(0.065 * x, 0.29, 0), P(0.065 * x, 0.045, -0.005), 0.032f * s, 0.022f * s,
                                             seg(32)));  // shin
        parts.push_back(make_ellipsoid(P(0.065 * x, 0.03, 0.035), P(0.04, 0.03, 0.085), seg(32)));  // foot, sole at y = 0
    }
    place(parts);
    return parts;
}

std::vector<Part> duck_parts(float length, int detail) {
    check_model(length, detail, "make_duck: length must be positive and finite");
    const float s = length;
    auto P = [s](double x, double y, double z) { return Vec3{float(x * s), float(y * s), float(z * s)}; };
    auto seg = [detail](int base) { return base * detail; };
    std::vector<Part> parts;
    parts.push_back(make_ellipsoid(P(-0.06, 0.22, 0), P(0.40, 0.22, 0.27), seg(64)));  // body, resting on its pole
    parts.push_back(make_ellipsoid(P(-0.42, 0.30, 0), P(0.11, 0.05, 0.13), seg(40),
                                   quat_from_axis_angle({0, 0, 1}, float(-40 * pi / 180))));  // tail, raised
    parts.push_back(make_ellipsoid(P(0.18, 0.50, 0), P(0.15, 0.15, 0.15), seg(48)));  // head
    parts.push_back(make_ellipsoid(P(0.36, 0.47, 0), P(0.10, 0.028, 0.07), seg(40)));  // beak
    place(parts);
    return parts;
}

}  // namespace

// ---- primitives ----

Part make_ellipsoid(Vec3 centre, Vec3 radii, int segments, Quat rotation) {
    require(positive(radii.x) && positive(radii.y) && positive(radii.z) && is_finite(centre),
            "make_ellipsoid: radii must be positive and finite");
    require(segments >= 3, "make_ellipsoid: need at least 3 segments");
    const int steps = std::max(2, segments / 2);
    Profile unit{{0, -1}};
    for (int k = 1; k < steps; ++k) {
        const double a = pi * k / steps;
        unit.push_back({std::sin(a), -std::cos(a)});
    }
    unit.push_back({0, 1});
    // (x, -z, y) is right-handed: the unit sphere about +y.
    Mesh m = revolve(unit, {0, 0, 0}, {1, 0, 0}, {0, 0, -1}, {0, 1, 0}, segments);
    const Quat q = normalize(rotation);
    for (Vec3& p : m.positions) p = centre + rotate(q, cmul(radii, p));
    return finish(std::move(m), 4.0 / 3.0 * pi * double(radii.x) * radii.y * radii.z);
}

Part make_capsule(Vec3 a, Vec3 b, float radius, int segments) {
    return make_tapered_capsule(a, b, radius, radius, segments);
}

Part make_tapered_capsule(Vec3 a, Vec3 b, float radius_a, float radius_b, int segments) {
    require(is_finite(a) && is_finite(b) && a != b, "make_tapered_capsule: ends must be finite and distinct");
    require(positive(radius_a) && positive(radius_b), "make_tapered_capsule: radii must be positive and finite");
    require(segments >= 3, "make_tapered_capsule: need at least 3 segments");
    const double ra = radius_a, rb = radius_b;
    const double len = std::sqrt(double(b.x - a.x) * (b.x - a.x) + double(b.y - a.y) * (b.y - a.y) +
                                 double(b.z - a.z) * (b.z - a.z));
    Vec3 w = normalize(b - a), u, v;
    frame(w, u, v);
    // Cap steps as long as those around the wider end; the straight side (exact whatever
    // its steps) at twice that, enough for bending a long thin part.
    const int cap = std::max(2, segments / 4);
    const double spacing = 2 * pi * std::max(ra, rb) / segments;
    const int side = std::max(1, int(std::lround(std::hypot(len, ra - rb) / (2 * spacing))));
    Profile p{{0, -ra}};
    for (int k = 1; k <= cap; ++k) {
        const double angle = -pi / 2 + pi / 2 * k / cap;
        p.push_back({k == cap ? ra : ra * std::cos(angle), k == cap ? 0 : ra * std::sin(angle)});
    }
    for (int k = 1; k <= side; ++k) {
        const double t = double(k) / side;
        p.push_back({ra + (rb - ra) * t, len * t});
    }
    for (int k = 1; k < cap; ++k) {
        const double angle = pi / 2 * k / cap;
        p.push_back({rb * std::cos(angle), len + rb * std::sin(angle)});
    }
    p.push_back({0, len + rb});
    const double volume = 2.0 / 3.0 * pi * (ra * ra * ra + rb * rb * rb) + pi * len / 3 * (ra * ra + ra * rb + rb * rb);
    return finish(revolve(p, a, u, v, w, segments), volume);
}

Part make_box(Vec3 centre, Vec3 half_extents, float spacing, Quat rotation) {
    require(positive(half_extents.x) && positive(half_extents.y) && positive(half_extents.z) && is_finite(centre),
            "make_box: half extents must be positive and finite");
    require(positive(spacing), "make_box: spacing must be positive and finite");
    int n[3];
    for (int k = 0; k < 3; ++k) {
        const double cells = std::round(2.0 * half_extents[k] / spacing);
        require(cells <= 4096, "make_box: more than 4096 cells along an edge");
        n[k] = std::max(1, int(cells));
    }
    const Quat q = normalize(rotation);
    Mesh m;
    // Vertices keyed by lattice coordinates, so faces that meet share them.
    std::unordered_map<uint64_t, uint32_t> index_of;
    auto vertex = [&](const int (&c)[3]) {
        const uint64_t key = (uint64_t(c[0]) * uint64_t(n[1] + 1) + uint64_t(c[1])) * uint64_t(n[2] + 1) + uint64_t(c[2]);
        auto [it, inserted] = index_of.try_emplace(key, static_cast<uint32_t>(m.positions.size()));
        if (inserted) {
            Vec3 local;
            for (int k = 0; k < 3; ++k) {
                const float h = half_extents[k];
                local[k] = c[k] == 0 ? -h : (c[k] == n[k] ? h : float(-double(h) + 2.0 * h * c[k] / n[k]));
            }
            m.positions.push_back(centre + rotate(q, local));
        }
        return it->second;
    };
    struct Face {
        int n, t, b;
        bool positive_side;
    };
    // e_t x e_b points out of the face: counter-clockwise seen from outside.
    const Face faces[6] = {{0, 1, 2, true}, {0, 2, 1, false}, {1, 2, 0, true},
                           {1, 0, 2, false}, {2, 0, 1, true}, {2, 1, 0, false}};
    for (const Face& f : faces)
        for (int j = 0; j < n[f.b]; ++j)
            for (int i = 0; i < n[f.t]; ++i) {
                auto corner = [&](int di, int dj) {
                    int c[3];
                    c[f.n] = f.positive_side ? n[f.n] : 0;
                    c[f.t] = i + di;
                    c[f.b] = j + dj;
                    return vertex(c);
                };
                const uint32_t a = corner(0, 0), b = corner(1, 0), c = corner(1, 1), d = corner(0, 1);
                m.indices.insert(m.indices.end(), {a, b, c, a, c, d});
            }
    return finish(std::move(m), 8.0 * half_extents.x * double(half_extents.y) * half_extents.z);
}

Part make_lathe(const std::vector<std::array<float, 2>>& profile, int segments) {
    Profile p;
    for (const auto& [r, h] : profile) p.push_back({r, h});
    require(valid_profile(p), "make_lathe: need >= 3 finite points, r == 0 at the ends and r > 0 between");
    require(segments >= 3, "make_lathe: need at least 3 segments");
    const double volume = revolved_volume(p);
    require(volume > 0, "make_lathe: the profile runs the wrong way round (the solid would be inside out)");
    return finish(revolve(p, {0, 0, 0}, {1, 0, 0}, {0, 0, -1}, {0, 1, 0}, segments), volume);
}

Part make_torus_section(Vec3 centre, Vec3 axis, Vec3 start, float major, float minor, float angle,
                        int major_segments, int minor_segments) {
    require(positive(minor) && major > minor && std::isfinite(major) && is_finite(centre),
            "make_torus_section: need 0 < minor < major");
    require(angle > 0 && angle < float(2 * pi), "make_torus_section: need 0 < angle < 2 pi");
    require(major_segments >= 1 && minor_segments >= 3, "make_torus_section: need >= 1 and >= 3 segments");
    const Vec3 n = normalize(axis);
    const Vec3 e1 = normalize(start - dot(start, n) * n);
    require(n != Vec3{} && e1 != Vec3{} && is_finite(e1), "make_torus_section: axis and start must be non-zero and not parallel");
    const Vec3 e2 = cross(n, e1);
    auto on_arc = [&](double phi) {
        return centre + major * (float(std::cos(phi)) * e1 + float(std::sin(phi)) * e2);
    };
    // Flat caps: each end's centre is a pole fanned to the end ring, in the ring's plane.
    std::vector<std::vector<Vec3>> rings{{on_arc(0)}};
    for (int k = 0; k <= major_segments; ++k) {
        const double phi = double(angle) * k / major_segments;
        const Vec3 c = on_arc(phi);
        const Vec3 u = float(std::cos(phi)) * e1 + float(std::sin(phi)) * e2;   // away from the centre
        const Vec3 w = float(-std::sin(phi)) * e1 + float(std::cos(phi)) * e2;  // along the arc
        const Vec3 v = cross(w, u);
        std::vector<Vec3> ring;
        for (int j = 0; j < minor_segments; ++j) {
            const double t = 2 * pi * j / minor_segments;
            ring.push_back(c + minor * (float(std::cos(t)) * u + float(std::sin(t)) * v));
        }
        rings.push_back(std::move(ring));
    }
    rings.push_back({on_arc(angle)});
    return finish(sweep(rings), pi * double(minor) * minor * major * angle);
}

void append(Mesh& into, const Mesh& part) {
    const std::size_t base = into.positions.size();
    const bool normals = into.normals.size() == base && part.normals.size() == part.positions.size();
    into.positions.insert(into.positions.end(), part.positions.begin(), part.positions.end());
    if (normals) into.normals.insert(into.normals.end(), part.normals.begin(), part.normals.end());
    else into.normals.clear();
    into.uvs.clear();  // the parts have none
    for (uint32_t i : part.indices) into.indices.push_back(static_cast<uint32_t>(base + i));
}

// ---- models ----

Mesh make_mug(float height, int detail) { return merge(mug_parts(height, detail), "mug"); }
Mesh make_animal(float length, int detail) { return merge(animal_parts(length, detail), "animal"); }
Mesh make_ribbed_panel(float width, int detail) { return merge(ribbed_panel_parts(width, detail), "ribbed_panel"); }
Mesh make_figure(float height, int detail) { return merge(figure_parts(height, detail), "figure"); }
Mesh make_duck(float length, int detail) { return merge(duck_parts(length, detail), "duck"); }

std::vector<std::string> model_names() { return {"mug", "animal", "ribbed_panel", "figure", "duck"}; }

std::vector<Part> model_parts(std::string_view name, int detail) {
    if (name == "mug") return mug_parts(0.12f, detail);
    if (name == "animal") return animal_parts(1.0f, detail);
    if (name == "ribbed_panel") return ribbed_panel_parts(1.0f, detail);
    if (name == "figure") return figure_parts(1.8f, detail);
    if (name == "duck") return duck_parts(0.3f, detail);
    throw std::invalid_argument("models: unknown model '" + std::string(name) +
                                "' (mug, animal, ribbed_panel, figure, duck)");
}

Mesh make_model(std::string_view name, int detail) {
    std::vector<Part> parts = model_parts(name, detail);
    return merge(parts, std::string(name).c_str());
}

}  // namespace pbdeform::models
