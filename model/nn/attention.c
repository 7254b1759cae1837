/* attention.c -- additive attention, forward and backward (docs/model.md §3.3). */
#include "attention.h"
#include "mathx.h"

#include <string.h>

#define ATT_MAX_HA 4096

/* score of key row k against query q: v · tanh(k + q); a receives tanh(k + q). */
static rg_real score_row(int Ha, const rg_real *k, const rg_real *q, const rg_real *v, rg_real *a)
{
    for (int j = 0; j < Ha; j++)
        a[j] = k[j] + q[j];
    rg_tanh_v(a, Ha);
    rg_real s = 0;
    for (int j = 0; j < Ha; j++)
        s += v[j] * a[j];
    return s;
}

#ifdef RG_FAST_VECTOR_MATH
/* v · tanh(k + q) in one pass, 16 values at a time in two chains; the
 * Ha % 8 tail is zero-padded into one more vector (tanh 0 = 0 and v's pad is
 * 0, so it adds nothing).  The same sum as score_row up to rounding. */
static float score_fused(int Ha, const float *k, const float *q, const float *v)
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
    acc0 = _mm256_add_ps(acc0, acc1);
    __m128 s = _mm_add_ps(_mm256_castps256_ps128(acc0), _mm256_extractf128_ps(acc0, 1));
    s = _mm_add_ps(s, _mm_movehl_ps(s, s));
    s = _mm_add_ss(s, _mm_shuffle_ps(s, s, 1));
    return _mm_cvtss_f32(s);
}
#endif

/* r[e] += a * h[e] over E values. */
static void axpy(int E, rg_real a, const rg_real *h, rg_real *r)
{
    int e = 0;
#ifdef RG_FAST_VECTOR_MATH
    __m256 va = _mm256_set1_ps(a);
    for (; e + 8 <= E; e += 8)
        _mm256_storeu_ps(r + e, _mm256_fmadd_ps(va, _mm256_loadu_ps(h + e), _mm256_loadu_ps(r + e)));
#endif
    for (; e < E; e++)
        r[e] += a * h[e];
}

void att_step_forward(const att_dims *d, const rg_real *keys, const rg_real *henc,
                      const rg_real *q, const rg_real *v, rg_real *alpha, rg_real *r, int ldr)
{
#ifndef RG_FAST_VECTOR_MATH
    rg_real a[ATT_MAX_HA];
#endif
    const int T = d->T, B = d->B, S = d->S, Ha = d->Ha, E = d->E;
    for (int b = 0; b < B; b++) {
        rg_real *al = alpha + (size_t)b * T;
        const rg_real *qb = q + (size_t)b * Ha;
        rg_real mx = 0;
        for (int s = 0; s < S; s++) {
#ifdef RG_FAST_VECTOR_MATH
            al[s] = score_fused(Ha, keys + ((size_t)s * B + b) * Ha, qb, v);
#else
            al[s] = score_row(Ha, keys + ((size_t)s * B + b) * Ha, qb, v, a);
#endif
            if (s == 0 || al[s] > mx)
                mx = al[s];
        }
        rg_real sum = 0;
        for (int s = 0; s < S; s++)
            sum += (al[s] = rg_exp(al[s] - mx));
        for (int s = 0; s < S; s++)
            al[s] /= sum;
        for (int s = S; s < T; s++)
            al[s] = 0;
        rg_real *rb = r + (size_t)b * ldr;
        memset(rb, 0, (size_t)E * sizeof *rb);
        for (int s = 0; s < S; s++)
            axpy(E, al[s], henc + ((size_t)s * B + b) * E, rb);
    }
}

#ifdef RG_FAST_VECTOR_MATH
static float hsum8(__m256 x)
{
    __m128 s = _mm_add_ps(_mm256_castps256_ps128(x), _mm256_extractf128_ps(x, 1));
    s = _mm_add_ps(s, _mm_movehl_ps(s, s));
    s = _mm_add_ss(s, _mm_shuffle_ps(s, s, 1));
    return _mm_cvtss_f32(s);
}

/* dr · h over E values, and dh += al dr. */
static float dot_axpy(int E, const float *dr, const float *h, float al, float *dh)
{
    __m256 acc = _mm256_setzero_ps(), va = _mm256_set1_ps(al);
    int e = 0;
    for (; e + 8 <= E; e += 8) {
        __m256 d = _mm256_loadu_ps(dr + e);
        acc = _mm256_fmadd_ps(d, _mm256_loadu_ps(h + e), acc);
        _mm256_storeu_ps(dh + e, _mm256_fmadd_ps(va, d, _mm256_loadu_ps(dh + e)));
    }
    float s = hsum8(acc);
    for (; e < E; e++) {
        s += dr[e] * h[e];
        dh[e] += al * dr[e];
    }
    return s;
}

/* The score's backward for one key row, tanh recomputed on the fly:
 * a = tanh(k + q); dv += ds a; dpre = ds v (1 - a^2); dk += dpre; dq += dpre.
 * The Ha % 8 tail goes through one zero-padded vector, as in score_fused. */
static void score_backward(int Ha, const float *k, const float *q, const float *v, float ds,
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
#endif

void att_step_backward(const att_dims *d, const rg_real *keys, const rg_real *henc,
                       const rg_real *q, const rg_real *v, const rg_real *alpha,
                       const rg_real *dr, int ldr, rg_real *dkeys, rg_real *dhenc, rg_real *dq,
                       rg_real *dv, rg_real *dalpha, const rg_real *dalpha_direct)
{
#ifndef RG_FAST_VECTOR_MATH
    rg_real a[ATT_MAX_HA];
#endif
    const int T = d->T, B = d->B, S = d->S, Ha = d->Ha, E = d->E;
    memset(dq, 0, (size_t)B * Ha * sizeof *dq);
    for (int b = 0; b < B; b++) {
        const rg_real *al = alpha + (size_t)b * T;
        const rg_real *drb = dr + (size_t)b * ldr;
        const rg_real *qb = q + (size_t)b * Ha;
        rg_real *dqb = dq + (size_t)b * Ha;
        /* dalpha(s) = dr · h_s; the softmax backward needs Σ alpha dalpha. */
        rg_real dot = 0;
        for (int s = 0; s < S; s++) {
            const rg_real *h = henc + ((size_t)s * B + b) * E;
            rg_real *dh = dhenc + ((size_t)s * B + b) * E;
#ifdef RG_FAST_VECTOR_MATH
            rg_real da = dot_axpy(E, drb, h, al[s], dh);
#else
            rg_real da = 0;
            for (int e = 0; e < E; e++) {
                da += drb[e] * h[e];
                dh[e] += al[s] * drb[e];
            }
#endif
            if (dalpha_direct)
                da += dalpha_direct[s];
            dalpha[s] = da;
            dot += al[s] * da;
        }
        for (int s = 0; s < S; s++) {
            rg_real dscore = al[s] * (dalpha[s] - dot);
            const rg_real *k = keys + ((size_t)s * B + b) * Ha;
            rg_real *dk = dkeys + ((size_t)s * B + b) * Ha;
#ifdef RG_FAST_VECTOR_MATH
            score_backward(Ha, k, qb, v, dscore, dv, dk, dqb);
#else
            score_row(Ha, k, qb, v, a);
            for (int j = 0; j < Ha; j++) {
                rg_real dpre = dscore * v[j] * (1 - a[j] * a[j]);
                dv[j] += dscore * a[j];
                dk[j] += dpre;
                dqb[j] += dpre;
            }
#endif
        }
    }
}
