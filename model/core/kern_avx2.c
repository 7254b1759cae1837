/* kern_avx2.c -- the kernels of kern.h in AVX2 + FMA, 8 floats at a time.
 * The Makefile compiles this file alone with -mavx2 -mfma; without those
 * flags (another architecture, `make portable`) or in the double build it
 * has no table and rg_kern_avx2() is NULL.  mathx.h's rg_exp8, rg_tanh8 and
 * rg_sigmoid8 are the math. */
#include "kern.h"
#include "mathx.h"

#if defined(__AVX2__) && defined(__FMA__) && !defined(RG_DOUBLE)

static void a_sigmoid_v(float *x, int n)
{
    int i = 0;
    for (; i + 8 <= n; i += 8)
        _mm256_storeu_ps(x + i, rg_sigmoid8(_mm256_loadu_ps(x + i)));
    for (; i < n; i++)
        x[i] = rg_sigmoid(x[i]);
}

static void a_tanh_v(float *x, int n)
{
    int i = 0;
    for (; i + 8 <= n; i += 8)
        _mm256_storeu_ps(x + i, rg_tanh8(_mm256_loadu_ps(x + i)));
    for (; i < n; i++)
        x[i] = rg_tanh(x[i]);
}

static float hsum8(__m256 x)
{
    __m128 s = _mm_add_ps(_mm256_castps256_ps128(x), _mm256_extractf128_ps(x, 1));
    s = _mm_add_ps(s, _mm_movehl_ps(s, s));
    s = _mm_add_ss(s, _mm_shuffle_ps(s, s, 1));
    return _mm_cvtss_f32(s);
}

/* v · tanh(k + q) in one pass, 16 values at a time in two chains; the
 * Ha % 8 tail is zero-padded into one more vector (tanh 0 = 0 and v's pad is
 * 0, so it adds nothing). */
static float a_att_score(int Ha, const float *k, const float *q, const float *v)
{
    __m256 acc0 = _mm256_setzero_ps(), acc1 = _mm256_setzero_ps();
    int j = 0;
    for (; j + 16 <= Ha; j += 16) {
        __m256 a0 = rg_tanh8(_mm256_add_ps(_mm256_loadu_ps(k + j), _mm256_loadu_ps(q + j)));
        __m256 a1 = rg_tanh8(_mm256_add_ps(_mm256_loadu_ps(k + j + 8), _mm256_loadu_ps(q + j + 8)));
        acc0 = _mm256_fmadd_ps(_mm256_loadu_ps(v + j), a0, acc0);
        acc1 = _mm256_fmadd_ps(_mm256_loadu_ps(v + j + 8), a1, acc1);
    }
    for (; j + 8 <= Ha; j += 8) {
        __m256 a0 = rg_tanh8(_mm256_add_ps(_mm256_loadu_ps(k + j), _mm256_loadu_ps(q + j)));
        acc0 = _mm256_fmadd_ps(_mm256_loadu_ps(v + j), a0, acc0);
    }
    if (j < Ha) {
        float pk[8] = {0}, pv[8] = {0};
        for (int i = 0; j + i < Ha; i++) {
            pk[i] = k[j + i] + q[j + i];
            pv[i] = v[j + i];
        }
        acc1 = _mm256_fmadd_ps(_mm256_loadu_ps(pv), rg_tanh8(_mm256_loadu_ps(pk)), acc1);
    }
    return hsum8(_mm256_add_ps(acc0, acc1));
}

static void a_axpy(int n, float a, const float *x, float *y)
{
    __m256 va = _mm256_set1_ps(a);
    int e = 0;
    for (; e + 8 <= n; e += 8)
        _mm256_storeu_ps(y + e, _mm256_fmadd_ps(va, _mm256_loadu_ps(x + e), _mm256_loadu_ps(y + e)));
    for (; e < n; e++)
        y[e] += a * x[e];
}

static float a_dot_axpy(int n, const float *dr, const float *h, float al, float *dh)
{
    __m256 acc = _mm256_setzero_ps(), va = _mm256_set1_ps(al);
    int e = 0;
    for (; e + 8 <= n; e += 8) {
        __m256 d = _mm256_loadu_ps(dr + e);
        acc = _mm256_fmadd_ps(d, _mm256_loadu_ps(h + e), acc);
        _mm256_storeu_ps(dh + e, _mm256_fmadd_ps(va, d, _mm256_loadu_ps(dh + e)));
    }
    float s = hsum8(acc);
    for (; e < n; e++) {
        s += dr[e] * h[e];
        dh[e] += al * dr[e];
    }
    return s;
}

/* The Ha % 8 tail goes through one zero-padded vector, as in a_att_score. */
static void a_score_backward(int Ha, const float *k, const float *q, const float *v, float ds,
                             float *dv, float *dk, float *dq)
{
    const __m256 vds = _mm256_set1_ps(ds), one = _mm256_set1_ps(1.0f);
    int j = 0;
    for (; j + 8 <= Ha; j += 8) {
        __m256 a = rg_tanh8(_mm256_add_ps(_mm256_loadu_ps(k + j), _mm256_loadu_ps(q + j)));
        __m256 g = _mm256_mul_ps(_mm256_mul_ps(vds, _mm256_loadu_ps(v + j)),
                                 _mm256_fnmadd_ps(a, a, one));
        _mm256_storeu_ps(dv + j, _mm256_fmadd_ps(vds, a, _mm256_loadu_ps(dv + j)));
        _mm256_storeu_ps(dk + j, _mm256_add_ps(_mm256_loadu_ps(dk + j), g));
        _mm256_storeu_ps(dq + j, _mm256_add_ps(_mm256_loadu_ps(dq + j), g));
    }
    if (j < Ha) {
        float pk[8] = {0}, a[8];
        int n = Ha - j;
        for (int i = 0; i < n; i++)
            pk[i] = k[j + i] + q[j + i];
        _mm256_storeu_ps(a, rg_tanh8(_mm256_loadu_ps(pk)));
        for (int i = 0; i < n; i++) {
            float g = ds * v[j + i] * (1 - a[i] * a[i]);
            dv[j + i] += ds * a[i];
            dk[j + i] += g;
            dq[j + i] += g;
        }
    }
}

/* 8 bf16 weights widened to f32: a bf16 is the upper half of its f32. */
static inline __m256 a_bf16x8(const rg_bf16 *w)
{
    __m128i h = _mm_loadu_si128((const __m128i *)w);
    return _mm256_castsi256_ps(_mm256_slli_epi32(_mm256_cvtepu16_epi32(h), 16));
}

static inline float a_hsum(__m256 v)
{
    __m128 s = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
    s = _mm_add_ps(s, _mm_movehl_ps(s, s));
    s = _mm_add_ss(s, _mm_movehdup_ps(s));
    return _mm_cvtss_f32(s);
}

/* Four rows at a time (four FMA chains, x loaded once for all four); the
 * k tail of each row and the last rows one value at a time. */
static void a_gemv_bf16(int N, int K, const rg_bf16 *W, const float *x, float *y)
{
    float xr[RG_BF16_CHUNK];
    for (int k0 = 0; k0 < K; k0 += RG_BF16_CHUNK) {
        int kn = K - k0 < RG_BF16_CHUNK ? K - k0 : RG_BF16_CHUNK, kv = kn & ~7;
        rg_bf16_round_chunk(x + k0, kn, xr);
        int n = 0;
        for (; n + 4 <= N; n += 4) {
            const rg_bf16 *w0 = W + (size_t)n * K + k0, *w1 = w0 + K, *w2 = w1 + K, *w3 = w2 + K;
            __m256 s0 = _mm256_setzero_ps(), s1 = s0, s2 = s0, s3 = s0;
            for (int k = 0; k < kv; k += 8) {
                __m256 xv = _mm256_loadu_ps(xr + k);
                s0 = _mm256_fmadd_ps(a_bf16x8(w0 + k), xv, s0);
                s1 = _mm256_fmadd_ps(a_bf16x8(w1 + k), xv, s1);
                s2 = _mm256_fmadd_ps(a_bf16x8(w2 + k), xv, s2);
                s3 = _mm256_fmadd_ps(a_bf16x8(w3 + k), xv, s3);
            }
            float r0 = a_hsum(s0), r1 = a_hsum(s1), r2 = a_hsum(s2), r3 = a_hsum(s3);
            y[n] += rg_bf16_dot_tail(r0, w0, xr, kv, kn);
            y[n + 1] += rg_bf16_dot_tail(r1, w1, xr, kv, kn);
            y[n + 2] += rg_bf16_dot_tail(r2, w2, xr, kv, kn);
            y[n + 3] += rg_bf16_dot_tail(r3, w3, xr, kv, kn);
        }
        for (; n < N; n++) {
            const rg_bf16 *w0 = W + (size_t)n * K + k0;
            __m256 s0 = _mm256_setzero_ps();
            for (int k = 0; k < kv; k += 8)
                s0 = _mm256_fmadd_ps(a_bf16x8(w0 + k), _mm256_loadu_ps(xr + k), s0);
            float r0 = a_hsum(s0);
            y[n] += rg_bf16_dot_tail(r0, w0, xr, kv, kn);
        }
    }
}

static const rg_kern_ops avx2 = {"avx2",  a_sigmoid_v, a_tanh_v,        a_att_score,
                                 a_axpy, a_dot_axpy,  a_score_backward, a_gemv_bf16, "avx2"};

const rg_kern_ops *rg_kern_avx2(void) { return &avx2; }

#else

const rg_kern_ops *rg_kern_avx2(void) { return NULL; }

#endif
