/* attention.c -- additive attention, forward and backward (docs/model.md §3.3). */
#include "attention.h"
#include "kern.h"
#include "mathx.h"

#include <string.h>

/* The score, the context sum and their backward are the kernels of kern.h:
 * AVX-512, AVX2 + FMA or portable C, whichever rg_kernels_init chose. */

/* The rows of s + ATT_PF, fetched ahead of their use.  At each step the
 * forward and the backward read every (s, b) row of keys, dkeys, henc and
 * dhenc: [T][B][.] arrays of 1-2 MB a training worker, past L2, in runs
 * of 0.7-1.2 KB that jump B rows from one s to the next, which the
 * hardware prefetchers do not follow.  Two rows ahead measured as one
 * (four: slower); no bits change (docs/performance.md, step 11). */
#define ATT_PF 2
static inline void prefetch_row(const rg_real *p, int n)
{
    for (int o = 0; o < n; o += 64 / (int)sizeof *p)
        __builtin_prefetch(p + o);
}

void att_step_forward(const att_dims *d, const rg_real *keys, const rg_real *henc,
                      const rg_real *q, const rg_real *v, rg_real *alpha, rg_real *r, int ldr)
{
    const rg_kern_ops *k = rg_kern;
    const int T = d->T, B = d->B, S = d->S, Ha = d->Ha, E = d->E;
    for (int b = 0; b < B; b++) {
        rg_real *al = alpha + (size_t)b * T;
        const rg_real *qb = q + (size_t)b * Ha;
        rg_real mx = 0;
        for (int s = 0; s < S; s++) {
            const rg_real *ks = keys + ((size_t)s * B + b) * Ha;
            if (s + ATT_PF < S)
                prefetch_row(ks + (size_t)ATT_PF * B * Ha, Ha);
            al[s] = k->att_score(Ha, ks, qb, v);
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
            if (s + ATT_PF < S)
                prefetch_row(h + (size_t)ATT_PF * B * E, E);
            k->axpy(E, al[s], h, rb);
        }
    }
}

void att_step_backward(const att_dims *d, const rg_real *keys, const rg_real *henc,
                       const rg_real *q, const rg_real *v, const rg_real *alpha,
                       const rg_real *dr, int ldr, rg_real *dkeys, rg_real *dhenc, rg_real *dq,
                       rg_real *dv, rg_real *dalpha, const rg_real *dalpha_direct)
{
    const rg_kern_ops *kn = rg_kern;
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
            if (s + ATT_PF < S) {
                prefetch_row(h + (size_t)ATT_PF * B * E, E);
                prefetch_row(dh + (size_t)ATT_PF * B * E, E);
            }
            rg_real da = kn->dot_axpy(E, drb, h, al[s], dh);
            if (dalpha_direct)
                da += dalpha_direct[s];
            dalpha[s] = da;
            dot += al[s] * da;
        }
        for (int s = 0; s < S; s++) {
            rg_real dscore = al[s] * (dalpha[s] - dot);
            const rg_real *k = keys + ((size_t)s * B + b) * Ha;
            rg_real *dk = dkeys + ((size_t)s * B + b) * Ha;
            if (s + ATT_PF < S) {
                prefetch_row(k + (size_t)ATT_PF * B * Ha, Ha);
                prefetch_row(dk + (size_t)ATT_PF * B * Ha, Ha);
            }
            kn->score_backward(Ha, k, qb, v, dscore, dv, dk, dqb);
        }
    }
}

void att_fold_preroll(int K, int T, const rg_real *in, rg_real *out)
{
    out[0] = 0;
    for (int s = 0; s <= K; s++)
        out[0] += in[s];
    for (int s = 1; s < T; s++)
        out[s] = in[K + s];
}
