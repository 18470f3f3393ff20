#include "core/integrate.h"

#include "constraints/links.h"
#include "core/p4_simd.h"

namespace pbdeform::core {

namespace {

void predict_portable(P4* __restrict x, P4* __restrict x_prev, Vec3* __restrict v, Vec3 dv, double h, std::size_t begin,
                      std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) {
        x_prev[i] = x[i];
        if (x[i].w == 0) {
            v[i] = {};
            continue;
        }
        v[i] += dv;
        // In double: a float product here scaled every velocity by fl(h) fl(1/h) != 1 each
        // substep, a drift of 1e-4 a second.
        x[i].x += double(v[i].x) * h, x[i].y += double(v[i].y) * h, x[i].z += double(v[i].z) * h;
    }
}

// Local pointers: the stores into v cannot alias them, so nothing is reloaded per particle.
void velocities_portable(const P4* __restrict x, const P4* __restrict x_prev, Vec3* __restrict v,
                         std::uint8_t* __restrict done, const std::uint32_t* __restrict body,
                         const double* __restrict factor, std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) {
        if (done[i]) {
            done[i] = 0;
            continue;
        }
        if (x[i].w != 0) v[i] = displacement_velocity(x[i], x_prev[i], factor[body[i]]);
    }
}

void advance_portable(const AdvanceArgs& a, std::size_t begin, std::size_t end) {
    velocities_portable(a.x, a.x_prev, a.v, a.done, a.body, a.factor, begin, end);
    predict_portable(a.x, a.x_prev, a.v, a.dv, a.h, begin, end);
    constraints::enter_link_frame(a.x, a.body, a.origin, a.base, begin, end, constraints::LinkKernel::scalar);
}

#ifdef PBDEFORM_P4_SIMD
static_assert(sizeof(Vec3) == 12, "8 velocities are 24 floats");

// Eight Vec3 (24 floats: the first 16 in one 512-bit register, the last 8 in a 256-bit one)
// as x, y and z lanes, and back.
struct Vel8 {
    __m256 x, y, z;
};

__attribute__((target("avx512f,avx512vl,avx512dq"))) inline void load_vel8(const Vec3* v, Vel8& r) {
    const float* f = &v->x;
    const __m512 ab = _mm512_loadu_ps(f), c = _mm512_castps256_ps512(_mm256_loadu_ps(f + 16));
    r.x = _mm512_castps512_ps256(_mm512_permutex2var_ps(ab, _mm512_setr_epi32(0, 3, 6, 9, 12, 15, 18, 21, 0, 0, 0, 0, 0, 0, 0, 0), c));
    r.y = _mm512_castps512_ps256(_mm512_permutex2var_ps(ab, _mm512_setr_epi32(1, 4, 7, 10, 13, 16, 19, 22, 0, 0, 0, 0, 0, 0, 0, 0), c));
    r.z = _mm512_castps512_ps256(_mm512_permutex2var_ps(ab, _mm512_setr_epi32(2, 5, 8, 11, 14, 17, 20, 23, 0, 0, 0, 0, 0, 0, 0, 0), c));
}

__attribute__((target("avx512f,avx512vl,avx512dq"))) inline void store_vel8(Vec3* v, const Vel8& r) {
    // Float k of the 24 is component k % 3 of velocity k / 3: lanes 0-7 of xy hold x, 8-15 y,
    // and z comes from the second source (indices 16 on).
    const __m512 xy = _mm512_insertf32x8(_mm512_castps256_ps512(r.x), r.y, 1), z = _mm512_castps256_ps512(r.z);
    const __m512 ab = _mm512_permutex2var_ps(
        xy, _mm512_setr_epi32(0, 8, 16, 1, 9, 17, 2, 10, 18, 3, 11, 19, 4, 12, 20, 5), z);
    const __m512 c = _mm512_permutex2var_ps(
        xy, _mm512_setr_epi32(13, 21, 6, 14, 22, 7, 15, 23, 0, 0, 0, 0, 0, 0, 0, 0), z);
    float* f = &v->x;
    _mm512_storeu_ps(f, ab);
    _mm256_storeu_ps(f + 16, _mm512_castps512_ps256(c));
}

// The lanes whose inverse mass (the low half of each record's fourth double) is not 0.
__attribute__((target("avx512f,avx512vl,avx512dq"))) inline __mmask8 moving(const simd::Rows8& r) {
    const __m256 w = _mm256_castsi256_ps(_mm512_cvtepi64_epi32(_mm512_castpd_si512(r.w)));
    return _mm256_cmp_ps_mask(w, _mm256_setzero_ps(), _CMP_NEQ_UQ);
}

// The portable loops' operations lane by lane, 8 particles at a time; a block with a pinned
// particle (or, for velocities, a contact particle or two bodies) goes through the portable
// loop, so every particle gets the same bits either way.
__attribute__((target("avx512f,avx512vl,avx512dq"))) void predict_avx512(P4* x, P4* x_prev, Vec3* v, Vec3 dv, double h,
                                                                          std::size_t begin, std::size_t end) {
    const __m256 dvx = _mm256_set1_ps(dv.x), dvy = _mm256_set1_ps(dv.y), dvz = _mm256_set1_ps(dv.z);
    const __m512d hd = _mm512_set1_pd(h);
    std::size_t i = begin;
    for (; i + 8 <= end; i += 8) {
        simd::Rows8 r;
        simd::load8_run(x + i, r);
        if (moving(r) != 0xFF) {
            predict_portable(x, x_prev, v, dv, h, i, i + 8);
            continue;
        }
        const double* src = &x[i].x;
        double* dst = &x_prev[i].x;
        for (int k = 0; k < 4; ++k) _mm512_storeu_pd(dst + 8 * k, _mm512_loadu_pd(src + 8 * k));
        Vel8 u;
        load_vel8(v + i, u);
        u.x = _mm256_add_ps(u.x, dvx), u.y = _mm256_add_ps(u.y, dvy), u.z = _mm256_add_ps(u.z, dvz);
        r.x = _mm512_add_pd(r.x, _mm512_mul_pd(_mm512_cvtps_pd(u.x), hd));
        r.y = _mm512_add_pd(r.y, _mm512_mul_pd(_mm512_cvtps_pd(u.y), hd));
        r.z = _mm512_add_pd(r.z, _mm512_mul_pd(_mm512_cvtps_pd(u.z), hd));
        simd::store8_run(x + i, r);
        store_vel8(v + i, u);
    }
    _mm256_zeroupper();  // GCC emits none for target functions (constraints/links.cpp)
    predict_portable(x, x_prev, v, dv, h, i, end);
}

__attribute__((target("avx512f,avx512vl,avx512dq"))) void velocities_avx512(const P4* x, const P4* x_prev, Vec3* v,
                                                                             std::uint8_t* done, const std::uint32_t* body,
                                                                             const double* factor, std::size_t begin,
                                                                             std::size_t end) {
    std::size_t i = begin;
    for (; i + 8 <= end; i += 8) {
        std::uint64_t flags;
        __builtin_memcpy(&flags, done + i, sizeof flags);
        simd::Rows8 p, q;
        simd::load8_run(x + i, p);
        if (flags != 0 || body[i] != body[i + 7] || moving(p) != 0xFF) {
            velocities_portable(x, x_prev, v, done, body, factor, i, i + 8);
            continue;
        }
        simd::load8_run(x_prev + i, q);
        const __m512d f = _mm512_set1_pd(factor[body[i]]);  // bodies are index ranges: one body
        Vel8 u;
        u.x = _mm512_cvtpd_ps(_mm512_mul_pd(_mm512_sub_pd(p.x, q.x), f));
        u.y = _mm512_cvtpd_ps(_mm512_mul_pd(_mm512_sub_pd(p.y, q.y), f));
        u.z = _mm512_cvtpd_ps(_mm512_mul_pd(_mm512_sub_pd(p.z, q.z), f));
        store_vel8(v + i, u);
    }
    _mm256_zeroupper();
    velocities_portable(x, x_prev, v, done, body, factor, i, end);
}

// velocities_avx512, predict_avx512 and the link frame's enter_avx512 for a block of 8 at
// once: the positions are transposed in once, not three times, and the velocities never go
// back to memory in between. The same operations lane by lane as the three passes.
__attribute__((target("avx512f,avx512vl,avx512dq"))) void advance_avx512(const AdvanceArgs& a, std::size_t begin,
                                                                          std::size_t end) {
    const __m256 dvx = _mm256_set1_ps(a.dv.x), dvy = _mm256_set1_ps(a.dv.y), dvz = _mm256_set1_ps(a.dv.z);
    const __m512d hd = _mm512_set1_pd(a.h);
    // Rows x y z w (8 floats each) to 8 records: records 0-3 from lanes 0-3, 4-7 from 4-7.
    const __m512i rec_lo = _mm512_setr_epi32(0, 8, 16, 24, 1, 9, 17, 25, 2, 10, 18, 26, 3, 11, 19, 27);
    const __m512i rec_hi = _mm512_setr_epi32(4, 12, 20, 28, 5, 13, 21, 29, 6, 14, 22, 30, 7, 15, 23, 31);
    std::uint32_t body = UINT32_MAX;
    __m512d f = _mm512_setzero_pd(), ox = f, oy = f, oz = f;
    std::size_t i = begin;
    for (; i + 8 <= end; i += 8) {
        std::uint64_t flags;
        __builtin_memcpy(&flags, a.done + i, sizeof flags);
        simd::Rows8 p, q;
        simd::load8_run(a.x + i, p);
        if (flags != 0 || a.body[i] != a.body[i + 7] || moving(p) != 0xFF) {
            advance_portable(a, i, i + 8);
            continue;
        }
        if (a.body[i] != body) {
            body = a.body[i];
            const P4& o = a.origin[body];
            f = _mm512_set1_pd(a.factor[body]), ox = _mm512_set1_pd(o.x), oy = _mm512_set1_pd(o.y), oz = _mm512_set1_pd(o.z);
        }
        simd::load8_run(a.x_prev + i, q);
        Vel8 u;
        u.x = _mm256_add_ps(_mm512_cvtpd_ps(_mm512_mul_pd(_mm512_sub_pd(p.x, q.x), f)), dvx);
        u.y = _mm256_add_ps(_mm512_cvtpd_ps(_mm512_mul_pd(_mm512_sub_pd(p.y, q.y), f)), dvy);
        u.z = _mm256_add_ps(_mm512_cvtpd_ps(_mm512_mul_pd(_mm512_sub_pd(p.z, q.z), f)), dvz);
        const double* src = &a.x[i].x;
        double* dst = &a.x_prev[i].x;
        for (int k = 0; k < 4; ++k) _mm512_storeu_pd(dst + 8 * k, _mm512_loadu_pd(src + 8 * k));
        p.x = _mm512_add_pd(p.x, _mm512_mul_pd(_mm512_cvtps_pd(u.x), hd));
        p.y = _mm512_add_pd(p.y, _mm512_mul_pd(_mm512_cvtps_pd(u.y), hd));
        p.z = _mm512_add_pd(p.z, _mm512_mul_pd(_mm512_cvtps_pd(u.z), hd));
        simd::store8_run(a.x + i, p);
        store_vel8(a.v + i, u);
        // The frame's records: float(x - origin) and the inverse mass (the low half of w).
        const __m256 bx = _mm512_cvtpd_ps(_mm512_sub_pd(p.x, ox)), by = _mm512_cvtpd_ps(_mm512_sub_pd(p.y, oy));
        const __m256 bz = _mm512_cvtpd_ps(_mm512_sub_pd(p.z, oz));
        const __m256 bw = _mm256_castsi256_ps(_mm512_cvtepi64_epi32(_mm512_castpd_si512(p.w)));
        const __m512 xy = _mm512_insertf32x8(_mm512_castps256_ps512(bx), by, 1);
        const __m512 zw = _mm512_insertf32x8(_mm512_castps256_ps512(bz), bw, 1);
        float* out = &a.base[i].x;
        _mm512_storeu_ps(out, _mm512_permutex2var_ps(xy, rec_lo, zw));
        _mm512_storeu_ps(out + 16, _mm512_permutex2var_ps(xy, rec_hi, zw));
    }
    _mm256_zeroupper();
    advance_portable(a, i, end);
}

// The fused pass with AVX2, one particle per 256-bit register: a P4 record's doubles are
// its x y z w lanes. The w lanes are zeroed for the arithmetic (the low half of their
// double is the inverse mass, a denormal as a double) and put back on the stores.
__attribute__((target("avx2"))) void advance_avx2(const AdvanceArgs& a, std::size_t begin, std::size_t end) {
    const __m128 dv = _mm_setr_ps(a.dv.x, a.dv.y, a.dv.z, 0);
    const __m256d hd = _mm256_set1_pd(a.h), zero = _mm256_setzero_pd();
    std::uint32_t body = UINT32_MAX;
    __m256d f = zero, o = zero;
    for (std::size_t i = begin; i < end; ++i) {
        if (a.done[i] || a.x[i].w == 0) {  // the contact pass's velocity, or pinned
            advance_portable(a, i, i + 1);
            continue;
        }
        if (a.body[i] != body) {
            body = a.body[i];
            const P4& po = a.origin[body];
            f = _mm256_set1_pd(a.factor[body]), o = _mm256_setr_pd(po.x, po.y, po.z, 0);
        }
        const __m256d r = _mm256_load_pd(&a.x[i].x), q = _mm256_load_pd(&a.x_prev[i].x);
        const __m256d rz = _mm256_blend_pd(r, zero, 8);
        const __m128 u = _mm_add_ps(_mm256_cvtpd_ps(_mm256_mul_pd(_mm256_sub_pd(rz, _mm256_blend_pd(q, zero, 8)), f)), dv);
        _mm256_store_pd(&a.x_prev[i].x, r);
        const __m256d xn = _mm256_add_pd(rz, _mm256_mul_pd(_mm256_cvtps_pd(u), hd));
        _mm256_store_pd(&a.x[i].x, _mm256_blend_pd(xn, r, 8));
        _mm_storel_pi(reinterpret_cast<__m64*>(&a.v[i].x), u);
        _mm_store_ss(&a.v[i].z, _mm_movehl_ps(u, u));
        // The frame's record: float(x - origin), and the inverse mass (float 6 of the record).
        const __m128 w = _mm256_extractf128_ps(_mm256_castpd_ps(r), 1);
        _mm_store_ps(&a.base[i].x, _mm_blend_ps(_mm256_cvtpd_ps(_mm256_sub_pd(xn, o)), _mm_permute_ps(w, 0xAA), 8));
    }
    // See constraints::project_links' AVX-512 path.
    _mm256_zeroupper();
}
#endif

}  // namespace

void predict(P4* x, P4* x_prev, Vec3* v, Vec3 dv, double h, std::size_t begin, std::size_t end, simd::Path path) {
#ifdef PBDEFORM_P4_SIMD
    if (simd::path_for(path) == simd::Path::avx512) return predict_avx512(x, x_prev, v, dv, h, begin, end);
#else
    (void)path;
#endif
    predict_portable(x, x_prev, v, dv, h, begin, end);
}

void advance(const AdvanceArgs& args, std::size_t begin, std::size_t end, simd::Path path) {
#ifdef PBDEFORM_P4_SIMD
    const simd::Path use = simd::path_for(path);
    if (use == simd::Path::avx512) return advance_avx512(args, begin, end);
    if (use == simd::Path::avx2) return advance_avx2(args, begin, end);
#else
    (void)path;
#endif
    advance_portable(args, begin, end);
}

void velocities(const P4* x, const P4* x_prev, Vec3* v, std::uint8_t* done, const std::uint32_t* body,
                const double* factor, std::size_t begin, std::size_t end, simd::Path path) {
#ifdef PBDEFORM_P4_SIMD
    if (simd::path_for(path) == simd::Path::avx512) return velocities_avx512(x, x_prev, v, done, body, factor, begin, end);
#else
    (void)path;
#endif
    velocities_portable(x, x_prev, v, done, body, factor, begin, end);
}

}  // namespace pbdeform::core
