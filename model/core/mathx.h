/* mathx.h -- elementwise nonlinearities in rg_real precision.
 *
 * The vector forms (rg_sigmoid_v, rg_tanh_v) are kern.h's, chosen at run
 * time; the 8-wide AVX2 math below is compiled only where the unit's flags
 * allow it, i.e. in kern_avx2.c and kern_avx512.c. */
#ifndef RG_MATHX_H
#define RG_MATHX_H

#include "react.h"

#include <math.h>

#ifdef RG_DOUBLE
#define rg_tanh tanh
#define rg_exp exp
#define rg_sqrt sqrt
#define rg_log log
#define rg_fabs fabs
#else
#define rg_tanh tanhf
#define rg_exp expf
#define rg_sqrt sqrtf
#define rg_log logf
#define rg_fabs fabsf
#endif

static inline rg_real rg_sigmoid(rg_real x) { return 1 / (1 + rg_exp(-x)); }
/* The median of three values. */
static inline rg_real rg_median3(rg_real x, rg_real y, rg_real z)
{
    rg_real lo = x < y ? x : y, hi = x < y ? y : x;
    return z < lo ? lo : z > hi ? hi : z;
}

/* T frames of row values each (x[t * row + i]) through a 3-frame median in
 * time, value by value, the first and last frames kept: the recording
 * without its one-frame glitches (reactgan eval's "real B despiked" row,
 * train's --disc-real despiked).  y must not overlap x. */
static inline void rg_despike3(const rg_real *x, int T, size_t row, rg_real *y)
{
    for (int t = 0; t < T; t++) {
        const rg_real *c = x + (size_t)t * row;
        rg_real *out = y + (size_t)t * row;
        if (t == 0 || t == T - 1) {
            for (size_t i = 0; i < row; i++)
                out[i] = c[i];
            continue;
        }
        const rg_real *prev = c - row, *next = c + row;
        for (size_t i = 0; i < row; i++)
            out[i] = rg_median3(prev[i], c[i], next[i]);
    }
}

#if defined(__AVX2__) && defined(__FMA__) && !defined(RG_DOUBLE)
#include <immintrin.h>

/* e^x for 8 floats: Cephes' range reduction and polynomial, relative error
 * about 2e-7 over the clamped range [-87, 88]. */
static inline __m256 rg_exp8(__m256 x)
{
    x = _mm256_min_ps(_mm256_max_ps(x, _mm256_set1_ps(-87.0f)), _mm256_set1_ps(88.0f));
    __m256 n = _mm256_round_ps(_mm256_mul_ps(x, _mm256_set1_ps(1.44269504088896341f)),
                               _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
    x = _mm256_fnmadd_ps(n, _mm256_set1_ps(0.693359375f), x);
    x = _mm256_fnmadd_ps(n, _mm256_set1_ps(-2.12194440e-4f), x);
    __m256 y = _mm256_set1_ps(1.9875691500e-4f);
    y = _mm256_fmadd_ps(y, x, _mm256_set1_ps(1.3981999507e-3f));
    y = _mm256_fmadd_ps(y, x, _mm256_set1_ps(8.3334519073e-3f));
    y = _mm256_fmadd_ps(y, x, _mm256_set1_ps(4.1665795894e-2f));
    y = _mm256_fmadd_ps(y, x, _mm256_set1_ps(1.6666665459e-1f));
    y = _mm256_fmadd_ps(y, x, _mm256_set1_ps(5.0000001201e-1f));
    y = _mm256_fmadd_ps(y, _mm256_mul_ps(x, x), _mm256_add_ps(x, _mm256_set1_ps(1.0f)));
    __m256i e = _mm256_slli_epi32(_mm256_add_epi32(_mm256_cvtps_epi32(n), _mm256_set1_epi32(127)), 23);
    return _mm256_mul_ps(y, _mm256_castsi256_ps(e));
}

/* 1 / d for d > 0 in float range: the 12-bit estimate and one Newton
 * step, relative error about 1e-7, in place of a division (the slowest
 * instruction of tanh and sigmoid).  Where d is too large for the estimate
 * it is 0, as 1 / d nearly is. */
static inline __m256 rg_recip8(__m256 d)
{
    __m256 r = _mm256_rcp_ps(d);
    return _mm256_mul_ps(r, _mm256_fnmadd_ps(d, r, _mm256_set1_ps(2.0f)));
}

/* 1 / (1 + e^-x) */
static inline __m256 rg_sigmoid8(__m256 x)
{
    __m256 one = _mm256_set1_ps(1.0f);
    return rg_recip8(_mm256_add_ps(one, rg_exp8(_mm256_sub_ps(_mm256_setzero_ps(), x))));
}

/* tanh x as Eigen's float tanh does it: x P(x²) / Q(x²), degrees 13 / 6,
 * on x clamped to ±7.9988 (where tanh is 1 to float precision); absolute
 * error under 5e-7 (tests/unit/test_mathx.c).  Against 1 − 2 / (e^{2|x|} + 1)
 * it saves the exponential: about a third of the instructions, and tanh is
 * the bulk of attention's v · tanh(W_h h_s + W_d ĥ) over every (s, t). */
static inline __m256 rg_tanh8(__m256 x)
{
    x = _mm256_min_ps(_mm256_max_ps(x, _mm256_set1_ps(-7.99881172180175781f)),
                      _mm256_set1_ps(7.99881172180175781f));
    __m256 x2 = _mm256_mul_ps(x, x);
    __m256 p = _mm256_fmadd_ps(x2, _mm256_set1_ps(-2.76076847742355e-16f),
                               _mm256_set1_ps(2.00018790482477e-13f));
    p = _mm256_fmadd_ps(p, x2, _mm256_set1_ps(-8.60467152213735e-11f));
    p = _mm256_fmadd_ps(p, x2, _mm256_set1_ps(5.12229709037114e-08f));
    p = _mm256_fmadd_ps(p, x2, _mm256_set1_ps(1.48572235717979e-05f));
    p = _mm256_fmadd_ps(p, x2, _mm256_set1_ps(6.37261928875436e-04f));
    p = _mm256_fmadd_ps(p, x2, _mm256_set1_ps(4.89352455891786e-03f));
    p = _mm256_mul_ps(p, x);
    __m256 q = _mm256_fmadd_ps(x2, _mm256_set1_ps(1.19825839466702e-06f),
                               _mm256_set1_ps(1.18534705686654e-04f));
    q = _mm256_fmadd_ps(q, x2, _mm256_set1_ps(2.26843463243900e-03f));
    q = _mm256_fmadd_ps(q, x2, _mm256_set1_ps(4.89352518554385e-03f));
    return _mm256_mul_ps(p, rg_recip8(q)); /* q >= 4.9e-3 */
}
#endif

/* p = softmax(logits), n values; p may alias logits. */
static inline void rg_softmax(const rg_real *logits, int n, rg_real *p)
{
    rg_real mx = logits[0], sum = 0;
    for (int i = 1; i < n; i++)
        if (logits[i] > mx)
            mx = logits[i];
    for (int i = 0; i < n; i++)
        sum += (p[i] = rg_exp(logits[i] - mx));
    for (int i = 0; i < n; i++)
        p[i] /= sum;
}

#endif
