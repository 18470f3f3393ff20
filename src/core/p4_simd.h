// AVX-512 access to P4 records (core/particles.h): eight records transposed into x, y, z
// and w lanes and back. Shared by the link kernel and the contact pass. Internal.
#pragma once

#include "core/particles.h"
#include "core/simd_path.h"

#if defined(__x86_64__) && defined(__GNUC__)
#define PBDEFORM_P4_SIMD 1
// GCC 12 reports the deliberately undefined upper halves inside its own AVX-512 intrinsics
// as maybe-uninitialized (GCC bug 105593).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <immintrin.h>
#pragma GCC diagnostic pop

namespace pbdeform::simd {

// Four records as x, y, z and w lanes of doubles (AVX2).
struct Rows4 {
    __m256d x, y, z, w;
};
__attribute__((target("avx2"))) inline void load4_run(const P4* p, Rows4& r) {
    const __m256d r0 = _mm256_load_pd(&p[0].x), r1 = _mm256_load_pd(&p[1].x);
    const __m256d r2 = _mm256_load_pd(&p[2].x), r3 = _mm256_load_pd(&p[3].x);
    const __m256d t0 = _mm256_unpacklo_pd(r0, r1), t1 = _mm256_unpackhi_pd(r0, r1);  // x0 x1 z0 z1, y0 y1 w0 w1
    const __m256d t2 = _mm256_unpacklo_pd(r2, r3), t3 = _mm256_unpackhi_pd(r2, r3);
    r.x = _mm256_permute2f128_pd(t0, t2, 0x20), r.z = _mm256_permute2f128_pd(t0, t2, 0x31);
    r.y = _mm256_permute2f128_pd(t1, t3, 0x20), r.w = _mm256_permute2f128_pd(t1, t3, 0x31);
}
// The four inverse masses of Rows4::w (the low half of each double).
__attribute__((target("avx2"))) inline __m128 inverse_masses4(__m256d w) {
    const __m256 f = _mm256_permutevar8x32_ps(_mm256_castpd_ps(w), _mm256_setr_epi32(0, 2, 4, 6, 0, 2, 4, 6));
    return _mm256_castps256_ps128(f);
}
// AVX2: the 4-record paths. Asked once.
inline bool has_avx2() {
    static const bool yes = [] {
        __builtin_cpu_init();
        return __builtin_cpu_supports("avx2") != 0;
    }();
    return yes;
}

// AVX-512 F, VL and DQ: what the 8-record paths use. Asked once.
inline bool has_avx512() {
    static const bool yes = [] {
        __builtin_cpu_init();
        return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl") &&
               __builtin_cpu_supports("avx512dq");
    }();
    return yes;
}

// The path to take when the caller allows up to `cap`.
inline Path path_for(Path cap) {
    if (cap >= Path::avx512 && has_avx512()) return Path::avx512;
    if (cap >= Path::avx2 && has_avx2()) return Path::avx2;
    return Path::portable;
}

// Eight records in lanes: positions as 512-bit doubles.
struct Rows8 {
    __m512d x, y, z, w;  // w: the raw (w, pad) bits of each record
};

// The transpose's second half, shared by both loads: a0..a3 hold two records each; the
// unpacks pair x with x (z with z) and y with y (w with w), and `lo` / `hi` pick the lanes
// back into link order (they depend on which records each a holds).
__attribute__((target("avx512f,avx512vl,avx512dq"))) inline void rows_from_pairs(__m512d a0, __m512d a1, __m512d a2,
                                                                                __m512d a3, __m512i lo, __m512i hi,
                                                                                Rows8& r) {
    const __m512d t0 = _mm512_unpacklo_pd(a0, a1), t1 = _mm512_unpackhi_pd(a0, a1);
    const __m512d t2 = _mm512_unpacklo_pd(a2, a3), t3 = _mm512_unpackhi_pd(a2, a3);
    r.x = _mm512_permutex2var_pd(t0, lo, t2), r.y = _mm512_permutex2var_pd(t1, lo, t3);
    r.z = _mm512_permutex2var_pd(t0, hi, t2), r.w = _mm512_permutex2var_pd(t1, hi, t3);
}

// Eight consecutive records x[0..7], lane i from record i: four 512-bit loads of two records
// each, no index loads and no 256-bit inserts or extracts.
__attribute__((target("avx512f,avx512vl,avx512dq"))) inline void load8_run(const P4* x, Rows8& r) {
    const double* b = &x->x;
    const __m512d a0 = _mm512_loadu_pd(b), a1 = _mm512_loadu_pd(b + 8);  // x0 y0 z0 w0 x1 y1 z1 w1, x2 .. w3
    const __m512d a2 = _mm512_loadu_pd(b + 16), a3 = _mm512_loadu_pd(b + 24);
    // unpacklo(a0, a1): x0 x2 z0 z2 x1 x3 z1 z3, unpackhi: y0 y2 w0 w2 y1 y3 w1 w3.
    rows_from_pairs(a0, a1, a2, a3, _mm512_setr_epi64(0, 4, 1, 5, 8, 12, 9, 13),
                    _mm512_setr_epi64(2, 6, 3, 7, 10, 14, 11, 15), r);
}

__attribute__((target("avx512f,avx512vl,avx512dq"))) inline void store8_run(P4* x, const Rows8& r) {
    const __m512i first = _mm512_setr_epi64(0, 2, 8, 10, 1, 3, 9, 11), second = _mm512_setr_epi64(4, 6, 12, 14, 5, 7, 13, 15);
    const __m512d t0 = _mm512_permutex2var_pd(r.x, first, r.z), t2 = _mm512_permutex2var_pd(r.x, second, r.z);
    const __m512d t1 = _mm512_permutex2var_pd(r.y, first, r.w), t3 = _mm512_permutex2var_pd(r.y, second, r.w);
    double* b = &x->x;
    _mm512_storeu_pd(b, _mm512_unpacklo_pd(t0, t1));
    _mm512_storeu_pd(b + 8, _mm512_unpackhi_pd(t0, t1));
    _mm512_storeu_pd(b + 16, _mm512_unpacklo_pd(t2, t3));
    _mm512_storeu_pd(b + 24, _mm512_unpackhi_pd(t2, t3));
}

}  // namespace pbdeform::simd
#endif
