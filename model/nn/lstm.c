/* lstm.c -- LSTM cell forward and backward (docs/model.md §3). */
#include "lstm.h"
#include "model.h"
#include "blas.h"
#include "kern.h"
#include "mathx.h"

#include <string.h>

void lstm_input_forward(const rg_lstm_w *w, int in, int H, int n, const rg_real *x, int ldx,
                        rg_real *z)
{
    int G = 4 * H;
    for (int r = 0; r < n; r++)
        memcpy(z + (size_t)r * G, w->b, (size_t)G * sizeof *z);
    rg_matmul_xwt(n, G, in, x, ldx, w->w_ih, 1, z, G);
}

/* The cell once z holds all four gates' pre-activations. */
static void lstm_cell_forward(int H, int B, rg_real *z, const rg_real *c_prev, rg_real *c,
                              rg_real *h, int ldh)
{
    int G = 4 * H;
    for (int b = 0; b < B; b++) {
        rg_real *zb = z + (size_t)b * G;
        rg_real *cb = c + (size_t)b * H;
        rg_real *hb = h + (size_t)b * ldh;
        const rg_real *cp = c_prev ? c_prev + (size_t)b * H : NULL;
        rg_sigmoid_v(zb, H);         /* i */
        rg_sigmoid_v(zb + H, H);     /* f */
        rg_tanh_v(zb + 2 * H, H);    /* g */
        rg_sigmoid_v(zb + 3 * H, H); /* o */
        for (int j = 0; j < H; j++)
            cb[j] = (cp ? zb[H + j] * cp[j] : 0) + zb[j] * zb[2 * H + j];
        for (int j = 0; j < H; j++)
            hb[j] = cb[j];
        rg_tanh_v(hb, H);
        for (int j = 0; j < H; j++)
            hb[j] *= zb[3 * H + j];
    }
}

void lstm_step_forward(const rg_lstm_w *w, int H, int B, rg_real *z, const rg_real *h_prev,
                       int ldh_prev, const rg_real *c_prev, rg_real *c, rg_real *h, int ldh)
{
    if (h_prev)
        rg_matmul_xwt(B, 4 * H, H, h_prev, ldh_prev, w->w_hh, 1, z, 4 * H);
    lstm_cell_forward(H, B, z, c_prev, c, h, ldh);
}

void lstm_step_forward_bf16(const rg_bf16 *w_hh, int H, int B, rg_real *z, const rg_real *h_prev,
                            int ldh_prev, const rg_real *c_prev, rg_real *c, rg_real *h, int ldh)
{
    if (h_prev)
        rg_matmul_xwt_bf16(B, 4 * H, H, h_prev, ldh_prev, w_hh, 1, z, 4 * H);
    lstm_cell_forward(H, B, z, c_prev, c, h, ldh);
}

void lstm_step_forward_i8(const rg_i8_mat *w_hh, int H, int B, rg_real *z, const rg_real *h_prev,
                          int ldh_prev, const rg_real *c_prev, rg_real *c, rg_real *h, int ldh)
{
    if (h_prev)
        rg_i8_xwt(B, 0, 4 * H, 0, h_prev, ldh_prev, w_hh, 1, z, 4 * H);
    lstm_cell_forward(H, B, z, c_prev, c, h, ldh);
}

void lstm_step_backward(const rg_lstm_w *w, rg_lstm_w *g, int H, int B, const rg_real *gates,
                        const rg_real *c_prev, const rg_real *c, const rg_real *h_prev,
                        int ldh_prev, const rg_real *dh, int ldh, rg_real *dc, rg_real *dz,
                        rg_real *dh_prev)
{
    int G = 4 * H;
    for (int b = 0; b < B; b++) {
        const rg_real *gb = gates + (size_t)b * G;
        const rg_real *cb = c + (size_t)b * H;
        const rg_real *cp = c_prev ? c_prev + (size_t)b * H : NULL;
        const rg_real *dhb = dh + (size_t)b * ldh;
        rg_real *dcb = dc + (size_t)b * H;
        rg_real *dzb = dz + (size_t)b * G;
        /* tanh(c) goes where dz's output-gate part will be: each j reads
         * its tc there before writing dzb[3H + j] (no stack array) */
        rg_real *tcv = dzb + 3 * H;
        memcpy(tcv, cb, (size_t)H * sizeof *tcv);
        rg_tanh_v(tcv, H);
        rg_kern->lstm_cell_backward(H, gb, cp, dhb, dcb, dzb);
    }
    if (!h_prev)
        return;
    /* dW_hh[4H][H] += dz^T h_prev ; dh_prev[B][H] += dz W_hh */
    if (g)
        rg_wgrad(B, G, H, dz, G, h_prev, ldh_prev, g->w_hh, H);
    rg_gemm(0, 0, B, H, G, 1, dz, G, w->w_hh, H, 1, dh_prev, ldh_prev);
}

void lstm_hh_backward(rg_lstm_w *g, int H, int n, const rg_real *dz, const rg_real *h_prev,
                      int ldh_prev)
{
    if (n > 0)
        rg_wgrad(n, 4 * H, H, dz, 4 * H, h_prev, ldh_prev, g->w_hh, H);
}

void lstm_input_backward(const rg_lstm_w *w, rg_lstm_w *g, int in, int H, int n,
                         const rg_real *x, int ldx, const rg_real *dz, rg_real *dx, int lddx,
                         rg_real beta)
{
    int G = 4 * H;
    if (g) {
        rg_wgrad(n, G, in, dz, G, x, ldx, g->w_ih, in);
        for (int r = 0; r < n; r++)
            for (int j = 0; j < G; j++)
                g->b[j] += dz[(size_t)r * G + j];
    }
    if (dx)
        rg_xw(n, in, G, dz, G, w->w_ih, in, beta != 0, dx, lddx);
}
