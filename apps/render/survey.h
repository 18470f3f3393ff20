// What a run of a scene does, found by running it once without drawing (runs are
// deterministic, so the drawn run repeats it): where the bodies go, so one camera can keep
// them all in view; where a moving collider first touches a body, so the camera can face
// that side; and how far each frame deforms the bodies, so a strip can show the frame of
// largest deformation. No OpenGL.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "camera.h"
#include "pbdeform/scene.h"
#include "pbdeform/world.h"

namespace pbdeform::render {

struct RunSurvey {
    long frames = 0;                          // frames stepped after frame 0
    std::vector<std::vector<Aabb>> body_box;  // [frame][body], frames 0..frames
    std::vector<Vec3> start_colliders_min, start_colliders_max;  // non-plane colliders where they start
    // Per frame: over the bodies, the largest distance of a particle from where its body's
    // best rigid fit of the rest shape puts it (m).
    std::vector<float> deformation;
    long first_contact = -1;   // the first frame a moving collider touches a body; -1: none
    Vec3 contact_point{};      // the collider's centre then
    std::size_t contact_body = 0;  // the body nearest to it

    long peak_frame() const;   // of the largest deformation (the first of equals)
    // Every body over the whole run, and the colliders where they start.
    Aabb run_bounds() const;
    Aabb body_run_bounds(std::size_t body) const;
};

// Steps a fresh World of the scene for round(duration / dt) frames.
RunSurvey survey_run(const io::Scene& scene, double duration);

// The largest distance of a particle from the best rigid fit of the rest positions (x0) to
// the current ones (x); q is the fit's rotation, warm-started from the last call.
float rigid_fit_residual(std::span<const Vec3> x0, std::span<const Vec3> x, Quat& q);

// How the camera is chosen.
struct CameraRequest {
    enum class View { automatic, contact, fixed };
    View view = View::automatic;
    std::optional<Vec3> eye, target;  // --camera: both or neither
    float fov_deg = 45;
    long follow = -1;  // a body index the target follows, -1: none
};

// The camera for frame `frame` of the surveyed run. automatic: the whole run in view, from
// the side of the first contact when there is one; contact: the touched body over the run,
// from the side it is touched; fixed: the whole run from the default side. With follow, the
// target is that body's centre at the frame and the distance frames its run bounds.
Camera choose_camera(const RunSurvey& survey, const CameraRequest& request, float aspect, long frame);

}  // namespace pbdeform::render
