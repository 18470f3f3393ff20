// A C++ program built with -D_GLIBCXX_DEBUG: the C API is its way in, and it works.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <vector>

#include <pbdeform/pbdeform.h>

int main() {
    pbd_world_settings s = pbd_world_settings_default();
    pbd_world* w = pbd_world_create(&s);
    pbd_lattice_desc cube = pbd_lattice_desc_default();
    cube.nx = cube.ny = cube.nz = 4;
    cube.min_corner[1] = 1;
    const pbd_body b = pbd_body_add_lattice(w, &cube);
    for (int f = 0; f < 30; ++f) pbd_world_step(w, 1.0f / 60);
    std::vector<float> x(3 * pbd_body_particle_count(w, b));  // a debug-mode vector, our buffer
    const int rc = pbd_body_positions(w, b, x.data(), std::uint32_t(x.size() / 3));
    std::printf("debug-mode consumer: %zu particles, first at y %.3f\n", x.size() / 3, double(x[1]));
    pbd_world_destroy(w);
    // Half a second of free fall from y = 1: about 1.2 m down.
    return rc == PBD_OK && std::fabs(x[1] - (1 - 0.5f * 9.81f * 0.25f)) < 0.05f ? 0 : 1;
}
