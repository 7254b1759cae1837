/* discriminator.c -- D of docs/model.md §4, forward and backward. */
#include "discriminator.h"
#include "blas.h"
#include "kern.h"
#include "lstm.h"

#include <string.h>

static size_t disc_acts_walk(disc_acts *a, const rg_dims *d, int B, int T, rg_real *mem)
{
    size_t n = 0, tb = (size_t)T * B, H = (size_t)d->hdisc;
#define SLOT(ptr, count) RG_SLOT(mem, n, ptr, count)
    SLOT(a->gates_f, tb * 4 * H);
    SLOT(a->gates_b, tb * 4 * H);
    SLOT(a->c_f, tb * H);
    SLOT(a->c_b, tb * H);
    SLOT(a->h_f, tb * H);
    SLOT(a->h_b, tb * H);
    SLOT(a->phi, (size_t)B * 2 * H);
    SLOT(a->logit_b, (size_t)B);
    SLOT(a->logit_m, (size_t)B * (d->N + 1));
    SLOT(a->v, d->disc_vel ? tb * d->D : 0);
    size_t pk = B > RG_GEMV_MAX_ROWS ? rg_pack_len(4 * d->hdisc, d->hdisc) : 0;
    SLOT(a->pk_f, pk);
    SLOT(a->pk_b, pk);
#undef SLOT
    return n;
}

size_t disc_acts_size(const rg_dims *d, int max_b, int max_t)
{
    disc_acts a;
    return disc_acts_walk(&a, d, max_b, max_t, NULL);
}

void disc_acts_bind(disc_acts *a, const rg_dims *d, int max_b, int max_t, rg_real *mem)
{
    memset(a, 0, sizeof *a);
    a->max_b = max_b;
    a->max_t = max_t;
    disc_acts_walk(a, d, max_b, max_t, mem);
    if (max_b <= RG_GEMV_MAX_ROWS)
        a->pk_f = a->pk_b = NULL;
    if (!d->disc_vel)
        a->v = NULL;
}

/* v_t = x_t - x_{t-1} over [T][B][D], v_1 = 0: the velocity D reads with
 * d->disc_vel, from the same normalised features as its pose input. */
static void disc_velocity(int BD, int T, const rg_real *x, rg_real *v)
{
    memset(v, 0, (size_t)BD * sizeof *v);
    for (size_t i = (size_t)BD; i < (size_t)T * BD; i++)
        v[i] = x[i] - x[i - BD];
}

/* Its backward: dx_t += dv_t - dv_{t+1} (v_1 is a constant). */
static void disc_velocity_backward(int BD, int T, const rg_real *dv, rg_real *dx)
{
    for (size_t i = (size_t)BD; i < (size_t)T * BD; i++) {
        dx[i] += dv[i];
        dx[i - BD] -= dv[i];
    }
}

/* One direction of the BiLSTM; dir = +1 reads x_1..x_T, -1 reads x_T..x_1.
 * pk (B > RG_GEMV_MAX_ROWS): room for W_hh packed, whose per-step product
 * then runs in kern.h's small-M kernel. */
static void disc_lstm_forward(const rg_lstm_w *w, const rg_real *wv, const rg_dims *d, int B,
                              int T, const rg_real *x, const rg_real *v, rg_real *gates, rg_real *c,
                              rg_real *h, int dir, rg_real *pk)
{
    int H = d->hdisc, G = 4 * H;
    lstm_input_forward(w, d->D, H, T * B, x, d->D, gates);
    if (wv) /* gates += v W_vel^T */
        rg_matmul_xwt(T * B, G, d->D, v, d->D, wv, 1, gates, G);
    if (B <= RG_GEMV_MAX_ROWS)
        pk = NULL;
    if (pk)
        rg_pack(G, H, w->w_hh, H, pk);
    for (int i = 0; i < T; i++) {
        int t = dir > 0 ? i : T - 1 - i, tp = t - dir;
        size_t row = (size_t)t * B, prow = (size_t)tp * B;
        const rg_real *h_prev = i ? h + prow * H : NULL;
        if (pk && h_prev)
            rg_kern->xwt_packed(B, 0, G, H, h_prev, H, pk, 1, gates + row * G, G);
        lstm_step_forward(w, H, B, gates + row * G, pk ? NULL : h_prev, H,
                          i ? c + prow * H : NULL, c + row * H, h + row * H, H);
    }
}

void disc_forward(const rg_weights *w, const rg_dims *d, disc_acts *a, int B, int T,
                  const rg_real *x)
{
    int H = d->hdisc, N1 = d->N + 1;
    a->x = x;
    if (d->disc_vel)
        disc_velocity(B * d->D, T, x, a->v);
    disc_lstm_forward(&w->disc_fwd, w->disc_fwd_wv, d, B, T, x, a->v, a->gates_f, a->c_f, a->h_f,
                      +1, a->pk_f);
    disc_lstm_forward(&w->disc_bwd, w->disc_bwd_wv, d, B, T, x, a->v, a->gates_b, a->c_b, a->h_b,
                      -1, a->pk_b);
    for (int b = 0; b < B; b++) {
        rg_real *phi = a->phi + (size_t)b * 2 * H;
        memcpy(phi, a->h_f + ((size_t)(T - 1) * B + b) * H, (size_t)H * sizeof *phi);
        memcpy(phi + H, a->h_b + (size_t)b * H, (size_t)H * sizeof *phi);
        a->logit_b[b] = w->db_b[0];
        for (int j = 0; j < 2 * H; j++)
            a->logit_b[b] += w->db_w[j] * phi[j];
        memcpy(a->logit_m + (size_t)b * N1, w->dm_b, (size_t)N1 * sizeof *a->logit_m);
    }
    rg_matmul_xwt(B, N1, 2 * H, a->phi, 2 * H, w->dm_w, 1, a->logit_m, N1);
}

static size_t disc_grads_walk(disc_grads *g, const rg_dims *d, int B, int T, rg_real *mem)
{
    size_t n = 0, tb = (size_t)T * B, H = (size_t)d->hdisc;
#define SLOT(ptr, count) RG_SLOT(mem, n, ptr, count)
    SLOT(g->dz_f, tb * 4 * H);
    SLOT(g->dz_b, tb * 4 * H);
    SLOT(g->dh[0], (size_t)B * H);
    SLOT(g->dh[1], (size_t)B * H);
    SLOT(g->dc, (size_t)B * H);
    SLOT(g->dphi, (size_t)B * 2 * H);
    SLOT(g->dv, d->disc_vel ? tb * d->D : 0);
    size_t pk = B > RG_GEMV_MAX_ROWS ? rg_pack_len((int)H, 4 * (int)H) : 0;
    SLOT(g->pk_f_t, pk);
    SLOT(g->pk_b_t, pk);
#undef SLOT
    return n;
}

size_t disc_grads_size(const rg_dims *d, int max_b, int max_t)
{
    disc_grads g;
    return disc_grads_walk(&g, d, max_b, max_t, NULL);
}

void disc_grads_bind(disc_grads *g, const rg_dims *d, int max_b, int max_t, rg_real *mem)
{
    memset(g, 0, sizeof *g);
    disc_grads_walk(g, d, max_b, max_t, mem);
    if (max_b <= RG_GEMV_MAX_ROWS)
        g->pk_f_t = g->pk_b_t = NULL;
    if (!d->disc_vel)
        g->dv = NULL;
}

/* Backward through one direction.  The gradient enters at the direction's
 * last step (t_last) through dphi's columns [off, off + H). */
static void disc_lstm_backward(const rg_lstm_w *w, rg_lstm_w *gw, const rg_dims *d,
                               disc_grads *g, int B, int T, const rg_real *gates,
                               const rg_real *c, const rg_real *h, rg_real *dz, int dir, int off,
                               rg_real *pk)
{
    int H = d->hdisc, G = 4 * H;
    size_t bh = (size_t)B * H;
    if (B <= RG_GEMV_MAX_ROWS) /* pk: room for W_hh^T packed, as the forward's */
        pk = NULL;
    if (pk)
        rg_pack_t(H, G, w->w_hh, H, pk);
    for (int b = 0; b < B; b++)
        memcpy(g->dh[0] + (size_t)b * H, g->dphi + (size_t)b * 2 * H + off,
               (size_t)H * sizeof(rg_real));
    memset(g->dc, 0, bh * sizeof(rg_real));
    for (int i = T - 1; i >= 0; i--) { /* i counts this direction's steps */
        int t = dir > 0 ? i : T - 1 - i, tp = t - dir;
        size_t row = (size_t)t * B, prow = (size_t)tp * B;
        rg_real *dh = g->dh[(T - 1 - i) & 1], *dh_prev = g->dh[(T - i) & 1];
        if (i)
            memset(dh_prev, 0, bh * sizeof(rg_real));
        const rg_real *h_prev = i ? h + prow * H : NULL;
        lstm_step_backward(w, NULL, H, B, gates + row * G, i ? c + prow * H : NULL, c + row * H,
                           pk ? NULL : h_prev, H, dh, H, g->dc, dz + row * G,
                           i ? dh_prev : NULL);
        if (pk && h_prev) /* dh_prev += dz W_hh */
            rg_kern->xwt_packed(B, 0, H, G, dz + row * G, G, pk, 1, dh_prev, H);
    }
    if (!gw)
        return;
    /* dW_hh in one product: the forward direction's step t read h_{t-1}, the
     * backward direction's read h_{t+1} */
    size_t tail = (size_t)(T - 1) * B;
    if (dir > 0)
        lstm_hh_backward(gw, H, (int)tail, dz + (size_t)B * G, h, H);
    else
        lstm_hh_backward(gw, H, (int)tail, dz, h + (size_t)B * H, H);
}

void disc_backward(const rg_weights *w, rg_weights *gw, const rg_dims *d, const disc_acts *a,
                   disc_grads *g, int B, int T, const rg_real *dlb, const rg_real *dlm,
                   rg_real *dx)
{
    int H = d->hdisc, N1 = d->N + 1, D = d->D;
    for (int b = 0; b < B; b++)
        for (int j = 0; j < 2 * H; j++)
            g->dphi[(size_t)b * 2 * H + j] = dlb[b] * w->db_w[j];
    rg_gemm(0, 0, B, 2 * H, N1, 1, dlm, N1, w->dm_w, 2 * H, 1, g->dphi, 2 * H);
    rg_weights *pw = gw;
    if (pw) {
        for (int b = 0; b < B; b++) {
            const rg_real *phi = a->phi + (size_t)b * 2 * H;
            for (int j = 0; j < 2 * H; j++)
                pw->db_w[j] += dlb[b] * phi[j];
            pw->db_b[0] += dlb[b];
            for (int k = 0; k < N1; k++)
                pw->dm_b[k] += dlm[(size_t)b * N1 + k];
        }
        rg_wgrad(B, N1, 2 * H, dlm, N1, a->phi, 2 * H, pw->dm_w, 2 * H);
    }
    disc_lstm_backward(&w->disc_fwd, pw ? &pw->disc_fwd : NULL, d, g, B, T, a->gates_f, a->c_f,
                       a->h_f, g->dz_f, +1, 0, g->pk_f_t);
    disc_lstm_backward(&w->disc_bwd, pw ? &pw->disc_bwd : NULL, d, g, B, T, a->gates_b, a->c_b,
                       a->h_b, g->dz_b, -1, H, g->pk_b_t);
    size_t tb = (size_t)T * B;
    if (pw) {
        lstm_input_backward(&w->disc_fwd, &pw->disc_fwd, D, H, (int)tb, a->x, D, g->dz_f, NULL,
                            0, 0);
        lstm_input_backward(&w->disc_bwd, &pw->disc_bwd, D, H, (int)tb, a->x, D, g->dz_b, NULL,
                            0, 0);
        if (d->disc_vel) { /* dW_vel += dz^T v */
            rg_wgrad((int)tb, 4 * H, D, g->dz_f, 4 * H, a->v, D, pw->disc_fwd_wv, D);
            rg_wgrad((int)tb, 4 * H, D, g->dz_b, 4 * H, a->v, D, pw->disc_bwd_wv, D);
        }
    }
    if (dx) {
        lstm_input_backward(&w->disc_fwd, NULL, D, H, (int)tb, NULL, 0, g->dz_f, dx, D, 0);
        lstm_input_backward(&w->disc_bwd, NULL, D, H, (int)tb, NULL, 0, g->dz_b, dx, D, 1);
        if (d->disc_vel) { /* dv = dz W_vel over both directions, then into dx */
            rg_gemm(0, 0, (int)tb, D, 4 * H, 1, g->dz_f, 4 * H, w->disc_fwd_wv, D, 0, g->dv, D);
            rg_gemm(0, 0, (int)tb, D, 4 * H, 1, g->dz_b, 4 * H, w->disc_bwd_wv, D, 1, g->dv, D);
            disc_velocity_backward(B * D, T, g->dv, dx);
        }
    }
}
