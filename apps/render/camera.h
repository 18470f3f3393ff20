// An orbit camera (target, yaw, pitch, distance) and the 4x4 matrices the renderer needs.
#pragma once

#include <span>
#include <string>

#include "pbdeform/math.h"
#include "pbdeform/world.h"

namespace pbdeform::render {

// Column-major, as OpenGL reads it: m[col * 4 + row].
struct Mat4 {
    float m[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
};
Mat4 operator*(const Mat4& a, const Mat4& b);

struct Ray {
    Vec3 origin, dir;  // dir unit
};

struct Camera {
    Vec3 target{0, 0.5f, 0};
    float yaw = 0.6f;     // rad about +y; 0 looks along -z
    float pitch = 0.35f;  // rad above the horizon
    float distance = 4.0f;
    float fov_y = 0.7854f;  // rad

    Vec3 eye() const;
    Vec3 forward() const;  // unit, eye to target
    Vec3 right() const;
    Vec3 up() const;
    Mat4 view() const;
    // Near and far planes follow the distance so depth precision suits any scene scale.
    Mat4 projection(float aspect) const;

    void orbit(float dyaw, float dpitch);
    void pan(float dx, float dy);  // in units of the distance
    void zoom(float factor);       // distance *= factor
    // Through pixel (px, py) of a width x height view, y down (window coordinates).
    Ray ray(float px, float py, int width, int height) const;
    // Aims at the box and backs off until it fits the view.
    void frame(const Aabb& box, float aspect);
    // Places the eye and the target (eye != target), keeping the field of view.
    void look_at(Vec3 eye, Vec3 target);
    // True when p projects inside the view (with the given aspect), in front of the eye.
    bool sees(Vec3 p, float aspect) const;
};

// "EX,EY,EZ,TX,TY,TZ" (the eye, then the target, in metres) as two points; false when it
// is not six finite numbers or the two points coincide.
bool parse_eye_target(const std::string& text, Vec3& eye, Vec3& target);

// Bodies and the non-plane colliders of a world, the box a camera should frame.
Aabb scene_bounds(const World& world);

}  // namespace pbdeform::render
