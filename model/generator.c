/* generator.c -- G forward (and, in generator_backward.c, backward). */
#include "generator.h"
#include "attention.h"
#include "blas.h"
#include "lstm.h"

#include <string.h>

/* Walks the buffers of a gen_acts in one order: counts their values when
 * mem is NULL, points them into mem otherwise. */
static size_t gen_acts_walk(gen_acts *a, const rg_dims *d, int B, int T, rg_real *mem)
{
    size_t n = 0, tb = (size_t)T * B;
#define SLOT(ptr, count)                                                                 \
    do {                                                                                 \
        if (mem)                                                                         \
            (ptr) = mem + n;                                                             \
        n += (count);                                                                    \
    } while (0)
    for (int k = 0; k < d->K; k++) {
        SLOT(a->part_x[k], tb * d->part_in[k]);
        SLOT(a->enc_gates[k], tb * 4 * d->he);
        SLOT(a->enc_c[k], tb * d->he);
    }
    SLOT(a->henc, tb * d->E);
    SLOT(a->keys, tb * d->ha);
    SLOT(a->q, tb * d->ha);
    SLOT(a->alpha, tb * T);
    SLOT(a->u, tb * (d->D + d->E));
    SLOT(a->dec_gates, tb * 4 * d->hd);
    SLOT(a->dec_c, tb * d->hd);
    SLOT(a->dec_h, tb * d->hd);
    SLOT(a->xhat, tb * d->D);
    SLOT(a->x0, (size_t)B * d->D);
#undef SLOT
    return n;
}

size_t gen_acts_size(const rg_dims *d, int max_b, int max_t)
{
    gen_acts a;
    return gen_acts_walk(&a, d, max_b, max_t, NULL);
}

void gen_acts_bind(gen_acts *a, const rg_dims *d, int max_b, int max_t, rg_real *mem)
{
    memset(a, 0, sizeof *a);
    a->max_b = max_b;
    a->max_t = max_t;
    gen_acts_walk(a, d, max_b, max_t, mem);
}

/* Part k's LSTM over all frames; its states land in henc at column k·He. */
static void encoder_part_forward(const rg_lstm_w *w, const rg_dims *d, gen_acts *a, int k, int B,
                                 int T, const rg_real *xa)
{
    int in = d->part_in[k], H = d->he, G = 4 * H, E = d->E;
    size_t tb = (size_t)T * B;
    rg_real *px = a->part_x[k];
    for (size_t r = 0; r < tb; r++)
        for (int i = 0; i < in / 3; i++)
            memcpy(px + r * in + 3 * i, xa + r * d->D + 3 * (size_t)d->part_joint[k][i],
                   3 * sizeof *px);
    lstm_input_forward(w, in, H, (int)tb, px, in, a->enc_gates[k]);
    for (int t = 0; t < T; t++) {
        size_t row = (size_t)t * B;
        const rg_real *h_prev = t ? a->henc + (row - B) * E + (size_t)k * H : NULL;
        const rg_real *c_prev = t ? a->enc_c[k] + (row - B) * H : NULL;
        lstm_step_forward(w, H, B, a->enc_gates[k] + row * G, h_prev, E, c_prev,
                          a->enc_c[k] + row * H, a->henc + row * E + (size_t)k * H, E);
    }
}

static void decoder_forward(const rg_weights *w, const rg_dims *d, gen_acts *a, int B, int T,
                            int causal)
{
    const int D = d->D, E = d->E, U = D + E, Hd = d->hd, Ha = d->ha, G = 4 * Hd;
    for (int t = 0; t < T; t++) {
        size_t row = (size_t)t * B;
        rg_real *u = a->u + row * U, *q = a->q + row * Ha;
        const rg_real *h_prev = t ? a->dec_h + (row - B) * Hd : NULL;
        const rg_real *x_prev = t ? a->xhat + (row - B) * D : a->x0;
        if (h_prev)
            rg_matmul_xwt(B, Ha, Hd, h_prev, Hd, w->att_wd, 0, q, Ha);
        else
            memset(q, 0, (size_t)B * Ha * sizeof *q);
        att_dims ad = {T, B, causal ? t + 1 : T, Ha, E};
        att_step_forward(&ad, a->keys, a->henc, q, w->att_v, a->alpha + row * T, u + D, U);
        for (int b = 0; b < B; b++)
            memcpy(u + (size_t)b * U, x_prev + (size_t)b * D, (size_t)D * sizeof *u);
        rg_real *z = a->dec_gates + row * G;
        lstm_input_forward(&w->dec, U, Hd, B, u, U, z);
        lstm_step_forward(&w->dec, Hd, B, z, h_prev, Hd, t ? a->dec_c + (row - B) * Hd : NULL,
                          a->dec_c + row * Hd, a->dec_h + row * Hd, Hd);
        rg_real *x = a->xhat + row * D;
        for (int b = 0; b < B; b++)
            memcpy(x + (size_t)b * D, w->out_b, (size_t)D * sizeof *x);
        rg_matmul_xwt(B, D, Hd, a->dec_h + row * Hd, Hd, w->out_w, 1, x, D);
    }
}

void gen_forward(const rg_weights *w, const rg_dims *d, gen_acts *a, int B, int T,
                 const rg_real *xa, const rg_real *x0, int causal)
{
    for (int k = 0; k < d->K; k++)
        encoder_part_forward(&w->enc[k], d, a, k, B, T, xa);
    size_t tb = (size_t)T * B;
    for (size_t r = 0; r < tb; r++)
        memcpy(a->keys + r * d->ha, w->att_b, (size_t)d->ha * sizeof *a->keys);
    rg_matmul_xwt((int)tb, d->ha, d->E, a->henc, d->E, w->att_wh, 1, a->keys, d->ha);
    if (x0)
        memcpy(a->x0, x0, (size_t)B * d->D * sizeof *a->x0);
    else
        memset(a->x0, 0, (size_t)B * d->D * sizeof *a->x0);
    decoder_forward(w, d, a, B, T, causal);
}
