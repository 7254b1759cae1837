/* attention.c -- additive attention, forward and backward (docs/model.md §3.3). */
#include "attention.h"
#include "kern.h"
#include "mathx.h"

#include <string.h>

/* The score, the context sum and their backward are the kernels of kern.h:
 * AVX-512, AVX2 + FMA or portable C, whichever rg_kernels_init chose. */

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
            al[s] = k->att_score(Ha, keys + ((size_t)s * B + b) * Ha, qb, v);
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
            k->axpy(E, al[s], henc + ((size_t)s * B + b) * E, rb);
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
            kn->score_backward(Ha, k, qb, v, dscore, dv, dk, dqb);
        }
    }
}
