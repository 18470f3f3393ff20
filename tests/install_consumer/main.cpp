// The README's API tour, as a game would build it: a 100 kg soft cube on the ground hit by a
// 10 kg ball.
#include <cmath>
#include <cstdio>
#include <vector>

#include <pbdeform/cage.h>
#include <pbdeform/version.h>
#include <pbdeform/world.h>
#ifdef WITH_TBB
#include <pbdeform/executor.h>
#endif

static_assert(PBDEFORM_VERSION_MAJOR == 0 && PBDEFORM_VERSION_NUMBER >= 100, "the version macros");

int main() {
    pbdeform::World world({.substeps = 10, .gravity = {0, -9.81f, 0}});
#ifdef WITH_TBB
    auto exec = pbdeform::make_tbb_executor(2);
    world.set_executor(exec.get());
#endif
    pbdeform::BodySettings cube{.name = "cube", .cage = pbdeform::cage::lattice({-0.35f, 0.05f, -0.35f}, {0.35f, 0.75f, 0.35f}, 0.1f, 26),
                                .mass = 100, .radius = 0.05f, .link_compliance = 5e-5f};
    auto body = world.add_body(cube);
    world.add_collider({.shape = pbdeform::Plane{{0, 1, 0}, 0}});
    auto ball = world.add_collider({.shape = pbdeform::Sphere{{-0.85f, 0.4f, 0}, 0.3f}, .motion = pbdeform::Motion::dynamic,
                                    .mass = 10, .velocity = {10, 0, 0}, .spawn_time = 0.5f});
    for (int frame = 0; frame < 120; ++frame) world.step(1.0f / 60);
    std::vector<pbdeform::Vec3> particles = world.positions(body);
    const auto c = world.center_of_mass(body);
    const auto b = world.collider_state(ball);
    std::printf("%zu particles; cube centre x %.3f m, ball velocity x %.2f m/s\n", particles.size(), c.x, b.velocity.x);
    // The hit pushed the cube forward and threw the ball back.
    return (std::isfinite(c.x) && c.x > 0.05f && b.velocity.x < 0) ? 0 : 1;
}
