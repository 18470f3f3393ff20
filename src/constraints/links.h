// Distance links (the thesis's mass-spring), XPBD: C = |x_a - x_b| - d.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "core/particles.h"

namespace pbdeform::constraints {

// One array per field, sorted by colour so a colour range is contiguous.
struct LinkArrays {
    std::vector<std::uint32_t> a, b;
    std::vector<float> rest;        // rest length d (m)
    std::vector<float> compliance;  // alpha (m/N)
    std::vector<float> lambda;      // multiplier, reset each substep (used with iterations > 1)

    std::size_t size() const { return a.size(); }
    void resize(std::size_t n) {
        a.resize(n), b.resize(n), rest.resize(n), compliance.resize(n), lambda.resize(n);
    }
};

// Projects links [begin, end) once, Gauss-Seidel. With_lambda keeps the multiplier (needed
// when a substep sweeps more than once); without it lambda is taken as 0, exact for one sweep.
void project_links(P4* x, LinkArrays& links, float inv_h2, std::size_t begin, std::size_t end, bool with_lambda);

}  // namespace pbdeform::constraints
