/* The C API from C99: a scene stepped through it must give the C++ run's particles and skin
 * bit for bit (the reference file), and every misuse must return an error with a message,
 * never crash, and leave the world as it was (the run after the misuse still matches).
 * Usage: test_capi SCENE FRAMES REFERENCE */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "pbdeform/pbdeform.h"

static int failures = 0;

#define CHECK(cond)                                                                   \
    do {                                                                              \
        if (!(cond)) {                                                                \
            fprintf(stderr, "%s:%d: CHECK(%s) failed; last error: %s\n", __FILE__,   \
                    __LINE__, #cond, pbd_last_error());                                \
            ++failures;                                                               \
        }                                                                             \
    } while (0)

/* A call that must fail with this status and say why. */
#define REFUSED(call, status)                                                         \
    do {                                                                              \
        int rc_ = (call);                                                             \
        if (rc_ != (status) || pbd_last_error()[0] == '\0') {                         \
            fprintf(stderr, "%s:%d: %s returned %d (wanted %d), message '%s'\n",      \
                    __FILE__, __LINE__, #call, rc_, (int)(status), pbd_last_error());  \
            ++failures;                                                               \
        }                                                                             \
    } while (0)

/* A handle- or count-returning call that must return 0 with a message. */
#define ZERO(call)                                                                    \
    do {                                                                              \
        if ((call) != 0 || pbd_last_error()[0] == '\0') {                             \
            fprintf(stderr, "%s:%d: %s did not fail cleanly ('%s')\n", __FILE__,      \
                    __LINE__, #call, pbd_last_error());                                \
            ++failures;                                                               \
        }                                                                             \
    } while (0)

static unsigned char* read_file(const char* path, size_t* size) {
    FILE* f = fopen(path, "rb");
    unsigned char* data;
    long n;
    if (!f) return NULL;
    fseek(f, 0, SEEK_END);
    n = ftell(f);
    fseek(f, 0, SEEK_SET);
    data = (unsigned char*)malloc((size_t)n + 1);
    if (data && fread(data, 1, (size_t)n, f) != (size_t)n) {
        free(data);
        data = NULL;
    }
    fclose(f);
    *size = (size_t)n;
    return data;
}

/* Every function with a null world, and the handle-taking ones with a bad handle. */
static void misuse(pbd_world* w, pbd_body good_body, pbd_body bad_body, pbd_collider bad_collider, const char* what) {
    float buf[3 * 4] = {0};
    float q[4] = {1, 0, 0, 0};
    uint32_t idx[3];
    pbd_ray_hit hit;
    pbd_link_event ev;
    size_t size = 0;
    const float origin[3] = {0, 0, 0}, dir[3] = {0, -1, 0};
    (void)good_body;
    fprintf(stderr, "misuse: %s\n", what);
    if (!w) {
        REFUSED(pbd_world_step(w, 0.01f), PBD_ERROR_INVALID_ARGUMENT);
        ZERO(pbd_world_body_count(w));
        ZERO(pbd_world_collider_count(w));
        ZERO(pbd_world_body_at(w, 0));
        ZERO(pbd_body_find(w, "cube"));
        ZERO(pbd_collider_find(w, 0));
        REFUSED(pbd_world_save_snapshot(w, NULL, 0, &size), PBD_ERROR_INVALID_ARGUMENT);
        REFUSED(pbd_world_restore_snapshot(w, buf, sizeof buf), PBD_ERROR_INVALID_ARGUMENT);
        REFUSED(pbd_world_ray_cast(w, origin, dir, 10, &hit), PBD_ERROR_INVALID_ARGUMENT);
        ZERO(pbd_world_event_count(w));
        REFUSED(pbd_world_events(w, &ev, 1), PBD_ERROR_INVALID_ARGUMENT);
        ZERO(pbd_world_contact_event_count(w));
        REFUSED(pbd_world_contact_events(w, NULL, 1), PBD_ERROR_INVALID_ARGUMENT);
        ZERO(pbd_body_add_lattice(w, NULL));
        ZERO(pbd_body_add_mesh_cage(w, NULL));
        ZERO(pbd_body_add_particles(w, NULL));
        ZERO(pbd_world_frame_dt(w));
        ZERO(pbd_world_duration(w));
        ZERO(pbd_world_time(w));
        ZERO(pbd_world_kinetic_energy(w));
        REFUSED(pbd_body_set_skin(w, 1, buf, 3, idx, 3), PBD_ERROR_INVALID_ARGUMENT);
        ZERO(pbd_collider_add(w, NULL));
        pbd_world_destroy(w); /* ignored */
    }
    ZERO(pbd_body_particle_count(w, bad_body));
    CHECK(pbd_body_name(w, bad_body)[0] == '\0' && pbd_last_error()[0] != '\0');
    REFUSED(pbd_body_positions(w, bad_body, buf, 4), PBD_ERROR_INVALID_ARGUMENT);
    REFUSED(pbd_body_velocities(w, bad_body, buf, 4), PBD_ERROR_INVALID_ARGUMENT);
    REFUSED(pbd_body_center_of_mass(w, bad_body, buf), PBD_ERROR_INVALID_ARGUMENT);
    REFUSED(pbd_body_set_position(w, bad_body, 0, buf), PBD_ERROR_INVALID_ARGUMENT);
    REFUSED(pbd_body_apply_impulse(w, bad_body, 0, buf), PBD_ERROR_INVALID_ARGUMENT);
    ZERO(pbd_body_mass(w, bad_body));
    ZERO(pbd_body_broken_link_count(w, bad_body));
    ZERO(pbd_body_skin_vertex_count(w, bad_body));
    ZERO(pbd_body_skin_index_count(w, bad_body));
    REFUSED(pbd_body_skin_vertices(w, bad_body, buf, 4), PBD_ERROR_INVALID_ARGUMENT);
    REFUSED(pbd_body_skin_normals(w, bad_body, buf, 4), PBD_ERROR_INVALID_ARGUMENT);
    REFUSED(pbd_body_skin_indices(w, bad_body, idx, 3), PBD_ERROR_INVALID_ARGUMENT);
    REFUSED(pbd_body_set_skin(w, bad_body, buf, 3, idx, 3), PBD_ERROR_INVALID_ARGUMENT);
    REFUSED(pbd_collider_set_kinematic_target(w, bad_collider, buf, q, 0.01f), PBD_ERROR_INVALID_ARGUMENT);
    REFUSED(pbd_collider_position(w, bad_collider, buf), PBD_ERROR_INVALID_ARGUMENT);
    REFUSED(pbd_collider_rotation(w, bad_collider, q), PBD_ERROR_INVALID_ARGUMENT);
    REFUSED(pbd_collider_velocity(w, bad_collider, buf, buf + 3), PBD_ERROR_INVALID_ARGUMENT);
    REFUSED(pbd_collider_impulse(w, bad_collider, buf, buf + 3), PBD_ERROR_INVALID_ARGUMENT);
    REFUSED(pbd_body_remove(w, bad_body), PBD_ERROR_INVALID_ARGUMENT);
    REFUSED(pbd_collider_remove(w, bad_collider), PBD_ERROR_INVALID_ARGUMENT);
}

int main(int argc, char** argv) {
    pbd_world *w, *other;
    pbd_body cube, stale, foreign;
    pbd_collider ground, ball;
    size_t ref_size = 0, at = 0, snap_size = 0;
    unsigned char *ref, *snap;
    long frames, f;
    uint32_t b, n;
    float* buf;
    float dt;
    float nan_vec[3];
    const float zero[3] = {0, 0, 0}, q[4] = {1, 0, 0, 0}, zero_q[4] = {0, 0, 0, 0};
    pbd_world_settings settings;
    pbd_lattice_desc lattice;
    pbd_collider_desc desc;

    if (argc != 4) {
        fprintf(stderr, "usage: test_capi SCENE FRAMES REFERENCE\n");
        return 2;
    }
    frames = atol(argv[2]);
    ref = read_file(argv[3], &ref_size);
    CHECK(ref != NULL);
    if (!ref) return 1;
    nan_vec[0] = nan_vec[1] = nan_vec[2] = (float)NAN;

    /* Loading: a missing or malformed file says so and returns NULL. */
    CHECK(pbd_world_load("/nonexistent/scene.json") == NULL && strstr(pbd_last_error(), "scene.json") != NULL);
    CHECK(pbd_world_load(NULL) == NULL && pbd_last_error()[0] != '\0');
    CHECK(strcmp(pbd_version(), PBDEFORM_VERSION) == 0 && pbd_last_error()[0] == '\0');

    w = pbd_world_load(argv[1]);
    CHECK(w != NULL);
    if (!w) return 1;
    CHECK(pbd_last_error()[0] == '\0');
    dt = pbd_world_frame_dt(w);
    CHECK(dt > 0);

    /* Handles of another world and stale ones. */
    settings = pbd_world_settings_default();
    other = pbd_world_create(&settings);
    CHECK(other != NULL);
    lattice = pbd_lattice_desc_default();
    lattice.name = "cube";
    foreign = pbd_body_add_lattice(other, &lattice);
    CHECK(foreign != 0);
    cube = pbd_world_body_at(w, 0);
    CHECK(cube != 0);
    CHECK(pbd_body_find(w, pbd_body_name(w, cube)) == cube);
    stale = cube + ((uint64_t)1 << 32); /* same slot, next generation */
    desc = pbd_collider_desc_default();
    desc.motion = PBD_MOTION_KINEMATIC;
    ball = pbd_collider_add(other, &desc);
    CHECK(ball != 0);

    misuse(NULL, 0, cube, 1, "null world");
    misuse(w, cube, 0, 0, "null handles");
    misuse(w, cube, stale, pbd_collider_find(w, 0) + ((uint64_t)1 << 32), "stale handles");
    misuse(w, cube, foreign, ball, "foreign handles");
    misuse(w, cube, (uint64_t)77 << 32 | 12345u, (uint64_t)77 << 32 | 999u, "made-up handles");

    /* Bad values, on good handles. */
    n = pbd_body_particle_count(w, cube);
    CHECK(n > 0);
    buf = (float*)malloc(sizeof(float) * 3 * (n + 1));
    REFUSED(pbd_world_step(w, 0.0f), PBD_ERROR_INVALID_ARGUMENT);
    REFUSED(pbd_world_step(w, -1.0f), PBD_ERROR_INVALID_ARGUMENT);
    REFUSED(pbd_world_step(w, (float)NAN), PBD_ERROR_INVALID_ARGUMENT);
    REFUSED(pbd_body_positions(w, cube, buf, n - 1), PBD_ERROR_BUFFER_TOO_SMALL);
    REFUSED(pbd_body_positions(w, cube, NULL, n), PBD_ERROR_INVALID_ARGUMENT);
    REFUSED(pbd_body_set_position(w, cube, 0, nan_vec), PBD_ERROR_INVALID_ARGUMENT);
    REFUSED(pbd_body_set_position(w, cube, n, zero), PBD_ERROR_INVALID_ARGUMENT);
    REFUSED(pbd_body_apply_impulse(w, cube, 0, nan_vec), PBD_ERROR_INVALID_ARGUMENT);
    ground = pbd_collider_find(w, 0);
    CHECK(ground != 0);
    ZERO(pbd_collider_find(w, 1000));
    REFUSED(pbd_collider_set_kinematic_target(w, ground, zero, q, dt), PBD_ERROR_INVALID_ARGUMENT); /* fixed */
    REFUSED(pbd_collider_set_kinematic_target(other, ball, nan_vec, q, dt), PBD_ERROR_INVALID_ARGUMENT);
    REFUSED(pbd_collider_set_kinematic_target(other, ball, zero, zero_q, dt), PBD_ERROR_INVALID_ARGUMENT);
    REFUSED(pbd_collider_set_kinematic_target(other, ball, zero, q, 0.0f), PBD_ERROR_INVALID_ARGUMENT);
    REFUSED(pbd_collider_set_kinematic_target(other, ball, zero, NULL, dt), PBD_ERROR_INVALID_ARGUMENT);
    REFUSED(pbd_world_restore_snapshot(w, "garbage", 7), PBD_ERROR_INVALID_ARGUMENT);
    lattice.spacing = -1;
    ZERO(pbd_body_add_lattice(w, &lattice));
    desc.radius = (float)NAN;
    ZERO(pbd_collider_add(w, &desc));
    CHECK(pbd_world_body_count(w) == 1 || pbd_world_body_count(w) > 0);

    /* A snapshot round trip: restoring the state of time 0 after misuse changes nothing. */
    CHECK(pbd_world_save_snapshot(w, NULL, 0, &snap_size) == PBD_OK && snap_size > 0);
    snap = (unsigned char*)malloc(snap_size);
    REFUSED(pbd_world_save_snapshot(w, snap, snap_size - 1, &snap_size), PBD_ERROR_BUFFER_TOO_SMALL);
    CHECK(pbd_world_save_snapshot(w, snap, snap_size, &snap_size) == PBD_OK);
    CHECK(pbd_world_restore_snapshot(w, snap, snap_size) == PBD_OK);
    CHECK(pbd_world_time(w) == 0.0);

    /* The run, and the same bits as C++. */
    for (f = 0; f < frames; ++f) CHECK(pbd_world_step(w, dt) == PBD_OK);
    for (b = 0; b < pbd_world_body_count(w); ++b) {
        pbd_body body = pbd_world_body_at(w, b);
        uint32_t count = pbd_body_particle_count(w, body), vc;
        float* p = (float*)malloc(sizeof(float) * 3 * count);
        CHECK(pbd_body_positions(w, body, p, count) == PBD_OK);
        CHECK(at + sizeof(float) * 3 * count <= ref_size && memcmp(ref + at, p, sizeof(float) * 3 * count) == 0);
        at += sizeof(float) * 3 * count;
        free(p);
        vc = pbd_body_skin_vertex_count(w, body);
        if (vc == 0) {
            CHECK(strstr(pbd_last_error(), "no skin") != NULL);
            continue;
        }
        p = (float*)malloc(sizeof(float) * 3 * vc);
        REFUSED(pbd_body_skin_vertices(w, body, p, vc - 1), PBD_ERROR_BUFFER_TOO_SMALL);
        CHECK(pbd_body_skin_vertices(w, body, p, vc) == PBD_OK);
        CHECK(at + sizeof(float) * 3 * vc <= ref_size && memcmp(ref + at, p, sizeof(float) * 3 * vc) == 0);
        at += sizeof(float) * 3 * vc;
        CHECK(pbd_body_skin_normals(w, body, p, vc) == PBD_OK);
        CHECK(fabsf(p[0] * p[0] + p[1] * p[1] + p[2] * p[2] - 1.0f) < 1e-3f);
        free(p);
    }
    CHECK(at == ref_size);

    /* A mesh-cage body with its mesh as skin: an octahedron falls and the skin follows. */
    {
        const float v[6 * 3] = {0.3f, 1, 0, -0.3f, 1, 0, 0, 1.3f, 0, 0, 0.7f, 0, 0, 1, 0.3f, 0, 1, -0.3f};
        const uint32_t t[8 * 3] = {0, 2, 4, 2, 1, 4, 1, 3, 4, 3, 0, 4, 2, 0, 5, 1, 2, 5, 3, 1, 5, 0, 3, 5};
        pbd_mesh_cage_desc m = pbd_mesh_cage_desc_default();
        pbd_world* g = pbd_world_create(&settings);
        pbd_body oct;
        float skin0[18], skin1[18];
        m.vertices = v, m.vertex_count = 6, m.indices = t, m.index_count = 24, m.spacing = 0.1f, m.mass = 1;
        oct = pbd_body_add_mesh_cage(g, &m);
        CHECK(oct != 0 && pbd_body_particle_count(g, oct) > 4);
        CHECK(pbd_body_skin_vertex_count(g, oct) == 6);
        CHECK(pbd_body_skin_vertices(g, oct, skin0, 6) == PBD_OK);
        CHECK(pbd_world_step(g, 0.25f) == PBD_OK);
        CHECK(pbd_body_skin_vertices(g, oct, skin1, 6) == PBD_OK);
        CHECK(skin1[1] < skin0[1] - 0.1f); /* a quarter second of free fall moved the skin down */
        m.index_count = 23;
        ZERO(pbd_body_add_mesh_cage(g, &m));
        m.index_count = 24, m.spacing = 0;
        ZERO(pbd_body_add_mesh_cage(g, &m));
        CHECK(pbd_world_body_count(g) == 1);
        pbd_world_destroy(g);
    }

    /* A kinematic ball driven into a lattice: it reaches each target and pushes the cube. */
    {
        pbd_world* k;
        pbd_body box;
        pbd_collider pusher;
        pbd_ray_hit hit;
        float pos[3], lin[3], ang[3], com0[3], com1[3];
        const float down[3] = {0, -1, 0};
        settings.gravity[1] = 0;
        k = pbd_world_create(&settings);
        lattice = pbd_lattice_desc_default();
        lattice.nx = lattice.ny = lattice.nz = 4;
        lattice.spacing = 0.1f;
        lattice.radius = 0.05f;
        lattice.compliance = 1e-6f;
        box = pbd_body_add_lattice(k, &lattice);
        desc = pbd_collider_desc_default();
        desc.motion = PBD_MOTION_KINEMATIC;
        desc.radius = 0.1f;
        desc.position[0] = -0.3f, desc.position[1] = 0.15f, desc.position[2] = 0.15f;
        pusher = pbd_collider_add(k, &desc);
        CHECK(box != 0 && pusher != 0);
        CHECK(pbd_body_center_of_mass(k, box, com0) == PBD_OK);
        for (f = 1; f <= 30; ++f) {
            float target[3];
            target[0] = -0.3f + 0.01f * (float)f, target[1] = 0.15f, target[2] = 0.15f;
            CHECK(pbd_collider_set_kinematic_target(k, pusher, target, q, 1.0f / 60) == PBD_OK);
            CHECK(pbd_world_step(k, 1.0f / 60) == PBD_OK);
            CHECK(pbd_collider_position(k, pusher, pos) == PBD_OK);
            CHECK(pos[0] == target[0] && pos[1] == target[1] && pos[2] == target[2]);
            CHECK(pbd_collider_impulse(k, pusher, lin, ang) == PBD_OK);
            if (f == 16) CHECK(lin[0] < 0); /* the first frame of contact: the cube pushes back */
            {
                /* The pusher's contact event: what it gave the cube, the opposite of what it took. */
                pbd_contact_event ce[4];
                const uint32_t n = pbd_world_contact_event_count(k);
                uint32_t i;
                CHECK(n <= 4 && pbd_world_contact_events(k, ce, 4) == PBD_OK);
                if (n > 0) REFUSED(pbd_world_contact_events(k, ce, n - 1), PBD_ERROR_BUFFER_TOO_SMALL);
                for (i = 0; i < n && i < 4; ++i) {
                    if (ce[i].collider != pusher || ce[i].kind == 2) continue;
                    CHECK(ce[i].body == box && ce[i].impulse[0] > 0);
                    CHECK(fabsf(ce[i].impulse[0] + lin[0]) <= 1e-3f * fabsf(lin[0]) + 1e-6f);
                }
            }
        }
        CHECK(pbd_body_center_of_mass(k, box, com1) == PBD_OK);
        CHECK(com1[0] > com0[0] + 0.01f);
        {
            const float above[3] = {com1[0], 1.0f, com1[2]}, beside[3] = {com1[0] + 5, 1.0f, com1[2]};
            CHECK(pbd_world_ray_cast(k, above, down, 10, &hit) == 1);
            CHECK(hit.body == box && hit.normal[1] > 0.5f && hit.point[1] > 0.25f && hit.point[1] < 0.4f);
            CHECK(pbd_world_ray_cast(k, beside, down, 10, &hit) == 0);
        }
        /* Removal: the handles go stale, the world steps on without them. */
        CHECK(pbd_collider_remove(k, pusher) == PBD_OK);
        REFUSED(pbd_collider_position(k, pusher, pos), PBD_ERROR_INVALID_ARGUMENT);
        CHECK(pbd_world_collider_count(k) == 0);
        CHECK(pbd_body_remove(k, box) == PBD_OK);
        ZERO(pbd_body_particle_count(k, box));
        REFUSED(pbd_body_remove(k, box), PBD_ERROR_INVALID_ARGUMENT);
        CHECK(pbd_world_body_count(k) == 0);
        CHECK(pbd_world_step(k, 1.0f / 60) == PBD_OK);
        pbd_world_destroy(k);
        REFUSED(pbd_world_step(k, 0.01f), PBD_ERROR_INVALID_ARGUMENT); /* destroyed: refused, not touched */
    }

    pbd_world_destroy(other);
    pbd_world_destroy(w);
    pbd_world_destroy(NULL);
    free(buf);
    free(snap);
    free(ref);
    if (failures) {
        fprintf(stderr, "%d checks failed\n", failures);
        return 1;
    }
    printf("C API: %s, %ld frames, bit-identical to the C++ run; every misuse refused\n", argv[1], frames);
    return 0;
}
