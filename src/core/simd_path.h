// Which instruction-set path a bulk pass may take: the best the CPU has, capped by the
// caller (the tests run every path the CPU has against the portable loop). Internal.
#pragma once

#include <cstdint>

namespace pbdeform::simd {

enum class Path : std::uint8_t { portable, avx2, avx512 };

}  // namespace pbdeform::simd
