// Which of a body's links have snapped, for callers that follow the fracture (Pieces, a
// tearing Skin) without allocating.
#include <algorithm>
#include <stdexcept>
#include <string>

#include "core/world_state.h"
#include "pbdeform/world.h"

namespace pbdeform {

void World::broken_links(BodyId id, std::span<std::uint8_t> out) const {
    const auto& b = s_->body(id);
    if (out.size() != b.link_broken.size())
        throw std::invalid_argument("World::broken_links: the buffer holds " + std::to_string(out.size()) +
                                    " entries, the body has " + std::to_string(b.link_broken.size()) + " links");
    std::copy(b.link_broken.begin(), b.link_broken.end(), out.begin());
}

}  // namespace pbdeform
