#include "survey.h"

#include <algorithm>
#include <cmath>
#include <variant>

#include "pbdeform/rotation.h"

namespace pbdeform::render {

namespace {

constexpr float kPi = 3.14159265f;
// The default side: a three-quarter view from +x +z, a little above.
constexpr float kDefaultYaw = 0.6f, kDefaultPitch = 0.35f;
// From the side of a contact, turned this much off it, so the struck face shows in depth.
constexpr float kContactTurn = 0.55f;

Aabb empty_box() { return {{1e30f, 1e30f, 1e30f}, {-1e30f, -1e30f, -1e30f}}; }
void grow(Aabb& into, const Aabb& b) {
    into.min = vmin(into.min, b.min);
    into.max = vmax(into.max, b.max);
}

Vec3 centre(const Aabb& b) { return (b.min + b.max) * 0.5f; }

// The body's box, leaving out particles torn loose (every link of theirs broke): debris
// thrown far would otherwise shrink the body to a dot in the view.
Aabb held_box(const World& world, BodyId id, const std::vector<Vec3>& x) {
    const float r = world.body_settings(id).radius;
    if (world.broken_link_count(id) == 0) {
        const Aabb b = world.aabb(id);
        return {b.min - Vec3{r, r, r}, b.max + Vec3{r, r, r}};
    }
    std::vector<bool> held(x.size(), false);
    for (const Link& l : world.links(id))
        for (std::uint32_t p : l)
            if (p < held.size()) held[p] = true;
    Aabb box = empty_box();
    for (std::size_t i = 0; i < x.size(); ++i)
        if (held[i]) grow(box, {x[i] - Vec3{r, r, r}, x[i] + Vec3{r, r, r}});
    return box.min.x > box.max.x ? world.aabb(id) : box;
}

}  // namespace

float rigid_fit_residual(std::span<const Vec3> x0, std::span<const Vec3> x, Quat& q) {
    const std::size_t n = std::min(x0.size(), x.size());
    if (n == 0) return 0;
    Vec3 c0{}, c{};
    for (std::size_t i = 0; i < n; ++i) c0 += x0[i], c += x[i];
    c0 = c0 / float(n), c = c / float(n);
    Mat3 a = Mat3::zero();
    for (std::size_t i = 0; i < n; ++i) add_outer(a, x[i] - c, x0[i] - c0, 1.0f);
    extract_rotation(a, q, 20);
    float worst = 0;
    for (std::size_t i = 0; i < n; ++i) worst = std::max(worst, length(x[i] - c - rotate(q, x0[i] - c0)));
    return worst;
}

long RunSurvey::peak_frame() const {
    if (deformation.empty()) return 0;
    return long(std::max_element(deformation.begin(), deformation.end()) - deformation.begin());
}

Aabb RunSurvey::body_run_bounds(std::size_t body) const {
    Aabb box = empty_box();
    for (const auto& frame : body_box)
        if (body < frame.size()) grow(box, frame[body]);
    return box;
}

Aabb RunSurvey::run_bounds() const {
    Aabb box = empty_box();
    for (const auto& frame : body_box)
        for (const Aabb& b : frame) grow(box, b);
    for (std::size_t i = 0; i < start_colliders_min.size(); ++i) grow(box, {start_colliders_min[i], start_colliders_max[i]});
    if (box.min.x > box.max.x) return {{-1, 0, -1}, {1, 1, 1}};
    return box;
}

RunSurvey survey_run(const io::Scene& scene, double duration) {
    World world = io::make_world(scene);
    RunSurvey s;
    const float dt = scene.solver.dt;
    s.frames = std::max(0L, std::lround(duration / double(dt)));
    for (std::size_t i = 0; i < world.collider_count(); ++i) {
        const Shape& shape = world.collider_settings(world.collider_at(i)).shape;
        Vec3 lo{}, hi{};
        if (auto* sp = std::get_if<Sphere>(&shape)) {
            const Vec3 r{sp->radius, sp->radius, sp->radius};
            lo = sp->center - r, hi = sp->center + r;
        } else if (auto* bx = std::get_if<Box>(&shape)) {
            const float r = length(bx->half_extents);
            lo = bx->center - Vec3{r, r, r}, hi = bx->center + Vec3{r, r, r};
        } else if (auto* cp = std::get_if<Capsule>(&shape)) {
            const Vec3 r{cp->radius, cp->radius, cp->radius};
            lo = vmin(cp->a, cp->b) - r, hi = vmax(cp->a, cp->b) + r;
        } else if (auto* m = std::get_if<TriangleMesh>(&shape); m && !m->positions.empty()) {
            lo = hi = m->positions.front();
            for (Vec3 p : m->positions) lo = vmin(lo, p), hi = vmax(hi, p);
        } else {
            continue;
        }
        s.start_colliders_min.push_back(lo);
        s.start_colliders_max.push_back(hi);
    }
    std::vector<std::vector<Vec3>> rest(world.body_count());
    std::vector<Quat> fit(world.body_count());
    for (std::size_t b = 0; b < world.body_count(); ++b) rest[b] = world.positions(world.body_at(b));
    std::vector<Vec3> x;
    auto record = [&](long f) {
        std::vector<Aabb> boxes;
        float worst = 0;
        for (std::size_t b = 0; b < world.body_count(); ++b) {
            const BodyId id = world.body_at(b);
            x = world.positions(id);
            boxes.push_back(held_box(world, id, x));
            worst = std::max(worst, rigid_fit_residual(rest[b], x, fit[b]));
        }
        s.body_box.push_back(std::move(boxes));
        s.deformation.push_back(worst);
        if (s.first_contact >= 0 || f == 0) return;
        for (std::size_t i = 0; i < world.collider_count(); ++i) {
            const ColliderId id = world.collider_at(i);
            if (world.collider_settings(id).motion == Motion::fixed) continue;
            const ColliderImpulse imp = world.collider_impulse(id);
            if (!(length(imp.linear) > 0)) continue;
            s.first_contact = f;
            s.contact_point = world.collider_state(id).position;
            float best = 1e30f;
            for (std::size_t b = 0; b < world.body_count(); ++b) {
                const float d = length(centre(world.aabb(world.body_at(b))) - s.contact_point);
                if (d < best) best = d, s.contact_body = b;
            }
            break;
        }
    };
    record(0);
    for (long f = 1; f <= s.frames; ++f) {
        world.step(dt);
        record(f);
        if (world.find_non_finite()) break;
    }
    return s;
}

Camera choose_camera(const RunSurvey& survey, const CameraRequest& request, float aspect, long frame) {
    Camera cam;
    cam.fov_y = std::clamp(request.fov_deg, 1.0f, 170.0f) * kPi / 180.0f;
    if (request.eye && request.target) {
        cam.look_at(*request.eye, *request.target);
        if (request.follow >= 0) {
            // The same offset from the followed body's centre as from the given target.
            const std::size_t b = std::size_t(request.follow);
            const long f = std::clamp(frame, 0L, long(survey.body_box.size()) - 1);
            if (f >= 0 && b < survey.body_box[std::size_t(f)].size()) {
                const Vec3 offset = *request.eye - *request.target;
                const Vec3 c = centre(survey.body_box[std::size_t(f)][b]);
                cam.look_at(c + offset, c);
            }
        }
        return cam;
    }
    cam.yaw = kDefaultYaw;
    cam.pitch = kDefaultPitch;
    const bool contact = survey.first_contact >= 0 && request.view != CameraRequest::View::fixed;
    Aabb box = survey.run_bounds();
    if (contact) {
        const Aabb body = survey.body_run_bounds(survey.contact_body);
        const Vec3 d = survey.contact_point - centre(body);
        if (std::hypot(d.x, d.z) > 1e-6f) {
            // The camera sits on the side the collider came from (forward points away from it).
            cam.yaw = std::atan2(d.x, d.z) + kContactTurn;
        }
        if (request.view == CameraRequest::View::contact) box = body;
    }
    if (request.follow >= 0) {
        // The followed body's largest size in any frame sets the distance; its centre now the target.
        const std::size_t b = std::size_t(request.follow);
        Vec3 size{};
        for (const auto& boxes : survey.body_box)
            if (b < boxes.size()) size = vmax(size, boxes[b].max - boxes[b].min);
        const long f = std::clamp(frame, 0L, long(survey.body_box.size()) - 1);
        const Aabb now = f >= 0 && b < survey.body_box[std::size_t(f)].size() ? survey.body_box[std::size_t(f)][b] : box;
        cam.frame({centre(now) - size * 0.5f, centre(now) + size * 0.5f}, aspect);
        return cam;
    }
    cam.frame(box, aspect);
    return cam;
}

}  // namespace pbdeform::render
