#include <algorithm>
#include <cmath>
#include <cstdio>

#include "pbdeform/scene.h"

namespace pbdeform::io {

namespace {

std::string g3(double v) {
    char b[32];
    std::snprintf(b, sizeof b, "%.3g", v);
    return b;
}

}  // namespace

std::vector<std::string> coverage_report(const Scene& scene, const World& world, const std::vector<const Skin*>& skins) {
    constexpr std::size_t kFineLimit = 200000;
    std::vector<std::string> out;
    for (std::size_t b = 0; b < scene.bodies.size() && b < world.body_count(); ++b) {
        const BodySettings& body = scene.bodies[b];
        const std::string name = "body '" + body.name + "'";
        const std::size_t n = world.particle_count(world.body_at(b));
        float spacing = 0;
        if (b < scene.mesh_cages.size() && scene.mesh_cages[b]) spacing = scene.mesh_cages[b]->spacing;
        else if (b < scene.materials.size() && scene.materials[b]) spacing = scene.materials[b]->spacing;
        else spacing = 2 * body.radius;
        std::string line = name + ": coverage: " + std::to_string(n) + " particles at spacing " + g3(spacing) + " m";
        double worst = 0;
        const Skin* skin = b < skins.size() ? skins[b] : nullptr;
        if (skin) {
            const auto offsets = skin->influence_offsets();
            const std::size_t k = std::size_t(skin->influences_per_vertex());
            for (std::size_t v = 0; k > 0 && v * k < offsets.size(); ++v) worst = std::max(worst, double(length(offsets[v * k])));
            line += ", largest binding distance " + g3(worst) + " m (" + g3(spacing > 0 ? worst / spacing : 0) + " spacings)";
        }
        std::size_t covered = 0, thin = 0;
        if (b < scene.mesh_cages.size() && scene.mesh_cages[b]) covered = scene.mesh_cages[b]->report.covered, thin = scene.mesh_cages[b]->report.thin_cells;
        if (covered > 0) line += ", " + std::to_string(covered) + " particles added to cover the surface";
        if (thin > 0) line += ", " + std::to_string(thin) + " cells hold parts thinner than the spacing";
        else if (b < scene.mesh_cages.size() && scene.mesh_cages[b]) line += ", no part thinner than the spacing";
        out.push_back(line);
        if (skin && spacing > 0 && worst > 1.05 * spacing)
            out.push_back("warning: " + name + ": a render vertex lies " + g3(worst) + " m from its nearest particle, more than the spacing " +
                          g3(spacing) + " m: the cage is too coarse for the mesh there; use a spacing of about " + g3(worst / 2) +
                          " m (or \"cover\": true on the mesh cage)");
        if (n > kFineLimit)
            out.push_back("warning: " + name + ": " + std::to_string(n) + " particles, beyond 200000 a body costs several ms a frame; " +
                          "use a spacing of about " + g3(spacing * std::cbrt(double(n) / double(kFineLimit))) + " m");
        if (thin > 0 && spacing > 0)
            out.push_back("warning: " + name + ": parts thinner than the spacing " + g3(spacing) +
                          " m move as whole cells around them; for their own shape use a spacing of about " + g3(spacing / 2) + " m");
    }
    return out;
}

}  // namespace pbdeform::io
