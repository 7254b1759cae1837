/* attention.c -- additive attention, forward and backward (model.md §3). */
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

void att_step_forward(const att_dims *d, const rg_real *keys, const rg_real *henc,
                      const rg_real *q, const rg_real *v, rg_real *alpha, rg_real *r, int ldr)
{
    rg_real a[ATT_MAX_HA];
    const int T = d->T, B = d->B, S = d->S, Ha = d->Ha, E = d->E;
    for (int b = 0; b < B; b++) {
        rg_real *al = alpha + (size_t)b * T;
        const rg_real *qb = q + (size_t)b * Ha;
        rg_real mx = 0;
        for (int s = 0; s < S; s++) {
            al[s] = score_row(Ha, keys + ((size_t)s * B + b) * Ha, qb, v, a);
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
        for (int s = 0; s < S; s++) {
            const rg_real *h = henc + ((size_t)s * B + b) * E;
            for (int e = 0; e < E; e++)
                rb[e] += al[s] * h[e];
        }
    }
}

void att_step_backward(const att_dims *d, const rg_real *keys, const rg_real *henc,
                       const rg_real *q, const rg_real *v, const rg_real *alpha,
                       const rg_real *dr, int ldr, rg_real *dkeys, rg_real *dhenc, rg_real *dq,
                       rg_real *dv, rg_real *dalpha)
{
    rg_real a[ATT_MAX_HA];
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
            rg_real da = 0;
            for (int e = 0; e < E; e++) {
                da += drb[e] * h[e];
                dh[e] += al[s] * drb[e];
            }
            dalpha[s] = da;
            dot += al[s] * da;
        }
        for (int s = 0; s < S; s++) {
            rg_real dscore = al[s] * (dalpha[s] - dot);
            const rg_real *k = keys + ((size_t)s * B + b) * Ha;
            rg_real *dk = dkeys + ((size_t)s * B + b) * Ha;
            score_row(Ha, k, qb, v, a);
            for (int j = 0; j < Ha; j++) {
                rg_real dpre = dscore * v[j] * (1 - a[j] * a[j]);
                dv[j] += dscore * a[j];
                dk[j] += dpre;
                dqb[j] += dpre;
            }
        }
    }
}
