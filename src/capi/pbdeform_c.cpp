// The C API (include/pbdeform/pbdeform.h) over World, the scene loader and Skin: every
// exception becomes a status and this thread's message, and every handle is checked before
// use (worlds against a registry of live ones, ids by the World's own tag and generation).
#include "pbdeform/pbdeform.h"

#include <array>
#include <cmath>
#include <cstring>
#include <memory>
#include <mutex>
#include <new>
#include <optional>
#include <stdexcept>
#include <string>
#include <unordered_set>
#include <vector>

#include "pbdeform/cage.h"
#include "pbdeform/executor.h"
#include "pbdeform/mesh.h"
#include "pbdeform/scene.h"
#include "pbdeform/skin.h"
#include "pbdeform/world.h"

using namespace pbdeform;

struct pbd_world {
    World world;
    std::unique_ptr<TaskExecutor> exec;
    std::vector<std::optional<Skin>> skins;  // by body slot
    std::vector<ColliderId> colliders;       // in creation order
    float frame_dt = 1.0f / 60.0f;
    double duration = 0;

    explicit pbd_world(World w) : world(std::move(w)) {}
};

namespace {

thread_local std::string last_error;

// Live worlds: a destroyed or made-up pointer is refused instead of dereferenced.
std::mutex registry_mutex;
std::unordered_set<const pbd_world*>& registry() {
    static std::unordered_set<const pbd_world*> live;
    return live;
}

struct Failure {
    pbd_status status;
    std::string what;
};

[[noreturn]] void refuse(pbd_status status, std::string what) { throw Failure{status, std::move(what)}; }

template <class W>
W& checked(W* w, const char* fn) {
    if (!w) refuse(PBD_ERROR_INVALID_ARGUMENT, std::string(fn) + ": the world is null");
    std::lock_guard lock(registry_mutex);
    if (!registry().count(w)) refuse(PBD_ERROR_INVALID_ARGUMENT, std::string(fn) + ": not a live world (destroyed, or never made)");
    return *w;
}

void require(bool ok, const char* fn, const std::string& what) {
    if (!ok) refuse(PBD_ERROR_INVALID_ARGUMENT, std::string(fn) + ": " + what);
}

template <class P>
P* nonnull(P* p, const char* fn, const char* name) {
    require(p != nullptr, fn, std::string(name) + " is null");
    return p;
}

void note(const std::string& what) noexcept {
    try {
        last_error = what;
    } catch (...) {  // no memory for the message: keep the status at least
        last_error.clear();
    }
}

// For int-returning calls: f's failure as a status and this thread's message.
template <class F>
int status_of(const char* fn, F&& f) noexcept {
    last_error.clear();
    const std::string name = fn;
    try {
        f();
        return PBD_OK;
    } catch (const Failure& e) {
        note(e.what);
        return e.status;
    } catch (const std::invalid_argument& e) {
        note(name + ": " + e.what());
        return PBD_ERROR_INVALID_ARGUMENT;
    } catch (const std::logic_error& e) {
        note(name + ": " + e.what());
        return PBD_ERROR_WRONG_STATE;
    } catch (const std::bad_alloc&) {
        note(name + ": out of memory");
        return PBD_ERROR_OUT_OF_MEMORY;
    } catch (const std::exception& e) {
        note(name + ": " + e.what());
        return PBD_ERROR_INTERNAL;
    } catch (...) {
        note(name + ": unknown error");
        return PBD_ERROR_INTERNAL;
    }
}

// For calls that return a value: on_error when f fails.
template <class R, class F>
R guarded(const char* fn, R on_error, F&& f) noexcept {
    R out = on_error;
    status_of(fn, [&] { out = f(); });
    return out;
}

template <class Tag>
std::uint64_t handle_of(Id<Tag> id) {
    return id.is_null() ? 0 : (std::uint64_t(id.generation) << 32) | id.index;
}
BodyId body_id(pbd_body b) { return {std::uint32_t(b & 0xFFFFFFFFu), std::uint32_t(b >> 32)}; }
ColliderId collider_id(pbd_collider c) { return {std::uint32_t(c & 0xFFFFFFFFu), std::uint32_t(c >> 32)}; }

Vec3 vec3(const float* p, const char* fn, const char* name) {
    nonnull(p, fn, name);
    const Vec3 v{p[0], p[1], p[2]};
    require(is_finite(v), fn, std::string(name) + " must be finite");
    return v;
}
void put(float* out, Vec3 v) { out[0] = v.x, out[1] = v.y, out[2] = v.z; }

void check_buffer(std::size_t count, std::size_t needed, const char* fn) {
    if (count < needed)
        refuse(PBD_ERROR_BUFFER_TOO_SMALL, std::string(fn) + ": the buffer holds " + std::to_string(count) + ", " +
                                               std::to_string(needed) + " needed");
}

const Skin& skin_of(const pbd_world& w, pbd_body b, const char* fn) {
    const BodyId id = body_id(b);
    (void)w.world.particle_count(id);  // checks the id
    if (id.index >= w.skins.size() || !w.skins[id.index])
        refuse(PBD_ERROR_WRONG_STATE, std::string(fn) + ": the body has no skin");
    return *w.skins[id.index];
}

pbd_world* publish(std::unique_ptr<pbd_world> w) {
    std::lock_guard lock(registry_mutex);
    registry().insert(w.get());
    return w.release();
}

void use_threads(pbd_world& w, int threads) {
    if (threads == 1) return;
    w.exec = make_tbb_executor(threads);
    w.world.set_executor(w.exec.get());
}

}  // namespace

// The definitions take C linkage from the header's declarations.
const char* pbd_version(void) {
    last_error.clear();
    return PBDEFORM_VERSION;
}
const char* pbd_last_error(void) { return last_error.c_str(); }
void pbd_clear_error(void) { last_error.clear(); }

pbd_world_settings pbd_world_settings_default(void) {
    const WorldSettings d;
    pbd_world_settings s{};
    s.substeps = d.substeps;
    s.iterations = d.iterations;
    s.gravity[0] = d.gravity.x, s.gravity[1] = d.gravity.y, s.gravity[2] = d.gravity.z;
    s.seed = d.seed;
    s.threads = 1;
    return s;
}

pbd_world* pbd_world_load(const char* scene_path) {
    return guarded("pbd_world_load", static_cast<pbd_world*>(nullptr), [&]() -> pbd_world* {
        nonnull(scene_path, "pbd_world_load", "scene_path");
        io::SceneResult r = io::load_scene(scene_path);
        if (!r.ok()) {
            std::string all;
            for (const auto& e : r.errors) all += (all.empty() ? "" : "\n") + e;
            refuse(PBD_ERROR_INVALID_ARGUMENT, all);
        }
        const io::Scene& scene = *r.scene;
        auto w = std::make_unique<pbd_world>(io::make_world(scene));
        w->frame_dt = scene.solver.dt;
        w->duration = scene.duration;
        use_threads(*w, scene.solver.threads);
        for (std::size_t i = 0; i < w->world.collider_count(); ++i) w->colliders.push_back(w->world.collider_at(i));
        w->skins.resize(w->world.body_count());
        for (std::size_t b = 0; b < w->skins.size() && b < scene.skins.size(); ++b) {
            if (!scene.skins[b]) continue;
            try {
                w->skins[b].emplace(scene.skins[b]->mesh, w->world, w->world.body_at(b), scene.skins[b]->settings, w->exec.get());
            } catch (const std::invalid_argument& e) {
                refuse(PBD_ERROR_INVALID_ARGUMENT, scene.file.string() + ": /bodies/" + std::to_string(b) + "/skin: " + e.what());
            }
        }
        return publish(std::move(w));
    });
}

pbd_world* pbd_world_create(const pbd_world_settings* settings) {
    return guarded("pbd_world_create", static_cast<pbd_world*>(nullptr), [&]() -> pbd_world* {
        const pbd_world_settings& s = *nonnull(settings, "pbd_world_create", "settings");
        require(s.threads >= 0, "pbd_world_create", "threads must be >= 0");
        WorldSettings ws;
        ws.substeps = s.substeps;
        ws.iterations = s.iterations;
        ws.gravity = vec3(s.gravity, "pbd_world_create", "gravity");
        ws.seed = s.seed;
        auto w = std::make_unique<pbd_world>(World(ws));
        use_threads(*w, s.threads);
        return publish(std::move(w));
    });
}

void pbd_world_destroy(pbd_world* w) {
    if (!w) return;
    {
        std::lock_guard lock(registry_mutex);
        if (!registry().erase(w)) {
            note("pbd_world_destroy: not a live world (destroyed twice?)");
            return;
        }
    }
    delete w;
}

int pbd_world_step(pbd_world* w, float dt) {
    return status_of("pbd_world_step", [&] { checked(w, "pbd_world_step").world.step(dt); });
}

float pbd_world_frame_dt(const pbd_world* w) {
    return guarded("pbd_world_frame_dt", 0.0f, [&] { return checked(w, "pbd_world_frame_dt").frame_dt; });
}
double pbd_world_duration(const pbd_world* w) {
    return guarded("pbd_world_duration", 0.0, [&] { return checked(w, "pbd_world_duration").duration; });
}
double pbd_world_time(const pbd_world* w) {
    return guarded("pbd_world_time", 0.0, [&] { return checked(w, "pbd_world_time").world.time(); });
}
uint32_t pbd_world_body_count(const pbd_world* w) {
    return guarded("pbd_world_body_count", 0u, [&] { return uint32_t(checked(w, "pbd_world_body_count").world.body_count()); });
}
uint32_t pbd_world_collider_count(const pbd_world* w) {
    return guarded("pbd_world_collider_count", 0u, [&] { return uint32_t(checked(w, "pbd_world_collider_count").world.collider_count()); });
}
pbd_body pbd_world_body_at(const pbd_world* w, uint32_t i) {
    return guarded("pbd_world_body_at", pbd_body(0), [&] {
        const pbd_world& c = checked(w, "pbd_world_body_at");
        require(i < c.world.body_count(), "pbd_world_body_at", "index " + std::to_string(i) + " out of range");
        return handle_of(c.world.body_at(i));
    });
}
double pbd_world_kinetic_energy(const pbd_world* w) {
    return guarded("pbd_world_kinetic_energy", 0.0, [&] { return checked(w, "pbd_world_kinetic_energy").world.kinetic_energy(); });
}

int pbd_world_save_snapshot(const pbd_world* w, void* bytes, size_t capacity, size_t* size) {
    return status_of("pbd_world_save_snapshot", [&] {
        const pbd_world& c = checked(w, "pbd_world_save_snapshot");
        nonnull(size, "pbd_world_save_snapshot", "size");
        const std::vector<std::byte> snap = c.world.save_snapshot();
        *size = snap.size();
        if (!bytes) return;
        check_buffer(capacity, snap.size(), "pbd_world_save_snapshot");
        std::memcpy(bytes, snap.data(), snap.size());
    });
}
int pbd_world_restore_snapshot(pbd_world* w, const void* bytes, size_t size) {
    return status_of("pbd_world_restore_snapshot", [&] {
        pbd_world& c = checked(w, "pbd_world_restore_snapshot");
        nonnull(bytes, "pbd_world_restore_snapshot", "bytes");
        c.world.restore_snapshot({static_cast<const std::byte*>(bytes), size});
    });
}

pbd_body pbd_body_find(const pbd_world* w, const char* name) {
    return guarded("pbd_body_find", pbd_body(0), [&]() -> pbd_body {
        const pbd_world& c = checked(w, "pbd_body_find");
        nonnull(name, "pbd_body_find", "name");
        for (std::size_t i = 0; i < c.world.body_count(); ++i) {
            const BodyId id = c.world.body_at(i);
            if (c.world.body_settings(id).name == name) return handle_of(id);
        }
        return 0;
    });
}
const char* pbd_body_name(const pbd_world* w, pbd_body b) {
    return guarded("pbd_body_name", "", [&] { return checked(w, "pbd_body_name").world.body_settings(body_id(b)).name.c_str(); });
}
uint32_t pbd_body_particle_count(const pbd_world* w, pbd_body b) {
    return guarded("pbd_body_particle_count", 0u,
                   [&] { return uint32_t(checked(w, "pbd_body_particle_count").world.particle_count(body_id(b))); });
}

namespace {
template <class Read>
int read_vectors(const pbd_world* w, pbd_body b, float* xyz, uint32_t count, const char* fn, Read read) {
    return status_of(fn, [&] {
        const pbd_world& c = checked(w, fn);
        const BodyId id = body_id(b);
        const std::size_t n = c.world.particle_count(id);
        nonnull(xyz, fn, "xyz");
        check_buffer(count, n, fn);
        // Vec3 is three packed floats: the caller's buffer is read into as it is.
        static_assert(sizeof(Vec3) == 3 * sizeof(float));
        read(c.world, id, std::span<Vec3>(reinterpret_cast<Vec3*>(xyz), n));
    });
}
}  // namespace

int pbd_body_positions(const pbd_world* w, pbd_body b, float* xyz, uint32_t count) {
    return read_vectors(w, b, xyz, count, "pbd_body_positions",
                        [](const World& world, BodyId id, std::span<Vec3> out) { world.positions(id, out); });
}
int pbd_body_velocities(const pbd_world* w, pbd_body b, float* xyz, uint32_t count) {
    return read_vectors(w, b, xyz, count, "pbd_body_velocities",
                        [](const World& world, BodyId id, std::span<Vec3> out) { world.velocities(id, out); });
}
int pbd_body_center_of_mass(const pbd_world* w, pbd_body b, float xyz[3]) {
    return status_of("pbd_body_center_of_mass", [&] {
        const pbd_world& c = checked(w, "pbd_body_center_of_mass");
        const Vec3 p = c.world.center_of_mass(body_id(b));
        put(nonnull(xyz, "pbd_body_center_of_mass", "xyz"), p);
    });
}
float pbd_body_mass(const pbd_world* w, pbd_body b) {
    return guarded("pbd_body_mass", 0.0f, [&] { return checked(w, "pbd_body_mass").world.mass(body_id(b)); });
}
uint32_t pbd_body_broken_link_count(const pbd_world* w, pbd_body b) {
    return guarded("pbd_body_broken_link_count", 0u,
                   [&] { return uint32_t(checked(w, "pbd_body_broken_link_count").world.broken_link_count(body_id(b))); });
}
int pbd_body_set_position(pbd_world* w, pbd_body b, uint32_t particle, const float xyz[3]) {
    return status_of("pbd_body_set_position", [&] {
        pbd_world& c = checked(w, "pbd_body_set_position");
        c.world.set_position(body_id(b), particle, vec3(xyz, "pbd_body_set_position", "xyz"));
    });
}
int pbd_body_apply_impulse(pbd_world* w, pbd_body b, uint32_t particle, const float impulse[3]) {
    return status_of("pbd_body_apply_impulse", [&] {
        pbd_world& c = checked(w, "pbd_body_apply_impulse");
        c.world.apply_impulse(body_id(b), particle, vec3(impulse, "pbd_body_apply_impulse", "impulse"));
    });
}

namespace {
// The fields every body descriptor has, into the settings.
template <class Desc>
void common_body(BodySettings& s, const Desc& d, const char* fn) {
    if (d.name) s.name = d.name;
    s.mass = d.mass;
    s.radius = d.radius;
    s.link_compliance = d.compliance;
    s.velocity = vec3(d.velocity, fn, "velocity");
    s.friction = d.friction;
    s.restitution = d.restitution;
    s.damping = d.damping;
}
pbd_body add_body(pbd_world& w, const BodySettings& s) {
    const BodyId id = w.world.add_body(s);
    w.skins.resize(w.world.body_count());
    return handle_of(id);
}

// A body descriptor with BodySettings' defaults in the fields every descriptor has.
template <class Desc>
Desc body_desc_default() {
    const BodySettings d;
    Desc desc{};
    desc.mass = d.mass, desc.radius = d.radius, desc.compliance = d.link_compliance;
    desc.friction = d.friction, desc.restitution = d.restitution, desc.damping = d.damping;
    return desc;
}

}  // namespace

pbd_lattice_desc pbd_lattice_desc_default(void) {
    pbd_lattice_desc l = body_desc_default<pbd_lattice_desc>();
    l.nx = l.ny = l.nz = 2;
    l.spacing = 0.1f;
    return l;
}

pbd_body pbd_body_add_lattice(pbd_world* w, const pbd_lattice_desc* desc) {
    return guarded("pbd_body_add_lattice", pbd_body(0), [&] {
        const char* fn = "pbd_body_add_lattice";
        pbd_world& c = checked(w, fn);
        const pbd_lattice_desc& d = *nonnull(desc, fn, "desc");
        require(d.nx >= 1 && d.ny >= 1 && d.nz >= 1 && std::uint64_t(d.nx) * d.ny * d.nz <= (1u << 24), fn,
                "nx, ny and nz must be >= 1 and their product at most 2^24");
        require(d.spacing > 0 && std::isfinite(d.spacing), fn, "spacing must be > 0");
        const Vec3 lo = vec3(d.min_corner, fn, "min_corner");
        const Vec3 hi = lo + Vec3{float(d.nx - 1), float(d.ny - 1), float(d.nz - 1)} * d.spacing;
        BodySettings s;
        s.cage = cage::lattice(lo, hi, d.spacing);
        common_body(s, d, fn);
        return add_body(c, s);
    });
}

pbd_particles_desc pbd_particles_desc_default(void) { return body_desc_default<pbd_particles_desc>(); }

pbd_body pbd_body_add_particles(pbd_world* w, const pbd_particles_desc* desc) {
    return guarded("pbd_body_add_particles", pbd_body(0), [&] {
        const char* fn = "pbd_body_add_particles";
        pbd_world& c = checked(w, fn);
        const pbd_particles_desc& d = *nonnull(desc, fn, "desc");
        require(d.particle_count > 0 && d.positions, fn, "needs positions of at least one particle");
        require(d.link_count == 0 || d.links, fn, "links is null but link_count is not 0");
        require(d.fixed_count == 0 || d.fixed, fn, "fixed is null but fixed_count is not 0");
        BodySettings s;
        for (uint32_t i = 0; i < d.particle_count; ++i)
            s.cage.positions.push_back({d.positions[3 * i], d.positions[3 * i + 1], d.positions[3 * i + 2]});
        if (d.masses) s.cage.masses.assign(d.masses, d.masses + d.particle_count);
        for (uint32_t k = 0; k < d.link_count; ++k) s.cage.links.push_back({d.links[2 * k], d.links[2 * k + 1]});
        s.fixed.assign(d.fixed, d.fixed + d.fixed_count);
        common_body(s, d, fn);
        return add_body(c, s);
    });
}

pbd_mesh_cage_desc pbd_mesh_cage_desc_default(void) {
    pbd_mesh_cage_desc m = body_desc_default<pbd_mesh_cage_desc>();
    m.spacing = 0.05f;
    m.cover = 1;
    m.skin = 1;
    return m;
}

pbd_body pbd_body_add_mesh_cage(pbd_world* w, const pbd_mesh_cage_desc* desc) {
    return guarded("pbd_body_add_mesh_cage", pbd_body(0), [&] {
        const char* fn = "pbd_body_add_mesh_cage";
        pbd_world& c = checked(w, fn);
        const pbd_mesh_cage_desc& d = *nonnull(desc, fn, "desc");
        require(d.vertex_count > 0 && d.vertices, fn, "needs vertices");
        require(d.index_count >= 3 && d.index_count % 3 == 0 && d.indices, fn, "needs triangles (indices, a multiple of 3)");
        require(d.spacing > 0 && std::isfinite(d.spacing), fn, "spacing must be > 0");
        Mesh m;
        for (uint32_t i = 0; i < d.vertex_count; ++i) m.positions.push_back({d.vertices[3 * i], d.vertices[3 * i + 1], d.vertices[3 * i + 2]});
        m.indices.assign(d.indices, d.indices + d.index_count);
        for (std::uint32_t i : m.indices) require(i < d.vertex_count, fn, "index " + std::to_string(i) + " out of range");
        compute_normals(m);
        BodySettings s;
        s.cage = cage::from_mesh(m, d.spacing, 26, false, d.cover != 0).cage;
        common_body(s, d, fn);
        // The skin binds before the body joins, so a bad mesh leaves the world as it was.
        std::optional<Skin> skin;
        if (d.skin) {
            std::vector<std::array<std::uint32_t, 2>> links(s.cage.links.begin(), s.cage.links.end());
            skin.emplace(m, std::span<const Vec3>(s.cage.positions), std::span<const std::array<std::uint32_t, 2>>(links), SkinSettings{},
                         c.exec.get());
        }
        const pbd_body b = add_body(c, s);
        if (skin) c.skins[body_id(b).index] = std::move(skin);
        return b;
    });
}

int pbd_body_remove(pbd_world* w, pbd_body b) {
    return status_of("pbd_body_remove", [&] {
        pbd_world& c = checked(w, "pbd_body_remove");
        const BodyId id = body_id(b);
        c.world.remove_body(id);
        if (id.index < c.skins.size()) c.skins[id.index].reset();
    });
}

uint32_t pbd_body_skin_vertex_count(const pbd_world* w, pbd_body b) {
    return guarded("pbd_body_skin_vertex_count", 0u, [&] {
        return uint32_t(skin_of(checked(w, "pbd_body_skin_vertex_count"), b, "pbd_body_skin_vertex_count").vertex_count());
    });
}
uint32_t pbd_body_skin_index_count(const pbd_world* w, pbd_body b) {
    return guarded("pbd_body_skin_index_count", 0u, [&] {
        return uint32_t(skin_of(checked(w, "pbd_body_skin_index_count"), b, "pbd_body_skin_index_count").mesh().indices.size());
    });
}
int pbd_body_skin_vertices(pbd_world* w, pbd_body b, float* xyz, uint32_t count) {
    return status_of("pbd_body_skin_vertices", [&] {
        const char* fn = "pbd_body_skin_vertices";
        pbd_world& c = checked(w, fn);
        const Skin& k = skin_of(c, b, fn);
        nonnull(xyz, fn, "xyz");
        check_buffer(count, k.vertex_count(), fn);
        Skin& skin = *c.skins[body_id(b).index];
        skin.update(c.world, body_id(b), c.exec.get());
        std::memcpy(xyz, skin.positions().data(), skin.vertex_count() * sizeof(Vec3));
    });
}
int pbd_body_skin_normals(const pbd_world* w, pbd_body b, float* xyz, uint32_t count) {
    return status_of("pbd_body_skin_normals", [&] {
        const char* fn = "pbd_body_skin_normals";
        const Skin& k = skin_of(checked(w, fn), b, fn);
        nonnull(xyz, fn, "xyz");
        check_buffer(count, k.normals().size(), fn);
        std::memcpy(xyz, k.normals().data(), k.normals().size() * sizeof(Vec3));
    });
}
int pbd_body_skin_indices(const pbd_world* w, pbd_body b, uint32_t* indices, uint32_t count) {
    return status_of("pbd_body_skin_indices", [&] {
        const char* fn = "pbd_body_skin_indices";
        const Skin& k = skin_of(checked(w, fn), b, fn);
        nonnull(indices, fn, "indices");
        check_buffer(count, k.mesh().indices.size(), fn);
        std::memcpy(indices, k.mesh().indices.data(), k.mesh().indices.size() * sizeof(uint32_t));
    });
}
int pbd_body_set_skin(pbd_world* w, pbd_body b, const float* xyz, uint32_t vertex_count, const uint32_t* indices,
                      uint32_t index_count) {
    return status_of("pbd_body_set_skin", [&] {
        const char* fn = "pbd_body_set_skin";
        pbd_world& c = checked(w, fn);
        const BodyId id = body_id(b);
        (void)c.world.particle_count(id);
        require(vertex_count > 0 && xyz, fn, "needs at least one vertex");
        require(index_count % 3 == 0 && (index_count == 0 || indices), fn, "indices must be triangles (a multiple of 3)");
        Mesh m;
        for (uint32_t i = 0; i < vertex_count; ++i) m.positions.push_back({xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]});
        m.indices.assign(indices, indices + index_count);
        compute_normals(m);
        Skin skin(m, c.world, id, {}, c.exec.get());  // throws before anything changes
        c.skins.resize(c.world.body_count());
        c.skins[id.index].emplace(std::move(skin));
    });
}

pbd_collider_desc pbd_collider_desc_default(void) {
    const ColliderSettings d;
    pbd_collider_desc c{};
    c.shape = PBD_SHAPE_SPHERE;
    c.motion = PBD_MOTION_FIXED;
    c.rotation[0] = 1;
    c.normal[1] = 1;
    c.radius = 0.5f;
    c.half_extents[0] = c.half_extents[1] = c.half_extents[2] = 0.5f;
    c.half_height = 0.5f;
    c.friction = d.friction, c.restitution = d.restitution;
    c.mass = 1;
    return c;
}

pbd_collider pbd_collider_add(pbd_world* w, const pbd_collider_desc* desc) {
    return guarded("pbd_collider_add", pbd_collider(0), [&] {
        const char* fn = "pbd_collider_add";
        pbd_world& c = checked(w, fn);
        const pbd_collider_desc& d = *nonnull(desc, fn, "desc");
        ColliderSettings s;
        const Vec3 p = vec3(d.position, fn, "position");
        const Quat q{d.rotation[0], d.rotation[1], d.rotation[2], d.rotation[3]};
        const float q2 = q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z;
        require(q2 > 1e-12f && std::isfinite(q2), fn, "rotation must be a finite, non-zero quaternion");
        const Quat r = normalize(q);
        switch (d.shape) {
            case PBD_SHAPE_PLANE: {
                const Vec3 n = vec3(d.normal, fn, "normal");
                require(length(n) > 0, fn, "a plane's normal must not be zero");
                s.shape = Plane{normalize(n), dot(normalize(n), p)};
                break;
            }
            case PBD_SHAPE_SPHERE: s.shape = Sphere{p, d.radius}; break;
            case PBD_SHAPE_BOX: s.shape = Box{p, vec3(d.half_extents, fn, "half_extents"), r}; break;
            case PBD_SHAPE_CAPSULE: {
                require(d.half_height >= 0 && std::isfinite(d.half_height), fn, "half_height must be >= 0");
                const Vec3 axis = rotate(r, Vec3{0, d.half_height, 0});
                s.shape = Capsule{p - axis, p + axis, d.radius};
                break;
            }
            default: refuse(PBD_ERROR_INVALID_ARGUMENT, std::string(fn) + ": unknown shape " + std::to_string(int(d.shape)));
        }
        switch (d.motion) {
            case PBD_MOTION_FIXED: s.motion = Motion::fixed; break;
            case PBD_MOTION_DYNAMIC: s.motion = Motion::dynamic; break;
            case PBD_MOTION_KINEMATIC: s.motion = Motion::kinematic; break;
            default: refuse(PBD_ERROR_INVALID_ARGUMENT, std::string(fn) + ": unknown motion " + std::to_string(int(d.motion)));
        }
        s.friction = d.friction, s.restitution = d.restitution, s.mass = d.mass;
        s.velocity = vec3(d.velocity, fn, "velocity");
        s.angular_velocity = vec3(d.angular_velocity, fn, "angular_velocity");
        const ColliderId id = c.world.add_collider(s);
        c.colliders.push_back(id);
        return handle_of(id);
    });
}

int pbd_collider_remove(pbd_world* w, pbd_collider c) {
    return status_of("pbd_collider_remove", [&] { checked(w, "pbd_collider_remove").world.remove_collider(collider_id(c)); });
}

pbd_collider pbd_collider_find(const pbd_world* w, uint32_t scene_index) {
    return guarded("pbd_collider_find", pbd_collider(0), [&]() -> pbd_collider {
        const pbd_world& c = checked(w, "pbd_collider_find");
        require(scene_index < c.colliders.size(), "pbd_collider_find",
                "index " + std::to_string(scene_index) + " out of range (" + std::to_string(c.colliders.size()) + " colliders)");
        return handle_of(c.colliders[scene_index]);
    });
}

int pbd_collider_set_kinematic_target(pbd_world* w, pbd_collider c, const float position[3], const float rotation_wxyz[4],
                                      float dt) {
    return status_of("pbd_collider_set_kinematic_target", [&] {
        const char* fn = "pbd_collider_set_kinematic_target";
        pbd_world& x = checked(w, fn);
        const Vec3 p = vec3(position, fn, "position");
        nonnull(rotation_wxyz, fn, "rotation");
        x.world.set_kinematic_target(collider_id(c), p, Quat{rotation_wxyz[0], rotation_wxyz[1], rotation_wxyz[2], rotation_wxyz[3]},
                                     dt);
    });
}
int pbd_collider_position(const pbd_world* w, pbd_collider c, float position[3]) {
    return status_of("pbd_collider_position", [&] {
        const ColliderState st = checked(w, "pbd_collider_position").world.collider_state(collider_id(c));
        put(nonnull(position, "pbd_collider_position", "position"), st.position);
    });
}
int pbd_collider_rotation(const pbd_world* w, pbd_collider c, float rotation_wxyz[4]) {
    return status_of("pbd_collider_rotation", [&] {
        const ColliderState st = checked(w, "pbd_collider_rotation").world.collider_state(collider_id(c));
        float* q = nonnull(rotation_wxyz, "pbd_collider_rotation", "rotation");
        q[0] = st.rotation.w, q[1] = st.rotation.x, q[2] = st.rotation.y, q[3] = st.rotation.z;
    });
}
int pbd_collider_velocity(const pbd_world* w, pbd_collider c, float linear[3], float angular[3]) {
    return status_of("pbd_collider_velocity", [&] {
        const ColliderState st = checked(w, "pbd_collider_velocity").world.collider_state(collider_id(c));
        put(nonnull(linear, "pbd_collider_velocity", "linear"), st.velocity);
        put(nonnull(angular, "pbd_collider_velocity", "angular"), st.angular_velocity);
    });
}
int pbd_collider_impulse(const pbd_world* w, pbd_collider c, float linear[3], float angular[3]) {
    return status_of("pbd_collider_impulse", [&] {
        const ColliderImpulse j = checked(w, "pbd_collider_impulse").world.collider_impulse(collider_id(c));
        put(nonnull(linear, "pbd_collider_impulse", "linear"), j.linear);
        put(nonnull(angular, "pbd_collider_impulse", "angular"), j.angular);
    });
}

int pbd_world_ray_cast(const pbd_world* w, const float origin[3], const float direction[3], float max_distance,
                       pbd_ray_hit* hit) {
    int hit_status = 0;
    const int st = status_of("pbd_world_ray_cast", [&] {
        const char* fn = "pbd_world_ray_cast";
        const pbd_world& c = checked(w, fn);
        nonnull(hit, fn, "hit");
        const auto h = c.world.ray_cast(vec3(origin, fn, "origin"), vec3(direction, fn, "direction"), max_distance);
        if (!h) return;
        hit_status = 1;
        hit->body = handle_of(h->body);
        hit->particle = h->particle;
        hit->triangle = h->triangle;
        hit->distance = h->distance;
        put(hit->point, h->point);
        put(hit->normal, h->normal);
    });
    return st != PBD_OK ? st : hit_status;
}

uint32_t pbd_world_contact_event_count(const pbd_world* w) {
    return guarded("pbd_world_contact_event_count", 0u,
                   [&] { return uint32_t(checked(w, "pbd_world_contact_event_count").world.contact_events().size()); });
}
int pbd_world_contact_events(const pbd_world* w, pbd_contact_event* events, uint32_t count) {
    return status_of("pbd_world_contact_events", [&] {
        const auto& ev = checked(w, "pbd_world_contact_events").world.contact_events();
        if (ev.empty()) return;
        nonnull(events, "pbd_world_contact_events", "events");
        check_buffer(count, ev.size(), "pbd_world_contact_events");
        for (std::size_t i = 0; i < ev.size(); ++i) {
            pbd_contact_event& e = events[i];
            e.collider = handle_of(ev[i].collider), e.body = handle_of(ev[i].body);
            put(e.point, ev[i].point), put(e.impulse, ev[i].impulse);
            e.approach_speed = ev[i].approach_speed, e.kind = std::uint32_t(ev[i].kind);
        }
    });
}

uint32_t pbd_world_event_count(const pbd_world* w) {
    return guarded("pbd_world_event_count", 0u, [&] { return uint32_t(checked(w, "pbd_world_event_count").world.events().size()); });
}
int pbd_world_events(const pbd_world* w, pbd_link_event* events, uint32_t count) {
    return status_of("pbd_world_events", [&] {
        const auto& ev = checked(w, "pbd_world_events").world.events();
        if (ev.empty()) return;
        nonnull(events, "pbd_world_events", "events");
        check_buffer(count, ev.size(), "pbd_world_events");
        for (std::size_t i = 0; i < ev.size(); ++i)
            events[i] = {ev[i].time, handle_of(ev[i].body), ev[i].link, std::uint32_t(ev[i].kind)};
    });
}
