/* kern_avx512.c -- the kernels of kern.h in AVX-512F, 16 floats at a time,
 * with masked loads and stores for the tails (no scalar remainder loops).
 * The Makefile compiles this file alone with -mavx512f -mavx2 -mfma where
 * the compiler knows them; otherwise (and in the double build)
 * rg_kern_avx512() is NULL.  The math is mathx.h's 8-wide math at twice the
 * width: the same polynomials and constants, rcp14 + one Newton step for
 * the reciprocal (at least as accurate as rcp + Newton). */
#include "kern.h"
#include "mathx.h"

#if defined(__AVX512F__) && !defined(RG_DOUBLE)
#include <immintrin.h>
#include <string.h>

#include "kern_i8_avx2.h"

static inline __m512 exp16(__m512 x)
{
    x = _mm512_min_ps(_mm512_max_ps(x, _mm512_set1_ps(-87.0f)), _mm512_set1_ps(88.0f));
    __m512 n = _mm512_roundscale_ps(_mm512_mul_ps(x, _mm512_set1_ps(1.44269504088896341f)),
                                    _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
    x = _mm512_fnmadd_ps(n, _mm512_set1_ps(0.693359375f), x);
    x = _mm512_fnmadd_ps(n, _mm512_set1_ps(-2.12194440e-4f), x);
    __m512 y = _mm512_set1_ps(1.9875691500e-4f);
    y = _mm512_fmadd_ps(y, x, _mm512_set1_ps(1.3981999507e-3f));
    y = _mm512_fmadd_ps(y, x, _mm512_set1_ps(8.3334519073e-3f));
    y = _mm512_fmadd_ps(y, x, _mm512_set1_ps(4.1665795894e-2f));
    y = _mm512_fmadd_ps(y, x, _mm512_set1_ps(1.6666665459e-1f));
    y = _mm512_fmadd_ps(y, x, _mm512_set1_ps(5.0000001201e-1f));
    y = _mm512_fmadd_ps(y, _mm512_mul_ps(x, x), _mm512_add_ps(x, _mm512_set1_ps(1.0f)));
    __m512i e = _mm512_slli_epi32(_mm512_add_epi32(_mm512_cvtps_epi32(n), _mm512_set1_epi32(127)), 23);
    return _mm512_mul_ps(y, _mm512_castsi512_ps(e));
}

static inline __m512 recip16(__m512 d)
{
    __m512 r = _mm512_rcp14_ps(d);
    return _mm512_mul_ps(r, _mm512_fnmadd_ps(d, r, _mm512_set1_ps(2.0f)));
}

static inline __m512 sigmoid16(__m512 x)
{
    return recip16(_mm512_add_ps(_mm512_set1_ps(1.0f), exp16(_mm512_sub_ps(_mm512_setzero_ps(), x))));
}

static inline __m512 tanh16(__m512 x)
{
    x = _mm512_min_ps(_mm512_max_ps(x, _mm512_set1_ps(-7.99881172180175781f)),
                      _mm512_set1_ps(7.99881172180175781f));
    __m512 x2 = _mm512_mul_ps(x, x);
    __m512 p = _mm512_fmadd_ps(x2, _mm512_set1_ps(-2.76076847742355e-16f),
                               _mm512_set1_ps(2.00018790482477e-13f));
    p = _mm512_fmadd_ps(p, x2, _mm512_set1_ps(-8.60467152213735e-11f));
    p = _mm512_fmadd_ps(p, x2, _mm512_set1_ps(5.12229709037114e-08f));
    p = _mm512_fmadd_ps(p, x2, _mm512_set1_ps(1.48572235717979e-05f));
    p = _mm512_fmadd_ps(p, x2, _mm512_set1_ps(6.37261928875436e-04f));
    p = _mm512_fmadd_ps(p, x2, _mm512_set1_ps(4.89352455891786e-03f));
    p = _mm512_mul_ps(p, x);
    __m512 q = _mm512_fmadd_ps(x2, _mm512_set1_ps(1.19825839466702e-06f),
                               _mm512_set1_ps(1.18534705686654e-04f));
    q = _mm512_fmadd_ps(q, x2, _mm512_set1_ps(2.26843463243900e-03f));
    q = _mm512_fmadd_ps(q, x2, _mm512_set1_ps(4.89352518554385e-03f));
    return _mm512_mul_ps(p, recip16(q));
}

/* the lanes of a tail of r < 16 values */
static inline __mmask16 tail(int r) { return (__mmask16)((1u << r) - 1); }

static void z_sigmoid_v(float *x, int n)
{
    int i = 0;
    for (; i + 16 <= n; i += 16)
        _mm512_storeu_ps(x + i, sigmoid16(_mm512_loadu_ps(x + i)));
    if (i < n) {
        __mmask16 m = tail(n - i);
        _mm512_mask_storeu_ps(x + i, m, sigmoid16(_mm512_maskz_loadu_ps(m, x + i)));
    }
}

static void z_tanh_v(float *x, int n)
{
    int i = 0;
    for (; i + 16 <= n; i += 16)
        _mm512_storeu_ps(x + i, tanh16(_mm512_loadu_ps(x + i)));
    if (i < n) {
        __mmask16 m = tail(n - i);
        _mm512_mask_storeu_ps(x + i, m, tanh16(_mm512_maskz_loadu_ps(m, x + i)));
    }
}

/* Masked-off lanes load 0: tanh(0 + 0) = 0 times v's 0 adds nothing. */
static float z_att_score(int Ha, const float *k, const float *q, const float *v)
{
    __m512 acc0 = _mm512_setzero_ps(), acc1 = _mm512_setzero_ps();
    int j = 0;
    for (; j + 32 <= Ha; j += 32) {
        __m512 a0 = tanh16(_mm512_add_ps(_mm512_loadu_ps(k + j), _mm512_loadu_ps(q + j)));
        __m512 a1 = tanh16(_mm512_add_ps(_mm512_loadu_ps(k + j + 16), _mm512_loadu_ps(q + j + 16)));
        acc0 = _mm512_fmadd_ps(_mm512_loadu_ps(v + j), a0, acc0);
        acc1 = _mm512_fmadd_ps(_mm512_loadu_ps(v + j + 16), a1, acc1);
    }
    for (; j < Ha; j += 16) {
        __mmask16 m = Ha - j >= 16 ? (__mmask16)0xffff : tail(Ha - j);
        __m512 a = tanh16(_mm512_add_ps(_mm512_maskz_loadu_ps(m, k + j), _mm512_maskz_loadu_ps(m, q + j)));
        acc0 = _mm512_fmadd_ps(_mm512_maskz_loadu_ps(m, v + j), a, acc0);
    }
    return _mm512_reduce_add_ps(_mm512_add_ps(acc0, acc1));
}

static void z_axpy(int n, float a, const float *x, float *y)
{
    __m512 va = _mm512_set1_ps(a);
    for (int e = 0; e < n; e += 16) {
        __mmask16 m = n - e >= 16 ? (__mmask16)0xffff : tail(n - e);
        _mm512_mask_storeu_ps(y + e, m, _mm512_fmadd_ps(va, _mm512_maskz_loadu_ps(m, x + e),
                                                        _mm512_maskz_loadu_ps(m, y + e)));
    }
}

static float z_dot_axpy(int n, const float *dr, const float *h, float al, float *dh)
{
    __m512 acc = _mm512_setzero_ps(), va = _mm512_set1_ps(al);
    for (int e = 0; e < n; e += 16) {
        __mmask16 m = n - e >= 16 ? (__mmask16)0xffff : tail(n - e);
        __m512 d = _mm512_maskz_loadu_ps(m, dr + e);
        acc = _mm512_fmadd_ps(d, _mm512_maskz_loadu_ps(m, h + e), acc);
        _mm512_mask_storeu_ps(dh + e, m, _mm512_fmadd_ps(va, d, _mm512_maskz_loadu_ps(m, dh + e)));
    }
    return _mm512_reduce_add_ps(acc);
}

static void z_score_backward(int Ha, const float *k, const float *q, const float *v, float ds,
                             float *dv, float *dk, float *dq)
{
    const __m512 vds = _mm512_set1_ps(ds), one = _mm512_set1_ps(1.0f);
    for (int j = 0; j < Ha; j += 16) {
        __mmask16 m = Ha - j >= 16 ? (__mmask16)0xffff : tail(Ha - j);
        __m512 a = tanh16(_mm512_add_ps(_mm512_maskz_loadu_ps(m, k + j), _mm512_maskz_loadu_ps(m, q + j)));
        __m512 g = _mm512_mul_ps(_mm512_mul_ps(vds, _mm512_maskz_loadu_ps(m, v + j)),
                                 _mm512_fnmadd_ps(a, a, one));
        _mm512_mask_storeu_ps(dv + j, m, _mm512_fmadd_ps(vds, a, _mm512_maskz_loadu_ps(m, dv + j)));
        _mm512_mask_storeu_ps(dk + j, m, _mm512_add_ps(_mm512_maskz_loadu_ps(m, dk + j), g));
        _mm512_mask_storeu_ps(dq + j, m, _mm512_add_ps(_mm512_maskz_loadu_ps(m, dq + j), g));
    }
}

/* rg_lstm_cell_backward_c 16 rows of j at a time: the same products in
 * the same order, each a separate multiply (no FMA), so the same bits. */
static void z_lstm_cell_backward(int H, const float *gates, const float *c_prev, const float *dh,
                                 float *dc, float *dz)
{
    const __m512 one = _mm512_set1_ps(1.0f);
    for (int j = 0; j < H; j += 16) {
        __mmask16 m = H - j >= 16 ? (__mmask16)0xffff : tail(H - j);
        __m512 i = _mm512_maskz_loadu_ps(m, gates + j);
        __m512 f = _mm512_maskz_loadu_ps(m, gates + H + j);
        __m512 gg = _mm512_maskz_loadu_ps(m, gates + 2 * H + j);
        __m512 o = _mm512_maskz_loadu_ps(m, gates + 3 * H + j);
        __m512 tc = _mm512_maskz_loadu_ps(m, dz + 3 * H + j);
        __m512 d = _mm512_maskz_loadu_ps(m, dh + j);
        /* dct = dc + ((dh * o) * (1 - tc * tc)) */
        __m512 dct = _mm512_add_ps(_mm512_maskz_loadu_ps(m, dc + j),
                                   _mm512_mul_ps(_mm512_mul_ps(d, o),
                                                 _mm512_sub_ps(one, _mm512_mul_ps(tc, tc))));
        __m512 zi = _mm512_mul_ps(_mm512_mul_ps(_mm512_mul_ps(dct, gg), i), _mm512_sub_ps(one, i));
        __m512 zf = _mm512_setzero_ps();
        if (c_prev)
            zf = _mm512_mul_ps(
                _mm512_mul_ps(_mm512_mul_ps(dct, _mm512_maskz_loadu_ps(m, c_prev + j)), f),
                _mm512_sub_ps(one, f));
        __m512 zg = _mm512_mul_ps(_mm512_mul_ps(dct, i), _mm512_sub_ps(one, _mm512_mul_ps(gg, gg)));
        __m512 zo = _mm512_mul_ps(_mm512_mul_ps(_mm512_mul_ps(d, tc), o), _mm512_sub_ps(one, o));
        _mm512_mask_storeu_ps(dz + j, m, zi);
        _mm512_mask_storeu_ps(dz + H + j, m, zf);
        _mm512_mask_storeu_ps(dz + 2 * H + j, m, zg);
        _mm512_mask_storeu_ps(dz + 3 * H + j, m, zo);
        _mm512_mask_storeu_ps(dc + j, m, _mm512_mul_ps(dct, f));
    }
}

/* ---- the bf16 GEMV (kern.h) ------------------------------------------ */

/* 16 bf16 weights widened to f32: a bf16 is the upper half of its f32. */
static inline __m512 z_bf16x16(const rg_bf16 *w)
{
    __m256i h = _mm256_loadu_si256((const __m256i *)w);
    return _mm512_castsi512_ps(_mm512_slli_epi32(_mm512_cvtepu16_epi32(h), 16));
}

/* AVX-512F alone: the widening loop of bench --figures gemv, four rows at
 * a time; the k tail of each row one value at a time. */
static void z_gemv_bf16(int N, int K, const rg_bf16 *W, const float *x, float *y)
{
    float xr[RG_BF16_CHUNK];
    for (int k0 = 0; k0 < K; k0 += RG_BF16_CHUNK) {
        int kn = K - k0 < RG_BF16_CHUNK ? K - k0 : RG_BF16_CHUNK, kv = kn & ~15;
        rg_bf16_round_chunk(x + k0, kn, xr);
        int n = 0;
        for (; n + 4 <= N; n += 4) {
            const rg_bf16 *w0 = W + (size_t)n * K + k0, *w1 = w0 + K, *w2 = w1 + K, *w3 = w2 + K;
            __m512 s0 = _mm512_setzero_ps(), s1 = s0, s2 = s0, s3 = s0;
            for (int k = 0; k < kv; k += 16) {
                __m512 xv = _mm512_loadu_ps(xr + k);
                s0 = _mm512_fmadd_ps(z_bf16x16(w0 + k), xv, s0);
                s1 = _mm512_fmadd_ps(z_bf16x16(w1 + k), xv, s1);
                s2 = _mm512_fmadd_ps(z_bf16x16(w2 + k), xv, s2);
                s3 = _mm512_fmadd_ps(z_bf16x16(w3 + k), xv, s3);
            }
            float r0 = _mm512_reduce_add_ps(s0), r1 = _mm512_reduce_add_ps(s1);
            float r2 = _mm512_reduce_add_ps(s2), r3 = _mm512_reduce_add_ps(s3);
            y[n] += rg_bf16_dot_tail(r0, w0, xr, kv, kn);
            y[n + 1] += rg_bf16_dot_tail(r1, w1, xr, kv, kn);
            y[n + 2] += rg_bf16_dot_tail(r2, w2, xr, kv, kn);
            y[n + 3] += rg_bf16_dot_tail(r3, w3, xr, kv, kn);
        }
        for (; n < N; n++) {
            const rg_bf16 *w0 = W + (size_t)n * K + k0;
            __m512 s0 = _mm512_setzero_ps();
            for (int k = 0; k < kv; k += 16)
                s0 = _mm512_fmadd_ps(z_bf16x16(w0 + k), _mm512_loadu_ps(xr + k), s0);
            float r0 = _mm512_reduce_add_ps(s0);
            y[n] += rg_bf16_dot_tail(r0, w0, xr, kv, kn);
        }
    }
}

/* AVX512_BF16: vdpbf16ps takes 32 bf16 pairs of W and x per instruction
 * (no widening), so x is converted to bf16 once per chunk, zero-padded to
 * a multiple of 32 so that a row's masked tail needs only W's mask.  Four
 * rows at a time, two accumulators each (eight chains for the two FMA
 * pipes).  Only this function is compiled for the extension; it runs only
 * where cpuid says so (rg_kern_avx512). */
#define Z_BF16_TARGET __attribute__((target("avx512f,avx512bw,avx512bf16")))

static inline Z_BF16_TARGET __m512bh z_ldw(__mmask32 m, const rg_bf16 *w)
{
    return (__m512bh)_mm512_maskz_loadu_epi16(m, w);
}

static Z_BF16_TARGET void zb_gemv_bf16(int N, int K, const rg_bf16 *W, const float *x, float *y)
{
    rg_bf16 xb[RG_BF16_CHUNK + 32] __attribute__((aligned(64)));
    for (int k0 = 0; k0 < K; k0 += RG_BF16_CHUNK) {
        int kn = K - k0 < RG_BF16_CHUNK ? K - k0 : RG_BF16_CHUNK, kp = (kn + 31) & ~31;
        for (int k = 0; k < kp; k += 32) {
            __mmask16 lo = k + 16 <= kn ? (__mmask16)0xffff : k < kn ? tail(kn - k) : 0;
            __mmask16 hi = k + 32 <= kn ? (__mmask16)0xffff : k + 16 < kn ? tail(kn - k - 16) : 0;
            __m512 a = _mm512_maskz_loadu_ps(lo, x + k0 + k);
            __m512 b = _mm512_maskz_loadu_ps(hi, x + k0 + k + 16);
            _mm512_store_si512((__m512i *)(xb + k), (__m512i)_mm512_cvtne2ps_pbh(b, a));
        }
        /* full 64-value blocks, then at most one 32-value block, masked */
        int k64 = kn & ~63;
        __mmask32 mt = kn - k64 >= 32 ? (__mmask32)0xffffffffu : (__mmask32)((1ull << (kn - k64)) - 1);
        int k32 = k64 + 32;
        __mmask32 mt2 = kn > k32 ? (__mmask32)((1ull << (kn - k32)) - 1) : 0;
        if (kn - k32 >= 32)
            mt2 = (__mmask32)0xffffffffu;
        int n = 0;
        for (; n + 4 <= N; n += 4) {
            const rg_bf16 *w0 = W + (size_t)n * K + k0, *w1 = w0 + K, *w2 = w1 + K, *w3 = w2 + K;
            __m512 a0 = _mm512_setzero_ps(), a1 = a0, a2 = a0, a3 = a0;
            __m512 b0 = a0, b1 = a0, b2 = a0, b3 = a0;
            for (int k = 0; k < k64; k += 64) {
                __m512bh x0 = (__m512bh)_mm512_load_si512((const __m512i *)(xb + k));
                __m512bh x1 = (__m512bh)_mm512_load_si512((const __m512i *)(xb + k + 32));
                a0 = _mm512_dpbf16_ps(a0, z_ldw(~0u, w0 + k), x0);
                a1 = _mm512_dpbf16_ps(a1, z_ldw(~0u, w1 + k), x0);
                a2 = _mm512_dpbf16_ps(a2, z_ldw(~0u, w2 + k), x0);
                a3 = _mm512_dpbf16_ps(a3, z_ldw(~0u, w3 + k), x0);
                b0 = _mm512_dpbf16_ps(b0, z_ldw(~0u, w0 + k + 32), x1);
                b1 = _mm512_dpbf16_ps(b1, z_ldw(~0u, w1 + k + 32), x1);
                b2 = _mm512_dpbf16_ps(b2, z_ldw(~0u, w2 + k + 32), x1);
                b3 = _mm512_dpbf16_ps(b3, z_ldw(~0u, w3 + k + 32), x1);
            }
            if (k64 < kn) {
                __m512bh x0 = (__m512bh)_mm512_load_si512((const __m512i *)(xb + k64));
                a0 = _mm512_dpbf16_ps(a0, z_ldw(mt, w0 + k64), x0);
                a1 = _mm512_dpbf16_ps(a1, z_ldw(mt, w1 + k64), x0);
                a2 = _mm512_dpbf16_ps(a2, z_ldw(mt, w2 + k64), x0);
                a3 = _mm512_dpbf16_ps(a3, z_ldw(mt, w3 + k64), x0);
            }
            if (mt2) {
                __m512bh x1 = (__m512bh)_mm512_load_si512((const __m512i *)(xb + k32));
                b0 = _mm512_dpbf16_ps(b0, z_ldw(mt2, w0 + k32), x1);
                b1 = _mm512_dpbf16_ps(b1, z_ldw(mt2, w1 + k32), x1);
                b2 = _mm512_dpbf16_ps(b2, z_ldw(mt2, w2 + k32), x1);
                b3 = _mm512_dpbf16_ps(b3, z_ldw(mt2, w3 + k32), x1);
            }
            y[n] += _mm512_reduce_add_ps(_mm512_add_ps(a0, b0));
            y[n + 1] += _mm512_reduce_add_ps(_mm512_add_ps(a1, b1));
            y[n + 2] += _mm512_reduce_add_ps(_mm512_add_ps(a2, b2));
            y[n + 3] += _mm512_reduce_add_ps(_mm512_add_ps(a3, b3));
        }
        for (; n < N; n++) {
            const rg_bf16 *w0 = W + (size_t)n * K + k0;
            __m512 a0 = _mm512_setzero_ps();
            for (int k = 0; k < kp; k += 32) {
                __mmask32 m = kn - k >= 32 ? (__mmask32)0xffffffffu : (__mmask32)((1ull << (kn - k)) - 1);
                a0 = _mm512_dpbf16_ps(a0, z_ldw(m, w0 + k),
                                      (__m512bh)_mm512_load_si512((const __m512i *)(xb + k)));
            }
            y[n] += _mm512_reduce_add_ps(a0);
        }
    }
}

/* ---- the packed small-M product (kern.h) ----------------------------- */

/* The columns of panel p (16 outputs from c = 16 p) inside [n0, n1). */
static inline __mmask16 zp_mask(int c, int n0, int n1)
{
    int lo = n0 > c ? n0 - c : 0, hi = n1 - c < 16 ? n1 - c : 16;
    if (hi <= lo)
        return 0;
    return (__mmask16)(((1u << hi) - 1) & ~((1u << lo) - 1));
}

/* y (masked) = (beta ? y : 0) + acc */
static inline void zp_store(float *y, __mmask16 m, __m512 acc, int beta)
{
    if (beta)
        acc = _mm512_add_ps(_mm512_maskz_loadu_ps(m, y), acc);
    _mm512_mask_storeu_ps(y, m, acc);
}

/* f32: MR rows x NP panels of accumulators (8 x 2: 16 of the 32 zmm), one
 * broadcast of x and NP loads of W per k.  Instantiated per (MR, NP) with
 * constants, so that the accumulators stay in registers. */
#define ZP_MR 8
static inline __attribute__((always_inline)) void
zp_block(const int MR, const int NP, int K, const float *X, int ldx, const float *P, int c,
         const __mmask16 *mk, int beta, float *Y, int ldy)
{
    __m512 acc[ZP_MR][2];
#pragma GCC unroll 8
    for (int r = 0; r < MR; r++)
#pragma GCC unroll 2
        for (int j = 0; j < NP; j++)
            acc[r][j] = _mm512_setzero_ps();
    const float *p1 = P + (size_t)K * 16;
    for (int k = 0; k < K; k++) {
        __m512 w0 = _mm512_loadu_ps(P + (size_t)k * 16);
        __m512 w1 = NP > 1 ? _mm512_loadu_ps(p1 + (size_t)k * 16) : w0;
#pragma GCC unroll 8
        for (int r = 0; r < MR; r++) {
            __m512 xv = _mm512_set1_ps(X[(size_t)r * ldx + k]);
            acc[r][0] = _mm512_fmadd_ps(w0, xv, acc[r][0]);
            if (NP > 1)
                acc[r][1] = _mm512_fmadd_ps(w1, xv, acc[r][1]);
        }
    }
#pragma GCC unroll 8
    for (int r = 0; r < MR; r++)
#pragma GCC unroll 2
        for (int j = 0; j < NP; j++)
            zp_store(Y + (size_t)r * ldy + c + 16 * j, mk[j], acc[r][j], beta);
}

typedef void (*zp_fn)(int K, const float *X, int ldx, const float *P, int c,
                      const __mmask16 *mk, int beta, float *Y, int ldy);
#define ZP_INST(mr, np)                                                                         \
    static void zp_##mr##_##np(int K, const float *X, int ldx, const float *P, int c,           \
                               const __mmask16 *mk, int beta, float *Y, int ldy)                \
    {                                                                                           \
        zp_block(mr, np, K, X, ldx, P, c, mk, beta, Y, ldy);                                    \
    }
#define ZP_INST_NP(mr) ZP_INST(mr, 1) ZP_INST(mr, 2)
ZP_INST_NP(1) ZP_INST_NP(2) ZP_INST_NP(3) ZP_INST_NP(4)
ZP_INST_NP(5) ZP_INST_NP(6) ZP_INST_NP(7) ZP_INST_NP(8)
static const zp_fn zp_fns[ZP_MR][2] = {
    {zp_1_1, zp_1_2}, {zp_2_1, zp_2_2}, {zp_3_1, zp_3_2}, {zp_4_1, zp_4_2},
    {zp_5_1, zp_5_2}, {zp_6_1, zp_6_2}, {zp_7_1, zp_7_2}, {zp_8_1, zp_8_2}};

/* Panel pairs outside, row blocks inside: a pair's K x 32 weights (38 KB
 * at K = 300) stay in L1 while every block of rows passes over them. */
static void z_xwt_packed(int M, int n0, int n1, int K, const float *X, int ldx, const float *P,
                         int beta, float *Y, int ldy)
{
    if (n1 <= n0 || M < 1)
        return;
    for (int p = n0 / 16, plast = (n1 - 1) / 16; p <= plast; p += 2) {
        int np = plast - p + 1 >= 2 ? 2 : 1, c = 16 * p;
        __mmask16 mk[2] = {zp_mask(c, n0, n1), zp_mask(c + 16, n0, n1)};
        const float *pp = P + (size_t)p * K * 16;
        for (int m = 0; m < M; m += ZP_MR) {
            int mr = M - m < ZP_MR ? M - m : ZP_MR;
            zp_fns[mr - 1][np - 1](K, X + (size_t)m * ldx, ldx, pp, c, mk, beta,
                                   Y + (size_t)m * ldy, ldy);
        }
    }
}

/* bf16: x's rows are rounded to bf16 pairs (one 32-bit value per pair of
 * k) for a group of up to ZB_MG rows and RG_PACK_KC values of k at a time,
 * then every panel pair passes over the group's row blocks.  Both the
 * vdpbf16ps and the widening form share this frame; only the block
 * differs. */
#define ZB_MG 32
#define ZB_MR 8

static void zb_round_rows(int mg, int k0, int kn, const float *X, int ldx, uint32_t *xb)
{
    const int kp = (kn + 1) / 2;
    for (int r = 0; r < mg; r++) {
        const float *x = X + (size_t)r * ldx + k0;
        uint32_t *o = xb + (size_t)r * (RG_PACK_KC / 2);
        for (int kk = 0; kk < kp; kk++) {
            uint32_t lo = rg_bf16_from_f32(x[2 * kk]);
            uint32_t hi = 2 * kk + 1 < kn ? rg_bf16_from_f32(x[2 * kk + 1]) : 0;
            o[kk] = lo | hi << 16;
        }
    }
}

/* Widening: a vector of 16 pairs gives the even k's weights by a shift and
 * the odd k's by a mask, then two FMAs, k in order. */
static inline __attribute__((always_inline)) void
zw_block(const int MR, const int NP, int kp, const uint32_t *xb, const rg_bf16 *P, size_t pstride,
         __m512 acc[ZB_MR][2])
{
    const __m512i hi = _mm512_set1_epi32((int)0xffff0000u);
    for (int kk = 0; kk < kp; kk++) {
        __m512i v0 = _mm512_loadu_si512((const void *)(P + (size_t)kk * 32));
        __m512i v1 = NP > 1 ? _mm512_loadu_si512((const void *)(P + pstride + (size_t)kk * 32)) : v0;
        __m512 e0 = _mm512_castsi512_ps(_mm512_slli_epi32(v0, 16));
        __m512 o0 = _mm512_castsi512_ps(_mm512_and_si512(v0, hi));
        __m512 e1 = _mm512_castsi512_ps(_mm512_slli_epi32(v1, 16));
        __m512 o1 = _mm512_castsi512_ps(_mm512_and_si512(v1, hi));
#pragma GCC unroll 8
        for (int r = 0; r < MR; r++) {
            uint32_t pr = xb[(size_t)r * (RG_PACK_KC / 2) + kk];
            __m512 xe = _mm512_castsi512_ps(_mm512_set1_epi32((int)(pr << 16)));
            __m512 xo = _mm512_castsi512_ps(_mm512_set1_epi32((int)(pr & 0xffff0000u)));
            acc[r][0] = _mm512_fmadd_ps(o0, xo, _mm512_fmadd_ps(e0, xe, acc[r][0]));
            if (NP > 1)
                acc[r][1] = _mm512_fmadd_ps(o1, xo, _mm512_fmadd_ps(e1, xe, acc[r][1]));
        }
    }
}

#define ZB_FRAME(name, block, attr)                                                              \
    typedef void (*name##_fn)(int kp, const uint32_t *xb, const rg_bf16 *P, size_t pstride,      \
                              int c, const __mmask16 *mk, int beta, float *Y, int ldy);          \
    static inline attr __attribute__((always_inline)) void                                       \
    name##_run(const int MR, const int NP, int kp, const uint32_t *xb, const rg_bf16 *P,         \
               size_t pstride, int c, const __mmask16 *mk, int beta, float *Y, int ldy)          \
    {                                                                                            \
        __m512 acc[ZB_MR][2];                                                                    \
        _Pragma("GCC unroll 8") for (int r = 0; r < MR; r++)                                     \
            acc[r][0] = acc[r][1] = _mm512_setzero_ps();                                         \
        block(MR, NP, kp, xb, P, pstride, acc);                                                  \
        _Pragma("GCC unroll 8") for (int r = 0; r < MR; r++)                                     \
            _Pragma("GCC unroll 2") for (int j = 0; j < NP; j++)                                 \
                zp_store(Y + (size_t)r * ldy + c + 16 * j, mk[j], acc[r][j], beta);              \
    }                                                                                            \
    ZB_INSTS(name, attr)                                                                         \
    static attr void name(int M, int n0, int n1, int K, const float *X, int ldx,                 \
                          const rg_bf16 *P, int beta, float *Y, int ldy)                         \
    {                                                                                            \
        uint32_t xb[ZB_MG * (RG_PACK_KC / 2)];                                                   \
        const size_t K2 = (size_t)(K + 1) / 2, pstride = K2 * 32;                                \
        if (n1 <= n0)                                                                            \
            return;                                                                              \
        for (int g = 0; g < M; g += ZB_MG) {                                                     \
            int mg = M - g < ZB_MG ? M - g : ZB_MG;                                              \
            for (int k0 = 0; k0 < K; k0 += RG_PACK_KC) {                                         \
                int kn = K - k0 < RG_PACK_KC ? K - k0 : RG_PACK_KC, kp = (kn + 1) / 2;           \
                zb_round_rows(mg, k0, kn, X + (size_t)g * ldx, ldx, xb);                         \
                for (int p = n0 / 16, plast = (n1 - 1) / 16; p <= plast; p += 2) {               \
                    int np = plast - p + 1 >= 2 ? 2 : 1, c = 16 * p;                             \
                    __mmask16 mk[2] = {zp_mask(c, n0, n1), zp_mask(c + 16, n0, n1)};             \
                    const rg_bf16 *pp = P + (size_t)p * pstride + (size_t)k0 / 2 * 32;           \
                    for (int m = 0; m < mg; m += ZB_MR) {                                        \
                        int mr = mg - m < ZB_MR ? mg - m : ZB_MR;                                \
                        name##_fns[mr - 1][np - 1](kp, xb + (size_t)m * (RG_PACK_KC / 2), pp,    \
                                                   pstride, c, mk, beta || k0,                   \
                                                   Y + (size_t)(g + m) * ldy, ldy);              \
                    }                                                                            \
                }                                                                                \
            }                                                                                    \
        }                                                                                        \
    }

#define ZB_INST(name, attr, mr, np)                                                              \
    static attr void name##_##mr##_##np(int kp, const uint32_t *xb, const rg_bf16 *P,           \
                                        size_t pstride, int c, const __mmask16 *mk, int beta,    \
                                        float *Y, int ldy)                                       \
    {                                                                                            \
        name##_run(mr, np, kp, xb, P, pstride, c, mk, beta, Y, ldy);                             \
    }
#define ZB_INST_NP(name, attr, mr) ZB_INST(name, attr, mr, 1) ZB_INST(name, attr, mr, 2)
#define ZB_INSTS(name, attr)                                                                     \
    ZB_INST_NP(name, attr, 1) ZB_INST_NP(name, attr, 2) ZB_INST_NP(name, attr, 3)                \
    ZB_INST_NP(name, attr, 4) ZB_INST_NP(name, attr, 5) ZB_INST_NP(name, attr, 6)                \
    ZB_INST_NP(name, attr, 7) ZB_INST_NP(name, attr, 8)                                          \
    static const name##_fn name##_fns[ZB_MR][2] = {                                              \
        {name##_1_1, name##_1_2}, {name##_2_1, name##_2_2}, {name##_3_1, name##_3_2},            \
        {name##_4_1, name##_4_2}, {name##_5_1, name##_5_2}, {name##_6_1, name##_6_2},            \
        {name##_7_1, name##_7_2}, {name##_8_1, name##_8_2}};

#define Z_NOATTR
ZB_FRAME(zw_xwt_packed16, zw_block, Z_NOATTR)

/* vdpbf16ps: one instruction per 16 outputs and pair of k, x's pair
 * broadcast as one 32-bit value. */
static inline Z_BF16_TARGET __attribute__((always_inline)) void
zd_block(const int MR, const int NP, int kp, const uint32_t *xb, const rg_bf16 *P, size_t pstride,
         __m512 acc[ZB_MR][2])
{
    for (int kk = 0; kk < kp; kk++) {
        __m512bh v0 = (__m512bh)_mm512_loadu_si512((const void *)(P + (size_t)kk * 32));
        __m512bh v1 = NP > 1 ? (__m512bh)_mm512_loadu_si512((const void *)(P + pstride +
                                                                          (size_t)kk * 32))
                             : v0;
#pragma GCC unroll 8
        for (int r = 0; r < MR; r++) {
            __m512bh xv = (__m512bh)_mm512_set1_epi32((int)xb[(size_t)r * (RG_PACK_KC / 2) + kk]);
            acc[r][0] = _mm512_dpbf16_ps(acc[r][0], v0, xv);
            if (NP > 1)
                acc[r][1] = _mm512_dpbf16_ps(acc[r][1], v1, xv);
        }
    }
}

ZB_FRAME(zd_xwt_packed16, zd_block, Z_BF16_TARGET)

/* ---- the weight gradients' product C (+)= A^T B (kern.h, atb) -------- */

/* ZG_NR rows of C (columns of A, one broadcast each per m) x NP vectors of
 * 16 columns (B's row slice, masked loads at the end of a row): 16
 * accumulators at 8 x 2, the same register block as zp_block with the
 * roles of the operands' strides swapped, so no operand is copied. */
#define ZG_NR 8
/* Rows of B and A are ldb and lda apart, too far for the hardware's
 * prefetch to keep the loads in L1: fetched ZG_PF rows ahead (at M = 640,
 * N = 1200, K = 300: 150 GFLOP/s without, 199 with, SGEMM 109). */
#define ZG_PF 4
static inline __attribute__((always_inline)) void
zg_block(const int NR, const int NP, int M, const float *A, int lda, const float *B, int ldb,
         const __mmask16 *mk, int beta, float *C, int ldc)
{
    __m512 acc[ZG_NR][2];
#pragma GCC unroll 8
    for (int r = 0; r < NR; r++)
#pragma GCC unroll 2
        for (int j = 0; j < NP; j++)
            acc[r][j] = _mm512_setzero_ps();
    for (int m = 0; m < M; m++) {
        const float *b = B + (size_t)m * ldb, *a = A + (size_t)m * lda;
        if (m + ZG_PF < M) {
            _mm_prefetch((const char *)(b + ZG_PF * (size_t)ldb), _MM_HINT_T0);
            _mm_prefetch((const char *)(b + ZG_PF * (size_t)ldb + 16), _MM_HINT_T0);
            _mm_prefetch((const char *)(a + ZG_PF * (size_t)lda), _MM_HINT_T0);
        }
        __m512 b0 = _mm512_maskz_loadu_ps(mk[0], b);
        __m512 b1 = NP > 1 ? _mm512_maskz_loadu_ps(mk[1], b + 16) : b0;
#pragma GCC unroll 8
        for (int r = 0; r < NR; r++) {
            __m512 av = _mm512_set1_ps(a[r]);
            acc[r][0] = _mm512_fmadd_ps(b0, av, acc[r][0]);
            if (NP > 1)
                acc[r][1] = _mm512_fmadd_ps(b1, av, acc[r][1]);
        }
    }
#pragma GCC unroll 8
    for (int r = 0; r < NR; r++)
#pragma GCC unroll 2
        for (int j = 0; j < NP; j++)
            zp_store(C + (size_t)r * ldc + 16 * j, mk[j], acc[r][j], beta);
}

typedef void (*zg_fn)(int M, const float *A, int lda, const float *B, int ldb,
                      const __mmask16 *mk, int beta, float *C, int ldc);
#define ZG_INST(nr, np)                                                                         \
    static void zg_##nr##_##np(int M, const float *A, int lda, const float *B, int ldb,         \
                               const __mmask16 *mk, int beta, float *C, int ldc)                \
    {                                                                                           \
        zg_block(nr, np, M, A, lda, B, ldb, mk, beta, C, ldc);                                  \
    }
#define ZG_INST_NP(nr) ZG_INST(nr, 1) ZG_INST(nr, 2)
ZG_INST_NP(1) ZG_INST_NP(2) ZG_INST_NP(3) ZG_INST_NP(4)
ZG_INST_NP(5) ZG_INST_NP(6) ZG_INST_NP(7) ZG_INST_NP(8)
static const zg_fn zg_fns[ZG_NR][2] = {
    {zg_1_1, zg_1_2}, {zg_2_1, zg_2_2}, {zg_3_1, zg_3_2}, {zg_4_1, zg_4_2},
    {zg_5_1, zg_5_2}, {zg_6_1, zg_6_2}, {zg_7_1, zg_7_2}, {zg_8_1, zg_8_2}};

/* B's columns are taken in chunks of zg_kc(M) (a multiple of 32), so that
 * a chunk's M rows (up to ZG_SLAB bytes) stay in L2 while every block of
 * C's rows passes over them; at M = 1248 (T B at one thread) all of B is
 * 1.5 MB at K = 300, more than this machine's 1 MB of L2. */
#define ZG_SLAB (512 * 1024)
static int zg_kc(int M)
{
    size_t kc = ZG_SLAB / ((size_t)(M > 0 ? M : 1) * sizeof(float)) / 32 * 32;
    return kc < 32 ? 32 : kc > 4096 ? 4096 : (int)kc;
}

/* Chunks of B's columns outside (zg_kc: a chunk's rows stay in L2),
 * row blocks of C inside them, column pairs innermost: a block's M x 8
 * values of A (M lines of 64 bytes, 40 KB at M = 640) stay near while the
 * column pairs stream the chunk's rows. */
static void z_atb(int M, int N, int K, const float *A, int lda, const float *B, int ldb,
                  int beta, float *C, int ldc)
{
    const int kc = zg_kc(M);
    for (int k0 = 0; k0 < K; k0 += kc) {
        int k1 = K - k0 < kc ? K : k0 + kc;
        for (int n = 0; n < N; n += ZG_NR) {
            int nr = N - n < ZG_NR ? N - n : ZG_NR;
            for (int k = k0; k < k1; k += 32) {
                int np = k1 - k > 16 ? 2 : 1;
                __mmask16 mk[2] = {zp_mask(k, k, k1), zp_mask(k + 16, k, k1)};
                zg_fns[nr - 1][np - 1](M, A + n, lda, B + k, ldb, mk, beta,
                                       C + (size_t)n * ldc + k, ldc);
            }
        }
    }
}

/* ---- the unpacked product Y (+)= X W (kern.h, xw) -------------------- */

/* zp_block's register block (MR rows x NP vectors of 16 outputs) reading
 * W's rows where they lie, ldw apart, with masked loads at the column
 * ends instead of a packed copy's zeros.  Each output's chain of fused
 * products over k is zp_block's, so an output has the packed kernel's bits
 * over rg_pack_t of the same W.  Rows ldw apart defeat the hardware's
 * prefetch as in zg_block: the first and last line of the row's slice
 * (up to 3 lines, unaligned) fetched ZG_PF rows ahead. */
static inline __attribute__((always_inline)) void
zx_block(const int MR, const int NP, int K, const float *X, int ldx, const float *W, int ldw,
         const __mmask16 *mk, int beta, float *Y, int ldy)
{
    __m512 acc[ZP_MR][2];
#pragma GCC unroll 8
    for (int r = 0; r < MR; r++)
#pragma GCC unroll 2
        for (int j = 0; j < NP; j++)
            acc[r][j] = _mm512_setzero_ps();
    for (int k = 0; k < K; k++) {
        const float *w = W + (size_t)k * ldw;
        if (k + ZG_PF < K) {
            _mm_prefetch((const char *)(w + ZG_PF * (size_t)ldw), _MM_HINT_T0);
            _mm_prefetch((const char *)(w + ZG_PF * (size_t)ldw + 16 * NP - 1), _MM_HINT_T0);
        }
        __m512 w0 = _mm512_maskz_loadu_ps(mk[0], w);
        __m512 w1 = NP > 1 ? _mm512_maskz_loadu_ps(mk[1], w + 16) : w0;
#pragma GCC unroll 8
        for (int r = 0; r < MR; r++) {
            __m512 xv = _mm512_set1_ps(X[(size_t)r * ldx + k]);
            acc[r][0] = _mm512_fmadd_ps(w0, xv, acc[r][0]);
            if (NP > 1)
                acc[r][1] = _mm512_fmadd_ps(w1, xv, acc[r][1]);
        }
    }
#pragma GCC unroll 8
    for (int r = 0; r < MR; r++)
#pragma GCC unroll 2
        for (int j = 0; j < NP; j++)
            zp_store(Y + (size_t)r * ldy + 16 * j, mk[j], acc[r][j], beta);
}

typedef void (*zx_fn)(int K, const float *X, int ldx, const float *W, int ldw,
                      const __mmask16 *mk, int beta, float *Y, int ldy);
#define ZX_INST(mr, np)                                                                         \
    static void zx_##mr##_##np(int K, const float *X, int ldx, const float *W, int ldw,         \
                               const __mmask16 *mk, int beta, float *Y, int ldy)                \
    {                                                                                           \
        zx_block(mr, np, K, X, ldx, W, ldw, mk, beta, Y, ldy);                                  \
    }
#define ZX_INST_NP(mr) ZX_INST(mr, 1) ZX_INST(mr, 2)
ZX_INST_NP(1) ZX_INST_NP(2) ZX_INST_NP(3) ZX_INST_NP(4)
ZX_INST_NP(5) ZX_INST_NP(6) ZX_INST_NP(7) ZX_INST_NP(8)
static const zx_fn zx_fns[ZP_MR][2] = {
    {zx_1_1, zx_1_2}, {zx_2_1, zx_2_2}, {zx_3_1, zx_3_2}, {zx_4_1, zx_4_2},
    {zx_5_1, zx_5_2}, {zx_6_1, zx_6_2}, {zx_7_1, zx_7_2}, {zx_8_1, zx_8_2}};

/* z_xwt_packed's order: column pairs outside (a pair's K x 32 weights, 38
 * KB at K = 300, stay in L1 across the row blocks), row blocks inside. */
static void z_xw(int M, int n0, int n1, int K, const float *X, int ldx, const float *W, int ldw,
                 int beta, float *Y, int ldy)
{
    for (int c = n0; c < n1; c += 32) {
        int np = n1 - c > 16 ? 2 : 1;
        __mmask16 mk[2] = {zp_mask(c, c, n1), zp_mask(c + 16, c, n1)};
        for (int m = 0; m < M; m += ZP_MR) {
            int mr = M - m < ZP_MR ? M - m : ZP_MR;
            zx_fns[mr - 1][np - 1](K, X + (size_t)m * ldx, ldx, W + c, ldw, mk, beta,
                                   Y + (size_t)m * ldy + c, ldy);
        }
    }
}

/* ---- the int8 GEMV (kern.h) ------------------------------------------ */

/* Without AVX512_VNNI: the AVX2 form (kern_i8_avx2.h), which needs no
 * AVX512BW for its 16-bit lanes. */
static void z_gemv_i8(int N, int K, const rg_q8 *W, int ldw, const float *s, const float *x,
                      float *y)
{
    ai8_gemv(N, K, W, ldw, s, x, y);
}

/* AVX512_VNNI: vpdpbusd multiplies 64 unsigned bytes (the weights, offset
 * binary) by 64 signed ones (x quantized, zero-padded to a multiple of 64)
 * and adds each group of four products into an int32 lane, exactly (a
 * lane's chunk sum stays under 1024 * 255 * 127 < 2^25).  16 rows at a
 * time, one chain each, x loaded once for all; the k tail a masked load
 * (bytes past the row read as 0).  The 16 chains are then reduced into one
 * vector of the 16 rows' sums by a transposing tree (45 instructions, where
 * a reduce_add per row took about 150), and the offset's share 128 sum_k
 * q_x[k] comes off, and rg_i8_apply's f32 operations run 16 rows wide: the
 * same IEEE operations in the same order, so the same bits.  (With a
 * reduce_add per row this kernel timed 6.2 us on 1200 x 300 against the
 * bf16 one's 5.4.) */
#define Z_VNNI_TARGET __attribute__((target("avx512f,avx512bw,avx512vnni")))
#define Z_VNNI_MR 16

/* The 16 row sums of acc[0..15] as one vector, lane r row r's. */
static inline Z_VNNI_TARGET __attribute__((always_inline)) __m512i zv_reduce16(const __m512i *a)
{
    __m512i t[8], u[4];
#pragma GCC unroll 8
    for (int i = 0; i < 8; i++) /* per 128-bit lane: a0+a2, b0+b2, a1+a3, b1+b3 */
        t[i] = _mm512_add_epi32(_mm512_unpacklo_epi32(a[2 * i], a[2 * i + 1]),
                                _mm512_unpackhi_epi32(a[2 * i], a[2 * i + 1]));
#pragma GCC unroll 4
    for (int i = 0; i < 4; i++) /* per 128-bit lane: rows 4i .. 4i+3, partial */
        u[i] = _mm512_add_epi32(_mm512_unpacklo_epi64(t[2 * i], t[2 * i + 1]),
                                _mm512_unpackhi_epi64(t[2 * i], t[2 * i + 1]));
    __m512i w01 = _mm512_add_epi32(_mm512_shuffle_i32x4(u[0], u[1], 0x88),
                                   _mm512_shuffle_i32x4(u[0], u[1], 0xdd));
    __m512i w23 = _mm512_add_epi32(_mm512_shuffle_i32x4(u[2], u[3], 0x88),
                                   _mm512_shuffle_i32x4(u[2], u[3], 0xdd));
    return _mm512_add_epi32(_mm512_shuffle_i32x4(w01, w23, 0x88),
                            _mm512_shuffle_i32x4(w01, w23, 0xdd));
}

/* MR <= 16 rows from w (row stride ldw): y[r] = rg_i8_apply(y[r], s[r], sx,
 * sum_r - corr) for r < MR. */
static inline Z_VNNI_TARGET __attribute__((always_inline)) void
zv_rows(const int MR, int kn, const rg_q8 *w, int ldw, const int8_t *xq, int32_t corr,
        const float *s, float sx, float *y)
{
    __m512i acc[Z_VNNI_MR];
#pragma GCC unroll 16
    for (int r = 0; r < Z_VNNI_MR; r++)
        acc[r] = _mm512_setzero_si512();
    int k = 0;
    for (; k + 64 <= kn; k += 64) {
        __m512i xv = _mm512_load_si512((const void *)(xq + k));
#pragma GCC unroll 16
        for (int r = 0; r < MR; r++)
            acc[r] = _mm512_dpbusd_epi32(
                acc[r], _mm512_loadu_si512((const void *)(w + (size_t)r * ldw + k)), xv);
    }
    if (k < kn) {
        __mmask64 m = ~0ull >> (64 - (kn - k)); /* kn - k in [1, 63] */
        __m512i xv = _mm512_load_si512((const void *)(xq + k));
#pragma GCC unroll 16
        for (int r = 0; r < MR; r++)
            acc[r] = _mm512_dpbusd_epi32(acc[r], _mm512_maskz_loadu_epi8(m, w + (size_t)r * ldw + k),
                                         xv);
    }
    __mmask16 mr = (__mmask16)((1u << MR) - 1);
    __m512i sum = _mm512_sub_epi32(zv_reduce16(acc), _mm512_set1_epi32(corr));
    __m512 t = _mm512_mul_ps(_mm512_mul_ps(_mm512_maskz_loadu_ps(mr, s), _mm512_set1_ps(sx)),
                             _mm512_cvtepi32_ps(sum));
    _mm512_mask_storeu_ps(y, mr, _mm512_add_ps(_mm512_maskz_loadu_ps(mr, y), t));
}

/* rg_i8_quantize_chunk 16 values at a time, with the same bits: max is
 * exact in any order, the scale and its inverse are the same scalar
 * operations, x inv the same IEEE product, vcvtps2dq rounds it to nearest
 * even (the default mode) as rg_i8_round does for |v| <= 2^22, and the
 * clamp and the integer sum are exact.  A NaN or infinity goes to the
 * scalar function (which makes sx NaN).  Writes xq up to a multiple of 64,
 * zero past kn. */
static inline Z_VNNI_TARGET float zv_quantize(const float *x, int kn, int8_t *xq, int32_t *sum)
{
    __m512 amax = _mm512_setzero_ps();
    __mmask16 bad = 0;
    for (int k = 0; k < kn; k += 16) {
        __mmask16 m = kn - k >= 16 ? (__mmask16)0xffff : (__mmask16)((1u << (kn - k)) - 1);
        __m512 a = _mm512_abs_ps(_mm512_maskz_loadu_ps(m, x + k));
        bad |= _mm512_cmp_ps_mask(a, _mm512_set1_ps(0x1.fffffep127f), _CMP_NLE_UQ);
        amax = _mm512_max_ps(amax, a);
    }
    float am = _mm512_reduce_max_ps(amax);
    if (bad || am == 0) { /* all zero, or NaN: the scalar function's answer, padded
                           * (then sx is 0 or NaN: the padding keeps only the sign
                           * of a zero output the scalar path's) */
        float sx = rg_i8_quantize_chunk(x, kn, xq, sum);
        for (int k = kn; k < ((kn + 63) & ~63); k++)
            xq[k] = 0;
        return sx;
    }
    __m512 inv = _mm512_set1_ps(127.0f / am);
    __m512i lo = _mm512_set1_epi32(-127), hi = _mm512_set1_epi32(127), acc = _mm512_setzero_si512();
    int kp = (kn + 63) & ~63;
    for (int k = 0; k < kp; k += 16) {
        int left = kn - k;
        __mmask16 m = left >= 16 ? (__mmask16)0xffff : left > 0 ? (__mmask16)((1u << left) - 1) : 0;
        __m512i q = _mm512_cvtps_epi32(_mm512_mul_ps(_mm512_maskz_loadu_ps(m, x + k), inv));
        q = _mm512_min_epi32(_mm512_max_epi32(q, lo), hi);
        acc = _mm512_add_epi32(acc, q);
        _mm_store_si128((__m128i *)(void *)(xq + k), _mm512_cvtepi32_epi8(q));
    }
    *sum = _mm512_reduce_add_epi32(acc);
    return am / 127.0f;
}

static Z_VNNI_TARGET void zv_gemv_i8(int N, int K, const rg_q8 *W, int ldw, const float *s,
                                     const float *x, float *y)
{
    int8_t xq[RG_I8_CHUNK + 64] __attribute__((aligned(64)));
    for (int k0 = 0; k0 < K; k0 += RG_I8_CHUNK) {
        int kn = K - k0 < RG_I8_CHUNK ? K - k0 : RG_I8_CHUNK;
        int32_t sum;
        float sx = zv_quantize(x + k0, kn, xq, &sum);
        int32_t corr = 128 * sum;
        const rg_q8 *w = W + k0;
        int n = 0;
        for (; n + Z_VNNI_MR <= N; n += Z_VNNI_MR)
            zv_rows(Z_VNNI_MR, kn, w + (size_t)n * ldw, ldw, xq, corr, s + n, sx, y + n);
        /* the last rows by 8, 4 and 1: each MR a constant, so that the
         * chains stay in registers */
        if (n + 8 <= N)
            zv_rows(8, kn, w + (size_t)n * ldw, ldw, xq, corr, s + n, sx, y + n), n += 8;
        if (n + 4 <= N)
            zv_rows(4, kn, w + (size_t)n * ldw, ldw, xq, corr, s + n, sx, y + n), n += 4;
        for (; n < N; n++)
            zv_rows(1, kn, w + (size_t)n * ldw, ldw, xq, corr, s + n, sx, y + n);
    }
}

/* zv_gemv_i8 over rg_i8_pack's layout (kern.h), for up to ZV_PM rows of X
 * at a time: a block's 16 weight rows are the 16 int32 lanes, so each
 * vpdpbusd takes one aligned 64-byte load of the weights and an X row's
 * four bytes broadcast, the block's sums come out as one vector (no
 * transposing tree), and the weights loaded once serve every X row.  Two
 * chains per X row (even and odd groups; the integer sums are exact in any
 * order).  On 1200 x 300, one row: 2.1 us against zv_gemv_i8's 4.1 (more
 * chains or two blocks side by side were no faster).  Then the same offset
 * correction and rg_i8_apply's f32 operations as zv_rows, per X row: the
 * same bits at every M. */
#define ZV_PM 8

static inline Z_VNNI_TARGET __m512i zv_bcast4(const int8_t *p)
{
    int32_t v;
    memcpy(&v, p, sizeof v);
    return _mm512_set1_epi32(v);
}

typedef struct zv_xq {
    int8_t q[ZV_PM][RG_I8_CHUNK + 64] __attribute__((aligned(64)));
    int32_t corr[ZV_PM];
    float sx[ZV_PM];
} zv_xq;

static inline Z_VNNI_TARGET __attribute__((always_inline)) void
zv_block(const int MR, const __m512i *w, int gc, const zv_xq *x, const float *s, int rows,
         float *y, int ldy)
{
    __m512i a[ZV_PM][2];
#pragma GCC unroll 8
    for (int m = 0; m < MR; m++)
        a[m][0] = a[m][1] = _mm512_setzero_si512();
    int g = 0;
    for (; g + 2 <= gc; g += 2) {
        __m512i w0 = _mm512_load_si512(w + g), w1 = _mm512_load_si512(w + g + 1);
#pragma GCC unroll 8
        for (int m = 0; m < MR; m++) {
            a[m][0] = _mm512_dpbusd_epi32(a[m][0], w0, zv_bcast4(x->q[m] + 4 * g));
            a[m][1] = _mm512_dpbusd_epi32(a[m][1], w1, zv_bcast4(x->q[m] + 4 * g + 4));
        }
    }
    if (g < gc) {
        __m512i w0 = _mm512_load_si512(w + g);
#pragma GCC unroll 8
        for (int m = 0; m < MR; m++)
            a[m][0] = _mm512_dpbusd_epi32(a[m][0], w0, zv_bcast4(x->q[m] + 4 * g));
    }
    __mmask16 k = rows >= 16 ? (__mmask16)0xffff : (__mmask16)((1u << rows) - 1);
    __m512 sv = _mm512_maskz_loadu_ps(k, s);
#pragma GCC unroll 8
    for (int m = 0; m < MR; m++) {
        __m512i sum = _mm512_sub_epi32(_mm512_add_epi32(a[m][0], a[m][1]),
                                       _mm512_set1_epi32(x->corr[m]));
        __m512 t = _mm512_mul_ps(_mm512_mul_ps(sv, _mm512_set1_ps(x->sx[m])),
                                 _mm512_cvtepi32_ps(sum));
        float *ym = y + (size_t)m * ldy;
        _mm512_mask_storeu_ps(ym, k, _mm512_add_ps(_mm512_maskz_loadu_ps(k, ym), t));
    }
}

/* Rows [r0, r1) of one chunk of groups [g0, g0 + gc) for MR rows of X. */
static inline Z_VNNI_TARGET __attribute__((always_inline)) void
zv_blocks(const int MR, const rg_q8 *P, int kg, int g0, int gc, int r0, int r1, const zv_xq *x,
          const float *s, float *Y, int ldy)
{
    for (int r = r0; r < r1; r += 16) {
        const __m512i *w = (const __m512i *)(const void *)(P + ((size_t)(r / 16) * kg + g0) * 64);
        zv_block(MR, w, gc, x, s + r, r1 - r, Y + r, ldy);
    }
}

static Z_VNNI_TARGET void zv_gemm_i8p(int M, const rg_q8 *P, int kn, int r0, int r1,
                                      const float *s, const float *X, int ldx, float *Y, int ldy)
{
    zv_xq x; /* 8.7 KB of the stack (no thread here sets a small one) */
    const int kg = (kn + 3) / 4;
    for (int m0 = 0; m0 < M; m0 += ZV_PM) {
        const int mr = M - m0 < ZV_PM ? M - m0 : ZV_PM;
        for (int k0 = 0; k0 < kn; k0 += RG_I8_CHUNK) {
            int kc = kn - k0 < RG_I8_CHUNK ? kn - k0 : RG_I8_CHUNK;
            for (int m = 0; m < mr; m++) {
                int32_t sum;
                x.sx[m] = zv_quantize(X + (size_t)(m0 + m) * ldx + k0, kc, x.q[m], &sum);
                x.corr[m] = 128 * sum;
            }
            const int g0 = k0 / 4, gc = (kc + 3) / 4;
            float *Ym = Y + (size_t)m0 * ldy;
            switch (mr) { /* each MR a constant, so that the chains stay in registers */
            case 1: zv_blocks(1, P, kg, g0, gc, r0, r1, &x, s, Ym, ldy); break;
            case 2: zv_blocks(2, P, kg, g0, gc, r0, r1, &x, s, Ym, ldy); break;
            case 3: zv_blocks(3, P, kg, g0, gc, r0, r1, &x, s, Ym, ldy); break;
            case 4: zv_blocks(4, P, kg, g0, gc, r0, r1, &x, s, Ym, ldy); break;
            case 5: zv_blocks(5, P, kg, g0, gc, r0, r1, &x, s, Ym, ldy); break;
            case 6: zv_blocks(6, P, kg, g0, gc, r0, r1, &x, s, Ym, ldy); break;
            case 7: zv_blocks(7, P, kg, g0, gc, r0, r1, &x, s, Ym, ldy); break;
            default: zv_blocks(8, P, kg, g0, gc, r0, r1, &x, s, Ym, ldy); break;
            }
        }
    }
}

/* The four AVX-512 tables: with or without vdpbf16ps (bf16) and vpdpbusd
 * (int8); REACTD_KERNELS=avx512 names them all. */
#define Z_TABLE(name, gemv16, isa16, packed16, gemv8, isa8, gemv8p)                              \
    static const rg_kern_ops name = {"avx512",  z_sigmoid_v,  z_tanh_v, z_att_score,            \
                                     z_axpy,    z_dot_axpy,   z_score_backward, gemv16,         \
                                     isa16,     z_xwt_packed, packed16, z_atb,                  \
                                     z_xw,      gemv8,        isa8,     gemv8p,                 \
                                     z_lstm_cell_backward}
Z_TABLE(avx512, z_gemv_bf16, "avx512f", zw_xwt_packed16, z_gemv_i8, "avx2", NULL);
Z_TABLE(avx512_bf16, zb_gemv_bf16, "avx512bf16", zd_xwt_packed16, z_gemv_i8, "avx2", NULL);
Z_TABLE(avx512_vnni, z_gemv_bf16, "avx512f", zw_xwt_packed16, zv_gemv_i8, "avx512vnni",
        zv_gemm_i8p);
Z_TABLE(avx512_both, zb_gemv_bf16, "avx512bf16", zd_xwt_packed16, zv_gemv_i8, "avx512vnni",
        zv_gemm_i8p);

/* vdpbf16ps where cpuid has AVX512_BF16, vpdpbusd where it has
 * AVX512_VNNI (each with BW, for the masked 8- and 16-bit loads). */
const rg_kern_ops *rg_kern_avx512(void)
{
    __builtin_cpu_init();
    int bw = __builtin_cpu_supports("avx512bw");
    int bf16 = bw && __builtin_cpu_supports("avx512bf16");
    int vnni = bw && __builtin_cpu_supports("avx512vnni");
    return bf16 ? (vnni ? &avx512_both : &avx512_bf16) : (vnni ? &avx512_vnni : &avx512);
}

const rg_kern_ops *rg_kern_avx512_nobf16(void)
{
    const rg_kern_ops *t = rg_kern_avx512();
    return t->gemv_i8 == zv_gemv_i8 ? &avx512_vnni : &avx512;
}

const rg_kern_ops *rg_kern_avx512_novnni(void)
{
    const rg_kern_ops *t = rg_kern_avx512();
    return t->gemv_bf16 == zb_gemv_bf16 ? &avx512_bf16 : &avx512;
}

#else

const rg_kern_ops *rg_kern_avx512(void) { return NULL; }
const rg_kern_ops *rg_kern_avx512_nobf16(void) { return NULL; }
const rg_kern_ops *rg_kern_avx512_novnni(void) { return NULL; }

#endif
