// Pins (fixed particles): inverse mass 0 and a target, applied last so they always win.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "core/particles.h"

namespace pbdeform::constraints {

struct PinArrays {
    std::vector<std::uint32_t> particle;
    std::vector<Vec3> target;
};

inline void apply_pins(P4* x, const PinArrays& pins) {
    for (std::size_t k = 0; k < pins.particle.size(); ++k) set_xyz(x[pins.particle[k]], pins.target[k]);
}

}  // namespace pbdeform::constraints
