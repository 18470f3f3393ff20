#include "constraints/links.h"

#include <algorithm>
#include <cmath>

#include "core/p4_simd.h"

namespace pbdeform::constraints {

namespace {

// The scalar reference. Every vector path below performs exactly these IEEE operations in
// this order (no reciprocal or rsqrt estimates, no fused multiply-add), so all paths give
// bit-identical results and the choice of path depends only on the CPU, never the answer.
template <bool kLambda>
void project_scalar(P4* __restrict x, const std::uint32_t* __restrict ia, const std::uint32_t* __restrict ib,
                    const float* __restrict rest, const float* __restrict alpha, const float* __restrict inv_denom,
                    float* __restrict lambda, float inv_h2, std::size_t begin, std::size_t end) {
    for (std::size_t k = begin; k < end; ++k) {
        P4& p = x[ia[k]];
        P4& q = x[ib[k]];
        const float dx = float(p.x - q.x), dy = float(p.y - q.y), dz = float(p.z - q.z);
        const float len = std::sqrt(dx * dx + dy * dy + dz * dz);
        // A zero-length pair has no direction: a zero step through a select, not a branch.
        const float inv_len = len > 1e-12f ? 1.0f / len : 0.0f;
        float dl = -(len - rest[k]);
        if constexpr (kLambda) dl -= alpha[k] * inv_h2 * lambda[k];
        dl *= inv_denom[k];
        if constexpr (kLambda) lambda[k] += dl;
        const float s = dl * inv_len;
        const float sp = s * p.w, sq = s * q.w;
        p.x += sp * dx, p.y += sp * dy, p.z += sp * dz;
        q.x -= sq * dx, q.y -= sq * dy, q.z -= sq * dz;
    }
}

#ifdef PBDEFORM_P4_SIMD
#define PBDEFORM_LINKS_X86 1
using simd::load8_run;
using simd::Rows8;
using simd::rows_from_pairs;
using simd::store8_run;

// Vector paths: a block of links is projected at once, its particles loaded as whole P4
// records and transposed into x, y, z, w lanes, then transposed back and stored. A block
// may do this only because a colour's links share no particle (project_links' contract).
// Gathers were measured slower than loads plus shuffles on this CPU family (DESIGN.md).

// Passed by reference, not returned: vector returns from target functions trip -Wpsabi.
__attribute__((target("avx512f,avx512vl,avx512dq"))) inline void load8(const P4* x, const std::uint32_t* idx, Rows8& r) {
#define PBDEFORM_ROW(i) _mm256_load_pd(&x[idx[i]].x)
    const __m512d a0 = _mm512_insertf64x4(_mm512_castpd256_pd512(PBDEFORM_ROW(0)), PBDEFORM_ROW(4), 1);  // x0 y0 z0 w0 x4 y4 z4 w4
    const __m512d a1 = _mm512_insertf64x4(_mm512_castpd256_pd512(PBDEFORM_ROW(1)), PBDEFORM_ROW(5), 1);
    const __m512d a2 = _mm512_insertf64x4(_mm512_castpd256_pd512(PBDEFORM_ROW(2)), PBDEFORM_ROW(6), 1);
    const __m512d a3 = _mm512_insertf64x4(_mm512_castpd256_pd512(PBDEFORM_ROW(3)), PBDEFORM_ROW(7), 1);
#undef PBDEFORM_ROW
    // unpacklo(a0, a1): x0 x1 z0 z1 x4 x5 z4 z5, unpackhi: y0 y1 w0 w1 y4 y5 w4 w5.
    rows_from_pairs(a0, a1, a2, a3, _mm512_setr_epi64(0, 1, 8, 9, 4, 5, 12, 13),
                    _mm512_setr_epi64(2, 3, 10, 11, 6, 7, 14, 15), r);
}

__attribute__((target("avx512f,avx512vl,avx512dq"))) inline void store8(P4* x, const std::uint32_t* idx, const Rows8& r) {
    // The same two index vectors invert the transpose (see load8).
    const __m512i lo = _mm512_setr_epi64(0, 1, 8, 9, 4, 5, 12, 13), hi = _mm512_setr_epi64(2, 3, 10, 11, 6, 7, 14, 15);
    const __m512d t0 = _mm512_permutex2var_pd(r.x, lo, r.z), t2 = _mm512_permutex2var_pd(r.x, hi, r.z);
    const __m512d t1 = _mm512_permutex2var_pd(r.y, lo, r.w), t3 = _mm512_permutex2var_pd(r.y, hi, r.w);
    const __m512d a0 = _mm512_unpacklo_pd(t0, t1), a1 = _mm512_unpackhi_pd(t0, t1);
    const __m512d a2 = _mm512_unpacklo_pd(t2, t3), a3 = _mm512_unpackhi_pd(t2, t3);
    _mm256_store_pd(&x[idx[0]].x, _mm512_castpd512_pd256(a0));
    _mm256_store_pd(&x[idx[1]].x, _mm512_castpd512_pd256(a1));
    _mm256_store_pd(&x[idx[2]].x, _mm512_castpd512_pd256(a2));
    _mm256_store_pd(&x[idx[3]].x, _mm512_castpd512_pd256(a3));
    _mm256_store_pd(&x[idx[4]].x, _mm512_extractf64x4_pd(a0, 1));
    _mm256_store_pd(&x[idx[5]].x, _mm512_extractf64x4_pd(a1, 1));
    _mm256_store_pd(&x[idx[6]].x, _mm512_extractf64x4_pd(a2, 1));
    _mm256_store_pd(&x[idx[7]].x, _mm512_extractf64x4_pd(a3, 1));
}

// Whether links k..k+7 join x[a..a+7] to x[b..b+7] (a = ia[k], b = ib[k]).
__attribute__((target("avx512f,avx512vl,avx512dq"))) inline bool is_run(const std::uint32_t* ia, const std::uint32_t* ib) {
    const __m256i step = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    const __m256i ea = _mm256_add_epi32(_mm256_set1_epi32(int(ia[0])), step);
    const __m256i eb = _mm256_add_epi32(_mm256_set1_epi32(int(ib[0])), step);
    const __mmask8 m = _mm256_cmpeq_epi32_mask(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(ia)), ea) &
                       _mm256_cmpeq_epi32_mask(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(ib)), eb);
    return m == 0xFF;
}

template <bool kLambda>
__attribute__((target("avx512f,avx512vl,avx512dq"))) void project_avx512(
    P4* __restrict x, const std::uint32_t* __restrict ia, const std::uint32_t* __restrict ib,
    const float* __restrict rest, const float* __restrict alpha, const float* __restrict inv_denom,
    float* __restrict lambda, float inv_h2, std::size_t begin, std::size_t end) {
    const __m256 vinv_h2 = _mm256_set1_ps(inv_h2), one = _mm256_set1_ps(1.0f);
    const __m256 tiny = _mm256_set1_ps(1e-12f), sign = _mm256_set1_ps(-0.0f);
    std::size_t k = begin;
    for (; k + 8 <= end; k += 8) {
        Rows8 p, q;
        const bool run = is_run(ia + k, ib + k);
        if (run)
            load8_run(x + ia[k], p), load8_run(x + ib[k], q);
        else
            load8(x, ia + k, p), load8(x, ib + k, q);
        // The inverse mass is the low half of each record's fourth double.
        const __m256 pw = _mm256_castsi256_ps(_mm512_cvtepi64_epi32(_mm512_castpd_si512(p.w)));
        const __m256 qw = _mm256_castsi256_ps(_mm512_cvtepi64_epi32(_mm512_castpd_si512(q.w)));
        const __m256 dx = _mm512_cvtpd_ps(_mm512_sub_pd(p.x, q.x));
        const __m256 dy = _mm512_cvtpd_ps(_mm512_sub_pd(p.y, q.y));
        const __m256 dz = _mm512_cvtpd_ps(_mm512_sub_pd(p.z, q.z));
        const __m256 len = _mm256_sqrt_ps(
            _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(dx, dx), _mm256_mul_ps(dy, dy)), _mm256_mul_ps(dz, dz)));
        const __m256 inv_len = _mm256_and_ps(_mm256_cmp_ps(len, tiny, _CMP_GT_OQ), _mm256_div_ps(one, len));
        __m256 dl = _mm256_xor_ps(_mm256_sub_ps(len, _mm256_loadu_ps(rest + k)), sign);
        if constexpr (kLambda) {
            const __m256 at = _mm256_mul_ps(_mm256_loadu_ps(alpha + k), vinv_h2);
            dl = _mm256_sub_ps(dl, _mm256_mul_ps(at, _mm256_loadu_ps(lambda + k)));
        }
        dl = _mm256_mul_ps(dl, _mm256_loadu_ps(inv_denom + k));
        if constexpr (kLambda) _mm256_storeu_ps(lambda + k, _mm256_add_ps(_mm256_loadu_ps(lambda + k), dl));
        const __m256 s = _mm256_mul_ps(dl, inv_len);
        const __m256 sp = _mm256_mul_ps(s, pw), sq = _mm256_mul_ps(s, qw);
        p.x = _mm512_add_pd(p.x, _mm512_cvtps_pd(_mm256_mul_ps(sp, dx)));
        p.y = _mm512_add_pd(p.y, _mm512_cvtps_pd(_mm256_mul_ps(sp, dy)));
        p.z = _mm512_add_pd(p.z, _mm512_cvtps_pd(_mm256_mul_ps(sp, dz)));
        q.x = _mm512_sub_pd(q.x, _mm512_cvtps_pd(_mm256_mul_ps(sq, dx)));
        q.y = _mm512_sub_pd(q.y, _mm512_cvtps_pd(_mm256_mul_ps(sq, dy)));
        q.z = _mm512_sub_pd(q.z, _mm512_cvtps_pd(_mm256_mul_ps(sq, dz)));
        if (run) {
            store8_run(x + ia[k], p), store8_run(x + ib[k], q);
        } else {
            store8(x, ia + k, p);
            store8(x, ib + k, q);
        }
    }
    project_scalar<kLambda>(x, ia, ib, rest, alpha, inv_denom, lambda, inv_h2, k, end);
    // GCC emits no vzeroupper for target("avx...") functions: without it the caller's SSE
    // code runs with the upper register halves dirty, which made every plain loop after a
    // sweep (contacts, prediction, velocities) about 3x slower on the Zen 5 measured.
    _mm256_zeroupper();
}

// 4 links per step with AVX2: positions in 256-bit double lanes, the maths in 128-bit floats.
struct Rows4 {
    __m256d x, y, z, w;
};

__attribute__((target("avx2"))) inline void load4(const P4* x, const std::uint32_t* idx, Rows4& r) {
    const __m256d r0 = _mm256_load_pd(&x[idx[0]].x), r1 = _mm256_load_pd(&x[idx[1]].x);
    const __m256d r2 = _mm256_load_pd(&x[idx[2]].x), r3 = _mm256_load_pd(&x[idx[3]].x);
    const __m256d t0 = _mm256_unpacklo_pd(r0, r1), t1 = _mm256_unpackhi_pd(r0, r1);  // x0 x1 z0 z1, y0 y1 w0 w1
    const __m256d t2 = _mm256_unpacklo_pd(r2, r3), t3 = _mm256_unpackhi_pd(r2, r3);
    r.x = _mm256_permute2f128_pd(t0, t2, 0x20), r.y = _mm256_permute2f128_pd(t1, t3, 0x20);
    r.z = _mm256_permute2f128_pd(t0, t2, 0x31), r.w = _mm256_permute2f128_pd(t1, t3, 0x31);
}

__attribute__((target("avx2"))) inline void store4(P4* x, const std::uint32_t* idx, const Rows4& r) {
    const __m256d t0 = _mm256_permute2f128_pd(r.x, r.z, 0x20), t2 = _mm256_permute2f128_pd(r.x, r.z, 0x31);
    const __m256d t1 = _mm256_permute2f128_pd(r.y, r.w, 0x20), t3 = _mm256_permute2f128_pd(r.y, r.w, 0x31);
    _mm256_store_pd(&x[idx[0]].x, _mm256_unpacklo_pd(t0, t1));
    _mm256_store_pd(&x[idx[1]].x, _mm256_unpackhi_pd(t0, t1));
    _mm256_store_pd(&x[idx[2]].x, _mm256_unpacklo_pd(t2, t3));
    _mm256_store_pd(&x[idx[3]].x, _mm256_unpackhi_pd(t2, t3));
}

__attribute__((target("avx2"))) inline __m128 inverse_mass4(__m256d w) {
    const __m256i even = _mm256_setr_epi32(0, 2, 4, 6, 0, 2, 4, 6);
    return _mm256_castps256_ps128(_mm256_permutevar8x32_ps(_mm256_castpd_ps(w), even));
}

template <bool kLambda>
__attribute__((target("avx2"))) void project_avx2(P4* __restrict x, const std::uint32_t* __restrict ia,
                                                  const std::uint32_t* __restrict ib, const float* __restrict rest,
                                                  const float* __restrict alpha, const float* __restrict inv_denom,
                                                  float* __restrict lambda, float inv_h2, std::size_t begin,
                                                  std::size_t end) {
    const __m128 vinv_h2 = _mm_set1_ps(inv_h2), one = _mm_set1_ps(1.0f);
    const __m128 tiny = _mm_set1_ps(1e-12f), sign = _mm_set1_ps(-0.0f);
    std::size_t k = begin;
    for (; k + 4 <= end; k += 4) {
        Rows4 p, q;
        load4(x, ia + k, p), load4(x, ib + k, q);
        const __m128 pw = inverse_mass4(p.w), qw = inverse_mass4(q.w);
        const __m128 dx = _mm256_cvtpd_ps(_mm256_sub_pd(p.x, q.x));
        const __m128 dy = _mm256_cvtpd_ps(_mm256_sub_pd(p.y, q.y));
        const __m128 dz = _mm256_cvtpd_ps(_mm256_sub_pd(p.z, q.z));
        const __m128 len = _mm_sqrt_ps(_mm_add_ps(_mm_add_ps(_mm_mul_ps(dx, dx), _mm_mul_ps(dy, dy)), _mm_mul_ps(dz, dz)));
        const __m128 inv_len = _mm_and_ps(_mm_cmpgt_ps(len, tiny), _mm_div_ps(one, len));
        __m128 dl = _mm_xor_ps(_mm_sub_ps(len, _mm_loadu_ps(rest + k)), sign);
        if constexpr (kLambda) {
            const __m128 at = _mm_mul_ps(_mm_loadu_ps(alpha + k), vinv_h2);
            dl = _mm_sub_ps(dl, _mm_mul_ps(at, _mm_loadu_ps(lambda + k)));
        }
        dl = _mm_mul_ps(dl, _mm_loadu_ps(inv_denom + k));
        if constexpr (kLambda) _mm_storeu_ps(lambda + k, _mm_add_ps(_mm_loadu_ps(lambda + k), dl));
        const __m128 s = _mm_mul_ps(dl, inv_len);
        const __m128 sp = _mm_mul_ps(s, pw), sq = _mm_mul_ps(s, qw);
        p.x = _mm256_add_pd(p.x, _mm256_cvtps_pd(_mm_mul_ps(sp, dx)));
        p.y = _mm256_add_pd(p.y, _mm256_cvtps_pd(_mm_mul_ps(sp, dy)));
        p.z = _mm256_add_pd(p.z, _mm256_cvtps_pd(_mm_mul_ps(sp, dz)));
        q.x = _mm256_sub_pd(q.x, _mm256_cvtps_pd(_mm_mul_ps(sq, dx)));
        q.y = _mm256_sub_pd(q.y, _mm256_cvtps_pd(_mm_mul_ps(sq, dy)));
        q.z = _mm256_sub_pd(q.z, _mm256_cvtps_pd(_mm_mul_ps(sq, dz)));
        store4(x, ia + k, p);
        store4(x, ib + k, q);
    }
    project_scalar<kLambda>(x, ia, ib, rest, alpha, inv_denom, lambda, inv_h2, k, end);
    // GCC emits no vzeroupper for target("avx...") functions: without it the caller's SSE
    // code runs with the upper register halves dirty, which made every plain loop after a
    // sweep (contacts, prediction, velocities) about 3x slower on the Zen 5 measured.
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
void project(LinkKernel kernel, P4* x, LinkArrays& l, float inv_h2, std::size_t begin, std::size_t end) {
    kernel = std::min(kernel, kBest);
#ifdef PBDEFORM_LINKS_X86
    if (kernel == LinkKernel::avx512)
        return project_avx512<kLambda>(x, l.a.data(), l.b.data(), l.rest.data(), l.compliance.data(),
                                       l.inv_denom.data(), l.lambda.data(), inv_h2, begin, end);
    if (kernel == LinkKernel::avx2)
        return project_avx2<kLambda>(x, l.a.data(), l.b.data(), l.rest.data(), l.compliance.data(),
                                     l.inv_denom.data(), l.lambda.data(), inv_h2, begin, end);
#endif
    project_scalar<kLambda>(x, l.a.data(), l.b.data(), l.rest.data(), l.compliance.data(), l.inv_denom.data(),
                            l.lambda.data(), inv_h2, begin, end);
}

}  // namespace

LinkKernel best_link_kernel() { return kBest; }

void project_links(P4* x, LinkArrays& l, float inv_h2, std::size_t begin, std::size_t end, bool with_lambda,
                   LinkKernel kernel) {
    if (with_lambda)
        project<true>(kernel, x, l, inv_h2, begin, end);
    else
        project<false>(kernel, x, l, inv_h2, begin, end);
}

void project_links(P4* x, LinkArrays& l, float inv_h2, std::size_t begin, std::size_t end, bool with_lambda) {
    project_links(x, l, inv_h2, begin, end, with_lambda, kBest);
}

void runs_first(const std::uint32_t* a, const std::uint32_t* b, std::size_t begin, std::size_t end,
                std::vector<std::uint32_t>& order) {
    order.clear();
    // Two passes over the runs: their whole blocks, then their remainders.
    for (std::size_t k = begin; k < end;) {
        std::size_t r = k + 1;
        while (r < end && a[r] == a[r - 1] + 1 && b[r] == b[r - 1] + 1) ++r;
        const std::size_t whole = k + (r - k) / 8 * 8;
        for (std::size_t i = k; i < whole; ++i) order.push_back(std::uint32_t(i - begin));
        k = r;
    }
    for (std::size_t k = begin; k < end;) {
        std::size_t r = k + 1;
        while (r < end && a[r] == a[r - 1] + 1 && b[r] == b[r - 1] + 1) ++r;
        for (std::size_t i = k + (r - k) / 8 * 8; i < r; ++i) order.push_back(std::uint32_t(i - begin));
        k = r;
    }
}

void prepare_links(const P4* x, LinkArrays& l, float inv_h2) {
    l.inv_denom.resize(l.size());
    for (std::size_t k = 0; k < l.size(); ++k) {
        // Two pinned ends have no mobility: a zero step.
        const float denom = x[l.a[k]].w + x[l.b[k]].w + l.compliance[k] * inv_h2;
        l.inv_denom[k] = denom > 0 ? 1.0f / denom : 0.0f;
    }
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
