// Drops a small lattice on the ground through the installed package.
#include <cmath>
#include <cstdio>

#include <pbdeform/cage.h>
#include <pbdeform/world.h>

int main() {
    pbdeform::World world({.substeps = 10});
    pbdeform::BodySettings cube;
    cube.name = "cube";
    cube.cage = pbdeform::cage::lattice({-0.2f, 0.5f, -0.2f}, {0.2f, 0.9f, 0.2f}, 0.1f, 26);
    cube.radius = 0.05f;
    cube.link_compliance = 1e-6f;
    auto id = world.add_body(cube);
    world.add_collider({pbdeform::Plane{{0, 1, 0}, 0}});
    for (int i = 0; i < 120; ++i) world.step(1.0f / 60);
    auto box = world.aabb(id);
    std::printf("cube rests with its bottom at %.4f m\n", box.min.y);
    return (std::isfinite(box.min.y) && box.min.y > 0.04f && box.min.y < 0.06f) ? 0 : 1;
}
