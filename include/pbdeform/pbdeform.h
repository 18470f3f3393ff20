/* The pbdeform C API: plain C99 over the C++ World, for engines and languages that cannot
 * call C++ (C#/Unity, Python, Rust, Godot). Conventions:
 *  - Handles: a pbd_world pointer; bodies and colliders are 64-bit ids, 0 for none. An id
 *    from another world, or of something removed, is refused (never dereferenced).
 *  - Errors: functions that return int return PBD_OK (0) or a negative pbd_status; those that
 *    return a handle or a count return 0 on error. Either way pbd_last_error() then says
 *    why, for the calling thread, and the world is left as it was. Every call clears the
 *    message first, so "" after a call means it succeeded. No C++ exception crosses this
 *    interface.
 *  - Buffers are the caller's: `count` is how many elements (xyz triples for positions) the
 *    buffer holds, and must be at least what the call writes.
 *  - Units: SI (m, kg, s); rotations as quaternions w, x, y, z.
 *  - A world may be used from one thread at a time; different worlds from different threads.
 */
#ifndef PBDEFORM_PBDEFORM_H
#define PBDEFORM_PBDEFORM_H

#include <stddef.h>
#include <stdint.h>

#include "pbdeform/version.h"

#if defined(_WIN32) && defined(PBDEFORM_BUILDING)
#define PBD_API __declspec(dllexport)
#elif defined(_WIN32)
#define PBD_API __declspec(dllimport)
#elif defined(__GNUC__)
#define PBD_API __attribute__((visibility("default")))
#else
#define PBD_API
#endif

#ifdef __cplusplus
extern "C" {
#endif

typedef struct pbd_world pbd_world;
typedef uint64_t pbd_body;     /* 0: none */
typedef uint64_t pbd_collider; /* 0: none */

typedef enum pbd_status {
    PBD_OK = 0,
    PBD_ERROR_INVALID_ARGUMENT = -1, /* null, stale or foreign handle, NaN, dt <= 0, bad scene */
    PBD_ERROR_BUFFER_TOO_SMALL = -2, /* count below what the call writes */
    PBD_ERROR_WRONG_STATE = -3,      /* e.g. called from inside a step, or no skin */
    PBD_ERROR_OUT_OF_MEMORY = -4,
    PBD_ERROR_INTERNAL = -5
} pbd_status;

/* The library's version, e.g. "0.1.0" (PBDEFORM_VERSION of the build). */
PBD_API const char* pbd_version(void);
/* The message of this thread's last call if it failed, else "". */
PBD_API const char* pbd_last_error(void);
PBD_API void pbd_clear_error(void);

/* ---- Worlds ---------------------------------------------------------------------------- */

typedef struct pbd_world_settings {
    int32_t substeps;   /* >= 1 (10) */
    int32_t iterations; /* >= 1 (1) */
    float gravity[3];   /* m/s^2 (0, -9.81, 0) */
    uint64_t seed;      /* colour order seed */
    int32_t threads;    /* 1: serial, 0: all cores, n: n workers (results are the same) */
} pbd_world_settings;

/* The defaults of an empty world. */
PBD_API pbd_world_settings pbd_world_settings_default(void);
/* A world as a scene file describes it (bodies, skins, colliders, solver). NULL on error. */
PBD_API pbd_world* pbd_world_load(const char* scene_path);
/* An empty world. NULL on error. */
PBD_API pbd_world* pbd_world_create(const pbd_world_settings* settings);
/* Null is ignored. */
PBD_API void pbd_world_destroy(pbd_world* w);

PBD_API int pbd_world_step(pbd_world* w, float dt);
/* The scene's frame length (solver/dt) and duration (s); 1/60 and 0 for a created world. */
PBD_API float pbd_world_frame_dt(const pbd_world* w);
PBD_API double pbd_world_duration(const pbd_world* w);
PBD_API double pbd_world_time(const pbd_world* w);
PBD_API uint32_t pbd_world_body_count(const pbd_world* w);
PBD_API uint32_t pbd_world_collider_count(const pbd_world* w);
/* Bodies and colliders in creation (scene) order, i < count; 0 when out of range. */
PBD_API pbd_body pbd_world_body_at(const pbd_world* w, uint32_t i);
PBD_API double pbd_world_kinetic_energy(const pbd_world* w);

/* Snapshots of the whole runtime state, restorable into a world made the same way. With
 * bytes NULL, *size receives the size needed; else capacity is the buffer's size. */
PBD_API int pbd_world_save_snapshot(const pbd_world* w, void* bytes, size_t capacity, size_t* size);
PBD_API int pbd_world_restore_snapshot(pbd_world* w, const void* bytes, size_t size);

/* ---- Bodies ---------------------------------------------------------------------------- */

/* The first body of that name; 0 when none. */
PBD_API pbd_body pbd_body_find(const pbd_world* w, const char* name);
/* The body's name ("" when none, or on error); valid while the world lives. */
PBD_API const char* pbd_body_name(const pbd_world* w, pbd_body b);
PBD_API uint32_t pbd_body_particle_count(const pbd_world* w, pbd_body b);
/* count: xyz triples the buffer holds, >= the particle count. */
PBD_API int pbd_body_positions(const pbd_world* w, pbd_body b, float* xyz, uint32_t count);
PBD_API int pbd_body_velocities(const pbd_world* w, pbd_body b, float* xyz, uint32_t count);
PBD_API int pbd_body_center_of_mass(const pbd_world* w, pbd_body b, float xyz[3]);
PBD_API float pbd_body_mass(const pbd_world* w, pbd_body b);
PBD_API uint32_t pbd_body_broken_link_count(const pbd_world* w, pbd_body b);
PBD_API int pbd_body_set_position(pbd_world* w, pbd_body b, uint32_t particle, const float xyz[3]);
PBD_API int pbd_body_apply_impulse(pbd_world* w, pbd_body b, uint32_t particle, const float impulse[3]);

/* A lattice body: a box of nx * ny * nz particles, spacing apart, from min_corner, linked to
 * its 26 neighbours. mass: total kg; compliance: of every link (m/N, 0 rigid). */
typedef struct pbd_lattice_desc {
    const char* name;
    float min_corner[3];
    uint32_t nx, ny, nz;
    float spacing;
    float mass;
    float radius;     /* particles' collision radius (m) */
    float compliance; /* links (m/N) */
    float velocity[3];
    float friction, restitution, damping;
} pbd_lattice_desc;
PBD_API pbd_lattice_desc pbd_lattice_desc_default(void);
PBD_API pbd_body pbd_body_add_lattice(pbd_world* w, const pbd_lattice_desc* desc);

/* A body from explicit particles and links (pairs of indices). masses: one per particle, or
 * NULL to spread mass evenly. fixed: indices of pinned particles (may be NULL if 0). */
typedef struct pbd_particles_desc {
    const char* name;
    const float* positions; /* xyz * particle_count */
    uint32_t particle_count;
    const float* masses;
    float mass;
    const uint32_t* links; /* 2 * link_count */
    uint32_t link_count;
    const uint32_t* fixed;
    uint32_t fixed_count;
    float radius, compliance;
    float velocity[3];
    float friction, restitution, damping;
} pbd_particles_desc;
PBD_API pbd_particles_desc pbd_particles_desc_default(void);
PBD_API pbd_body pbd_body_add_particles(pbd_world* w, const pbd_particles_desc* desc);

/* A body voxelised from a closed triangle mesh (particles on the grid points inside it,
 * `spacing` apart, linked to their 26 neighbours; with `cover`, every corner of each cell
 * the solid reaches, so thin parts get whole cells), and, with `skin`, that mesh bound to it
 * as its skin. Other fields as pbd_lattice_desc. */
typedef struct pbd_mesh_cage_desc {
    const char* name;
    const float* vertices; /* xyz * vertex_count */
    uint32_t vertex_count;
    const uint32_t* indices; /* 3 per triangle */
    uint32_t index_count;
    float spacing;
    int32_t cover, skin;
    float mass, radius, compliance;
    float velocity[3];
    float friction, restitution, damping;
} pbd_mesh_cage_desc;
PBD_API pbd_mesh_cage_desc pbd_mesh_cage_desc_default(void);
PBD_API pbd_body pbd_body_add_mesh_cage(pbd_world* w, const pbd_mesh_cage_desc* desc);

/* Take a body or collider out; its handle (and every copy) is stale from then on. The others
 * step on exactly as in a world that never had it. */
PBD_API int pbd_body_remove(pbd_world* w, pbd_body b);

/* ---- Skins (render meshes bound to a body) ---------------------------------------------- */

/* 0 when the body has no skin (pbd_last_error says so, or why the handle is bad). */
PBD_API uint32_t pbd_body_skin_vertex_count(const pbd_world* w, pbd_body b);
PBD_API uint32_t pbd_body_skin_index_count(const pbd_world* w, pbd_body b);
/* Deform the skin to the body's particles now and write its vertices (normals). */
PBD_API int pbd_body_skin_vertices(pbd_world* w, pbd_body b, float* xyz, uint32_t count);
/* The normals of the last pbd_body_skin_vertices. */
PBD_API int pbd_body_skin_normals(const pbd_world* w, pbd_body b, float* xyz, uint32_t count);
PBD_API int pbd_body_skin_indices(const pbd_world* w, pbd_body b, uint32_t* indices, uint32_t count);
/* Bind a render mesh (triangles) to a body: up to 4 particles a vertex. */
PBD_API int pbd_body_set_skin(pbd_world* w, pbd_body b, const float* xyz, uint32_t vertex_count, const uint32_t* indices,
                              uint32_t index_count);

/* ---- Colliders -------------------------------------------------------------------------- */

typedef enum pbd_shape { PBD_SHAPE_PLANE = 0, PBD_SHAPE_SPHERE = 1, PBD_SHAPE_BOX = 2, PBD_SHAPE_CAPSULE = 3 } pbd_shape;
typedef enum pbd_motion { PBD_MOTION_FIXED = 0, PBD_MOTION_DYNAMIC = 1, PBD_MOTION_KINEMATIC = 2 } pbd_motion;

typedef struct pbd_collider_desc {
    pbd_shape shape;
    pbd_motion motion;
    float position[3];     /* centre (sphere, box), segment midpoint (capsule), a point (plane) */
    float rotation[4];     /* w, x, y, z (box, capsule) */
    float normal[3];       /* plane */
    float radius;          /* sphere, capsule */
    float half_extents[3]; /* box */
    float half_height;     /* capsule: half the segment, along its local y */
    float friction, restitution;
    float mass; /* dynamic */
    float velocity[3], angular_velocity[3];
} pbd_collider_desc;
PBD_API pbd_collider_desc pbd_collider_desc_default(void);
PBD_API pbd_collider pbd_collider_add(pbd_world* w, const pbd_collider_desc* desc);
PBD_API int pbd_collider_remove(pbd_world* w, pbd_collider c);

/* The collider made scene_index-th (its place in the scene's "colliders", then those added),
 * removed ones included (their handles are stale); 0 when none. */
PBD_API pbd_collider pbd_collider_find(const pbd_world* w, uint32_t scene_index);
/* Kinematic colliders: over the next step, move to this pose dt seconds ahead. */
PBD_API int pbd_collider_set_kinematic_target(pbd_world* w, pbd_collider c, const float position[3],
                                              const float rotation_wxyz[4], float dt);
PBD_API int pbd_collider_position(const pbd_world* w, pbd_collider c, float position[3]);
PBD_API int pbd_collider_rotation(const pbd_world* w, pbd_collider c, float rotation_wxyz[4]);
PBD_API int pbd_collider_velocity(const pbd_world* w, pbd_collider c, float linear[3], float angular[3]);
/* What the soft bodies gave a moving collider in the last step: linear (N s) and angular
 * (N m s, about its centre) impulse, for the host engine's copy of the body. */
PBD_API int pbd_collider_impulse(const pbd_world* w, pbd_collider c, float linear[3], float angular[3]);

/* ---- Queries and events ----------------------------------------------------------------- */

typedef struct pbd_ray_hit {
    pbd_body body;
    uint32_t particle;
    int32_t triangle; /* surface triangle, -1: a particle's sphere */
    float distance;
    float point[3], normal[3];
} pbd_ray_hit;
/* 1 and *hit filled when the ray hits a body within max_distance, 0 when not, < 0 on error. */
PBD_API int pbd_world_ray_cast(const pbd_world* w, const float origin[3], const float direction[3], float max_distance,
                               pbd_ray_hit* hit);

typedef struct pbd_link_event {
    double time;
    pbd_body body;
    uint32_t link; /* index into the body's original links */
    uint32_t kind; /* 0: broke */
} pbd_link_event;
/* Events of the last step. */
PBD_API uint32_t pbd_world_event_count(const pbd_world* w);
PBD_API int pbd_world_events(const pbd_world* w, pbd_link_event* events, uint32_t count);

/* A soft body and a collider in touch during the last step, one per pair (World::contact_events). */
typedef struct pbd_contact_event {
    pbd_collider collider;
    pbd_body body;
    float point[3];       /* the contacts' points weighted by their impulses */
    float impulse[3];     /* what the collider gave the body over the step (N s) */
    float approach_speed; /* the fastest a particle closed on the collider as it touched (m/s) */
    uint32_t kind;        /* 0: began, 1: persisted, 2: ended (point and impulse zero) */
} pbd_contact_event;
PBD_API uint32_t pbd_world_contact_event_count(const pbd_world* w);
PBD_API int pbd_world_contact_events(const pbd_world* w, pbd_contact_event* events, uint32_t count);

#ifdef __cplusplus
}
#endif

#endif /* PBDEFORM_PBDEFORM_H */
