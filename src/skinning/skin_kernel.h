// Instruction-set paths of the linear blend skinning loop (skin.cpp). Every path performs
// the same IEEE operations lane by lane in the same order (no fused multiply-add, no
// reciprocal estimates), so they agree bit for bit and the choice only changes the speed.
#pragma once

#include <cstdint>

namespace pbdeform::skinning {

enum class SkinKernel : std::uint8_t { portable, avx };

// The fastest path this CPU runs.
SkinKernel best_skin_kernel();

// The path Skin::update uses from now on, capped at best_skin_kernel() (default: the best).
// For tests that compare the paths; not to be changed while an update runs.
void set_skin_kernel(SkinKernel kernel);
SkinKernel skin_kernel();

}  // namespace pbdeform::skinning
