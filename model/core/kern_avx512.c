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

static const rg_kern_ops avx512 = {"avx512", z_sigmoid_v, z_tanh_v,        z_att_score,
                                   z_axpy,   z_dot_axpy,  z_score_backward};

const rg_kern_ops *rg_kern_avx512(void) { return &avx512; }

#else

const rg_kern_ops *rg_kern_avx512(void) { return NULL; }

#endif
