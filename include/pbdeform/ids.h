// Small typed handles (Box2D style): an index plus a generation. A default-constructed
// id is null; an id from a removed or foreign slot is caught, never dereferenced.
#pragma once

#include <cstdint>

namespace pbdeform {

template <class Tag>
struct Id {
    std::uint32_t index = 0;
    std::uint32_t generation = 0;  // 0: null

    constexpr bool is_null() const { return generation == 0; }
    friend constexpr bool operator==(Id, Id) = default;
};

using BodyId = Id<struct BodyTag>;
using ColliderId = Id<struct ColliderTag>;

}  // namespace pbdeform
