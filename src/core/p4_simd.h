// AVX-512 access to P4 records (core/particles.h): eight records transposed into x, y, z
// and w lanes and back. Shared by the link kernel and the contact pass. Internal.
#pragma once

#include "core/particles.h"

#if defined(__x86_64__) && defined(__GNUC__)
#define PBDEFORM_P4_SIMD 1
// GCC 12 reports the deliberately undefined upper halves inside its own AVX-512 intrinsics
// as maybe-uninitialized (GCC bug 105593).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <immintrin.h>
#pragma GCC diagnostic pop

namespace pbdeform::simd {

// AVX-512 F, VL and DQ: what the 8-record paths use. Asked once.
inline bool has_avx512() {
    static const bool yes = [] {
        __builtin_cpu_init();
        return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl") &&
               __builtin_cpu_supports("avx512dq");
    }();
    return yes;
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
