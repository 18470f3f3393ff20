#include "constraints/links.h"

#include <algorithm>
#include <cmath>

namespace pbdeform::constraints {

namespace {

template <bool kLambda>
void project(P4* __restrict x, const std::uint32_t* __restrict ia, const std::uint32_t* __restrict ib,
             const float* __restrict rest, const float* __restrict alpha, float* __restrict lambda, float inv_h2,
             std::size_t begin, std::size_t end) {
    for (std::size_t k = begin; k < end; ++k) {
        P4& p = x[ia[k]];
        P4& q = x[ib[k]];
        const float dx = float(p.x - q.x), dy = float(p.y - q.y), dz = float(p.z - q.z);
        const float len = std::sqrt(dx * dx + dy * dy + dz * dz);
        const float at = alpha[k] * inv_h2;
        const float denom = p.w + q.w + at;
        // A zero-length pair has no direction and two pinned rigid ends have no mobility:
        // both give a zero step through selects, not branches.
        const float inv_len = len > 1e-12f ? 1.0f / len : 0.0f;
        const float inv_denom = denom > 0 ? 1.0f / denom : 0.0f;
        float dl = -(len - rest[k]);
        if constexpr (kLambda) dl -= at * lambda[k];
        dl *= inv_denom;
        if constexpr (kLambda) lambda[k] += dl;
        const float s = dl * inv_len;
        const float sp = s * p.w, sq = s * q.w;
        p.x += sp * dx, p.y += sp * dy, p.z += sp * dz;
        q.x -= sq * dx, q.y -= sq * dy, q.z -= sq * dz;
    }
}

}  // namespace

void project_links(P4* x, LinkArrays& l, float inv_h2, std::size_t begin, std::size_t end, bool with_lambda) {
    if (with_lambda)
        project<true>(x, l.a.data(), l.b.data(), l.rest.data(), l.compliance.data(), l.lambda.data(), inv_h2, begin, end);
    else
        project<false>(x, l.a.data(), l.b.data(), l.rest.data(), l.compliance.data(), l.lambda.data(), inv_h2, begin, end);
}

void project_plasticity(const P4* x, LinkArrays& l, std::size_t begin, std::size_t end,
                        std::vector<std::uint32_t>& broken) {
    for (std::size_t k = begin; k < end; ++k) {
        const P4& p = x[l.a[k]];
        const P4& q = x[l.b[k]];
        const float dx = float(p.x - q.x), dy = float(p.y - q.y), dz = float(p.z - q.z);
        const float len = std::sqrt(dx * dx + dy * dy + dz * dz);
        const float rest0 = l.rest0[k];
        if (len - rest0 > l.break_at[k] * rest0) {
            broken.push_back(std::uint32_t(k));
            continue;
        }
        const float d = l.rest[k];
        const float strain = (len - d) / d;
        const float y = l.yield[k];
        if (!(std::fabs(strain) > y)) continue;
        // The rest length at which the elastic strain is exactly the yield strain.
        const float target = len / (1 + (strain > 0 ? y : -y));
        float next = target + (d - target) * l.creep_keep[k];
        const float lo = rest0 * (1 - l.max_plastic[k]), hi = rest0 * (1 + l.max_plastic[k]);
        l.rest[k] = std::clamp(next, lo, hi);
    }
}

}  // namespace pbdeform::constraints
