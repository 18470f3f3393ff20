#include "constraints/links.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>

#include "core/p4_simd.h"

namespace pbdeform::constraints {

namespace {

// The scalar reference. Every vector path below performs exactly these IEEE operations in
// this order (no reciprocal or rsqrt estimates, no fused multiply-add), so all paths give
// bit-identical results and the choice of path depends only on the CPU, never the answer.
template <bool kLambda>
void project_scalar(const F4* __restrict base, F4* __restrict delta, const std::uint32_t* __restrict ia,
                    const std::uint32_t* __restrict ib, const float* __restrict rest, const float* __restrict alpha,
                    const float* __restrict inv_denom, float* __restrict lambda, float inv_h2, std::size_t begin,
                    std::size_t end) {
    for (std::size_t k = begin; k < end; ++k) {
        const F4& a = base[ia[k]];
        const F4& b = base[ib[k]];
        F4& p = delta[ia[k]];
        F4& q = delta[ib[k]];
        const float dx = (a.x - b.x) + (p.x - q.x), dy = (a.y - b.y) + (p.y - q.y), dz = (a.z - b.z) + (p.z - q.z);
        const float len = std::sqrt(dx * dx + dy * dy + dz * dz);
        // A zero-length pair has no direction: a zero step through a select, not a branch.
        const float inv_len = len > 1e-12f ? 1.0f / len : 0.0f;
        float dl = -(len - rest[k]);
        if constexpr (kLambda) dl -= alpha[k] * inv_h2 * lambda[k];
        dl *= inv_denom[k];
        if constexpr (kLambda) lambda[k] += dl;
        const float s = dl * inv_len;
        const float sp = s * a.w, sq = s * b.w;
        p.x += sp * dx, p.y += sp * dy, p.z += sp * dz;
        q.x -= sq * dx, q.y -= sq * dy, q.z -= sq * dz;
    }
}

void enter_scalar(const P4* x, const std::uint32_t* body_of, const P4* origin, F4* base, std::size_t begin,
                  std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) {
        const P4& o = origin[body_of[i]];
        base[i] = {float(x[i].x - o.x), float(x[i].y - o.y), float(x[i].z - o.z), x[i].w};
    }
}

void leave_scalar(P4* x, F4* delta, std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) {
        x[i].x += double(delta[i].x), x[i].y += double(delta[i].y), x[i].z += double(delta[i].z);
        delta[i] = {};
    }
}

#ifdef PBDEFORM_P4_SIMD
#define PBDEFORM_LINKS_X86 1

// Vector paths: a block of 8 links is projected at once, its particles' records loaded
// whole and stored back whole (AVX-512: worked on in record form; AVX2: transposed into
// x, y, z, w lanes and back). A block may do this only because a colour's links share no
// particle (project_links' contract).
// Gathers were measured slower than loads plus shuffles on this CPU family (DESIGN.md).
#define PBDEFORM_AVX512 __attribute__((target("avx512f,avx512vl,avx512dq")))

// Four records p[i[0..3]] in one register, in that order.
PBDEFORM_AVX512 inline __m512 load4(const F4* p, const std::uint32_t* i) {
    const __m256 lo = _mm256_insertf128_ps(_mm256_castps128_ps256(_mm_load_ps(&p[i[0]].x)), _mm_load_ps(&p[i[1]].x), 1);
    const __m256 hi = _mm256_insertf128_ps(_mm256_castps128_ps256(_mm_load_ps(&p[i[2]].x)), _mm_load_ps(&p[i[3]].x), 1);
    return _mm512_insertf32x8(_mm512_castps256_ps512(lo), hi, 1);
}

// Whether links k..k+7 join particles a..a+7 to b..b+7 (a = ia[k], b = ib[k]).
PBDEFORM_AVX512 inline bool is_run(const std::uint32_t* ia, const std::uint32_t* ib) {
    const __m256i step = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    const __m256i ea = _mm256_add_epi32(_mm256_set1_epi32(int(ia[0])), step);
    const __m256i eb = _mm256_add_epi32(_mm256_set1_epi32(int(ib[0])), step);
    const __mmask8 m = _mm256_cmpeq_epi32_mask(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(ia)), ea) &
                       _mm256_cmpeq_epi32_mask(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(ib)), eb);
    return m == 0xFF;
}

// Eight links' records as stored: links 0-3 in r0, 4-7 in r1, x y z w each.
struct Records8 {
    __m512 r0, r1;
};

PBDEFORM_AVX512 inline void load_records(const F4* p, const std::uint32_t* idx, bool run, Records8& r) {
    if (run) {
        const float* f = &p[idx[0]].x;
        r.r0 = _mm512_loadu_ps(f), r.r1 = _mm512_loadu_ps(f + 16);
    } else {
        r.r0 = load4(p, idx), r.r1 = load4(p, idx + 4);
    }
}

PBDEFORM_AVX512 inline void store_records(F4* p, const std::uint32_t* idx, bool run, const Records8& r) {
    if (run) {
        float* f = &p[idx[0]].x;
        _mm512_storeu_ps(f, r.r0), _mm512_storeu_ps(f + 16, r.r1);
        return;
    }
    _mm_store_ps(&p[idx[0]].x, _mm512_castps512_ps128(r.r0));
    _mm_store_ps(&p[idx[1]].x, _mm512_extractf32x4_ps(r.r0, 1));
    _mm_store_ps(&p[idx[2]].x, _mm512_extractf32x4_ps(r.r0, 2));
    _mm_store_ps(&p[idx[3]].x, _mm512_extractf32x4_ps(r.r0, 3));
    _mm_store_ps(&p[idx[4]].x, _mm512_castps512_ps128(r.r1));
    _mm_store_ps(&p[idx[5]].x, _mm512_extractf32x4_ps(r.r1, 1));
    _mm_store_ps(&p[idx[6]].x, _mm512_extractf32x4_ps(r.r1, 2));
    _mm_store_ps(&p[idx[7]].x, _mm512_extractf32x4_ps(r.r1, 3));
}

// One block of 8 links, k..k+7, their particles' indices at ra[0..7] and rb[0..7] (a run:
// ra[0] and rb[0] only) (kSeven: 7 links k..k+6 along rows, lane 7 the particles
// a + 7 and b + 7, loaded and stored back unchanged). The vectors and their squared lengths
// stay in record form (x y z 0 per link); only the per-link scalars (length, step, inverse
// masses) go to 8 lanes and back: about half the shuffles of transposing every record into
// x, y, z lanes.
template <bool kLambda, bool kSeven>
PBDEFORM_AVX512 __attribute__((always_inline)) inline void project_block_avx512(const F4* __restrict base, F4* __restrict delta,
                                                 const std::uint32_t* __restrict ra, const std::uint32_t* __restrict rb,
                                                 const float* __restrict rest, const float* __restrict alpha,
                                                 const float* __restrict inv_denom, float* __restrict lambda,
                                                 __m256 vinv_h2, std::size_t k, bool run) {
    const __m256 one = _mm256_set1_ps(1.0f), tiny = _mm256_set1_ps(1e-12f), sign = _mm256_set1_ps(-0.0f);
    const __mmask16 xyz = 0x7777, xyz1 = kSeven ? 0x0777 : 0x7777;  // r1: lane 7 left alone
    const __mmask8 lanes = kSeven ? 0x7F : 0xFF;  // the per-link arrays: 7 entries only
    const __m512i pick_x = _mm512_setr_epi32(0, 4, 8, 12, 16, 20, 24, 28, 0, 0, 0, 0, 0, 0, 0, 0);
    const __m512i pick_w = _mm512_setr_epi32(3, 7, 11, 15, 19, 23, 27, 31, 0, 0, 0, 0, 0, 0, 0, 0);
    const __m512i spread0 = _mm512_setr_epi32(0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2, 3, 3, 3, 3);
    const __m512i spread1 = _mm512_setr_epi32(4, 4, 4, 4, 5, 5, 5, 5, 6, 6, 6, 6, 7, 7, 7, 7);
    Records8 a, b, p, q;  // a, b: the ends' base records; p, q: their deltas
    load_records(base, ra, run, a), load_records(base, rb, run, b);
    load_records(delta, ra, run, p), load_records(delta, rb, run, q);
    // d = (a - b) + (p - q), its w lane 0.
    const __m512 d0 = _mm512_add_ps(_mm512_maskz_sub_ps(xyz, a.r0, b.r0), _mm512_maskz_sub_ps(xyz, p.r0, q.r0));
    const __m512 d1 = _mm512_add_ps(_mm512_maskz_sub_ps(xyz, a.r1, b.r1), _mm512_maskz_sub_ps(xyz, p.r1, q.r1));
    // (x^2 + y^2) + (z^2 + 0) in every float of a record: the scalar path's sum.
    const __m512 s0 = _mm512_mul_ps(d0, d0), s1 = _mm512_mul_ps(d1, d1);
    const __m512 t0 = _mm512_add_ps(s0, _mm512_permute_ps(s0, 0xB1)), t1 = _mm512_add_ps(s1, _mm512_permute_ps(s1, 0xB1));
    const __m512 u0 = _mm512_add_ps(t0, _mm512_permute_ps(t0, 0x4E)), u1 = _mm512_add_ps(t1, _mm512_permute_ps(t1, 0x4E));
    const __m256 len = _mm256_sqrt_ps(_mm512_castps512_ps256(_mm512_permutex2var_ps(u0, pick_x, u1)));
    const __m256 inv_len = _mm256_and_ps(_mm256_cmp_ps(len, tiny, _CMP_GT_OQ), _mm256_div_ps(one, len));
    __m256 dl = _mm256_xor_ps(_mm256_sub_ps(len, _mm256_maskz_loadu_ps(lanes, rest + k)), sign);
    if constexpr (kLambda) {
        const __m256 at = _mm256_mul_ps(_mm256_maskz_loadu_ps(lanes, alpha + k), vinv_h2);
        dl = _mm256_sub_ps(dl, _mm256_mul_ps(at, _mm256_maskz_loadu_ps(lanes, lambda + k)));
    }
    dl = _mm256_mul_ps(dl, _mm256_maskz_loadu_ps(lanes, inv_denom + k));
    if constexpr (kLambda) _mm256_mask_storeu_ps(lambda + k, lanes, _mm256_add_ps(_mm256_maskz_loadu_ps(lanes, lambda + k), dl));
    const __m256 s = _mm256_mul_ps(dl, inv_len);
    const __m256 wa = _mm512_castps512_ps256(_mm512_permutex2var_ps(a.r0, pick_w, a.r1));
    const __m256 wb = _mm512_castps512_ps256(_mm512_permutex2var_ps(b.r0, pick_w, b.r1));
    const __m512 sp = _mm512_castps256_ps512(_mm256_mul_ps(s, wa)), sq = _mm512_castps256_ps512(_mm256_mul_ps(s, wb));
    p.r0 = _mm512_mask_add_ps(p.r0, xyz, p.r0, _mm512_mul_ps(_mm512_permutexvar_ps(spread0, sp), d0));
    p.r1 = _mm512_mask_add_ps(p.r1, xyz1, p.r1, _mm512_mul_ps(_mm512_permutexvar_ps(spread1, sp), d1));
    q.r0 = _mm512_mask_sub_ps(q.r0, xyz, q.r0, _mm512_mul_ps(_mm512_permutexvar_ps(spread0, sq), d0));
    q.r1 = _mm512_mask_sub_ps(q.r1, xyz1, q.r1, _mm512_mul_ps(_mm512_permutexvar_ps(spread1, sq), d1));
    store_records(delta, ra, run, p);
    store_records(delta, rb, run, q);
}

template <bool kLambda>
PBDEFORM_AVX512 void project_avx512(const F4* __restrict base, F4* __restrict delta, const std::uint32_t* __restrict ia,
                                    const std::uint32_t* __restrict ib, const float* __restrict rest,
                                    const float* __restrict alpha, const float* __restrict inv_denom,
                                    float* __restrict lambda, float inv_h2, const LinkSpan& span) {
    const __m256 vinv_h2 = _mm256_set1_ps(inv_h2);
    // (Loops, not a lambda: a lambda does not inherit the target attribute, and the block
    // would not be inlined into it.)
    // The span's sections are link_span's: its whole blocks and blocks of 7 are runs.
    const RunHead* head = span.heads;
    std::size_t k = span.begin;
    for (; k + 8 <= span.sevens; k += 8, head += head != nullptr)
        project_block_avx512<kLambda, false>(base, delta, head ? &head->a : ia + k, head ? &head->b : ib + k, rest, alpha,
                                             inv_denom, lambda, vinv_h2, k, true);
    project_scalar<kLambda>(base, delta, ia, ib, rest, alpha, inv_denom, lambda, inv_h2, k, span.sevens);
    // A fixed stride of 7: a stride that depended on each block's kind made the next
    // block's index loads wait on this one's test (25% slower).
    for (k = span.sevens; k + 7 <= span.sevens_end; k += 7, head += head != nullptr)
        project_block_avx512<kLambda, true>(base, delta, head ? &head->a : ia + k, head ? &head->b : ib + k, rest, alpha,
                                            inv_denom, lambda, vinv_h2, k, true);
    for (k = span.sevens_end; k + 8 <= span.end; k += 8)
        project_block_avx512<kLambda, false>(base, delta, ia + k, ib + k, rest, alpha, inv_denom, lambda, vinv_h2, k,
                                             is_run(ia + k, ib + k));
    project_scalar<kLambda>(base, delta, ia, ib, rest, alpha, inv_denom, lambda, inv_h2, k, span.end);
    // GCC emits no vzeroupper for target("avx...") functions: without it the caller's SSE
    // code runs with the upper register halves dirty, which made every plain loop after a
    // sweep (contacts, prediction, velocities) about 3x slower on the Zen 5 measured.
    _mm256_zeroupper();
}

// The frame passes, two particles per 512-bit register with no transposes: a P4 pair's
// doubles x y z w line up with the F4 pair's floats. The w lanes are masked off: the low half
// of their double is the inverse mass, a denormal as a double (slow, and zero under DAZ).
PBDEFORM_AVX512 void enter_avx512(const P4* x, const std::uint32_t* body_of, const P4* origin, F4* base,
                                  std::size_t begin, std::size_t end) {
    std::size_t i = begin;
    std::uint32_t body = UINT32_MAX;
    __m512d oo = _mm512_setzero_pd();  // the origin of `body`, twice
    for (; i + 8 <= end; i += 8) {
        // Bodies are index ranges: one body when the block's ends agree.
        if (body_of[i] != body_of[i + 7]) {
            enter_scalar(x, body_of, origin, base, i, i + 8);
            continue;
        }
        if (body_of[i] != body) {
            body = body_of[i];
            const P4& o = origin[body];
            oo = _mm512_setr_pd(o.x, o.y, o.z, 0, o.x, o.y, o.z, 0);
        }
        for (std::size_t j = i; j < i + 8; j += 2) {
            const __m512d r = _mm512_loadu_pd(&x[j].x);
            const __m256 d = _mm512_cvtpd_ps(_mm512_maskz_sub_pd(0x77, r, oo));
            // The low 32 bits of each double: lanes 3 and 7 are the inverse masses.
            const __m256 w = _mm256_castsi256_ps(_mm512_cvtepi64_epi32(_mm512_castpd_si512(r)));
            _mm256_storeu_ps(&base[j].x, _mm256_blend_ps(d, w, 0x88));
        }
    }
    enter_scalar(x, body_of, origin, base, i, end);
    _mm256_zeroupper();
}

PBDEFORM_AVX512 void leave_avx512(P4* x, F4* delta, std::size_t begin, std::size_t end) {
    std::size_t i = begin;
    for (; i + 2 <= end; i += 2) {
        const __m512d r = _mm512_loadu_pd(&x[i].x);
        _mm512_storeu_pd(&x[i].x, _mm512_mask_add_pd(r, 0x77, r, _mm512_cvtps_pd(_mm256_loadu_ps(&delta[i].x))));
        _mm256_storeu_ps(&delta[i].x, _mm256_setzero_ps());
    }
    leave_scalar(x, delta, i, end);
    _mm256_zeroupper();
}

// AVX2: blocks of 8 links, two at a time. Each link's vector d = (a - b) + (p - q) is
// formed on the records as stored (two per register), and only d goes into x, y, z lanes for
// the lengths; the steps come back to the records by in-lane broadcasts, and the w lanes take
// -0 or +0 (x + -0 and x - +0 are x, bit for bit). About half the shuffles of transposing
// every record. Two blocks go through each stage together because one block is a chain of
// dependent operations (loads, square root, division, stores) longer than the core's
// floating-point window: one at a time ran at 80 cycles a block on the Zen 2 measured, two
// at 45 (bench_links: 5.7 -> 3.5 ns a link at cube-24).
// The kinds of block: a run (links k..k+7 join particles a0..a0+7 to b0..b0+7; register j
// holds records 2j and 2j+1, so lanes hold links 0 2 4 6 | 1 3 5 7), a block of 7 (a run of
// 7 and the records a0+7 and b0+7, loaded and stored back unchanged), and a gathered block
// (register j holds the records of links j and j+4: lanes in link order).
enum class Block { gathered, run, seven };

#define PBDEFORM_AVX2 __attribute__((target("avx2")))

// Per-link values in the block's lane order (a block of 7: 7 entries read, lane 7 zero).
template <Block K>
PBDEFORM_AVX2 inline __m256 link_lanes(const float* f) {
    const __m256i runs = _mm256_setr_epi32(0, 2, 4, 6, 1, 3, 5, 7);
    if constexpr (K == Block::seven)
        return _mm256_permutevar8x32_ps(_mm256_maskload_ps(f, _mm256_setr_epi32(-1, -1, -1, -1, -1, -1, -1, 0)), runs);
    else if constexpr (K == Block::run)
        return _mm256_permutevar8x32_ps(_mm256_loadu_ps(f), runs);
    else
        return _mm256_loadu_ps(f);
}

template <Block K>
PBDEFORM_AVX2 inline void store_link_lanes(float* f, __m256 v) {
    const __m256i back = _mm256_setr_epi32(0, 4, 1, 5, 2, 6, 3, 7);
    if constexpr (K == Block::seven)
        _mm256_maskstore_ps(f, _mm256_setr_epi32(-1, -1, -1, -1, -1, -1, -1, 0), _mm256_permutevar8x32_ps(v, back));
    else if constexpr (K == Block::run)
        _mm256_storeu_ps(f, _mm256_permutevar8x32_ps(v, back));
    else
        _mm256_storeu_ps(f, v);
}

// Register j of a block's records in `p` (see Block): a gathered block's from its indices
// idx, a run's from its first record `first` (read once: every store through the vector
// types may alias the indices, so idx[0] would be loaded again at each use).
template <Block K>
PBDEFORM_AVX2 inline __m256 pair_records(const F4* p, const std::uint32_t* idx, std::uint32_t first, int j) {
    if constexpr (K == Block::gathered)
        return _mm256_insertf128_ps(_mm256_castps128_ps256(_mm_load_ps(&p[idx[j]].x)), _mm_load_ps(&p[idx[j + 4]].x), 1);
    else
        return _mm256_loadu_ps(&p[first].x + 8 * j);
}

template <Block K>
PBDEFORM_AVX2 inline void store_pair_records(F4* p, const std::uint32_t* idx, std::uint32_t first, int j, __m256 r) {
    if constexpr (K == Block::gathered) {
        _mm_store_ps(&p[idx[j]].x, _mm256_castps256_ps128(r));
        _mm_store_ps(&p[idx[j + 4]].x, _mm256_extractf128_ps(r, 1));
    } else {
        _mm256_storeu_ps(&p[first].x + 8 * j, r);
    }
}

// H blocks of kind K at links k[0], k[1], ..., their particles' indices at ra[h] and rb[h]
// (a run: the first only): each stage for all H before the next.
template <bool kLambda, Block K, int H>
PBDEFORM_AVX2 __attribute__((always_inline)) inline void blocks_avx2(const F4* __restrict base, F4* __restrict delta,
                                                                    const float* __restrict rest,
                                                                    const float* __restrict alpha,
                                                                    const float* __restrict inv_denom,
                                                                    float* __restrict lambda, __m256 vinv_h2,
                                                                    const std::size_t (&k)[H],
                                                                    const std::uint32_t* const (&ra)[H],
                                                                    const std::uint32_t* const (&rb)[H]) {
    const __m256 one = _mm256_set1_ps(1.0f), tiny = _mm256_set1_ps(1e-12f), sign = _mm256_set1_ps(-0.0f);
    __m256 d[H][4], wa[H], wb[H], len[H], sp[H], sq[H];
    std::uint32_t first_a[H], first_b[H];  // a run's first records
#pragma GCC unroll 4
    for (int h = 0; h < H; ++h) first_a[h] = K == Block::gathered ? 0 : ra[h][0], first_b[h] = K == Block::gathered ? 0 : rb[h][0];
#pragma GCC unroll 4
    for (int h = 0; h < H; ++h) {
        const std::uint32_t *a = ra[h], *b = rb[h];
        __m256 rec_a[4], rec_b[4];
#pragma GCC unroll 4
        for (int j = 0; j < 4; ++j) {
            rec_a[j] = pair_records<K>(base, a, first_a[h], j), rec_b[j] = pair_records<K>(base, b, first_b[h], j);
            d[h][j] = _mm256_add_ps(_mm256_sub_ps(rec_a[j], rec_b[j]), _mm256_sub_ps(pair_records<K>(delta, a, first_a[h], j),
                                                                                     pair_records<K>(delta, b, first_b[h], j)));
        }
        wa[h] = _mm256_shuffle_ps(_mm256_unpackhi_ps(rec_a[0], rec_a[1]), _mm256_unpackhi_ps(rec_a[2], rec_a[3]), 0xEE);
        wb[h] = _mm256_shuffle_ps(_mm256_unpackhi_ps(rec_b[0], rec_b[1]), _mm256_unpackhi_ps(rec_b[2], rec_b[3]), 0xEE);
    }
#pragma GCC unroll 4
    for (int h = 0; h < H; ++h) {
        const __m256 t0 = _mm256_unpacklo_ps(d[h][0], d[h][1]), t1 = _mm256_unpackhi_ps(d[h][0], d[h][1]);
        const __m256 t2 = _mm256_unpacklo_ps(d[h][2], d[h][3]), t3 = _mm256_unpackhi_ps(d[h][2], d[h][3]);
        const __m256 dx = _mm256_shuffle_ps(t0, t2, 0x44), dy = _mm256_shuffle_ps(t0, t2, 0xEE);
        const __m256 dz = _mm256_shuffle_ps(t1, t3, 0x44);
        len[h] = _mm256_sqrt_ps(_mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(dx, dx), _mm256_mul_ps(dy, dy)), _mm256_mul_ps(dz, dz)));
    }
#pragma GCC unroll 4
    for (int h = 0; h < H; ++h) {
        const __m256 inv_len = _mm256_and_ps(_mm256_cmp_ps(len[h], tiny, _CMP_GT_OQ), _mm256_div_ps(one, len[h]));
        __m256 dl = _mm256_xor_ps(_mm256_sub_ps(len[h], link_lanes<K>(rest + k[h])), sign);
        if constexpr (kLambda) {
            const __m256 at = _mm256_mul_ps(link_lanes<K>(alpha + k[h]), vinv_h2);
            dl = _mm256_sub_ps(dl, _mm256_mul_ps(at, link_lanes<K>(lambda + k[h])));
        }
        dl = _mm256_mul_ps(dl, link_lanes<K>(inv_denom + k[h]));
        if constexpr (kLambda) store_link_lanes<K>(lambda + k[h], _mm256_add_ps(link_lanes<K>(lambda + k[h]), dl));
        const __m256 s = _mm256_mul_ps(dl, inv_len);
        sp[h] = _mm256_mul_ps(s, wa[h]), sq[h] = _mm256_mul_ps(s, wb[h]);
    }
    const __m256 neg0 = sign, pos0 = _mm256_setzero_ps();  // x + -0 and x - +0 are x
#pragma GCC unroll 4
    for (int h = 0; h < H; ++h) {
        const std::uint32_t *a = ra[h], *b = rb[h];
        // Register j's steps: lane-half i of sp holds the step of register j's records.
#define PBDEFORM_SPREAD(J, MASK)                                                                                  \
    store_pair_records<K>(delta, a, first_a[h], J,                                                                    \
                          _mm256_add_ps(pair_records<K>(delta, a, first_a[h], J),                                     \
                                        _mm256_blend_ps(_mm256_mul_ps(_mm256_permute_ps(sp[h], J * 0x55), d[h][J]), neg0, MASK))); \
    store_pair_records<K>(delta, b, first_b[h], J,                                                                    \
                          _mm256_sub_ps(pair_records<K>(delta, b, first_b[h], J),                                     \
                                        _mm256_blend_ps(_mm256_mul_ps(_mm256_permute_ps(sq[h], J * 0x55), d[h][J]), pos0, MASK)));
        PBDEFORM_SPREAD(0, 0x88)
        PBDEFORM_SPREAD(1, 0x88)
        PBDEFORM_SPREAD(2, 0x88)
        PBDEFORM_SPREAD(3, K == Block::seven ? 0xF8 : 0x88)  // a block of 7: record 7 whole
#undef PBDEFORM_SPREAD
    }
}

template <bool kLambda>
PBDEFORM_AVX2 void project_avx2(const F4* __restrict base, F4* __restrict delta, const std::uint32_t* __restrict ia,
                                const std::uint32_t* __restrict ib, const float* __restrict rest,
                                const float* __restrict alpha, const float* __restrict inv_denom,
                                float* __restrict lambda, float inv_h2, const LinkSpan& span_ref) {
    const LinkSpan span = span_ref;  // a copy: the stores through delta could alias a reference
    const __m256 vinv_h2 = _mm256_set1_ps(inv_h2);
    // A run block's particle indices: its head, or the link arrays' first entries.
    const RunHead* head = span.heads;
    const auto head_a = [&](std::size_t k, std::size_t i) { return head ? &head[i].a : ia + k; };
    const auto head_b = [&](std::size_t k, std::size_t i) { return head ? &head[i].b : ib + k; };
#define PBDEFORM_BLOCKS2(KIND, K0, K1, A0, A1, B0, B1) \
    blocks_avx2<kLambda, Block::KIND, 2>(base, delta, rest, alpha, inv_denom, lambda, vinv_h2, {K0, K1}, {A0, A1}, {B0, B1})
#define PBDEFORM_BLOCKS1(KIND, K0, A0, B0) \
    blocks_avx2<kLambda, Block::KIND, 1>(base, delta, rest, alpha, inv_denom, lambda, vinv_h2, {K0}, {A0}, {B0})
    // The span's sections are link_span's: its whole blocks and blocks of 7 are runs (testing
    // each block again cost 6% of the sweep).
    std::size_t k = span.begin, i = 0;  // i: the run block's number
    for (; k + 16 <= span.sevens; k += 16, i += 2)
        PBDEFORM_BLOCKS2(run, k, k + 8, head_a(k, i), head_a(k + 8, i + 1), head_b(k, i), head_b(k + 8, i + 1));
    if (k + 8 <= span.sevens) {
        PBDEFORM_BLOCKS1(run, k, head_a(k, i), head_b(k, i));
        k += 8, ++i;
    }
    project_scalar<kLambda>(base, delta, ia, ib, rest, alpha, inv_denom, lambda, inv_h2, k, span.sevens);
    // Blocks of 7 at a fixed stride (see project_avx512).
    for (k = span.sevens; k + 14 <= span.sevens_end; k += 14, i += 2)
        PBDEFORM_BLOCKS2(seven, k, k + 7, head_a(k, i), head_a(k + 7, i + 1), head_b(k, i), head_b(k + 7, i + 1));
    if (k + 7 <= span.sevens_end) PBDEFORM_BLOCKS1(seven, k, head_a(k, i), head_b(k, i));
    for (k = span.sevens_end; k + 16 <= span.end; k += 16)
        PBDEFORM_BLOCKS2(gathered, k, k + 8, ia + k, ia + k + 8, ib + k, ib + k + 8);
    if (k + 8 <= span.end) {
        PBDEFORM_BLOCKS1(gathered, k, ia + k, ib + k);
        k += 8;
    }
#undef PBDEFORM_BLOCKS1
#undef PBDEFORM_BLOCKS2
    project_scalar<kLambda>(base, delta, ia, ib, rest, alpha, inv_denom, lambda, inv_h2, k, span.end);
    // See project_avx512.
    _mm256_zeroupper();
}

// The frame passes with AVX2: one particle per register, a P4 record's doubles in its
// lanes (w zeroed for the arithmetic and put back: see enter_avx512).
PBDEFORM_AVX2 void enter_avx2(const P4* x, const std::uint32_t* body_of, const P4* origin, F4* base, std::size_t begin,
                              std::size_t end) {
    std::uint32_t body = UINT32_MAX;
    __m256d o = _mm256_setzero_pd();
    for (std::size_t i = begin; i < end; ++i) {
        if (body_of[i] != body) {
            body = body_of[i];
            o = _mm256_setr_pd(origin[body].x, origin[body].y, origin[body].z, 0);
        }
        const __m256d r = _mm256_load_pd(&x[i].x);
        const __m128 w = _mm256_extractf128_ps(_mm256_castpd_ps(r), 1);  // float 6: the inverse mass
        const __m128 d = _mm256_cvtpd_ps(_mm256_sub_pd(_mm256_blend_pd(r, _mm256_setzero_pd(), 8), o));
        _mm_store_ps(&base[i].x, _mm_blend_ps(d, _mm_permute_ps(w, 0xAA), 8));
    }
    _mm256_zeroupper();
}

PBDEFORM_AVX2 void leave_avx2(P4* x, F4* delta, std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) {
        const __m256d r = _mm256_load_pd(&x[i].x);
        const __m256d moved = _mm256_add_pd(_mm256_blend_pd(r, _mm256_setzero_pd(), 8), _mm256_cvtps_pd(_mm_load_ps(&delta[i].x)));
        _mm256_store_pd(&x[i].x, _mm256_blend_pd(moved, r, 8));
        _mm_store_ps(&delta[i].x, _mm_setzero_ps());
    }
    _mm256_zeroupper();
}

// Chosen once from what the CPU reports, so one binary runs on any x86-64.
LinkKernel detect_kernel() {
    if (simd::has_avx512()) return LinkKernel::avx512;
    __builtin_cpu_init();
    return __builtin_cpu_supports("avx2") ? LinkKernel::avx2 : LinkKernel::scalar;
}
#else
LinkKernel detect_kernel() { return LinkKernel::scalar; }
#endif

const LinkKernel kBest = detect_kernel();

template <bool kLambda>
void project(LinkKernel kernel, const F4* base, F4* delta, LinkArrays& l, float inv_h2, const LinkSpan& span) {
    kernel = std::min(kernel, kBest);
    const std::size_t begin = span.begin, end = span.end;
#ifdef PBDEFORM_LINKS_X86
    // The scalar path sweeps the blocks of 7 as any links (a colour's links share no
    // particle, so their order does not change the result).
    if (kernel == LinkKernel::avx512)
        return project_avx512<kLambda>(base, delta, l.a.data(), l.b.data(), l.rest.data(), l.compliance.data(),
                                       l.inv_denom.data(), l.lambda.data(), inv_h2, span);
    if (kernel == LinkKernel::avx2)
        return project_avx2<kLambda>(base, delta, l.a.data(), l.b.data(), l.rest.data(), l.compliance.data(),
                                     l.inv_denom.data(), l.lambda.data(), inv_h2, span);
#endif
    project_scalar<kLambda>(base, delta, l.a.data(), l.b.data(), l.rest.data(), l.compliance.data(),
                            l.inv_denom.data(), l.lambda.data(), inv_h2, begin, end);
}

}  // namespace

LinkKernel best_link_kernel() { return kBest; }

void project_links(const F4* base, F4* delta, LinkArrays& l, float inv_h2, const LinkSpan& span, bool with_lambda,
                   LinkKernel kernel) {
    if (with_lambda)
        project<true>(kernel, base, delta, l, inv_h2, span);
    else
        project<false>(kernel, base, delta, l, inv_h2, span);
}

void project_links(const F4* base, F4* delta, LinkArrays& l, float inv_h2, const LinkSpan& span, bool with_lambda) {
    project_links(base, delta, l, inv_h2, span, with_lambda, kBest);
}

void project_links(const F4* base, F4* delta, LinkArrays& l, float inv_h2, std::size_t begin, std::size_t end,
                   bool with_lambda, LinkKernel kernel) {
    project_links(base, delta, l, inv_h2, link_span(l.a.data(), l.b.data(), begin, end, 0, 0), with_lambda, kernel);
}

void project_links(const F4* base, F4* delta, LinkArrays& l, float inv_h2, std::size_t begin, std::size_t end,
                   bool with_lambda) {
    project_links(base, delta, l, inv_h2, link_span(l.a.data(), l.b.data(), begin, end, 0, 0), with_lambda, kBest);
}

void enter_link_frame(const P4* x, const std::uint32_t* body_of, const P4* origin, F4* base, std::size_t begin,
                      std::size_t end, LinkKernel kernel) {
#ifdef PBDEFORM_LINKS_X86
    if (std::min(kernel, kBest) == LinkKernel::avx512) return enter_avx512(x, body_of, origin, base, begin, end);
    if (std::min(kernel, kBest) == LinkKernel::avx2) return enter_avx2(x, body_of, origin, base, begin, end);
#endif
    (void)kernel;
    enter_scalar(x, body_of, origin, base, begin, end);
}

void enter_link_frame(const P4* x, const std::uint32_t* body_of, const P4* origin, F4* base, std::size_t begin,
                      std::size_t end) {
    enter_link_frame(x, body_of, origin, base, begin, end, kBest);
}

void leave_link_frame(P4* x, F4* delta, std::size_t begin, std::size_t end, LinkKernel kernel) {
#ifdef PBDEFORM_LINKS_X86
    if (std::min(kernel, kBest) == LinkKernel::avx512) return leave_avx512(x, delta, begin, end);
    if (std::min(kernel, kBest) == LinkKernel::avx2) return leave_avx2(x, delta, begin, end);
#endif
    (void)kernel;
    leave_scalar(x, delta, begin, end);
}

void leave_link_frame(P4* x, F4* delta, std::size_t begin, std::size_t end) { leave_link_frame(x, delta, begin, end, kBest); }

bool seven_block_fits(std::uint32_t a0, std::uint32_t b0, std::uint32_t lo, std::uint32_t hi) {
    // The eighth particles inside [lo, hi), and a's 8 particles apart from b's (else lane 7's
    // unchanged store would undo another lane's).
    const auto inside = [&](std::uint32_t p) { return p >= lo && p + 7 < hi; };
    return inside(a0) && inside(b0) && (a0 >= b0 ? a0 - b0 : b0 - a0) >= 8;
}

LinkSpan link_span(const std::uint32_t* a, const std::uint32_t* b, std::size_t begin, std::size_t end,
                   std::uint32_t seven_lo, std::uint32_t seven_hi) {
    const auto run = [&](std::size_t k, std::size_t len) {
        for (std::size_t j = 1; j < len; ++j)
            if (a[k + j] != a[k] + j || b[k + j] != b[k] + j) return false;
        return true;
    };
    std::size_t k = begin;
    while (k + 8 <= end && run(k, 8)) k += 8;
    const std::size_t whole_end = k;
    while (k + 7 <= end && run(k, 7) && seven_block_fits(a[k], b[k], seven_lo, seven_hi)) k += 7;
    return {begin, whole_end, k, end};
}

void run_heads(const std::uint32_t* a, const std::uint32_t* b, const LinkSpan& span, RunHead* out) {
    for (std::size_t k = span.begin; k + 8 <= span.sevens; k += 8) *out++ = {a[k], b[k]};
    for (std::size_t k = span.sevens; k + 7 <= span.sevens_end; k += 7) *out++ = {a[k], b[k]};
}

void runs_first(const std::uint32_t* a, const std::uint32_t* b, std::size_t begin, std::size_t end,
                std::vector<std::uint32_t>& order, std::uint32_t seven_lo, std::uint32_t seven_hi) {
    order.clear();
    // Three passes over the runs: their whole blocks, their remainders of 7 that fit a block
    // of 7, then the other remainders.
    const auto runs = [&](auto&& take) {
        for (std::size_t k = begin; k < end;) {
            std::size_t r = k + 1;
            while (r < end && a[r] == a[r - 1] + 1 && b[r] == b[r - 1] + 1) ++r;
            const std::size_t whole = k + (r - k) / 8 * 8;
            take(k, whole, r);
            k = r;
        }
    };
    const auto seven = [&](std::size_t whole, std::size_t r) {
        return r - whole == 7 && seven_block_fits(a[whole], b[whole], seven_lo, seven_hi);
    };
    const auto push = [&](std::size_t from, std::size_t to) {
        for (std::size_t i = from; i < to; ++i) order.push_back(std::uint32_t(i - begin));
    };
    runs([&](std::size_t k, std::size_t whole, std::size_t) { push(k, whole); });
    runs([&](std::size_t, std::size_t whole, std::size_t r) {
        if (seven(whole, r)) push(whole, r);
    });
    runs([&](std::size_t, std::size_t whole, std::size_t r) {
        if (!seven(whole, r)) push(whole, r);
    });
}

namespace {

// Inside its calm range [calm_lo, calm_hi] of lengths a link neither flows nor snaps: the
// bounds lie a relative 1e-5 inside the exact tests of flow_one, far wider than those tests'
// float rounding (a few 1e-7); an infinite yield or break strain leaves that side open. In
// double, the same operations as the vector path's, so both give the same bounds.
constexpr double kCalmMargin = 1e-5;
void set_calm(LinkArrays& l, std::size_t k) {
    const double d = l.rest[k], r0 = l.rest0[k], y = l.yield[k], brk = l.break_at[k];
    const double inf = std::numeric_limits<double>::infinity();
    const double flow_hi = std::isinf(y) ? inf : d * (1 + y) * (1 - kCalmMargin);
    const double snap_hi = std::isinf(brk) ? inf : r0 * (1 + brk) * (1 - kCalmMargin);
    const double hi = std::min(flow_hi, snap_hi);
    const double lo = std::isinf(y) ? -inf : d * (1 - y) + kCalmMargin * d;
    // NaN bounds (a corrupt link) leave no calm range: every length takes the exact path.
    l.calm_hi[k] = float(std::isnan(hi) ? -inf : hi);
    l.calm_lo[k] = float(std::isnan(lo) ? inf : lo);
}

// The plastic flow of link k at length len: the formula, and the only scalar copy of it.
inline void flow_one(LinkArrays& l, std::size_t k, float len, std::vector<std::uint32_t>& broken) {
    const float rest0 = l.rest0[k];
    if (len - rest0 > l.break_at[k] * rest0) {
        broken.push_back(std::uint32_t(k));
        return;
    }
    const float d = l.rest[k];
    const float strain = (len - d) / d;
    const float y = l.yield[k];
    if (!(std::fabs(strain) > y)) return;
    // The rest length at which the elastic strain is exactly the yield strain.
    const float target = len / (1 + (strain > 0 ? y : -y));
    float next = target + (d - target) * l.creep_keep[k];
    const float lo = rest0 * (1 - l.max_plastic[k]), hi = rest0 * (1 + l.max_plastic[k]);
    l.rest[k] = std::clamp(next, lo, hi);
    set_calm(l, k);
}

// A link's length as the formula measures it: double differences rounded to float.
inline float length_of(const P4& p, const P4& q) {
    const float dx = float(p.x - q.x), dy = float(p.y - q.y), dz = float(p.z - q.z);
    return std::sqrt(dx * dx + dy * dy + dz * dz);
}

void plastic_scalar(const P4* x, LinkArrays& l, std::size_t begin, std::size_t end, std::vector<std::uint32_t>& broken) {
    for (std::size_t k = begin; k < end; ++k) {
        const float len = length_of(x[l.a[k]], x[l.b[k]]);
        // Inside the calm range nothing changes (nor for a NaN length, either way).
        if (len > l.calm_hi[k] || len < l.calm_lo[k]) flow_one(l, k, len, broken);
    }
}

#ifdef PBDEFORM_LINKS_X86
// GCC 12 reports the undefined upper halves inside its own AVX-512 intrinsics (bug 105593).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wuninitialized"
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
// The eight links' vectors a - b as float records x y z 0 (links 0-3 in r0, 4-7 in r1) from
// the double positions, each difference rounded to float as length_of does (the w lanes, an
// inverse mass in the low half of a double, masked off).
PBDEFORM_AVX512 inline __m256 exact_pair(const P4* x, std::uint32_t a, std::uint32_t b, std::uint32_t a1, std::uint32_t b1) {
    const __m512d pa = _mm512_insertf64x4(_mm512_castpd256_pd512(_mm256_load_pd(&x[a].x)), _mm256_load_pd(&x[a1].x), 1);
    const __m512d pb = _mm512_insertf64x4(_mm512_castpd256_pd512(_mm256_load_pd(&x[b].x)), _mm256_load_pd(&x[b1].x), 1);
    return _mm512_cvtpd_ps(_mm512_maskz_sub_pd(0x77, pa, pb));
}

// The eight squared lengths, summed as length_of sums them: (x^2 + y^2) + (z^2 + 0).
PBDEFORM_AVX512 inline __m256 squared_lengths8(__m512 r0, __m512 r1) {
    const __m512i pick_x = _mm512_setr_epi32(0, 4, 8, 12, 16, 20, 24, 28, 0, 0, 0, 0, 0, 0, 0, 0);
    const __m512 s0 = _mm512_mul_ps(r0, r0), s1 = _mm512_mul_ps(r1, r1);
    const __m512 t0 = _mm512_add_ps(s0, _mm512_permute_ps(s0, 0xB1)), t1 = _mm512_add_ps(s1, _mm512_permute_ps(s1, 0xB1));
    const __m512 u0 = _mm512_add_ps(t0, _mm512_permute_ps(t0, 0x4E)), u1 = _mm512_add_ps(t1, _mm512_permute_ps(t1, 0x4E));
    return _mm512_castps512_ps256(_mm512_permutex2var_ps(u0, pick_x, u1));
}
PBDEFORM_AVX512 inline __m256 lengths8(__m512 r0, __m512 r1) { return _mm256_sqrt_ps(squared_lengths8(r0, r1)); }

// flow_one on the lanes of `lanes` of links k..k+7, 8 at once: the same IEEE operations lane
// by lane, so the same bits; the snapped ones appended in order. A run block's ends are
// a0 + i and b0 + i (contiguous records); a gathered block's ia[k + i] and ib[k + i].
PBDEFORM_AVX512 void flow8(const P4* x, LinkArrays& l, std::size_t k, std::uint32_t a0, std::uint32_t b0, bool run,
                           __mmask8 lanes, std::vector<std::uint32_t>& broken) {
    __m256 v[4];
    if (run) {
        const double *pa = &x[a0].x, *pb = &x[b0].x;
        for (int j = 0; j < 4; ++j)
            v[j] = _mm512_cvtpd_ps(_mm512_maskz_sub_pd(0x77, _mm512_loadu_pd(pa + 8 * j), _mm512_loadu_pd(pb + 8 * j)));
    } else {
        const std::uint32_t *ia = l.a.data() + k, *ib = l.b.data() + k;
        for (int j = 0; j < 4; ++j) v[j] = exact_pair(x, ia[2 * j], ib[2 * j], ia[2 * j + 1], ib[2 * j + 1]);
    }
    const __m256 len = lengths8(_mm512_insertf32x8(_mm512_castps256_ps512(v[0]), v[1], 1),
                                _mm512_insertf32x8(_mm512_castps256_ps512(v[2]), v[3], 1));
    const __m256 rest0 = _mm256_maskz_loadu_ps(lanes, l.rest0.data() + k);
    const __mmask8 snap = _mm256_mask_cmp_ps_mask(
        lanes, _mm256_sub_ps(len, rest0), _mm256_mul_ps(_mm256_maskz_loadu_ps(lanes, l.break_at.data() + k), rest0), _CMP_GT_OQ);
    for (unsigned m = snap; m != 0; m &= m - 1) broken.push_back(std::uint32_t(k + std::size_t(std::countr_zero(m))));
    const __mmask8 live = lanes & __mmask8(~snap);
    const __m256 d = _mm256_maskz_loadu_ps(live, l.rest.data() + k), y = _mm256_maskz_loadu_ps(live, l.yield.data() + k);
    const __m256 strain = _mm256_div_ps(_mm256_sub_ps(len, d), d);
    const __m256 sign = _mm256_set1_ps(-0.0f), one = _mm256_set1_ps(1.0f);
    const __mmask8 flow = _mm256_mask_cmp_ps_mask(live, _mm256_andnot_ps(sign, strain), y, _CMP_GT_OQ);
    if (flow == 0) return;
    const __mmask8 stretched = _mm256_cmp_ps_mask(strain, _mm256_setzero_ps(), _CMP_GT_OQ);
    const __m256 target = _mm256_div_ps(len, _mm256_add_ps(one, _mm256_mask_blend_ps(stretched, _mm256_xor_ps(y, sign), y)));
    const __m256 next = _mm256_add_ps(target, _mm256_mul_ps(_mm256_sub_ps(d, target), _mm256_maskz_loadu_ps(flow, l.creep_keep.data() + k)));
    const __m256 maxp = _mm256_maskz_loadu_ps(flow, l.max_plastic.data() + k);
    const __m256 lo = _mm256_mul_ps(rest0, _mm256_sub_ps(one, maxp)), hi = _mm256_mul_ps(rest0, _mm256_add_ps(one, maxp));
    // std::clamp: v < lo ? lo : (hi < v ? hi : v).
    const __m256 upper = _mm256_mask_blend_ps(_mm256_cmp_ps_mask(hi, next, _CMP_LT_OQ), next, hi);
    const __m256 rest = _mm256_mask_blend_ps(_mm256_cmp_ps_mask(next, lo, _CMP_LT_OQ), upper, lo);
    _mm256_mask_storeu_ps(l.rest.data() + k, flow, rest);
    // The new calm ranges: set_calm's double operations (finite yields here: they flowed).
    const __m512d dd = _mm512_cvtps_pd(rest), yd = _mm512_cvtps_pd(y), r0d = _mm512_cvtps_pd(rest0);
    const __m512d brkd = _mm512_cvtps_pd(_mm256_maskz_loadu_ps(flow, l.break_at.data() + k));
    const __m512d one_d = _mm512_set1_pd(1.0), keep = _mm512_set1_pd(1 - kCalmMargin), margin = _mm512_set1_pd(kCalmMargin);
    const __m512d flow_hi = _mm512_mul_pd(_mm512_mul_pd(dd, _mm512_add_pd(one_d, yd)), keep);
    const __m512d snap_hi = _mm512_mul_pd(_mm512_mul_pd(r0d, _mm512_add_pd(one_d, brkd)), keep);
    // std::min(flow_hi, snap_hi): snap_hi < flow_hi ? snap_hi : flow_hi.
    const __m512d hi_d = _mm512_mask_blend_pd(_mm512_cmp_pd_mask(snap_hi, flow_hi, _CMP_LT_OQ), flow_hi, snap_hi);
    const __m512d lo_d = _mm512_add_pd(_mm512_mul_pd(dd, _mm512_sub_pd(one_d, yd)), _mm512_mul_pd(margin, dd));
    _mm256_mask_storeu_ps(l.calm_hi.data() + k, flow, _mm512_cvtpd_ps(hi_d));
    _mm256_mask_storeu_ps(l.calm_lo.data() + k, flow, _mm512_cvtpd_ps(lo_d));
}

// The scan: lengths from the float frame (base, positions relative to each body's origin),
// widened by `slack` (what that frame's rounding can move a length), against the calm
// ranges; a block with a link outside takes flow8 on those links from the double positions.
PBDEFORM_AVX512 void plastic_avx512(const P4* x, const F4* frame, float slack, LinkArrays& l, const LinkSpan& span,
                                    std::vector<std::uint32_t>& broken) {
    const std::uint32_t *ia = l.a.data(), *ib = l.b.data();
    const __mmask16 xyz = 0x7777;
    const __m256 vslack = _mm256_set1_ps(slack), zero = _mm256_setzero_ps();
    const auto scan = [&](std::size_t k, const Records8& a, const Records8& b, __mmask8 lanes, std::uint32_t a0,
                          std::uint32_t b0, bool run) PBDEFORM_AVX512 {
        const __m256 len2 = squared_lengths8(_mm512_maskz_sub_ps(xyz, a.r0, b.r0), _mm512_maskz_sub_ps(xyz, a.r1, b.r1));
        // Squared lengths against the squared bounds (no square root on the way to the test);
        // a bound through zero leaves that side's test to the other one.
        const __m256 hi = _mm256_max_ps(_mm256_sub_ps(_mm256_maskz_loadu_ps(lanes, l.calm_hi.data() + k), vslack), zero);
        const __m256 lo = _mm256_max_ps(_mm256_add_ps(_mm256_maskz_loadu_ps(lanes, l.calm_lo.data() + k), vslack), zero);
        // Not inside (lo, hi) (a NaN length too): the exact path decides.
        const __mmask8 out = (lanes & ~_mm256_cmp_ps_mask(len2, _mm256_mul_ps(hi, hi), _CMP_LT_OQ)) |
                             (lanes & _mm256_cmp_ps_mask(len2, _mm256_mul_ps(lo, lo), _CMP_LT_OQ));
        if (out != 0) flow8(x, l, k, a0, b0, run, out, broken);
    };
    const RunHead* head = span.heads;
    Records8 a, b;
    std::size_t k = span.begin;
    for (; k + 8 <= span.sevens; k += 8, head += head != nullptr) {
        const std::uint32_t a0 = head ? head->a : ia[k], b0 = head ? head->b : ib[k];
        load_records(frame, &a0, true, a), load_records(frame, &b0, true, b);
        scan(k, a, b, 0xFF, a0, b0, true);
    }
    for (; k < span.sevens; ++k) {
        const float len = length_of(x[ia[k]], x[ib[k]]);
        if (len > l.calm_hi[k] || len < l.calm_lo[k]) flow_one(l, k, len, broken);
    }
    // A block of 7 reads its eighth records too (link_span keeps them inside the array).
    for (k = span.sevens; k + 7 <= span.sevens_end; k += 7, head += head != nullptr) {
        const std::uint32_t a0 = head ? head->a : ia[k], b0 = head ? head->b : ib[k];
        load_records(frame, &a0, true, a), load_records(frame, &b0, true, b);
        scan(k, a, b, 0x7F, a0, b0, true);
    }
    for (k = span.sevens_end; k + 8 <= span.end; k += 8) {
        load_records(frame, ia + k, false, a), load_records(frame, ib + k, false, b);
        scan(k, a, b, 0xFF, 0, 0, false);
    }
    plastic_scalar(x, l, k, span.end, broken);
    _mm256_zeroupper();
}

PBDEFORM_AVX512 float extent_avx512(const F4* f, std::size_t begin, std::size_t end) {
    __m512 m = _mm512_setzero_ps();
    std::size_t i = begin;
    for (; i + 4 <= end; i += 4) m = _mm512_mask_max_ps(m, 0x7777, m, _mm512_abs_ps(_mm512_loadu_ps(&f[i].x)));
    float r = _mm512_reduce_max_ps(m);
    for (; i < end; ++i) r = std::max({r, std::fabs(f[i].x), std::fabs(f[i].y), std::fabs(f[i].z)});
    _mm256_zeroupper();
    return r;
}
#pragma GCC diagnostic pop
#endif

}  // namespace

void prepare_links(const P4* x, LinkArrays& l, float inv_h2) {
    l.inv_denom.resize(l.size());
    l.calm_lo.resize(l.size()), l.calm_hi.resize(l.size());
    for (std::size_t k = 0; k < l.size(); ++k) {
        // Two pinned ends have no mobility: a zero step.
        const float denom = x[l.a[k]].w + x[l.b[k]].w + l.compliance[k] * inv_h2;
        l.inv_denom[k] = denom > 0 ? 1.0f / denom : 0.0f;
        set_calm(l, k);
    }
}

float enter_plastic_frame(const P4* x, const std::uint32_t* body_of, const P4* origin, F4* frame, std::size_t begin,
                          std::size_t end, LinkKernel kernel) {
    enter_link_frame(x, body_of, origin, frame, begin, end, kernel);
    float r = 0;
#ifdef PBDEFORM_LINKS_X86
    if (std::min(kernel, kBest) == LinkKernel::avx512) r = extent_avx512(frame, begin, end);
    else
#endif
        for (std::size_t i = begin; i < end; ++i) r = std::max({r, std::fabs(frame[i].x), std::fabs(frame[i].y), std::fabs(frame[i].z)});
    // A coordinate in the frame is off by 2^-24 of its size, a frame difference by as much
    // again, against the double difference rounded once: under 16 u R on a length (u = 2^-24,
    // R the largest coordinate); 32 u R, and NaN or infinite coordinates leave no calm range.
    return std::isfinite(r) ? 32 * 0x1p-24f * r : std::numeric_limits<float>::infinity();
}

void project_plasticity(const P4* x, const F4* frame, float slack, LinkArrays& l, const LinkSpan& span,
                        std::vector<std::uint32_t>& broken, LinkKernel kernel) {
#ifdef PBDEFORM_LINKS_X86
    if (std::min(kernel, kBest) == LinkKernel::avx512) return plastic_avx512(x, frame, slack, l, span, broken);
#endif
    (void)kernel, (void)frame, (void)slack;
    plastic_scalar(x, l, span.begin, span.end, broken);
}

void project_plasticity(const P4* x, const F4* frame, float slack, LinkArrays& l, const LinkSpan& span,
                        std::vector<std::uint32_t>& broken) {
    project_plasticity(x, frame, slack, l, span, broken, kBest);
}

void project_plasticity(const P4* x, LinkArrays& l, std::size_t begin, std::size_t end,
                        std::vector<std::uint32_t>& broken) {
    plastic_scalar(x, l, begin, end, broken);
}

}  // namespace pbdeform::constraints
