/* The same tour through the C API of libpbdeform.so. */
#include <math.h>
#include <stdio.h>

#include <pbdeform/pbdeform.h>

int main(void) {
    pbd_world_settings s = pbd_world_settings_default();
    pbd_world* w = pbd_world_create(&s);
    pbd_lattice_desc cube = pbd_lattice_desc_default();
    pbd_collider_desc ground = pbd_collider_desc_default(), ball = pbd_collider_desc_default();
    pbd_body body;
    pbd_collider b;
    float com[3], v[3], wv[3];
    int frame;
    cube.name = "cube";
    cube.min_corner[0] = -0.35f, cube.min_corner[1] = 0.05f, cube.min_corner[2] = -0.35f;
    cube.nx = cube.ny = cube.nz = 8;
    cube.spacing = 0.1f, cube.mass = 100, cube.radius = 0.05f, cube.compliance = 5e-5f;
    body = pbd_body_add_lattice(w, &cube);
    ground.shape = PBD_SHAPE_PLANE;
    pbd_collider_add(w, &ground);
    ball.motion = PBD_MOTION_DYNAMIC;
    ball.position[0] = -0.85f, ball.position[1] = 0.4f;
    ball.radius = 0.3f, ball.mass = 10, ball.velocity[0] = 10;
    b = pbd_collider_add(w, &ball);
    if (!w || !body || !b) {
        fprintf(stderr, "setup failed: %s\n", pbd_last_error());
        return 1;
    }
    for (frame = 0; frame < 120; ++frame)
        if (pbd_world_step(w, 1.0f / 60) != PBD_OK) return 1;
    pbd_body_center_of_mass(w, body, com);
    pbd_collider_velocity(w, b, v, wv);
    printf("pbdeform %s from C: cube centre x %.3f m, ball velocity x %.2f m/s\n", pbd_version(), com[0], v[0]);
    pbd_world_destroy(w);
    return (isfinite(com[0]) && com[0] > 0.05f && v[0] < 0) ? 0 : 1;
}
