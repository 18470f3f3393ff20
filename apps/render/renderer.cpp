#include "renderer.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <stdexcept>
#include <string>
#include <variant>

#include "gl.h"

namespace pbdeform::render {

namespace {

constexpr float kPi = 3.14159265f;

// Lambert from a key light above and in front, a fill from the camera, hemisphere
// ambient; two-sided, so open sheets (cloth) shade on both faces.
const char* kMeshVs = R"(#version 330 core
layout(location = 0) in vec3 pos;
layout(location = 1) in vec3 nrm;
layout(location = 2) in vec4 col;
uniform mat4 vp;
out vec3 v_n;
out vec3 v_p;
out vec4 v_c;
void main() { v_n = nrm; v_p = pos; v_c = col; gl_Position = vp * vec4(pos, 1.0); }
)";
const char* kMeshFs = R"(#version 330 core
in vec3 v_n;
in vec3 v_p;
in vec4 v_c;
uniform vec3 eye;
out vec4 frag;
void main() {
    vec3 n = normalize(v_n);
    vec3 v = normalize(eye - v_p);
    if (dot(n, v) < 0.0) n = -n;
    vec3 key = normalize(vec3(0.4, 1.0, 0.6));
    float diffuse = max(dot(n, key), 0.0) * 0.65 + max(dot(n, v), 0.0) * 0.25;
    float ambient = mix(0.18, 0.32, 0.5 + 0.5 * n.y);
    float spec = pow(max(dot(reflect(-key, n), v), 0.0), 32.0) * 0.15;
    frag = vec4(v_c.rgb * (ambient + diffuse) + vec3(spec), v_c.a);
}
)";
const char* kLineVs = R"(#version 330 core
layout(location = 0) in vec3 pos;
layout(location = 2) in vec4 col;
uniform mat4 vp;
out vec4 v_c;
void main() { v_c = col; gl_Position = vp * vec4(pos, 1.0); }
)";
const char* kLineFs = R"(#version 330 core
in vec4 v_c;
out vec4 frag;
void main() { frag = v_c; }
)";
// Sphere impostors: a point sprite sized to the sphere's projected radius, shaded as a
// sphere in the fragment shader (cheaper than thousands of sphere meshes).
const char* kPointVs = R"(#version 330 core
layout(location = 0) in vec3 pos;
layout(location = 1) in float radius;
layout(location = 2) in vec4 col;
uniform mat4 vp;
uniform float pixels_per_unit;
out vec4 v_c;
void main() {
    v_c = col;
    gl_Position = vp * vec4(pos, 1.0);
    gl_PointSize = max(2.0, 2.0 * radius * pixels_per_unit / max(gl_Position.w, 1e-4));
}
)";
const char* kPointFs = R"(#version 330 core
in vec4 v_c;
out vec4 frag;
void main() {
    vec2 d = gl_PointCoord * 2.0 - 1.0;
    float r2 = dot(d, d);
    if (r2 > 1.0) discard;
    vec3 n = vec3(d.x, -d.y, sqrt(1.0 - r2));
    float l = 0.35 + 0.65 * max(dot(n, normalize(vec3(-0.4, 0.6, 0.7))), 0.0);
    frag = vec4(v_c.rgb * l, v_c.a);
}
)";

unsigned compile(GLenum type, const char* src) {
    GLuint s = glCreateShader(type);
    glShaderSource(s, 1, &src, nullptr);
    glCompileShader(s);
    GLint ok = 0;
    glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
    if (!ok) {
        char log[2048] = {};
        glGetShaderInfoLog(s, sizeof log, nullptr, log);
        glDeleteShader(s);
        throw std::runtime_error(std::string("renderer: shader does not compile: ") + log);
    }
    return s;
}

unsigned link(const char* vs, const char* fs) {
    GLuint v = compile(GL_VERTEX_SHADER, vs), f = compile(GL_FRAGMENT_SHADER, fs);
    GLuint p = glCreateProgram();
    glAttachShader(p, v);
    glAttachShader(p, f);
    glLinkProgram(p);
    glDeleteShader(v);
    glDeleteShader(f);
    GLint ok = 0;
    glGetProgramiv(p, GL_LINK_STATUS, &ok);
    if (!ok) {
        char log[2048] = {};
        glGetProgramInfoLog(p, sizeof log, nullptr, log);
        glDeleteProgram(p);
        throw std::runtime_error(std::string("renderer: shader program does not link: ") + log);
    }
    return p;
}

void put(float (&dst)[3], Vec3 v) {
    dst[0] = v.x;
    dst[1] = v.y;
    dst[2] = v.z;
}
void put(std::uint8_t (&dst)[4], Rgba c) {
    dst[0] = c.r;
    dst[1] = c.g;
    dst[2] = c.b;
    dst[3] = c.a;
}

std::uint8_t lerp8(std::uint8_t a, std::uint8_t b, float t) {
    return std::uint8_t(std::lround(float(a) + (float(b) - float(a)) * t));
}
Rgba lerp(Rgba a, Rgba b, float t) {
    return {lerp8(a.r, b.r, t), lerp8(a.g, b.g, t), lerp8(a.b, b.b, t), lerp8(a.a, b.a, t)};
}
Rgba scaled(Rgba c, float s) {
    auto f = [s](std::uint8_t v) { return std::uint8_t(std::clamp(std::lround(float(v) * s), 0L, 255L)); };
    return {f(c.r), f(c.g), f(c.b), c.a};
}

// Any unit vector perpendicular to n.
Vec3 perpendicular(Vec3 n) {
    Vec3 t = std::fabs(n.x) < 0.9f ? Vec3{1, 0, 0} : Vec3{0, 1, 0};
    return normalize(cross(n, t));
}

template <class Vertex>
void upload(unsigned vbo, const std::vector<Vertex>& v) {
    glBindBuffer(GL_ARRAY_BUFFER, vbo);
    glBufferData(GL_ARRAY_BUFFER, GLsizeiptr(v.size() * sizeof(Vertex)), v.data(), GL_STREAM_DRAW);
}

}  // namespace

Rgba strain_colour(float strain, float full) {
    const Rgba rest{150, 150, 150, 255}, stretched{220, 30, 30, 255}, compressed{30, 70, 230, 255};
    const float t = std::clamp(std::fabs(strain) / std::max(full, 1e-9f), 0.0f, 1.0f);
    return lerp(rest, strain > 0 ? stretched : compressed, t);
}

Rgba body_colour(std::size_t index) {
    static const Rgba palette[] = {{226, 160, 70, 255}, {90, 170, 110, 255}, {110, 140, 210, 255},
                                   {200, 100, 160, 255}, {90, 180, 190, 255}, {190, 180, 80, 255}};
    return palette[index % std::size(palette)];
}

Renderer::Renderer() {
    mesh_prog_ = link(kMeshVs, kMeshFs);
    line_prog_ = link(kLineVs, kLineFs);
    point_prog_ = link(kPointVs, kPointFs);
    glGenVertexArrays(3, vao_);
    glGenBuffers(3, vbo_);
    auto attrib = [](GLuint loc, GLint n, GLenum type, GLboolean norm, GLsizei stride, std::size_t offset) {
        glEnableVertexAttribArray(loc);
        glVertexAttribPointer(loc, n, type, norm, stride, reinterpret_cast<const void*>(offset));
    };
    glBindVertexArray(vao_[0]);
    glBindBuffer(GL_ARRAY_BUFFER, vbo_[0]);
    attrib(0, 3, GL_FLOAT, GL_FALSE, sizeof(MeshVertex), offsetof(MeshVertex, p));
    attrib(1, 3, GL_FLOAT, GL_FALSE, sizeof(MeshVertex), offsetof(MeshVertex, n));
    attrib(2, 4, GL_UNSIGNED_BYTE, GL_TRUE, sizeof(MeshVertex), offsetof(MeshVertex, c));
    glBindVertexArray(vao_[1]);
    glBindBuffer(GL_ARRAY_BUFFER, vbo_[1]);
    attrib(0, 3, GL_FLOAT, GL_FALSE, sizeof(LineVertex), offsetof(LineVertex, p));
    attrib(2, 4, GL_UNSIGNED_BYTE, GL_TRUE, sizeof(LineVertex), offsetof(LineVertex, c));
    glBindVertexArray(vao_[2]);
    glBindBuffer(GL_ARRAY_BUFFER, vbo_[2]);
    attrib(0, 3, GL_FLOAT, GL_FALSE, sizeof(PointVertex), offsetof(PointVertex, p));
    attrib(1, 1, GL_FLOAT, GL_FALSE, sizeof(PointVertex), offsetof(PointVertex, r));
    attrib(2, 4, GL_UNSIGNED_BYTE, GL_TRUE, sizeof(PointVertex), offsetof(PointVertex, c));
    glBindVertexArray(0);
    if (GLenum e = glGetError(); e != GL_NO_ERROR)
        throw std::runtime_error("renderer: OpenGL error " + std::to_string(e) + " while setting up");
}

Renderer::~Renderer() {
    glDeleteBuffers(3, vbo_);
    glDeleteVertexArrays(3, vao_);
    glDeleteProgram(mesh_prog_);
    glDeleteProgram(line_prog_);
    glDeleteProgram(point_prog_);
}

void Renderer::triangle(Vec3 a, Vec3 b, Vec3 c, Vec3 na, Vec3 nb, Vec3 nc, Rgba colour) {
    MeshVertex v[3];
    put(v[0].p, a), put(v[1].p, b), put(v[2].p, c);
    put(v[0].n, na), put(v[1].n, nb), put(v[2].n, nc);
    for (auto& x : v) put(x.c, colour);
    tris_.insert(tris_.end(), v, v + 3);
}

void Renderer::mesh(std::span<const Vec3> positions, std::span<const Vec3> normals,
                    std::span<const std::uint32_t> indices, Rgba colour) {
    for (std::size_t i = 0; i + 2 < indices.size(); i += 3) {
        const std::uint32_t a = indices[i], b = indices[i + 1], c = indices[i + 2];
        if (a >= positions.size() || b >= positions.size() || c >= positions.size()) continue;
        Vec3 face = normalize(cross(positions[b] - positions[a], positions[c] - positions[a]));
        auto n = [&](std::uint32_t k) { return k < normals.size() ? normals[k] : face; };
        triangle(positions[a], positions[b], positions[c], n(a), n(b), n(c), colour);
    }
}

void Renderer::strain_mesh(std::span<const Vec3> positions, std::span<const Vec3> normals, std::span<const float> strain,
                           std::span<const std::uint32_t> indices, Rgba colour, float full) {
    auto tint = [&](std::uint32_t k) {
        const float v = k < strain.size() ? strain[k] : 0.0f;
        const float t = std::clamp(std::fabs(v) / std::max(full, 1e-9f), 0.0f, 1.0f);
        return lerp(colour, v > 0 ? Rgba{220, 30, 30, 255} : Rgba{30, 70, 230, 255}, t);
    };
    for (std::size_t i = 0; i + 2 < indices.size(); i += 3) {
        const std::uint32_t k[3] = {indices[i], indices[i + 1], indices[i + 2]};
        if (k[0] >= positions.size() || k[1] >= positions.size() || k[2] >= positions.size()) continue;
        MeshVertex v[3];
        for (int j = 0; j < 3; ++j) {
            put(v[j].p, positions[k[j]]);
            put(v[j].n, k[j] < normals.size() ? normals[k[j]] : Vec3{0, 1, 0});
            put(v[j].c, tint(k[j]));
        }
        tris_.insert(tris_.end(), v, v + 3);
    }
}

void Renderer::line(Vec3 a, Vec3 b, Rgba colour) {
    LineVertex v[2];
    put(v[0].p, a), put(v[1].p, b);
    put(v[0].c, colour), put(v[1].c, colour);
    lines_.insert(lines_.end(), v, v + 2);
}

void Renderer::point(Vec3 p, float radius, Rgba colour) {
    PointVertex v;
    put(v.p, p);
    v.r = radius;
    put(v.c, colour);
    points_.push_back(v);
}

void Renderer::sphere(Vec3 centre, float radius, Rgba colour) { capsule(centre, centre, radius, colour); }

void Renderer::box(Vec3 centre, Vec3 half, Quat q, Rgba colour) {
    for (int axis = 0; axis < 3; ++axis)
        for (float sign : {-1.0f, 1.0f}) {
            Vec3 n{}, u{}, v{};
            n[axis] = sign;
            u[(axis + 1) % 3] = half[(axis + 1) % 3];
            v[(axis + 2) % 3] = half[(axis + 2) % 3];
            Vec3 c = centre + rotate(q, n * half[axis]);
            Vec3 wn = rotate(q, n), wu = rotate(q, u), wv = rotate(q, v);
            // Winding is irrelevant: the mesh shader lights both faces.
            triangle(c - wu - wv, c + wu - wv, c + wu + wv, wn, wn, wn, colour);
            triangle(c - wu - wv, c + wu + wv, c - wu + wv, wn, wn, wn, colour);
        }
}

// Rings of latitude from the bottom pole to the top, the lower half around a, the upper
// around b: a sphere when a == b, a capsule otherwise.
void Renderer::capsule(Vec3 a, Vec3 b, float radius, Rgba colour) {
    Vec3 axis = length(b - a) > 1e-9f ? normalize(b - a) : Vec3{0, 1, 0};
    Vec3 u = perpendicular(axis), v = cross(axis, u);
    constexpr int kLon = 32, kHalfLat = 8;
    struct Ring {
        Vec3 centre;
        float phi;
    };
    std::vector<Ring> rings;
    for (int i = 0; i <= kHalfLat; ++i) rings.push_back({a, -0.5f * kPi + 0.5f * kPi * float(i) / kHalfLat});
    for (int i = 0; i <= kHalfLat; ++i) rings.push_back({b, 0.5f * kPi * float(i) / kHalfLat});
    auto vertex = [&](const Ring& r, int j, Vec3& p, Vec3& n) {
        float theta = 2.0f * kPi * float(j) / kLon;
        n = axis * std::sin(r.phi) + (u * std::cos(theta) + v * std::sin(theta)) * std::cos(r.phi);
        p = r.centre + n * radius;
    };
    for (std::size_t i = 0; i + 1 < rings.size(); ++i)
        for (int j = 0; j < kLon; ++j) {
            Vec3 p00, p01, p10, p11, n00, n01, n10, n11;
            vertex(rings[i], j, p00, n00);
            vertex(rings[i], j + 1, p01, n01);
            vertex(rings[i + 1], j, p10, n10);
            vertex(rings[i + 1], j + 1, p11, n11);
            triangle(p00, p01, p11, n00, n01, n11, colour);
            triangle(p00, p11, p10, n00, n11, n10, colour);
        }
}

void Renderer::plane_grid(const Plane& plane, Vec3 around, float extent, Rgba fill, Rgba lines) {
    const Vec3 n = normalize(plane.normal);
    const Vec3 c = around - n * (dot(n, around) - plane.offset);
    const Vec3 u = perpendicular(n), v = cross(n, u);
    // Spacing of 1, 2 or 5 times a power of ten, about 20 cells across.
    const float raw = 2.0f * extent / 20.0f;
    const float p10 = std::pow(10.0f, std::floor(std::log10(raw)));
    const float m = raw / p10;
    const float step = (m < 1.5f ? 1.0f : m < 3.5f ? 2.0f : m < 7.5f ? 5.0f : 10.0f) * p10;
    const int half = int(std::ceil(extent / step));
    const float e = float(half) * step;
    // Snap to the world grid so lines do not slide with `around`.
    const float cu = std::round(dot(c, u) / step) * step - dot(c, u);
    const float cv = std::round(dot(c, v) / step) * step - dot(c, v);
    const Vec3 o = c + u * cu + v * cv;
    triangle(o - u * e - v * e, o + u * e - v * e, o + u * e + v * e, n, n, n, fill);
    triangle(o - u * e - v * e, o + u * e + v * e, o - u * e + v * e, n, n, n, fill);
    const Vec3 lift = n * (1e-3f * e);  // above the fill, against depth fighting
    for (int i = -half; i <= half; ++i) {
        const float s = float(i) * step;
        Rgba col = i == 0 ? scaled(lines, 0.7f) : lines;
        line(o + u * s - v * e + lift, o + u * s + v * e + lift, col);
        line(o - u * e + v * s + lift, o + u * e + v * s + lift, col);
    }
}

void Renderer::add_world(const World& world, std::span<const Skin* const> skins, const DrawOptions& o) {
    const Aabb bounds = scene_bounds(world);
    const Vec3 centre = (bounds.min + bounds.max) * 0.5f;
    const float extent = std::max(2.0f, 1.5f * length(bounds.max - bounds.min));
    bool have_plane = false;
    for (std::size_t i = 0; i < world.collider_count(); ++i) {
        const ColliderId id = world.collider_at(i);
        const ColliderSettings& cs = world.collider_settings(id);
        // Moving colliders are drawn where they are now; the settings hold the spawn pose.
        const ColliderState st = world.collider_state(id);
        if (!st.active) continue;
        const Rgba col = cs.motion == Motion::fixed ? Rgba{175, 178, 186, 255} : Rgba{200, 80, 60, 255};
        if (auto* p = std::get_if<Plane>(&cs.shape)) {
            have_plane = true;
            if (o.grid) plane_grid(*p, centre, extent, {214, 217, 222, 255}, {160, 164, 172, 255});
        } else if (!o.colliders) {
            continue;
        } else if (auto* s = std::get_if<Sphere>(&cs.shape)) {
            sphere(st.position, s->radius, col);
        } else if (auto* b = std::get_if<Box>(&cs.shape)) {
            box(st.position, b->half_extents, st.rotation, col);
        } else if (auto* m = std::get_if<TriangleMesh>(&cs.shape)) {
            // Flat-shaded: each triangle with its face normal.
            for (std::size_t t = 0; t + 2 < m->indices.size(); t += 3) {
                const Vec3 p0 = m->positions[m->indices[t]], p1 = m->positions[m->indices[t + 1]];
                const Vec3 p2 = m->positions[m->indices[t + 2]];
                const Vec3 n = normalize(cross(p1 - p0, p2 - p0));
                triangle(p0, p1, p2, n, n, n, col);
            }
        } else if (auto* c = std::get_if<Capsule>(&cs.shape)) {
            if (cs.motion == Motion::fixed) {
                capsule(c->a, c->b, c->radius, col);
            } else {
                // A moving capsule's rotation takes its local y axis to the segment.
                const Vec3 h = rotate(st.rotation, {0, 0.5f * length(c->b - c->a), 0});
                capsule(st.position - h, st.position + h, c->radius, col);
            }
        }
    }
    if (o.grid && !have_plane) plane_grid(Plane{{0, 1, 0}, bounds.min.y}, centre, extent, {214, 217, 222, 255}, {160, 164, 172, 255});

    for (std::size_t bi = 0; bi < world.body_count(); ++bi) {
        const BodyId id = world.body_at(bi);
        const Skin* skin = bi < skins.size() ? skins[bi] : nullptr;
        const bool skinned = o.skins && skin;
        const Rgba colour = body_colour(bi);
        const std::vector<Vec3> x = world.positions(id);
        CageSurface* surface = !skinned && o.surface ? surface_of(world, bi) : nullptr;
        const bool tinted = o.strain_colours && (skinned ? o.skin_strain : surface != nullptr);
        const std::vector<Link> links = o.links || tinted ? world.links(id) : std::vector<Link>{};
        const std::vector<float> strain = o.links || tinted ? world.link_strains(id) : std::vector<float>{};
        // Each particle's value: the mean strain of its links.
        std::vector<float> particle_strain;
        if (tinted) {
            particle_strain.assign(x.size(), 0.0f);
            std::vector<int> count(x.size(), 0);
            for (std::size_t k = 0; k < links.size() && k < strain.size(); ++k)
                for (std::uint32_t p : links[k])
                    if (p < x.size()) particle_strain[p] += strain[k], ++count[p];
            for (std::size_t p = 0; p < x.size(); ++p)
                if (count[p]) particle_strain[p] /= float(count[p]);
        }
        if (skinned && tinted) {
            const std::size_t k = std::size_t(skin->influences_per_vertex());
            const auto ip = skin->influence_particles();
            const auto iw = skin->influence_weights();
            std::vector<float> v(skin->vertex_count(), 0.0f);
            for (std::size_t i = 0; i < v.size(); ++i)
                for (std::size_t j = i * k; j < (i + 1) * k && j < ip.size(); ++j)
                    if (ip[j] < particle_strain.size()) v[i] += iw[j] * particle_strain[ip[j]];
            strain_mesh(skin->positions(), skin->normals(), v, skin->mesh().indices, colour, o.strain_full);
        } else if (skinned) {
            mesh(skin->positions(), skin->normals(), skin->mesh().indices, colour);
        }
        if (surface) {
            // Faces whose edges broke are left out, so a tear shows.
            std::vector<bool> intact;
            const BodySettings& bs = world.body_settings(id);
            if (world.broken_link_count(id) > 0) {
                std::vector<Link> now = links.empty() ? world.links(id) : links;
                auto key = [](Link l) { return std::uint64_t(std::min(l[0], l[1])) << 32 | std::max(l[0], l[1]); };
                std::vector<std::uint64_t> keys;
                for (const Link& l : now) keys.push_back(key(l));
                std::sort(keys.begin(), keys.end());
                intact.resize(bs.cage.links.size());
                for (std::size_t l = 0; l < intact.size(); ++l) intact[l] = std::binary_search(keys.begin(), keys.end(), key(bs.cage.links[l]));
            }
            surface->update(x, particle_strain, intact);
            if (tinted) strain_mesh(surface->positions(), surface->normals(), surface->values(), surface->indices(), colour, o.strain_full);
            else mesh(surface->positions(), surface->normals(), surface->indices(), colour);
        }
        const bool solid = skinned || surface;
        if ((o.links || !solid) && (!solid || o.links_over_skin)) {
            const std::vector<Link> all = links.empty() ? world.links(id) : links;
            const std::vector<float> s = strain.empty() ? world.link_strains(id) : strain;
            for (std::size_t k = 0; k < all.size(); ++k) {
                Rgba c = o.strain_colours && k < s.size() ? strain_colour(s[k], o.strain_full) : Rgba{120, 120, 120, 255};
                line(x[all[k][0]], x[all[k][1]], c);
            }
        }
        // Particles torn off a surface are drawn as dots, at their contact radius.
        const bool torn = surface && world.broken_link_count(id) > 0;
        if ((o.particles && !skinned) || !solid || torn) {
            const BodySettings& bs = world.body_settings(id);
            std::vector<bool> pinned(x.size(), false);
            for (std::uint32_t f : bs.fixed)
                if (f < pinned.size()) pinned[f] = true;
            const bool all = (o.particles && !skinned) || !solid;
            const float r = bs.radius * (all ? o.particle_scale : 1.0f);
            for (std::size_t k = 0; k < x.size(); ++k)
                if (all || !surface->covers(k)) point(x[k], r, pinned[k] ? Rgba{60, 60, 60, 255} : colour);
        }
    }
}

CageSurface* Renderer::surface_of(const World& world, std::size_t body) {
    if (surfaces_.size() < world.body_count()) surfaces_.resize(world.body_count());
    const BodySettings& bs = world.body_settings(world.body_at(body));
    CachedSurface& c = surfaces_[body];
    const Vec3 first = bs.cage.positions.empty() ? Vec3{} : bs.cage.positions.front();
    if (c.settings != &bs || c.particles != bs.cage.positions.size() || c.links != bs.cage.links.size() || !(c.first == first)) {
        c.settings = &bs;
        c.particles = bs.cage.positions.size();
        c.links = bs.cage.links.size();
        c.first = first;
        c.surface = CageSurface::build(bs.cage, bs.radius);
    }
    return c.surface ? &*c.surface : nullptr;
}

namespace {
Rgba rgba(DebugColour c) {
    const auto byte = [](float v) { return std::uint8_t(std::lround(255 * std::clamp(v, 0.0f, 1.0f))); };
    return {byte(c.r), byte(c.g), byte(c.b), byte(c.a)};
}
}  // namespace

void Renderer::line(Vec3 from, Vec3 to, DebugColour colour) { line(from, to, rgba(colour)); }
void Renderer::point(Vec3 at, float radius, DebugColour colour) { point(at, radius, rgba(colour)); }
void Renderer::triangle(Vec3 a, Vec3 b, Vec3 c, DebugColour colour) {
    const Vec3 n = normalize(cross(b - a, c - a));
    triangle(a, b, c, n, n, n, rgba(colour));
}

void Renderer::add_contacts(const World& world, const DrawOptions& o) {
    if (!o.contacts || o.debug) return;  // the debug picture has them
    DebugDrawSettings only;
    only.links = only.particles = only.surfaces = only.colliders = false;
    world.debug_draw(*this, only);
}

void Renderer::add_debug(const World& world, const DrawOptions& o) {
    if (!o.debug) return;
    DebugDrawSettings ds;
    ds.surfaces = false;  // the scene's own surfaces and skins are drawn already
    ds.full_strain = o.strain_full;
    world.debug_draw(*this, ds);
}

void Renderer::add_broken_links(const World& world, std::span<const std::pair<std::size_t, Link>> broken,
                                const DrawOptions& o) {
    if (!o.broken_links) return;
    std::size_t cached_body = SIZE_MAX;
    std::vector<Vec3> x;
    for (const auto& [body, link] : broken) {
        if (body >= world.body_count()) continue;
        if (body != cached_body) x = world.positions(world.body_at(body)), cached_body = body;
        if (link[0] >= x.size() || link[1] >= x.size()) continue;
        // Each broken end drawn at most two contact radii long: an end thrown far away must not
        // draw a long line.
        const Vec3 a = x[link[0]], b = x[link[1]];
        const float len = length(b - a), end_length = std::min(0.3f * len, 2.0f * world.body_settings(world.body_at(body)).radius);
        if (!(len > 0)) continue;
        const Vec3 d = (b - a) / len * end_length;
        line(a, a + d, Rgba{20, 20, 20, 255});
        line(b, b - d, Rgba{20, 20, 20, 255});
    }
}

void Renderer::render(const Camera& camera, int width, int height, Rgba bg) {
    glViewport(0, 0, width, height);
    glClearColor(float(bg.r) / 255.0f, float(bg.g) / 255.0f, float(bg.b) / 255.0f, 1.0f);
    glClearDepth(1.0);
    glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
    glEnable(GL_DEPTH_TEST);
    glDepthFunc(GL_LEQUAL);
    glDisable(GL_CULL_FACE);
    glDisable(GL_BLEND);
    glEnable(GL_PROGRAM_POINT_SIZE);
    glEnable(GL_MULTISAMPLE);
    const Mat4 proj = camera.projection(float(width) / float(std::max(height, 1)));
    const Mat4 vp = proj * camera.view();
    const Vec3 eye = camera.eye();

    glUseProgram(mesh_prog_);
    glUniformMatrix4fv(glGetUniformLocation(mesh_prog_, "vp"), 1, GL_FALSE, vp.m);
    glUniform3f(glGetUniformLocation(mesh_prog_, "eye"), eye.x, eye.y, eye.z);
    upload(vbo_[0], tris_);
    glBindVertexArray(vao_[0]);
    glDrawArrays(GL_TRIANGLES, 0, GLsizei(tris_.size()));

    glUseProgram(point_prog_);
    glUniformMatrix4fv(glGetUniformLocation(point_prog_, "vp"), 1, GL_FALSE, vp.m);
    // proj[1][1] maps a unit at depth w to proj[1][1] / w of half the view height.
    glUniform1f(glGetUniformLocation(point_prog_, "pixels_per_unit"), proj.m[5] * 0.5f * float(height));
    upload(vbo_[2], points_);
    glBindVertexArray(vao_[2]);
    glDrawArrays(GL_POINTS, 0, GLsizei(points_.size()));

    glUseProgram(line_prog_);
    glUniformMatrix4fv(glGetUniformLocation(line_prog_, "vp"), 1, GL_FALSE, vp.m);
    upload(vbo_[1], lines_);
    glBindVertexArray(vao_[1]);
    glDrawArrays(GL_LINES, 0, GLsizei(lines_.size()));

    glBindVertexArray(0);
    glUseProgram(0);
    tris_.clear();
    lines_.clear();
    points_.clear();
}

image::Image read_pixels(int width, int height) {
    image::Image img(width, height);
    glPixelStorei(GL_PACK_ALIGNMENT, 1);
    glReadPixels(0, 0, width, height, GL_RGBA, GL_UNSIGNED_BYTE, img.rgba.data());
    image::flip_rows(img);
    for (std::size_t i = 3; i < img.rgba.size(); i += 4) img.rgba[i] = 255;  // opaque PNGs
    return img;
}

}  // namespace pbdeform::render
