// The OpenGL 3.3 core renderer shared by pbdeform-viewer and `pbdeform render`.
// Immediate mode: callers queue triangles, lines and particle spheres (or a whole World with
// add_world), render() draws the queue into the bound framebuffer and clears it. It is also
// the library's DebugRenderer, so World::debug_draw draws into the same queue (add_debug).
// Needs a current GL 3.3+ core context.
#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <utility>
#include <vector>

#include "cage_surface.h"
#include "camera.h"
#include "image.h"
#include "pbdeform/skin.h"
#include "pbdeform/world.h"

namespace pbdeform::render {

using image::Rgba;

struct DrawOptions {
    bool skins = true;       // a body's skinned render mesh where it has one
    bool surface = true;     // a body without a skin as its cage's smoothed surface (CageSurface)
    bool particles = false;  // particle spheres of bodies drawn without a skin (always without a surface)
    bool links = false;      // links of bodies drawn without a skin (always without a surface)
    bool links_over_skin = false;  // links also where a skin or surface is drawn
    bool strain_colours = true;    // links and cage surfaces red stretched, blue compressed
    bool skin_strain = false;      // skins tinted by their particles' link strain too
    bool broken_links = true;      // torn stubs where links broke (add_broken_links)
    bool contacts = false;         // contact normals of the last substep (add_contacts)
    bool debug = false;            // World::debug_draw over the scene: links by strain, contacts, collider outlines
    float strain_full = 0.05f;     // |strain| drawn in the full colour
    float particle_scale = 0.4f;   // sphere radius / contact radius
    bool colliders = true;
    bool grid = true;              // on plane colliders, or at the bodies' feet when none
    Rgba background{236, 238, 242, 255};
};

// Red for stretched, blue for compressed, grey at rest, saturating at |strain| = full.
Rgba strain_colour(float strain, float full);
// A distinct colour per body index.
Rgba body_colour(std::size_t index);

class Renderer : public DebugRenderer {
public:
    Renderer();  // compiles the shaders; throws std::runtime_error on a GL error
    ~Renderer();
    Renderer(const Renderer&) = delete;
    Renderer& operator=(const Renderer&) = delete;

    // Queued geometry, drawn and cleared by render().
    void triangle(Vec3 a, Vec3 b, Vec3 c, Vec3 na, Vec3 nb, Vec3 nc, Rgba colour);
    void mesh(std::span<const Vec3> positions, std::span<const Vec3> normals,
              std::span<const std::uint32_t> indices, Rgba colour);
    // A mesh tinted per vertex by a strain value (strain_colour's scale) over its colour.
    void strain_mesh(std::span<const Vec3> positions, std::span<const Vec3> normals, std::span<const float> strain,
                     std::span<const std::uint32_t> indices, Rgba colour, float full);
    void line(Vec3 a, Vec3 b, Rgba colour);
    void point(Vec3 p, float radius, Rgba colour);  // shaded sphere impostor
    // DebugRenderer: what World::debug_draw hands over, queued like the rest (flat-shaded triangles).
    void line(Vec3 from, Vec3 to, DebugColour colour) override;
    void point(Vec3 at, float radius, DebugColour colour) override;
    void triangle(Vec3 a, Vec3 b, Vec3 c, DebugColour colour) override;
    void sphere(Vec3 centre, float radius, Rgba colour);
    void box(Vec3 centre, Vec3 half_extents, Quat rotation, Rgba colour);
    void capsule(Vec3 a, Vec3 b, float radius, Rgba colour);
    // A grid of about `lines` lines each way on the plane, around `around`, extent half-width.
    void plane_grid(const Plane& plane, Vec3 around, float extent, Rgba fill, Rgba lines);

    // skins[i] (may be shorter than the body count, entries may be null): body i's skin,
    // already updated to the world's current positions.
    void add_world(const World& world, std::span<const Skin* const> skins, const DrawOptions& options);

    // Each broken link (body index, its two particles) as two short dark stubs, one from
    // each particle toward the other, so a tear shows as a gap.
    void add_broken_links(const World& world, std::span<const std::pair<std::size_t, Link>> broken,
                          const DrawOptions& options);
    // The contacts' normals, from the particles' centres (World::debug_draw's contacts).
    void add_contacts(const World& world, const DrawOptions& options);
    // World::debug_draw's links, contacts and collider outlines, when options.debug.
    void add_debug(const World& world, const DrawOptions& options);

    // Draws the queue into the bound framebuffer, viewport (0, 0, width, height).
    void render(const Camera& camera, int width, int height, Rgba background);

    std::size_t queued_triangles() const { return tris_.size() / 3; }

private:
    struct MeshVertex {
        float p[3];
        float n[3];
        std::uint8_t c[4];
    };
    struct LineVertex {
        float p[3];
        std::uint8_t c[4];
    };
    struct PointVertex {
        float p[3];
        float r;
        std::uint8_t c[4];
    };
    // The cage surfaces of the bodies last drawn, rebuilt when a body's cage changes.
    struct CachedSurface {
        const void* settings = nullptr;
        std::size_t particles = 0, links = 0;
        Vec3 first{};
        std::optional<CageSurface> surface;
    };
    CageSurface* surface_of(const World& world, std::size_t body);
    std::vector<CachedSurface> surfaces_;
    std::vector<MeshVertex> tris_;
    std::vector<LineVertex> lines_;
    std::vector<PointVertex> points_;
    unsigned mesh_prog_ = 0, line_prog_ = 0, point_prog_ = 0;
    unsigned vao_[3] = {0, 0, 0}, vbo_[3] = {0, 0, 0};
};

// The pixels of the bound read framebuffer as an image (rows top to bottom).
image::Image read_pixels(int width, int height);

}  // namespace pbdeform::render
