#include "pbdeform/scene.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <initializer_list>
#include <limits>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "pbdeform/cage.h"

namespace pbdeform::io {

namespace {

using json = nlohmann::json;

std::string escape_pointer_token(const std::string& key) {
    std::string out;
    for (char c : key) {
        if (c == '~') out += "~0";
        else if (c == '/') out += "~1";
        else out += c;
    }
    return out;
}

std::string describe(const json& v) {
    switch (v.type()) {
        case json::value_t::null: return "null";
        case json::value_t::boolean: return v.get<bool>() ? "true" : "false";
        case json::value_t::string: {
            std::string s = v.get<std::string>();
            if (s.size() > 40) s = s.substr(0, 40) + "...";
            return "the string \"" + s + "\"";
        }
        case json::value_t::array: return "an array of " + std::to_string(v.size());
        case json::value_t::object: return "an object";
        default: return v.dump();
    }
}

struct Keys {
    std::initializer_list<const char*> allowed;
    // key -> the issue that brings it
    std::initializer_list<std::pair<const char*, const char*>> later = {};
};

std::string one_line(const std::string& s) { return printable(s); }

class Reader {
public:
    Reader(std::string file, std::vector<std::string>& errors, std::int64_t max_particles)
        : file_(std::move(file)), errors_(errors), max_particles_(max_particles) {}

    void error(const std::string& ptr, const std::string& what) {
        errors_.push_back(one_line(file_ + ": " + (ptr.empty() ? std::string("/") : ptr) + ": " + what));
    }
    std::int64_t max_particles() const { return max_particles_; }
    std::size_t error_count() const { return errors_.size(); }

    static std::string child(const std::string& ptr, const std::string& key) { return ptr + "/" + escape_pointer_token(key); }
    static std::string child(const std::string& ptr, std::size_t i) { return ptr + "/" + std::to_string(i); }

    // Objects: unknown keys are errors (unless they start with '_'); keys of later
    // features are parsed and refused with a clear message.
    bool object(const json& v, const std::string& ptr, const Keys& keys) {
        if (!v.is_object()) {
            error(ptr, "expected an object, found " + describe(v));
            return false;
        }
        for (auto it = v.begin(); it != v.end(); ++it) {
            const std::string& k = it.key();
            if (!k.empty() && k[0] == '_') continue;
            bool known = false;
            for (const char* a : keys.allowed) known |= k == a;
            if (known) continue;
            bool later = false;
            for (auto [name, issue] : keys.later)
                if (k == name) {
                    error(child(ptr, k), std::string("not supported yet (") + issue + "); remove the key");
                    later = true;
                }
            if (!later) {
                std::string list;
                for (const char* a : keys.allowed) list += std::string(list.empty() ? "" : ", ") + a;
                error(child(ptr, k), "unknown key; expected one of: " + list);
            }
        }
        return true;
    }

    std::optional<double> number(const json& v, const std::string& ptr, const char* expected,
                                 const std::function<bool(double)>& ok = nullptr) {
        if (!v.is_number()) {
            error(ptr, std::string("expected ") + expected + ", found " + describe(v));
            return std::nullopt;
        }
        double x = v.get<double>();
        if (!std::isfinite(x) || (ok && !ok(x))) {
            error(ptr, std::string("expected ") + expected + ", found " + describe(v));
            return std::nullopt;
        }
        return x;
    }

    std::optional<std::int64_t> integer(const json& v, const std::string& ptr, const char* expected,
                                        const std::function<bool(std::int64_t)>& ok = nullptr) {
        bool integral = v.is_number_integer() ||
                        (v.is_number_float() && std::isfinite(v.get<double>()) &&
                         std::floor(v.get<double>()) == v.get<double>() && std::fabs(v.get<double>()) < 9e15);
        if (!integral) {
            error(ptr, std::string("expected ") + expected + ", found " + describe(v));
            return std::nullopt;
        }
        std::int64_t x = v.is_number_float() ? std::int64_t(v.get<double>())
                         : v.is_number_unsigned() ? std::int64_t(std::min<std::uint64_t>(v.get<std::uint64_t>(), INT64_MAX))
                                                  : v.get<std::int64_t>();
        if (ok && !ok(x)) {
            error(ptr, std::string("expected ") + expected + ", found " + describe(v));
            return std::nullopt;
        }
        return x;
    }

    std::optional<Vec3> vec3(const json& v, const std::string& ptr, const char* expected = "an array of 3 numbers") {
        if (!v.is_array() || v.size() != 3) {
            error(ptr, std::string("expected ") + expected + ", found " + describe(v));
            return std::nullopt;
        }
        Vec3 out;
        bool good = true;
        for (int i = 0; i < 3; ++i) {
            auto x = number(v[i], child(ptr, std::size_t(i)), "a finite number");
            if (x) out[i] = float(*x);
            else good = false;
        }
        if (good && !is_finite(out)) {
            error(ptr, "expected numbers within float range, found " + v.dump());
            return std::nullopt;
        }
        return good ? std::optional<Vec3>(out) : std::nullopt;
    }

    // Reads obj[key] into out when present; returns false only on an error.
    template <class F>
    void optional(const json& obj, const std::string& ptr, const char* key, F&& read) {
        auto it = obj.find(key);
        if (it != obj.end()) read(*it, child(ptr, key));
    }
    template <class F>
    bool required(const json& obj, const std::string& ptr, const char* key, const char* expected, F&& read) {
        auto it = obj.find(key);
        if (it == obj.end()) {
            error(child(ptr, key), std::string("missing key; expected ") + expected);
            return false;
        }
        read(*it, child(ptr, key));
        return true;
    }

private:
    std::string file_;
    std::vector<std::string>& errors_;
    std::int64_t max_particles_;
};

void set_float(Reader& r, const json& v, const std::string& p, float& out, const char* expected,
               const std::function<bool(double)>& ok) {
    if (auto x = r.number(v, p, expected, ok)) {
        if (std::fabs(*x) > double(std::numeric_limits<float>::max())) r.error(p, std::string("expected ") + expected + ", found " + v.dump());
        else out = float(*x);
    }
}

auto positive = [](double x) { return x > 0; };
auto non_negative = [](double x) { return x >= 0; };
auto unit_interval = [](double x) { return x >= 0 && x <= 1; };

void read_solver(Reader& r, const json& v, const std::string& ptr, SolverSettings& s) {
    if (!r.object(v, ptr, {{"dt", "substeps", "iterations", "gravity", "threads", "sweep", "seed"}})) return;
    r.optional(v, ptr, "sweep", [&](const json& x, const std::string& p) {
        if (x == "shuffled") s.sweep = Sweep::shuffled;
        else if (x == "symmetric") s.sweep = Sweep::symmetric;
        else r.error(p, "expected \"shuffled\" or \"symmetric\", found " + describe(x));
    });
    r.optional(v, ptr, "seed", [&](const json& x, const std::string& p) {
        if (auto n = r.integer(x, p, "an integer >= 0", [](auto m) { return m >= 0; })) s.seed = std::uint64_t(*n);
    });
    r.optional(v, ptr, "dt", [&](const json& x, const std::string& p) {
        set_float(r, x, p, s.dt, "a time step in seconds > 0", positive);
    });
    r.optional(v, ptr, "substeps", [&](const json& x, const std::string& p) {
        if (auto n = r.integer(x, p, "an integer >= 1 (and at most 10000)", [](auto m) { return m >= 1 && m <= 10000; }))
            s.substeps = int(*n);
    });
    r.optional(v, ptr, "iterations", [&](const json& x, const std::string& p) {
        if (auto n = r.integer(x, p, "an integer >= 1 (and at most 1000)", [](auto m) { return m >= 1 && m <= 1000; }))
            s.iterations = int(*n);
    });
    r.optional(v, ptr, "gravity", [&](const json& x, const std::string& p) {
        if (auto g = r.vec3(x, p)) s.gravity = *g;
    });
    r.optional(v, ptr, "threads", [&](const json& x, const std::string& p) {
        if (auto n = r.integer(x, p, "an integer >= 0 (0: all cores)", [](auto m) { return m >= 0 && m <= 1024; }))
            s.threads = int(*n);
    });
}

bool inside(Vec3 p, Vec3 lo, Vec3 hi) {
    return p.x >= lo.x && p.y >= lo.y && p.z >= lo.z && p.x <= hi.x && p.y <= hi.y && p.z <= hi.z;
}

// A mesh named by a scene, relative to the scene file's folder; load errors name the path
// as written and the loader's own message.
std::optional<Mesh> read_mesh(Reader& r, const json& x, const std::string& ptr, const std::filesystem::path& base_dir,
                              std::filesystem::path& resolved, const std::string& node = {}) {
    if (!x.is_string() || x.get<std::string>().empty()) {
        r.error(ptr, "expected the path of a mesh file (.obj, .gltf or .glb), found " + describe(x));
        return std::nullopt;
    }
    const std::string written = x.get<std::string>();
    resolved = base_dir / std::filesystem::path(written);
    try {
        return load_mesh(resolved, node);
    } catch (const MeshError& e) {
        r.error(ptr, "cannot load '" + written + "': " + e.what());
        return std::nullopt;
    }
}

// "node": the glTF node (and its children) to take from a mesh file; absent: all of it.
std::string read_node(Reader& r, const json& x, const std::string& p) {
    std::string node;
    r.optional(x, p, "node", [&](const json& y, const std::string& q) {
        if (!y.is_string() || y.get<std::string>().empty()) return r.error(q, "expected the name of a glTF node, found " + describe(y));
        node = y.get<std::string>();
    });
    return node;
}

void read_skin(Reader& r, const json& x, const std::string& p, const std::filesystem::path& base_dir,
               std::optional<SkinDesc>& skin) {
    if (!r.object(x, p, {{"mesh", "node", "max_influences", "method", "rotation_iterations", "tear"}})) return;
    const std::string node = read_node(r, x, p);
    const std::size_t errors_before = r.error_count();
    SkinDesc d;
    r.required(x, p, "mesh", "the path of a mesh file (.obj, .gltf or .glb)", [&](const json& m, const std::string& q) {
        if (auto mesh = read_mesh(r, m, q, base_dir, d.mesh_file, node)) d.mesh = std::move(*mesh);
    });
    r.optional(x, p, "max_influences", [&](const json& m, const std::string& q) {
        if (auto n = r.integer(m, q, "an integer in 1..8", [](auto k) { return k >= 1 && k <= 8; }))
            d.settings.max_influences = int(*n);
    });
    r.optional(x, p, "method", [&](const json& m, const std::string& q) {
        if (m == "linear") d.settings.method = SkinSettings::Method::linear;
        else if (m == "dual_quaternion") d.settings.method = SkinSettings::Method::dual_quaternion;
        else r.error(q, "expected \"linear\" or \"dual_quaternion\", found " + describe(m));
    });
    r.optional(x, p, "rotation_iterations", [&](const json& m, const std::string& q) {
        if (auto n = r.integer(m, q, "an integer in 0..100", [](auto k) { return k >= 0 && k <= 100; }))
            d.settings.rotation_iterations = int(*n);
    });
    r.optional(x, p, "tear", [&](const json& m, const std::string& q) {
        if (!m.is_boolean()) return r.error(q, "expected true or false, found " + describe(m));
        d.settings.tear = m.get<bool>();
    });
    if (r.error_count() == errors_before) skin = std::move(d);
}

// "plastic": { "yield", "max", "creep" }, as for links.
void read_plastic(Reader& r, const json& pl, const std::string& q, LinkPlasticity& out) {
    if (!r.object(pl, q, {{"yield", "max", "creep"}})) return;
    out.enabled = true;
    r.required(pl, q, "yield", "a yield strain > 0", [&](const json& y, const std::string& yp) {
        set_float(r, y, yp, out.yield, "a yield strain > 0", positive);
    });
    r.optional(pl, q, "max", [&](const json& y, const std::string& yp) {
        set_float(r, y, yp, out.max, "a largest plastic strain >= 0", non_negative);
    });
    r.optional(pl, q, "creep", [&](const json& y, const std::string& yp) {
        set_float(r, y, yp, out.creep, "a creep rate in 1/s >= 0 (0: instant flow)", non_negative);
    });
}

// "tets": { "model": "volume", "compliance" } or { "model": "neo_hookean", "youngs_modulus",
// "poisson", "plastic" }; lattices and mesh cages split their cells, other bodies give "indices".
void read_tets(Reader& r, const json& x, const std::string& p, bool is_lattice, bool is_mesh_cage, bool shape_ok,
               BodySettings& b) {
    if (!r.object(x, p, {{"model", "compliance", "youngs_modulus", "poisson", "plastic", "indices"}})) return;
    TetMaterial& m = b.tets;
    r.required(x, p, "model", "\"volume\" or \"neo_hookean\"", [&](const json& y, const std::string& q) {
        if (y == "volume") m.model = TetMaterial::Model::volume;
        else if (y == "neo_hookean") m.model = TetMaterial::Model::neo_hookean;
        else r.error(q, "expected \"volume\" or \"neo_hookean\", found " + describe(y));
    });
    const bool neo = m.model == TetMaterial::Model::neo_hookean, volume = m.model == TetMaterial::Model::volume;
    for (const char* key : {"youngs_modulus", "poisson", "plastic"})
        if (volume && x.contains(key)) r.error(Reader::child(p, key), "expected no \"" + std::string(key) + "\" with the volume model (it takes \"compliance\")");
    if (neo && x.contains("compliance")) r.error(Reader::child(p, "compliance"), "expected no \"compliance\" with the neo_hookean model (it takes \"youngs_modulus\" and \"poisson\")");
    r.optional(x, p, "compliance", [&](const json& y, const std::string& q) {
        set_float(r, y, q, m.compliance, "a volume compliance in m^5/N >= 0", non_negative);
    });
    if (neo)
        r.required(x, p, "youngs_modulus", "Young's modulus in Pa > 0", [&](const json& y, const std::string& q) {
            set_float(r, y, q, m.youngs_modulus, "Young's modulus in Pa > 0", positive);
        });
    r.optional(x, p, "poisson", [&](const json& y, const std::string& q) {
        set_float(r, y, q, m.poisson, "a Poisson's ratio in (-1, 0.5)", [](double u) { return u > -1 && u < 0.5; });
    });
    r.optional(x, p, "plastic", [&](const json& y, const std::string& q) { read_plastic(r, y, q, m.plastic); });
    if (!shape_ok) return;
    const std::size_t n = b.cage.positions.size();
    if (is_lattice || is_mesh_cage) {
        if (x.contains("indices"))
            r.error(Reader::child(p, "indices"), "expected no \"indices\": lattice and mesh_cage cells are split into tets automatically");
        else if (is_lattice)
            b.cage.tets = cage::lattice_tets(b.cage.lattice_dims);
        if (b.cage.tets.empty()) r.error(p, "expected a shape with at least one whole cell to split into tets, found none");
        return;
    }
    r.required(x, p, "indices", "an array of [a, b, c, d] particle indices", [&](const json& t, const std::string& q) {
        if (!t.is_array() || t.empty()) return r.error(q, "expected a non-empty array of [a, b, c, d] particle indices, found " + describe(t));
        const std::string range = "a particle index in [0, " + std::to_string(n) + ")";
        for (std::size_t k = 0; k < t.size(); ++k) {
            const std::string pk = Reader::child(q, k);
            if (!t[k].is_array() || t[k].size() != 4) {
                r.error(pk, "expected four particle indices [a, b, c, d], found " + describe(t[k]));
                continue;
            }
            Tet tet{};
            bool good = true;
            for (std::size_t i = 0; i < 4; ++i) {
                auto idx = r.integer(t[k][i], Reader::child(pk, i), range.c_str(), [&](auto u) { return u >= 0 && std::size_t(u) < n; });
                if (idx) tet[i] = std::uint32_t(*idx);
                else good = false;
            }
            if (!good) continue;
            if (tet[0] == tet[1] || tet[0] == tet[2] || tet[0] == tet[3] || tet[1] == tet[2] || tet[1] == tet[3] || tet[2] == tet[3]) {
                r.error(pk, "expected four different particles, found " + t[k].dump());
                continue;
            }
            const auto& x0 = b.cage.positions;
            const Vec3 e1 = x0[tet[1]] - x0[tet[0]], e2 = x0[tet[2]] - x0[tet[0]], e3 = x0[tet[3]] - x0[tet[0]];
            const float edge = std::max({length(e1), length(e2), length(e3), length(e2 - e1), length(e3 - e1), length(e3 - e2)});
            if (!(std::fabs(double(dot(e1, cross(e2, e3)))) > 1e-6 * double(edge) * edge * edge)) {
                r.error(pk, "expected a tet with volume, found four particles in one plane: " + t[k].dump());
                continue;
            }
            b.cage.tets.push_back(tet);
        }
    });
}

// "shape_matching": { "stiffness", "cluster_size", "plastic" }.
void read_shape_matching(Reader& r, const json& x, const std::string& p, BodySettings& b) {
    if (!r.object(x, p, {{"stiffness", "cluster_size", "plastic"}})) return;
    ShapeMatchingSettings& s = b.shape_matching;
    s.enabled = true;
    r.optional(x, p, "stiffness", [&](const json& y, const std::string& q) {
        set_float(r, y, q, s.stiffness, "a stiffness in [0, 1]", unit_interval);
    });
    r.optional(x, p, "cluster_size", [&](const json& y, const std::string& q) {
        set_float(r, y, q, s.cluster_size, "a cluster size in metres >= 0 (0: the whole body)", non_negative);
    });
    r.optional(x, p, "plastic", [&](const json& y, const std::string& q) { read_plastic(r, y, q, s.plastic); });
}

// "transform": { "scale": s | [sx, sy, sz], "rotation": [w, x, y, z], "translation": [x, y, z] }.
void read_transform(Reader& r, const json& x, const std::string& p, Transform& t) {
    if (!r.object(x, p, {{"scale", "rotation", "translation"}})) return;
    r.optional(x, p, "scale", [&](const json& y, const std::string& q) {
        const char* expected = "a scale > 0, or an array of 3 scales > 0";
        if (y.is_number()) {
            float k = 1;
            set_float(r, y, q, k, expected, positive);
            t.scale = {k, k, k};
            return;
        }
        auto sc = r.vec3(y, q, expected);
        if (!sc) return;
        if (!(sc->x > 0 && sc->y > 0 && sc->z > 0)) return r.error(q, std::string("expected ") + expected + ", found " + y.dump());
        t.scale = *sc;
    });
    r.optional(x, p, "rotation", [&](const json& y, const std::string& q) {
        if (!y.is_array() || y.size() != 4) return r.error(q, "expected a unit quaternion [w, x, y, z], found " + describe(y));
        float c[4] = {1, 0, 0, 0};
        for (std::size_t i = 0; i < 4; ++i) set_float(r, y[i], Reader::child(q, i), c[i], "a finite number", nullptr);
        const double n = std::sqrt(double(c[0]) * c[0] + double(c[1]) * c[1] + double(c[2]) * c[2] + double(c[3]) * c[3]);
        if (std::fabs(n - 1) > 1e-3) return r.error(q, "expected a unit quaternion [w, x, y, z] (length 1), found length " + std::to_string(n));
        t.rotation = normalize(Quat{c[0], c[1], c[2], c[3]});
    });
    r.optional(x, p, "translation", [&](const json& y, const std::string& q) {
        if (auto u = r.vec3(y, q)) t.translation = *u;
    });
}

// "material": { "preset", "density", "youngs_modulus", "poisson", "yield_stress", "break_strain" }.
std::optional<Material> read_material(Reader& r, const json& x, const std::string& p) {
    if (!r.object(x, p, {{"preset", "density", "youngs_modulus", "poisson", "yield_stress", "break_strain"}})) return std::nullopt;
    const std::size_t errors_before = r.error_count();
    Material m;
    std::string names;
    for (const auto& n : material_preset_names()) names += (names.empty() ? "" : ", ") + ("\"" + n + "\"");
    bool preset = false;
    r.optional(x, p, "preset", [&](const json& y, const std::string& q) {
        auto found = y.is_string() ? material_preset(y.get<std::string>()) : std::nullopt;
        if (!found) return r.error(q, "expected one of " + names + ", found " + describe(y));
        m = *found;
        preset = true;
    });
    if (!preset)
        for (const char* key : {"density", "youngs_modulus"})
            if (!x.contains(key))
                r.error(Reader::child(p, key), std::string("missing key; expected ") +
                                                   (std::string(key) == "density" ? "a density in kg/m^3 > 0" : "Young's modulus in Pa > 0") +
                                                   " (or a \"preset\": " + names + ")");
    r.optional(x, p, "density", [&](const json& y, const std::string& q) {
        set_float(r, y, q, m.density, "a density in kg/m^3 > 0", positive);
    });
    r.optional(x, p, "youngs_modulus", [&](const json& y, const std::string& q) {
        set_float(r, y, q, m.youngs_modulus, "Young's modulus in Pa > 0", positive);
    });
    r.optional(x, p, "poisson", [&](const json& y, const std::string& q) {
        set_float(r, y, q, m.poisson, "a Poisson's ratio in (-1, 0.5)", [](double u) { return u > -1 && u < 0.5; });
    });
    r.optional(x, p, "yield_stress", [&](const json& y, const std::string& q) {
        set_float(r, y, q, m.yield_stress, "a yield stress in Pa > 0", positive);
    });
    r.optional(x, p, "break_strain", [&](const json& y, const std::string& q) {
        set_float(r, y, q, m.break_strain, "a break strain > 0 (a relative length change)", positive);
    });
    if (r.error_count() != errors_before) return std::nullopt;
    return m;
}

std::string extent_text(Vec3 lo, Vec3 hi) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "%.4g x %.4g x %.4g m, from [%.4g, %.4g, %.4g] to [%.4g, %.4g, %.4g]", double(hi.x - lo.x),
                  double(hi.y - lo.y), double(hi.z - lo.z), double(lo.x), double(lo.y), double(lo.z), double(hi.x), double(hi.y),
                  double(hi.z));
    return buf;
}

// A typical particle spacing of an explicit particle set: the median link length, else the
// side of a cube of the bounds' volume shared among the particles.
float typical_spacing(const Cage& c) {
    if (!c.links.empty()) {
        std::vector<float> len;
        len.reserve(c.links.size());
        for (const Link& l : c.links) len.push_back(length(c.positions[l[0]] - c.positions[l[1]]));
        std::nth_element(len.begin(), len.begin() + std::ptrdiff_t(len.size() / 2), len.end());
        if (len[len.size() / 2] > 0) return len[len.size() / 2];
    }
    Vec3 lo = c.positions[0], hi = lo;
    for (Vec3 q : c.positions) lo = vmin(lo, q), hi = vmax(hi, q);
    const Vec3 e = hi - lo;
    const double side = std::max({double(e.x), double(e.y), double(e.z), 1e-6});
    const double vol = std::max(double(e.x), side * 1e-3) * std::max(double(e.y), side * 1e-3) * std::max(double(e.z), side * 1e-3);
    return float(std::cbrt(vol / double(c.positions.size())));
}

void read_body(Reader& r, const json& v, const std::string& ptr, std::size_t index, const std::filesystem::path& base_dir,
               const SolverSettings& solver, BodySettings& b, std::optional<SkinDesc>& skin,
               std::optional<MeshCageDesc>& mesh_cage, std::optional<MaterialReport>& material_report) {
    if (!r.object(v, ptr,
                  {{"name", "lattice", "particles", "mesh_cage", "mass", "radius", "velocity", "friction", "restitution",
                    "damping", "pin", "fixed", "links", "skin", "tets", "shape_matching", "self_collision",
                    "collide_with_bodies", "transform", "material"}}))
        return;
    const std::size_t errors_before = r.error_count();
    b.name = "body" + std::to_string(index);
    r.optional(v, ptr, "name", [&](const json& x, const std::string& p) {
        if (!x.is_string() || x.get<std::string>().empty()) r.error(p, "expected a non-empty string, found " + describe(x));
        else b.name = x.get<std::string>();
    });

    // Shape source: exactly one.
    int sources = int(v.contains("lattice")) + int(v.contains("particles")) + int(v.contains("mesh_cage"));
    if (sources == 0) r.error(ptr, "expected exactly one shape source (\"lattice\", \"particles\" or \"mesh_cage\"), found none");
    if (sources > 1) r.error(ptr, "expected exactly one shape source (\"lattice\", \"particles\" or \"mesh_cage\"), found " + std::to_string(sources));

    Transform place;
    r.optional(v, ptr, "transform", [&](const json& x, const std::string& p) { read_transform(r, x, p, place); });
    std::optional<Material> material;
    r.optional(v, ptr, "material", [&](const json& x, const std::string& p) { material = read_material(r, x, p); });
    if (v.contains("material") && v.contains("mass"))
        r.error(Reader::child(ptr, "mass"), "expected no \"mass\" beside \"material\" (the mass is its density x the body's volume)");
    if (v.contains("material") && v.contains("particles") && !(v["particles"].is_object() && v["particles"].contains("masses")))
        r.error(Reader::child(Reader::child(ptr, "particles"), "masses"),
                "missing key; a \"particles\" body with \"material\" gives its particles' masses (it has no volume to weigh)");
    // With a material and no links of its own, a lattice or mesh cage gets its 26 grid neighbours
    // (the net its clusters follow and its skin takes its frames from).
    const bool explicit_constraints = v.contains("links") || v.contains("tets") || v.contains("shape_matching");
    double volume = 0;

    bool is_lattice = false, is_mesh_cage = false, cover = false;
    float spacing = 0;
    Mesh cage_mesh;
    std::filesystem::path cage_file;
    Vec3 lo, hi;
    bool shape_ok = false;
    if (sources == 1 && v.contains("lattice")) {
        const std::string p = Reader::child(ptr, "lattice");
        const json& l = v["lattice"];
        if (r.object(l, p, {{"min", "max", "spacing"}})) {
            std::optional<Vec3> mn, mx;
            std::optional<double> sp;
            r.required(l, p, "min", "an array of 3 numbers", [&](const json& x, const std::string& q) { mn = r.vec3(x, q); });
            r.required(l, p, "max", "an array of 3 numbers", [&](const json& x, const std::string& q) { mx = r.vec3(x, q); });
            // Checked in float, as the lattice uses it: 1e99 became inf and 1e-99 became 0 there,
            // and cage::lattice threw out of the loader (found by fuzz_scene).
            auto positive_float = [](double x_) { return float(x_) > 0 && std::isfinite(float(x_)); };
            r.required(l, p, "spacing", "a spacing in metres > 0", [&](const json& x, const std::string& q) {
                sp = r.number(x, q, "a spacing in metres > 0 (and within float range)", positive_float);
            });
            if (mn && mx && sp) {
                bool ordered = true;
                for (int a = 0; a < 3; ++a)
                    if ((*mx)[a] < (*mn)[a]) ordered = false;
                if (!ordered) {
                    r.error(Reader::child(p, "max"), "expected max >= min on every axis, found max " + l["max"].dump() +
                                                         " and min " + l["min"].dump());
                } else {
                    double count = 1;
                    for (int a = 0; a < 3; ++a) count *= std::round((double((*mx)[a]) - (*mn)[a]) / *sp) + 1;
                    if (count > double(r.max_particles())) {
                        std::ostringstream os;
                        os << "expected a lattice of at most " << r.max_particles() << " particles, found " << std::llround(std::min(count, 1e18))
                           << " (about " << std::llround(std::min(count * 200 / 1e9, 1e12)) << " GB); raise the spacing";
                        r.error(Reader::child(p, "spacing"), os.str());
                    } else {
                        is_lattice = true, shape_ok = true;
                        spacing = float(*sp), lo = *mn, hi = *mx;
                    }
                }
            }
        }
    } else if (sources == 1 && v.contains("particles")) {
        const std::string p = Reader::child(ptr, "particles");
        const json& pj = v["particles"];
        if (r.object(pj, p, {{"positions", "masses", "surface"}})) {
            r.required(pj, p, "positions", "an array of [x, y, z]", [&](const json& x, const std::string& q) {
                if (!x.is_array()) return r.error(q, "expected an array of [x, y, z], found " + describe(x));
                if (x.empty()) return r.error(q, "expected at least one particle, found an empty array");
                if (std::int64_t(x.size()) > r.max_particles())
                    return r.error(q, "expected at most " + std::to_string(r.max_particles()) + " particles");
                bool good = true;
                b.cage.positions.reserve(x.size());
                for (std::size_t i = 0; i < x.size(); ++i) {
                    auto pos = r.vec3(x[i], Reader::child(q, i));
                    if (pos) b.cage.positions.push_back(*pos);
                    else good = false;
                }
                shape_ok = good;
            });
            r.optional(pj, p, "masses", [&](const json& x, const std::string& q) {
                if (!x.is_array()) return r.error(q, "expected an array of masses in kg, found " + describe(x));
                if (pj.contains("positions") && pj["positions"].is_array() && x.size() != pj["positions"].size())
                    return r.error(q, "expected one mass per particle (" + std::to_string(pj["positions"].size()) +
                                          "), found " + std::to_string(x.size()));
                for (std::size_t i = 0; i < x.size(); ++i) {
                    float m = 0;
                    set_float(r, x[i], Reader::child(q, i), m, "a mass in kg > 0", positive);
                    b.cage.masses.push_back(m);
                }
            });
            if (pj.contains("masses") && v.contains("mass"))
                r.error(Reader::child(ptr, "mass"), "expected either \"mass\" or \"particles/masses\", found both");
            r.optional(pj, p, "surface", [&](const json& x, const std::string& q) {
                if (!x.is_array()) return r.error(q, "expected an array of [i, j, k] particle index triangles, found " + describe(x));
                const std::size_t count = pj.contains("positions") && pj["positions"].is_array() ? pj["positions"].size() : 0;
                const std::string range = "a particle index in [0, " + std::to_string(count) + ")";
                for (std::size_t k = 0; k < x.size(); ++k) {
                    const json& t = x[k];
                    const std::string pk = Reader::child(q, k);
                    if (!t.is_array() || t.size() != 3) {
                        r.error(pk, "expected a triangle [i, j, k] of particle indices, found " + describe(t));
                        continue;
                    }
                    Face f{};
                    bool good = true;
                    for (std::size_t c = 0; c < 3; ++c) {
                        auto i = r.integer(t[c], Reader::child(pk, c), range.c_str(), [&](auto x_) { return x_ >= 0 && std::size_t(x_) < count; });
                        if (i) f[c] = std::uint32_t(*i);
                        else good = false;
                    }
                    if (!good) continue;
                    if (f[0] == f[1] || f[1] == f[2] || f[0] == f[2]) {
                        r.error(pk, "expected three different particles, found " + t.dump());
                        continue;
                    }
                    b.cage.surface.push_back(f);
                }
            });
        }
    } else if (sources == 1 && v.contains("mesh_cage")) {
        const std::string p = Reader::child(ptr, "mesh_cage");
        const json& mc = v["mesh_cage"];
        if (r.object(mc, p, {{"mesh", "node", "per_node", "spacing", "cover"}})) {
            const std::string node = read_node(r, mc, p);
            if (mc.contains("per_node"))
                r.error(Reader::child(p, "per_node"), "expected \"per_node\" only in a body of the scene's \"bodies\" (it makes one body per node)");
            cover = material.has_value();
            r.optional(mc, p, "cover", [&](const json& x, const std::string& q) {
                if (!x.is_boolean()) return r.error(q, "expected true or false, found " + describe(x));
                cover = x.get<bool>();
            });
            std::optional<Mesh> mesh;
            std::optional<double> sp;
            r.required(mc, p, "mesh", "the path of a closed mesh file (.obj, .gltf or .glb)",
                       [&](const json& x, const std::string& q) { mesh = read_mesh(r, x, q, base_dir, cage_file, node); });
            r.required(mc, p, "spacing", "a spacing in metres > 0", [&](const json& x, const std::string& q) {
                sp = r.number(x, q, "a spacing in metres > 0", positive);
            });
            if (mesh && sp) {
                is_mesh_cage = true, shape_ok = true;
                spacing = float(*sp);
                cage_mesh = std::move(*mesh);
            }
        }
    }

    r.optional(v, ptr, "mass", [&](const json& x, const std::string& p) {
        set_float(r, x, p, b.mass, "a total mass in kg > 0", positive);
    });
    // A lattice's spacing is in its own coordinates, which the transform scales; a mesh cage's
    // is in the world's (the mesh is placed first, then voxelised).
    const float world_spacing = is_lattice ? spacing * std::cbrt(place.scale.x * place.scale.y * place.scale.z) : spacing;
    b.radius = is_lattice || is_mesh_cage ? world_spacing / 2 : 0.01f;
    r.optional(v, ptr, "radius", [&](const json& x, const std::string& p) {
        set_float(r, x, p, b.radius, "a contact radius in metres >= 0", non_negative);
    });
    r.optional(v, ptr, "velocity", [&](const json& x, const std::string& p) {
        if (auto u = r.vec3(x, p)) b.velocity = *u;
    });
    r.optional(v, ptr, "friction", [&](const json& x, const std::string& p) {
        set_float(r, x, p, b.friction, "a friction coefficient >= 0", non_negative);
    });
    r.optional(v, ptr, "restitution", [&](const json& x, const std::string& p) {
        set_float(r, x, p, b.restitution, "a restitution in [0, 1]", unit_interval);
    });
    r.optional(v, ptr, "damping", [&](const json& x, const std::string& p) {
        set_float(r, x, p, b.damping, "a damping rate in 1/s >= 0", non_negative);
    });
    for (const char* key : {"self_collision", "collide_with_bodies"})
        r.optional(v, ptr, key, [&](const json& x, const std::string& p) {
            if (!x.is_boolean()) return r.error(p, "expected true or false, found " + describe(x));
            (std::string(key) == "self_collision" ? b.self_collision : b.collide_with_bodies) = x.get<bool>();
        });

    if (shape_ok && (is_lattice || is_mesh_cage)) {
        int hood = 0;
        if (v.contains("links") && v["links"].is_object() && v["links"].contains("neighbourhood")) {
            auto n = r.integer(v["links"]["neighbourhood"], Reader::child(Reader::child(ptr, "links"), "neighbourhood"),
                               "6, 18 or 26", [](auto m) { return m == 6 || m == 18 || m == 26; });
            hood = n ? int(*n) : 0;
        } else if (material && !explicit_constraints) {
            hood = 26;
        }
        if (is_lattice) {
            // The checks above mirror cage::lattice's; whatever it still refuses is reported,
            // never thrown out of the loader.
            try {
                Cage c = cage::lattice(lo, hi, spacing, hood);
                c.masses = std::move(b.cage.masses);
                b.cage = std::move(c);
                for (Vec3& q : b.cage.positions) q = place.apply(q);
                volume = double(hi.x - lo.x) * (hi.y - lo.y) * (hi.z - lo.z) * place.scale.x * place.scale.y * place.scale.z;
            } catch (const std::invalid_argument& e) {
                r.error(Reader::child(Reader::child(ptr, "lattice"), "spacing"), std::string("expected a lattice that can be built: ") + e.what());
                shape_ok = false;
            }
        } else {
            transform_mesh(cage_mesh, place);
            Vec3 mlo, mhi;
            mesh_bounds(cage_mesh, mlo, mhi);
            try {
                cage::MeshCage made = cage::from_mesh(cage_mesh, spacing, hood, v.contains("tets"), cover);
                b.cage = std::move(made.cage);
                mesh_cage = MeshCageDesc{cage_file, spacing, made.report};
                volume = enclosed_volume(cage_mesh);
            } catch (const std::invalid_argument& e) {
                std::string what = e.what();
                if (auto colon = what.find(": "); colon != std::string::npos) what = what.substr(colon + 2);  // "cage::from_mesh: "
                r.error(Reader::child(Reader::child(ptr, "mesh_cage"), "spacing"),
                        "expected a spacing that fits the mesh, found " + v["mesh_cage"]["spacing"].dump() + ": " + what +
                            " (the mesh spans " + extent_text(mlo, mhi) + (place.identity() ? "" : " after its transform") +
                            "; a mesh in other units than metres wants a \"transform\": {\"scale\": ...})");
                shape_ok = false;
            }
        }
    }
    if (shape_ok && !is_lattice && !is_mesh_cage)
        for (Vec3& q : b.cage.positions) q = place.apply(q);
    const std::size_t n = b.cage.positions.size();

    r.optional(v, ptr, "links", [&](const json& x, const std::string& p) {
        if (!r.object(x, p, {{"neighbourhood", "pairs", "compliance", "plastic", "break"}})) return;
        r.optional(x, p, "plastic", [&](const json& pl, const std::string& q) {
            if (!r.object(pl, q, {{"yield", "max", "creep"}})) return;
            b.plastic.enabled = true;
            r.required(pl, q, "yield", "a yield strain > 0", [&](const json& y, const std::string& yp) {
                set_float(r, y, yp, b.plastic.yield, "a yield strain > 0 (a relative length change)", positive);
            });
            r.optional(pl, q, "max", [&](const json& y, const std::string& yp) {
                set_float(r, y, yp, b.plastic.max, "a largest plastic strain >= 0", non_negative);
            });
            r.optional(pl, q, "creep", [&](const json& y, const std::string& yp) {
                set_float(r, y, yp, b.plastic.creep, "a creep rate in 1/s >= 0 (0: instant flow)", non_negative);
            });
        });
        r.optional(x, p, "break", [&](const json& y, const std::string& q) {
            set_float(r, y, q, b.break_strain, "a break strain > 0 (a relative length change)", positive);
        });
        if (x.contains("neighbourhood") && !is_lattice && !is_mesh_cage && shape_ok)
            r.error(Reader::child(p, "neighbourhood"), "expected \"pairs\": a neighbourhood needs a lattice or mesh_cage shape");
        if (x.contains("neighbourhood") && x.contains("pairs"))
            r.error(Reader::child(p, "pairs"), "expected either \"neighbourhood\" or \"pairs\", found both");
        r.optional(x, p, "compliance", [&](const json& c, const std::string& q) {
            set_float(r, c, q, b.link_compliance, "a compliance in m/N >= 0", non_negative);
        });
        r.optional(x, p, "pairs", [&](const json& pairs, const std::string& q) {
            if (!pairs.is_array()) return r.error(q, "expected an array of [i, j] particle index pairs, found " + describe(pairs));
            if (x.contains("neighbourhood")) return;
            for (std::size_t k = 0; k < pairs.size(); ++k) {
                const json& pr = pairs[k];
                const std::string pk = Reader::child(q, k);
                if (!pr.is_array() || pr.size() != 2) {
                    r.error(pk, "expected a pair [i, j] of particle indices, found " + describe(pr));
                    continue;
                }
                std::string range = "a particle index in [0, " + std::to_string(n) + ")";
                auto i = r.integer(pr[0], Reader::child(pk, std::size_t(0)), range.c_str(), [&](auto x_) { return x_ >= 0 && std::size_t(x_) < n; });
                auto j = r.integer(pr[1], Reader::child(pk, std::size_t(1)), range.c_str(), [&](auto x_) { return x_ >= 0 && std::size_t(x_) < n; });
                if (i && j && *i == *j) {
                    r.error(pk, "expected two different particles, found [" + std::to_string(*i) + ", " + std::to_string(*j) + "]");
                    continue;
                }
                if (i && j) b.cage.links.push_back({std::uint32_t(*i), std::uint32_t(*j)});
            }
        });
    });

    std::set<std::uint32_t> fixed;
    r.optional(v, ptr, "fixed", [&](const json& x, const std::string& p) {
        if (!x.is_array()) return r.error(p, "expected an array of particle indices, found " + describe(x));
        std::string range = "a particle index in [0, " + std::to_string(n) + ")";
        for (std::size_t k = 0; k < x.size(); ++k)
            if (auto i = r.integer(x[k], Reader::child(p, k), range.c_str(), [&](auto x_) { return x_ >= 0 && std::size_t(x_) < n; }))
                fixed.insert(std::uint32_t(*i));
    });
    r.optional(v, ptr, "pin", [&](const json& x, const std::string& p) {
        if (!x.is_array()) return r.error(p, "expected an array of boxes {\"min\": [..], \"max\": [..]}, found " + describe(x));
        for (std::size_t k = 0; k < x.size(); ++k) {
            const std::string pk = Reader::child(p, k);
            if (!r.object(x[k], pk, {{"min", "max"}})) continue;
            std::optional<Vec3> mn, mx;
            r.required(x[k], pk, "min", "an array of 3 numbers", [&](const json& y, const std::string& q) { mn = r.vec3(y, q); });
            r.required(x[k], pk, "max", "an array of 3 numbers", [&](const json& y, const std::string& q) { mx = r.vec3(y, q); });
            if (!mn || !mx) continue;
            std::size_t hits = 0;
            for (std::uint32_t i = 0; i < n; ++i)
                if (inside(b.cage.positions[i], *mn, *mx)) fixed.insert(i), ++hits;
            if (hits == 0 && shape_ok) r.error(pk, "expected a box holding at least one particle, found none inside");
        }
    });
    b.fixed.assign(fixed.begin(), fixed.end());
    r.optional(v, ptr, "tets", [&](const json& x, const std::string& p) { read_tets(r, x, p, is_lattice, is_mesh_cage, shape_ok, b); });
    r.optional(v, ptr, "shape_matching", [&](const json& x, const std::string& p) { read_shape_matching(r, x, p, b); });
    r.optional(v, ptr, "skin", [&](const json& x, const std::string& p) { read_skin(r, x, p, base_dir, skin); });
    if (skin && shape_ok && n > 0) {
        transform_mesh(skin->mesh, place);
        Vec3 slo, shi, clo = b.cage.positions[0], chi = clo;
        mesh_bounds(skin->mesh, slo, shi);
        for (Vec3 q : b.cage.positions) clo = vmin(clo, q), chi = vmax(chi, q);
        const float slack = std::max(b.radius, 1e-6f * length(chi - clo));
        bool overlap = true;
        for (int a = 0; a < 3; ++a) overlap = overlap && slo[a] <= chi[a] + slack && shi[a] >= clo[a] - slack;
        if (!overlap)
            r.error(Reader::child(Reader::child(ptr, "skin"), "mesh"),
                    "expected a render mesh over the body's particles, found one that spans " + extent_text(slo, shi) +
                        " while the particles span " + extent_text(clo, chi) +
                        " (give both the same coordinates; the body's \"transform\" places both)");
    }
    if (material && shape_ok && r.error_count() == errors_before) {
        const bool particles_body = !is_lattice && !is_mesh_cage;
        double total = 0;
        for (float m : b.cage.masses) total += m;
        if (particles_body) volume = total / double(material->density);
        const float s = particles_body ? typical_spacing(b.cage) : world_spacing;
        if (!(volume > 0)) {
            r.error(Reader::child(ptr, "material"), "expected a body with a volume to weigh, found " + std::to_string(volume) + " m^3");
        } else if (explicit_constraints) {
            // Constraints as written; the material gives the mass.
            if (!particles_body) b.mass = float(volume * material->density);
        } else {
            std::vector<float> masses = std::move(b.cage.masses);
            try {
                material_report = realise_material(b, *material, volume, s, MaterialBudget{solver.dt, solver.substeps});
            } catch (const std::invalid_argument& e) {
                r.error(Reader::child(ptr, "material"), std::string("expected a material the body can realise: ") + e.what());
            }
            if (particles_body) b.cage.masses = std::move(masses);
        }
    }
    if (r.error_count() != errors_before) b.cage = {}, skin.reset(), mesh_cage.reset(), material_report.reset();
}

// "mass" makes a collider dynamic; "kinematic": { "velocity", "angular_velocity" } moves it at
// set velocities; either may wait for "spawn_time".
void read_motion(Reader& r, const json& v, const std::string& ptr, ColliderSettings& c) {
    const bool has_mass = v.contains("mass"), kinematic = v.contains("kinematic");
    if (has_mass && kinematic)
        r.error(Reader::child(ptr, "kinematic"), "expected either \"mass\" (dynamic) or \"kinematic\", found both");
    r.optional(v, ptr, "mass", [&](const json& x, const std::string& p) {
        set_float(r, x, p, c.mass, "a mass in kg > 0", positive);
        c.motion = Motion::dynamic;
    });
    for (const char* key : {"velocity", "angular_velocity"})
        r.optional(v, ptr, key, [&](const json& x, const std::string& p) {
            if (!has_mass) return r.error(p, "expected \"mass\" beside it (a static collider does not move; a kinematic one takes its velocity in \"kinematic\")");
            if (auto u = r.vec3(x, p)) (std::string(key) == "velocity" ? c.velocity : c.angular_velocity) = *u;
        });
    r.optional(v, ptr, "kinematic", [&](const json& k, const std::string& p) {
        if (!r.object(k, p, {{"velocity", "angular_velocity"}})) return;
        c.motion = Motion::kinematic;
        r.optional(k, p, "velocity", [&](const json& x, const std::string& q) {
            if (auto u = r.vec3(x, q)) c.velocity = *u;
        });
        r.optional(k, p, "angular_velocity", [&](const json& x, const std::string& q) {
            if (auto u = r.vec3(x, q)) c.angular_velocity = *u;
        });
    });
    r.optional(v, ptr, "spawn_time", [&](const json& x, const std::string& p) {
        if (!has_mass && !kinematic) return r.error(p, "expected \"mass\" or \"kinematic\" beside it: only moving colliders spawn");
        set_float(r, x, p, c.spawn_time, "a time in seconds >= 0", non_negative);
    });
}

void read_collider(Reader& r, const json& v, const std::string& ptr, const std::filesystem::path& base_dir,
                   SceneCollider& c) {
    if (!v.is_object()) return r.error(ptr, "expected an object, found " + describe(v));
    auto t = v.find("type");
    if (t == v.end()) return r.error(Reader::child(ptr, "type"), "missing key; expected \"plane\", \"sphere\", \"box\", \"capsule\" or \"mesh\"");
    if (!t->is_string()) return r.error(Reader::child(ptr, "type"), "expected \"plane\", \"sphere\", \"box\", \"capsule\" or \"mesh\", found " + describe(*t));
    c.type = t->get<std::string>();
    auto common = [&](const json& obj) {
        r.optional(obj, ptr, "friction", [&](const json& x, const std::string& p) {
            set_float(r, x, p, c.settings.friction, "a friction coefficient >= 0", non_negative);
        });
        r.optional(obj, ptr, "restitution", [&](const json& x, const std::string& p) {
            set_float(r, x, p, c.settings.restitution, "a restitution in [0, 1]", unit_interval);
        });
    };
    auto vec = [&](const char* key, Vec3& out) {
        r.required(v, ptr, key, "an array of 3 numbers", [&](const json& x, const std::string& p) {
            if (auto u = r.vec3(x, p)) out = *u;
        });
    };
    auto radius = [&](float& out) {
        r.required(v, ptr, "radius", "a radius in metres > 0", [&](const json& x, const std::string& p) {
            set_float(r, x, p, out, "a radius in metres > 0", positive);
        });
    };
    if (c.type == "plane") {
        if (!r.object(v, ptr, {{"type", "normal", "offset", "friction", "restitution"}})) return;
        Plane pl;
        r.optional(v, ptr, "normal", [&](const json& x, const std::string& p) {
            auto u = r.vec3(x, p);
            if (u && length(*u) < 1e-6f) r.error(p, "expected a non-zero normal, found " + x.dump());
            else if (u) pl.normal = normalize(*u);
        });
        r.optional(v, ptr, "offset", [&](const json& x, const std::string& p) {
            set_float(r, x, p, pl.offset, "a finite offset in metres", nullptr);
        });
        c.settings.shape = pl;
    } else if (c.type == "sphere") {
        if (!r.object(v, ptr, {{"type", "center", "radius", "friction", "restitution", "mass", "velocity", "angular_velocity", "spawn_time", "kinematic"}})) return;
        Sphere s;
        vec("center", s.center);
        radius(s.radius);
        c.settings.shape = s;
    } else if (c.type == "box") {
        if (!r.object(v, ptr, {{"type", "center", "half_extents", "rotation", "friction", "restitution", "mass", "velocity", "angular_velocity", "spawn_time", "kinematic"}})) return;
        Box b;
        vec("center", b.center);
        r.required(v, ptr, "half_extents", "an array of 3 numbers > 0", [&](const json& x, const std::string& p) {
            auto u = r.vec3(x, p, "an array of 3 numbers > 0");
            if (u && !(u->x > 0 && u->y > 0 && u->z > 0)) r.error(p, "expected an array of 3 numbers > 0, found " + x.dump());
            else if (u) b.half_extents = *u;
        });
        r.optional(v, ptr, "rotation", [&](const json& x, const std::string& p) {
            const char* want = "a unit quaternion [w, x, y, z]";
            if (!x.is_array() || x.size() != 4) return r.error(p, std::string("expected ") + want + ", found " + describe(x));
            float q[4];
            for (std::size_t i = 0; i < 4; ++i) {
                auto e = r.number(x[i], Reader::child(p, i), "a finite number");
                if (!e) return;
                q[i] = float(*e);
            }
            float norm = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
            if (!(std::fabs(norm - 1) <= 1e-3f)) return r.error(p, std::string("expected ") + want + ", found " + x.dump() + " of length " + std::to_string(norm));
            b.rotation = normalize(Quat{q[0], q[1], q[2], q[3]});
        });
        c.settings.shape = b;
    } else if (c.type == "capsule") {
        if (!r.object(v, ptr, {{"type", "a", "b", "radius", "friction", "restitution", "mass", "velocity", "angular_velocity", "spawn_time", "kinematic"}})) return;
        Capsule cp;
        vec("a", cp.a);
        vec("b", cp.b);
        radius(cp.radius);
        c.settings.shape = cp;
    } else if (c.type == "mesh") {
        if (!r.object(v, ptr, {{"type", "mesh", "friction", "restitution"}})) return;
        TriangleMesh tm;
        r.required(v, ptr, "mesh", "the path of a mesh file (.obj, .gltf or .glb)", [&](const json& x, const std::string& p) {
            std::filesystem::path resolved;
            if (auto mesh = read_mesh(r, x, p, base_dir, resolved)) {
                tm.positions = std::move(mesh->positions);
                tm.indices = std::move(mesh->indices);
            }
        });
        c.settings.shape = std::move(tm);
    } else {
        return r.error(Reader::child(ptr, "type"), "expected \"plane\", \"sphere\", \"box\", \"capsule\" or \"mesh\", found " + describe(*t));
    }
    common(v);
    if (c.type != "plane") read_motion(r, v, ptr, c.settings);
}

// `what` is the parser's message; byte where it stopped (the end of the token it could not
// take: the 1e400 that overflows is reported on its own line).
std::string syntax_error(const std::string& file, const std::string_view text, std::size_t byte, const std::string& what) {
    std::string msg = what;
    // Drop nlohmann's "[json.exception.parse_error.101] parse error at line L, column C: ".
    if (auto p = msg.find("] "); p != std::string::npos) msg = msg.substr(p + 2);
    if (auto p = msg.find("column "); p != std::string::npos)
        if (auto q = msg.find(": ", p); q != std::string::npos) msg = msg.substr(q + 2);
    std::size_t line = 1, col = 1;
    for (std::size_t i = 0; i + 1 < byte && i < text.size(); ++i) {
        if (text[i] == '\n') ++line, col = 1;
        else ++col;
    }
    return file + ": line " + std::to_string(line) + ", column " + std::to_string(col) + ": invalid JSON: " + msg;
}

}  // namespace

// A problem is one line: control characters (from keys, strings or the file name) are
// written as escapes, so a key with a newline in it cannot split a line.
// Bytes that are not UTF-8 (a file name, or what the JSON parser last read) are written
// as \xNN, so a message is always valid UTF-8 and a terminal shows what was there.
std::string printable(std::string_view s) {
    std::string out;
    out.reserve(s.size());
    // The length of the well-formed UTF-8 sequence at i (RFC 3629: no overlong forms, no
    // surrogates, nothing past U+10FFFF), 0 when there is none.
    const auto sequence = [&](std::size_t i) -> std::size_t {
        const auto b = [&](std::size_t k) { return static_cast<unsigned char>(s[k]); };
        const unsigned char c = b(i);
        std::size_t n = c >= 0xc2 && c <= 0xdf ? 2 : c >= 0xe0 && c <= 0xef ? 3 : c >= 0xf0 && c <= 0xf4 ? 4 : 0;
        if (n == 0 || i + n > s.size()) return 0;
        for (std::size_t k = 1; k < n; ++k)
            if ((b(i + k) & 0xc0) != 0x80) return 0;
        const unsigned char c1 = b(i + 1);
        if ((c == 0xe0 && c1 < 0xa0) || (c == 0xed && c1 > 0x9f) || (c == 0xf0 && c1 < 0x90) || (c == 0xf4 && c1 > 0x8f))
            return 0;
        return n;
    };
    for (std::size_t i = 0; i < s.size();) {
        const unsigned char c = static_cast<unsigned char>(s[i]);
        char hex[8];
        if (c == '\n') out += "\\n";
        else if (c == '\r') out += "\\r";
        else if (c == '\t') out += "\\t";
        else if (c < 0x20 || c == 0x7f) {
            std::snprintf(hex, sizeof hex, "\\u%04x", unsigned(c));
            out += hex;
        } else if (c < 0x80) {
            out += char(c);
        } else if (const std::size_t n = sequence(i)) {
            out.append(s.substr(i, n));
            i += n;
            continue;
        } else {
            std::snprintf(hex, sizeof hex, "\\x%02x", unsigned(c));
            out += hex;
        }
        ++i;
    }
    return out;
}

SceneResult parse_scene(std::string_view text, const std::string& file, const std::filesystem::path& base_dir,
                        const SceneLimits& limits) {
    SceneResult result;
    // The document through nlohmann's SAX interface, built here: a key given twice in one
    // object is an error at its pointer (json::parse kept the last silently), and a parse
    // error keeps its position (a number that overflows, 1e400, came without one).
    struct Builder {
        json root;
        std::vector<json*> stack;
        std::vector<std::string> pointers;  // of each open container
        std::string pending_key;
        std::vector<std::string> duplicates;
        std::size_t error_byte = 0;
        std::string error;

        bool value(json v) {
            if (stack.empty()) {
                root = std::move(v);
                return true;
            }
            json& top = *stack.back();
            if (top.is_array()) {
                top.push_back(std::move(v));
            } else {
                if (top.contains(pending_key)) duplicates.push_back(pointers.back() + "/" + escape_pointer_token(pending_key));
                top[pending_key] = std::move(v);
            }
            return true;
        }
        bool open(json v) {
            std::string ptr;
            json* at = nullptr;
            if (stack.empty()) {
                root = std::move(v);
                at = &root;
            } else if (json& top = *stack.back(); top.is_array()) {
                ptr = pointers.back() + "/" + std::to_string(top.size());
                top.push_back(std::move(v));
                at = &top.back();
            } else {
                ptr = pointers.back() + "/" + escape_pointer_token(pending_key);
                if (top.contains(pending_key)) duplicates.push_back(ptr);
                top[pending_key] = std::move(v);
                at = &top[pending_key];
            }
            stack.push_back(at);
            pointers.push_back(std::move(ptr));
            return true;
        }
        bool close() {
            stack.pop_back();
            pointers.pop_back();
            return true;
        }
        bool null() { return value(nullptr); }
        bool boolean(bool v) { return value(v); }
        bool number_integer(json::number_integer_t v) { return value(v); }
        bool number_unsigned(json::number_unsigned_t v) { return value(v); }
        bool number_float(json::number_float_t v, const json::string_t&) { return value(v); }
        bool string(json::string_t& v) { return value(std::move(v)); }
        bool binary(json::binary_t& v) { return value(json::binary(std::move(v))); }
        bool start_object(std::size_t) { return open(json::object()); }
        bool key(json::string_t& k) {
            pending_key = std::move(k);
            return true;
        }
        bool end_object() { return close(); }
        bool start_array(std::size_t) { return open(json::array()); }
        bool end_array() { return close(); }
        bool parse_error(std::size_t position, const std::string&, const nlohmann::detail::exception& e) {
            error_byte = position;
            error = e.what();
            return false;
        }
    };
    Builder doc;
    bool parsed = false;
    try {
        parsed = json::sax_parse(text.begin(), text.end(), &doc);
    } catch (const json::exception& e) {
        doc.error = e.what();
    }
    if (!parsed) {
        result.errors.push_back(one_line(syntax_error(file, text, doc.error_byte, doc.error.empty() ? "unreadable" : doc.error)));
        return result;
    }
    for (const std::string& ptr : doc.duplicates)
        result.errors.push_back(one_line(file + ": " + ptr + ": duplicate key: a key may appear once in an object"));
    if (!result.errors.empty()) return result;
    json root = std::move(doc.root);
    // Mesh files (and their glTF buffers) only from where the caller allows.
    std::optional<ScopedMeshReadPolicy> read_policy;
    if (!limits.read_roots.empty()) read_policy.emplace(MeshReadPolicy{limits.read_roots, MeshReadPolicy{}.max_file_bytes, limits.outside_hint});
    Reader r(file, result.errors, limits.max_particles);
    Scene scene;
    scene.file = base_dir;
    if (!r.object(root, "", {{"format", "duration", "solver", "bodies", "colliders"}})) return result;
    r.optional(root, "", "format", [&](const json& x, const std::string& p) {
        if (!x.is_string() || x.get<std::string>() != "pbdeform/scene@1")
            r.error(p, "expected \"pbdeform/scene@1\", found " + describe(x));
    });
    r.optional(root, "", "duration", [&](const json& x, const std::string& p) {
        if (auto d = r.number(x, p, "a duration in seconds >= 0 (at most 1e6)", [](double x_) { return x_ >= 0 && x_ <= 1e6; }))
            scene.duration = *d;
    });
    r.optional(root, "", "solver", [&](const json& x, const std::string& p) {
        read_solver(r, x, p, scene.solver);
        const std::int64_t sweeps = std::int64_t(scene.solver.substeps) * scene.solver.iterations;
        if (sweeps > limits.max_sweeps)
            r.error(p, "expected substeps x iterations of at most " + std::to_string(limits.max_sweeps) + ", found " +
                           std::to_string(scene.solver.substeps) + " x " + std::to_string(scene.solver.iterations) + " = " +
                           std::to_string(sweeps) + " (each frame schedules every sweep ahead)");
    });
    r.optional(root, "", "bodies", [&](const json& x, const std::string& p) {
        if (!x.is_array()) return r.error(p, "expected an array of bodies, found " + describe(x));
        std::int64_t total = 0;
        std::map<std::string, std::size_t> names;
        // "mesh_cage": { "per_node": true } makes one body per glTF node that holds a mesh, named
        // "NAME/NODE", its cage (and its skin, when it names the same file) that node alone.
        std::vector<std::pair<std::size_t, json>> entries;
        for (std::size_t i = 0; i < x.size(); ++i) {
            const json& body = x[i];
            const bool split = body.is_object() && body.contains("mesh_cage") && body["mesh_cage"].is_object() &&
                               body["mesh_cage"].contains("per_node");
            if (!split) {
                entries.emplace_back(i, body);
                continue;
            }
            const std::string q = Reader::child(Reader::child(Reader::child(p, i), "mesh_cage"), "per_node");
            const json& mc = body["mesh_cage"];
            if (!mc["per_node"].is_boolean()) {
                r.error(q, "expected true or false, found " + describe(mc["per_node"]));
                continue;
            }
            json plain = body;
            plain["mesh_cage"].erase("per_node");
            if (!mc["per_node"].get<bool>()) {
                entries.emplace_back(i, plain);
                continue;
            }
            if (mc.contains("node")) {
                r.error(q, "expected either \"per_node\" or \"node\", found both");
                continue;
            }
            if (!mc.contains("mesh") || !mc["mesh"].is_string()) {
                entries.emplace_back(i, plain);  // read_body reports the missing mesh
                continue;
            }
            std::vector<std::string> nodes;
            try {
                nodes = mesh_node_names(base_dir / std::filesystem::path(mc["mesh"].get<std::string>()));
            } catch (const MeshError& e) {
                r.error(Reader::child(Reader::child(Reader::child(p, i), "mesh_cage"), "mesh"), std::string("cannot load it: ") + e.what());
                continue;
            }
            if (nodes.empty()) {
                r.error(q, "expected a glTF file with nodes that hold meshes, found none in " + mc["mesh"].dump());
                continue;
            }
            const std::string base = body.contains("name") && body["name"].is_string() ? body["name"].get<std::string>() : "body" + std::to_string(i);
            for (const std::string& node : nodes) {
                json one = plain;
                one["name"] = base + "/" + node;
                one["mesh_cage"]["node"] = node;
                if (one.contains("skin") && one["skin"].is_object() && !one["skin"].contains("node") && one["skin"].value("mesh", json()) == mc["mesh"])
                    one["skin"]["node"] = node;
                entries.emplace_back(i, std::move(one));
            }
        }
        for (const auto& [i, entry] : entries) {
            BodySettings b;
            std::optional<SkinDesc> skin;
            std::optional<MeshCageDesc> mesh_cage;
            std::optional<MaterialReport> material;
            read_body(r, entry, Reader::child(p, i), i, base_dir, scene.solver, b, skin, mesh_cage, material);
            scene.skins.push_back(std::move(skin));
            scene.mesh_cages.push_back(std::move(mesh_cage));
            scene.materials.push_back(std::move(material));
            total += std::int64_t(b.cage.positions.size());
            auto [it, fresh] = names.emplace(b.name, i);
            if (!fresh) r.error(Reader::child(Reader::child(p, i), "name"), "expected a unique name, found \"" + b.name + "\" again (first at /bodies/" + std::to_string(it->second) + ")");
            scene.bodies.push_back(std::move(b));
        }
        if (total > r.max_particles())
            r.error(p, "expected at most " + std::to_string(r.max_particles()) + " particles in all, found " + std::to_string(total));
    });
    r.optional(root, "", "colliders", [&](const json& x, const std::string& p) {
        if (!x.is_array()) return r.error(p, "expected an array of colliders, found " + describe(x));
        for (std::size_t i = 0; i < x.size(); ++i) {
            SceneCollider c;
            read_collider(r, x[i], Reader::child(p, i), base_dir, c);
            scene.colliders.push_back(std::move(c));
        }
    });
    if (!result.errors.empty()) return result;
    // The settings hash: the document without what leaves a run's results alone, then the
    // particles and triangles the files it names gave.
    std::uint64_t hash = 0xcbf29ce484222325ull;
    const auto mix = [&](const void* data, std::size_t bytes) {
        const auto* p = static_cast<const unsigned char*>(data);
        for (std::size_t i = 0; i < bytes; ++i) hash = (hash ^ p[i]) * 0x100000001b3ull;
    };
    const auto mix_vec = [&](const auto& v) {
        const std::uint64_t n = v.size();
        mix(&n, sizeof n);
        if (n) mix(v.data(), v.size() * sizeof(v[0]));
    };
    {
        json normal = root;
        normal.erase("duration");
        if (auto it = normal.find("solver"); it != normal.end() && it->is_object()) {
            it->erase("threads");
            if (it->empty()) normal.erase("solver");
        }
        std::vector<json*> pending{&normal};
        while (!pending.empty()) {
            json* j = pending.back();
            pending.pop_back();
            if (j->is_object()) {
                for (auto it = j->begin(); it != j->end();) {
                    if (!it.key().empty() && it.key()[0] == '_') it = j->erase(it);
                    else pending.push_back(&*it), ++it;
                }
            } else if (j->is_array()) {
                for (auto& e : *j) pending.push_back(&e);
            }
        }
        const std::string text_normal = normal.dump();
        mix(text_normal.data(), text_normal.size());
    }
    for (const BodySettings& b : scene.bodies) {
        mix_vec(b.cage.positions);
        mix_vec(b.cage.masses);
        mix_vec(b.cage.links);
        mix_vec(b.cage.tets);
    }
    for (const SceneCollider& c : scene.colliders)
        if (const auto* m = std::get_if<TriangleMesh>(&c.settings.shape)) {
            mix_vec(m->positions);
            mix_vec(m->indices);
        }
    scene.settings_hash = hash;
    result.scene = std::move(scene);
    return result;
}

SceneResult load_scene(const std::filesystem::path& file, const SceneLimits& limits) {
    SceneResult r;
    const std::string name = file.string();
    // Checked before it is opened: a FIFO blocked the open, /dev/zero read 4 GB first.
    std::error_code ec;
    const auto st = std::filesystem::status(file, ec);
    if (ec || !std::filesystem::exists(st)) {
        r.errors.push_back(one_line(name + ": cannot open the file" + (ec ? ": " + ec.message() : std::string(": no such file"))));
        return r;
    }
    if (std::filesystem::is_directory(st)) {
        r.errors.push_back(one_line(name + ": cannot open the file: expected a scene file, found a directory"));
        return r;
    }
    if (!std::filesystem::is_regular_file(st)) {
        r.errors.push_back(one_line(name + ": cannot open the file: expected a regular file, found a FIFO, socket or device"));
        return r;
    }
    const std::uintmax_t size = std::filesystem::file_size(file, ec);
    if (!ec && size > limits.max_file_bytes) {
        r.errors.push_back(one_line(name + ": expected a scene file of at most " + std::to_string(limits.max_file_bytes) +
                                    " bytes, found " + std::to_string(size)));
        return r;
    }
    std::ifstream in(file, std::ios::binary);
    if (!in) {
        r.errors.push_back(one_line(name + ": cannot open the file"));
        return r;
    }
    std::string text(ec ? 0 : static_cast<std::size_t>(size), '\0');
    in.read(text.data(), std::streamsize(text.size()));
    if (in.bad() || std::size_t(in.gcount()) != text.size()) {
        r.errors.push_back(one_line(name + ": cannot read the file"));
        return r;
    }
    r = parse_scene(text, name, file.parent_path(), limits);
    if (r.scene) r.scene->file = file;
    return r;
}

World make_world(const Scene& scene) {
    WorldSettings ws;
    ws.substeps = scene.solver.substeps;
    ws.iterations = scene.solver.iterations;
    ws.gravity = scene.solver.gravity;
    ws.sweep = scene.solver.sweep;
    ws.seed = scene.solver.seed;
    World world(ws);
    world.add_bodies(scene.bodies);
    for (const auto& c : scene.colliders) world.add_collider(c.settings);
    return world;
}

}  // namespace pbdeform::io
