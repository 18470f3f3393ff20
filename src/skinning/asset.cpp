// make_body_asset: the per-prop work done once.
#include "pbdeform/asset.h"

#include <array>
#include <span>
#include <stdexcept>
#include <vector>

#include "pbdeform/cage.h"

namespace pbdeform {

BodyAsset make_body_asset(BodySettings body, const Mesh* render_mesh, const SkinSettings& skin, TaskExecutor* exec) {
    Cage& c = body.cage;
    for (const Link& l : c.links)
        if (l[0] >= c.positions.size() || l[1] >= c.positions.size() || l[0] == l[1])
            throw std::invalid_argument("body '" + body.name + "': a link needs two different particles in range");
    if (c.link_colours.empty()) c.link_colours = cage::colour_links(c.links, c.positions.size());
    BodyAsset asset;
    if (render_mesh)
        asset.skin.emplace(*render_mesh, std::span<const Vec3>(c.positions), std::span<const std::array<std::uint32_t, 2>>(c.links),
                           skin, exec);
    asset.body = std::move(body);
    return asset;
}

}  // namespace pbdeform
