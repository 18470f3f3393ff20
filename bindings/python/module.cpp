// The Python module `pbdeform`, over the C API (so it computes exactly what C and C# do).
// Arrays come back as NumPy arrays of shape (n, 3), filled in place by the library (one
// write, no intermediate copy). Errors: ValueError with the library's message (bad scene,
// bad argument, short buffer), RuntimeError for a wrong state, MemoryError.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "pbdeform/pbdeform.h"

namespace py = pybind11;

namespace {

void check(int rc) {
    if (rc >= 0) return;
    const std::string what = pbd_last_error();
    if (rc == PBD_ERROR_OUT_OF_MEMORY) throw std::bad_alloc();
    if (rc == PBD_ERROR_WRONG_STATE) throw std::runtime_error(what);
    throw py::value_error(what);
}
// Calls that return 0 for both "nothing" and an error: an error leaves a message.
template <class T>
T checked_value(T v) {
    if (v == 0 && pbd_last_error()[0] != '\0') check(PBD_ERROR_INVALID_ARGUMENT);
    return v;
}

std::array<float, 3> vec3(const py::sequence& s, const char* name) {
    if (py::len(s) != 3) throw py::value_error(std::string(name) + ": expected 3 numbers");
    return {s[0].cast<float>(), s[1].cast<float>(), s[2].cast<float>()};
}

class PyWorld {
public:
    explicit PyWorld(pbd_world* w) : w_(w) {}
    PyWorld(const PyWorld&) = delete;
    PyWorld& operator=(const PyWorld&) = delete;
    ~PyWorld() { pbd_world_destroy(w_); }

    static std::unique_ptr<PyWorld> load(const std::string& path) {
        pbd_world* w = pbd_world_load(path.c_str());
        if (!w) throw py::value_error(pbd_last_error());
        return std::make_unique<PyWorld>(w);
    }
    static std::unique_ptr<PyWorld> create(int substeps, int iterations, const py::sequence& gravity, std::uint64_t seed,
                                           int threads) {
        pbd_world_settings s = pbd_world_settings_default();
        s.substeps = substeps, s.iterations = iterations, s.seed = seed, s.threads = threads;
        const auto g = vec3(gravity, "gravity");
        s.gravity[0] = g[0], s.gravity[1] = g[1], s.gravity[2] = g[2];
        pbd_world* w = pbd_world_create(&s);
        if (!w) throw py::value_error(pbd_last_error());
        return std::make_unique<PyWorld>(w);
    }

    void step(std::optional<float> dt, int frames) {
        const float d = dt.value_or(pbd_world_frame_dt(w_));
        py::gil_scoped_release unlocked;  // the world is this object's alone
        for (int f = 0; f < frames; ++f) {
            const int rc = pbd_world_step(w_, d);
            if (rc != PBD_OK) {
                py::gil_scoped_acquire locked;
                check(rc);
            }
        }
    }

    // A body by name or by index.
    pbd_body body(const py::object& which) const {
        if (py::isinstance<py::str>(which)) {
            const std::string name = which.cast<std::string>();
            const pbd_body b = pbd_body_find(w_, name.c_str());
            if (b == 0) throw py::value_error("no body named '" + name + "'");
            return b;
        }
        return checked_value(pbd_world_body_at(w_, which.cast<std::uint32_t>()));
    }
    pbd_collider collider(std::uint32_t i) const { return checked_value(pbd_collider_find(w_, i)); }

    py::array_t<float> positions(const py::object& which) const {
        const pbd_body b = body(which);
        const std::uint32_t n = checked_value(pbd_body_particle_count(w_, b));
        py::array_t<float> out({py::ssize_t(n), py::ssize_t(3)});
        check(pbd_body_positions(w_, b, out.mutable_data(), n));
        return out;
    }
    py::array_t<float> velocities(const py::object& which) const {
        const pbd_body b = body(which);
        const std::uint32_t n = checked_value(pbd_body_particle_count(w_, b));
        py::array_t<float> out({py::ssize_t(n), py::ssize_t(3)});
        check(pbd_body_velocities(w_, b, out.mutable_data(), n));
        return out;
    }
    py::array_t<float> skin_vertices(const py::object& which) {
        const pbd_body b = body(which);
        const std::uint32_t n = skin_count(b);
        py::array_t<float> out({py::ssize_t(n), py::ssize_t(3)});
        check(pbd_body_skin_vertices(w_, b, out.mutable_data(), n));
        return out;
    }
    py::array_t<float> skin_normals(const py::object& which) const {
        const pbd_body b = body(which);
        const std::uint32_t n = skin_count(b);
        py::array_t<float> out({py::ssize_t(n), py::ssize_t(3)});
        check(pbd_body_skin_normals(w_, b, out.mutable_data(), n));
        return out;
    }
    py::array_t<std::uint32_t> skin_triangles(const py::object& which) const {
        const pbd_body b = body(which);
        const std::uint32_t n = pbd_body_skin_index_count(w_, b);
        if (n == 0) check(PBD_ERROR_WRONG_STATE);
        py::array_t<std::uint32_t> out({py::ssize_t(n / 3), py::ssize_t(3)});
        check(pbd_body_skin_indices(w_, b, out.mutable_data(), n));
        return out;
    }
    std::vector<std::string> body_names() const {
        std::vector<std::string> names;
        for (std::uint32_t i = 0; i < pbd_world_body_count(w_); ++i) names.emplace_back(pbd_body_name(w_, pbd_world_body_at(w_, i)));
        return names;
    }
    std::array<float, 3> center_of_mass(const py::object& which) const {
        std::array<float, 3> c{};
        check(pbd_body_center_of_mass(w_, body(which), c.data()));
        return c;
    }
    void apply_impulse(const py::object& which, std::uint32_t particle, const py::sequence& impulse) {
        const auto j = vec3(impulse, "impulse");
        check(pbd_body_apply_impulse(w_, body(which), particle, j.data()));
    }

    std::array<float, 3> collider_position(std::uint32_t i) const {
        std::array<float, 3> p{};
        check(pbd_collider_position(w_, collider(i), p.data()));
        return p;
    }
    std::pair<std::array<float, 3>, std::array<float, 3>> collider_impulse(std::uint32_t i) const {
        std::array<float, 3> l{}, a{};
        check(pbd_collider_impulse(w_, collider(i), l.data(), a.data()));
        return {l, a};
    }
    void set_kinematic_target(std::uint32_t i, const py::sequence& position, const py::sequence& rotation, std::optional<float> dt) {
        const auto p = vec3(position, "position");
        if (py::len(rotation) != 4) throw py::value_error("rotation: expected 4 numbers (w, x, y, z)");
        const float q[4] = {rotation[0].cast<float>(), rotation[1].cast<float>(), rotation[2].cast<float>(), rotation[3].cast<float>()};
        check(pbd_collider_set_kinematic_target(w_, collider(i), p.data(), q, dt.value_or(pbd_world_frame_dt(w_))));
    }

    py::object ray_cast(const py::sequence& origin, const py::sequence& direction, float max_distance) const {
        const auto o = vec3(origin, "origin"), d = vec3(direction, "direction");
        pbd_ray_hit h{};
        const int rc = pbd_world_ray_cast(w_, o.data(), d.data(), max_distance, &h);
        check(rc);
        if (rc == 0) return py::none();
        py::dict hit;
        hit["body"] = index_of(h.body);
        hit["particle"] = h.particle;
        hit["triangle"] = h.triangle;
        hit["distance"] = h.distance;
        hit["point"] = std::array<float, 3>{h.point[0], h.point[1], h.point[2]};
        hit["normal"] = std::array<float, 3>{h.normal[0], h.normal[1], h.normal[2]};
        return hit;
    }

    py::bytes save_snapshot() const {
        std::size_t size = 0;
        check(pbd_world_save_snapshot(w_, nullptr, 0, &size));
        std::string bytes(size, '\0');
        check(pbd_world_save_snapshot(w_, bytes.data(), bytes.size(), &size));
        return py::bytes(bytes);
    }
    void restore_snapshot(const py::bytes& bytes) {
        const std::string b = bytes;
        check(pbd_world_restore_snapshot(w_, b.data(), b.size()));
    }
    std::vector<py::tuple> events() const {
        std::vector<pbd_link_event> ev(pbd_world_event_count(w_));
        check(pbd_world_events(w_, ev.data(), std::uint32_t(ev.size())));
        std::vector<py::tuple> out;
        for (const auto& e : ev) out.push_back(py::make_tuple(e.time, index_of(e.body), e.link, "broke"));
        return out;
    }

    py::list contact_events() const {
        std::vector<pbd_contact_event> ev(pbd_world_contact_event_count(w_));
        check(pbd_world_contact_events(w_, ev.data(), std::uint32_t(ev.size())));
        static const char* const kinds[] = {"began", "persisted", "ended"};
        py::list out;
        for (const auto& e : ev) {
            py::dict d;
            d["collider"] = collider_index(e.collider), d["body"] = index_of(e.body), d["kind"] = kinds[e.kind % 3];
            d["point"] = py::make_tuple(e.point[0], e.point[1], e.point[2]);
            d["impulse"] = py::make_tuple(e.impulse[0], e.impulse[1], e.impulse[2]);
            d["approach_speed"] = e.approach_speed;
            out.append(d);
        }
        return out;
    }

    void remove_body(const py::object& which) { check(pbd_body_remove(w_, body(which))); }
    void remove_collider(std::uint32_t i) {
        check(pbd_collider_remove(w_, collider(i)));
    }
    std::uint32_t body_count() const { return pbd_world_body_count(w_); }
    std::uint32_t collider_count() const { return pbd_world_collider_count(w_); }
    float frame_dt() const { return pbd_world_frame_dt(w_); }
    double duration() const { return pbd_world_duration(w_); }
    double time() const { return pbd_world_time(w_); }
    double kinetic_energy() const { return pbd_world_kinetic_energy(w_); }
    std::uint32_t particle_count(const py::object& which) const { return checked_value(pbd_body_particle_count(w_, body(which))); }

private:
    std::uint32_t skin_count(pbd_body b) const {
        const std::uint32_t n = pbd_body_skin_vertex_count(w_, b);
        if (n == 0) throw std::runtime_error(pbd_last_error());
        return n;
    }
    // A body handle's place in the world's order (the index positions() takes).
    std::uint32_t index_of(pbd_body b) const { return std::uint32_t(b & 0xFFFFFFFFu); }
    std::uint32_t collider_index(pbd_collider c) const { return std::uint32_t(c & 0xFFFFFFFFu); }

    pbd_world* w_;
};

}  // namespace

PYBIND11_MODULE(pbdeform, m) {
    m.doc() = "pbdeform: real-time soft-body deformation (XPBD) for games and tools";
    m.attr("__version__") = pbd_version();
    py::class_<PyWorld>(m, "World")
        .def(py::init(&PyWorld::create), py::arg("substeps") = 10, py::arg("iterations") = 1,
             py::arg("gravity") = std::vector<float>{0, -9.81f, 0}, py::arg("seed") = pbd_world_settings_default().seed,
             py::arg("threads") = 1, "An empty world.")
        .def_static("load", &PyWorld::load, py::arg("path"), "A world as a scene file describes it; ValueError on a bad scene.")
        .def("step", &PyWorld::step, py::arg("dt") = py::none(), py::arg("frames") = 1,
             "Advance `frames` frames of dt seconds (default: the scene's solver/dt).")
        .def("positions", &PyWorld::positions, py::arg("body"), "Particle positions, float32 (n, 3); body: name or index.")
        .def("velocities", &PyWorld::velocities, py::arg("body"))
        .def("skin_vertices", &PyWorld::skin_vertices, py::arg("body"), "The skin deformed to the body now, float32 (m, 3).")
        .def("skin_normals", &PyWorld::skin_normals, py::arg("body"))
        .def("skin_triangles", &PyWorld::skin_triangles, py::arg("body"))
        .def("particle_count", &PyWorld::particle_count, py::arg("body"))
        .def("center_of_mass", &PyWorld::center_of_mass, py::arg("body"))
        .def("apply_impulse", &PyWorld::apply_impulse, py::arg("body"), py::arg("particle"), py::arg("impulse"))
        .def("collider_position", &PyWorld::collider_position, py::arg("index"))
        .def("collider_impulse", &PyWorld::collider_impulse, py::arg("index"),
             "(linear, angular) impulse contacts gave the collider in the last step.")
        .def("set_kinematic_target", &PyWorld::set_kinematic_target, py::arg("index"), py::arg("position"),
             py::arg("rotation") = std::vector<float>{1, 0, 0, 0}, py::arg("dt") = py::none())
        .def("ray_cast", &PyWorld::ray_cast, py::arg("origin"), py::arg("direction"), py::arg("max_distance") = 1e30f,
             "The nearest hit as a dict (body, particle, triangle, distance, point, normal), or None.")
        .def("remove_body", &PyWorld::remove_body, py::arg("body"), "Take a body out (by name or index).")
        .def("remove_collider", &PyWorld::remove_collider, py::arg("index"), "Take the collider at this index out.")
        .def("save_snapshot", &PyWorld::save_snapshot)
        .def("restore_snapshot", &PyWorld::restore_snapshot, py::arg("snapshot"))
        .def("events", &PyWorld::events, "Link events of the last step: (time, body index, link, kind).")
        .def("contact_events", &PyWorld::contact_events,
             "Soft body / collider pairs in touch in the last step: dicts of collider, body (indices), kind "
             "('began', 'persisted', 'ended'), point, impulse (N s), approach_speed (m/s).")
        .def_property_readonly("body_names", &PyWorld::body_names)
        .def_property_readonly("body_count", &PyWorld::body_count)
        .def_property_readonly("collider_count", &PyWorld::collider_count)
        .def_property_readonly("frame_dt", &PyWorld::frame_dt)
        .def_property_readonly("duration", &PyWorld::duration)
        .def_property_readonly("time", &PyWorld::time)
        .def_property_readonly("kinetic_energy", &PyWorld::kinetic_energy);
}
