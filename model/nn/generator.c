/* generator.c -- G of docs/model.md §3, forward and backward. */
#include "generator.h"
#include "attention.h"
#include "blas.h"
#include "kern.h"
#include "lstm.h"

#include <string.h>

/* Walks the buffers of a gen_acts in one order: counts their values when
 * mem is NULL, points them into mem otherwise. */
static size_t gen_acts_walk(gen_acts *a, const rg_dims *d, int B, int T, rg_real *mem)
{
    size_t n = 0, tb = (size_t)T * B;
#define SLOT(ptr, count) RG_SLOT(mem, n, ptr, count)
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
    SLOT(a->enc_proj, (size_t)T * (B < RG_GEMV_MAX_ROWS ? B : RG_GEMV_MAX_ROWS) * 4 * d->hd);
    SLOT(a->wx_t, (size_t)d->D * 4 * d->hd);
    SLOT(a->dec_gates, tb * 4 * d->hd);
    SLOT(a->dec_c, tb * d->hd);
    SLOT(a->dec_h, tb * d->hd);
    SLOT(a->xhat, tb * d->D);
    SLOT(a->x0, (size_t)B * d->D);
    SLOT(a->z, (size_t)B * d->nz);
    SLOT(a->zg, d->nz ? (size_t)B * 4 * d->hd : 0);
    SLOT(a->xin, (size_t)B * d->D);
    const int packed = B > RG_GEMV_MAX_ROWS, G = 4 * d->hd;
    SLOT(a->pk_whh, packed ? rg_pack_len(G, d->hd) : 0);
    SLOT(a->pk_wih, packed ? rg_pack_len(G, d->D + d->E) : 0);
    SLOT(a->pk_wd, packed ? rg_pack_len(d->ha, d->hd) : 0);
    SLOT(a->pk_out, packed ? rg_pack_len(d->D, d->hd) : 0);
    for (int k = 0; k < d->K; k++)
        SLOT(a->pk_enc[k], packed ? rg_pack_len(4 * d->he, d->he) : 0);
    SLOT(a->adelta, d->skip ? tb * d->D : 0);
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
    if (max_b <= RG_GEMV_MAX_ROWS) {
        a->pk_whh = a->pk_wih = a->pk_wd = a->pk_out = NULL;
        memset(a->pk_enc, 0, sizeof a->pk_enc);
    }
}

/* Y (+)= X W^T, M rows.  At int8 one row at a time at every M (the BLAS's
 * GEMV, whose row does not depend on M), where f32 takes SGEMM above
 * RG_GEMV_MAX_ROWS rows: int8 rounds the next products' inputs to 255
 * levels, so a float difference between batch sizes here would now and
 * then move a level and the answer by far more than its own rounding. */
static void xwt_rows(const gen_acts *a, int M, int N, int K, const rg_real *X, int ldx,
                     const rg_real *W, rg_real beta, rg_real *Y, int ldy)
{
    if (!a->i8 || M <= RG_GEMV_MAX_ROWS) {
        rg_matmul_xwt(M, N, K, X, ldx, W, beta, Y, ldy);
        return;
    }
    for (int r = 0; r < M; r++)
        rg_matmul_xwt(1, N, K, X + (size_t)r * ldx, ldx, W, beta, Y + (size_t)r * ldy, ldy);
}

/* Y += X W^T over all T frames of B windows (X [T][B][ldx], Y [T][B][ldy],
 * time-major), one SGEMM of T rows per window: at int8, so that a window's
 * rows are the same sums whatever B (one SGEMM over T B rows blocks its
 * rows by M, and its bits for a row depend on it). */
static void win_xwt(int B, int T, int N, int K, const rg_real *X, int ldx, const rg_real *W,
                    rg_real *Y, int ldy)
{
    for (int b = 0; b < B; b++)
        rg_matmul_xwt(T, N, K, X + (size_t)b * ldx, B * ldx, W, 1, Y + (size_t)b * ldy, B * ldy);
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
    if (a->i8) /* per window (win_xwt) */
        for (size_t r = 0; r < tb; r++)
            memcpy(a->enc_gates[k] + r * G, w->b, (size_t)G * sizeof *a->enc_gates[k]);
    if (a->i8)
        win_xwt(B, T, G, in, px, in, w->w_ih, a->enc_gates[k], G);
    else
        lstm_input_forward(w, in, H, (int)tb, px, in, a->enc_gates[k]);
    /* a batch's per-step W_hh product by the packed kernel (gen_acts); at
     * int8 row by row (xwt_rows) */
    rg_real *pk = B > RG_GEMV_MAX_ROWS && !a->i8 ? a->pk_enc[k] : NULL;
    if (pk)
        rg_pack(G, H, w->w_hh, H, pk);
    for (int t = 0; t < T; t++) {
        size_t row = (size_t)t * B;
        const rg_real *h_prev = t ? a->henc + (row - B) * E + (size_t)k * H : NULL;
        const rg_real *c_prev = t ? a->enc_c[k] + (row - B) * H : NULL;
        rg_real *z = a->enc_gates[k] + row * G;
        if (pk && h_prev)
            rg_kern->xwt_packed(B, 0, G, H, h_prev, E, pk, 1, z, G);
        else if (a->i8 && h_prev) /* the int8 copy: each row of h the same sums at every B */
            rg_i8_xwt(B, 0, G, 0, h_prev, E, &a->i8->enc_whh[k], 1, z, G);
        lstm_step_forward(w, H, B, z, pk || a->i8 ? NULL : h_prev, E, c_prev,
                          a->enc_c[k] + row * H, a->henc + row * E + (size_t)k * H, E);
    }
}

/* The decoder's input gates z = b + W_ih [x̂_{t-1} ; r_t] for a few rows.
 * Since r_t = Σ_s α(s, t) h_s, the r part is Σ_s α(s, t) (W_ih[:, D:] h_s):
 * enc_proj holds W_ih[:, D:] h_s for every frame, made once per sequence by
 * one matrix product.  Each step then reads that T x 4Hd block instead of
 * the 4Hd x E block of W_ih, which for one sequence is what bounds the step
 * (docs/performance.md).  The x part reads wx_t, W_ih[:, :D] copied once
 * per sequence into contiguous rows: in place its rows of D values at
 * stride D + E took twice as long.  The sums are the same up to rounding. */
/* The x part alone: z = b + W_ih[:, :D] x̂_{t-1}, which needs no attention
 * (a split step runs it beside q, par.h). */
static void decoder_input_x(const rg_weights *w, const rg_dims *d, const gen_acts *a, int B,
                            const rg_real *x_prev, rg_real *z)
{
    const int D = d->D, G = 4 * d->hd;
    for (int b = 0; b < B; b++) {
        rg_real *zb = z + (size_t)b * G;
        memcpy(zb, w->dec.b, (size_t)G * sizeof *zb);
        rg_gemv_t(D, G, a->wx_t, G, x_prev + (size_t)b * D, zb);
    }
}

/* x_done: decoder_input_x already ran on z.  Each row's operations are the
 * same either way, in the same order. */
static void decoder_input_few(const rg_weights *w, const rg_dims *d, const gen_acts *a, int B,
                              int T, int S, const rg_real *alpha, const rg_real *x_prev,
                              rg_real *z, int x_done)
{
    const int G = 4 * d->hd;
    if (!x_done)
        decoder_input_x(w, d, a, B, x_prev, z);
    for (int b = 0; b < B; b++)
        rg_gemv_t(S, G, a->enc_proj + (size_t)b * G, (size_t)B * G, alpha + (size_t)b * T,
                  z + (size_t)b * G);
}

/* One decoder step's products of h_{t-1} split over a team (gen_acts.par):
 * first q = W_d h_{t-1}, then, once the gates hold their input part,
 * z += W_hh h_{t-1}; each by output rows, each part the same call as the
 * whole product on fewer rows (beta and all), in chunks of a multiple of 4
 * rows so that a four-rows-at-a-time GEMV puts each row in the same group.
 * A row's sum is then made exactly as in one call, whichever thread runs
 * its chunk.  (Computing W_hh h_{t-1} apart, alongside q, and adding it to
 * z later would save a join per step, but it is not the same sum: OpenBLAS
 * adds a row's k tail straight into y when K is not a multiple of 4, the
 * bf16 GEMV each 512-value chunk.)  The chunks: the caller takes them from
 * the first rows, the helper from the last (par.h), so the split moves to
 * whoever is ahead. */
/* One per-step weight matrix [N][K] in the forms a step may read it: w32
 * as stored (BLAS), p32 packed (rg_pack), p16 packed bf16 (rg_pack16; both
 * only for B > RG_GEMV_MAX_ROWS), w16 plain bf16 (the GEMV), w8 int8 (the
 * int8 GEMV, at every B).  The first of w8, p16, p32, w16 that is set is
 * used, else w32. */
typedef struct dec_w {
    const rg_real *w32, *p32;
    const rg_bf16 *w16, *p16;
    const rg_i8_mat *w8;
    int rows; /* w32 one row at a time at every B (int8's W_out, xwt_rows) */
} dec_w;

/* Y[B][N] (+)= X W^T over output columns [n0, n1) of W (Y from column 0). */
static void dec_xwt(const dec_w *w, int B, int n0, int n1, int K, const rg_real *x, int ldx,
                    int beta, rg_real *y, int ldy)
{
    if (n1 <= n0)
        return;
#ifndef RG_DOUBLE
    if (w->w8) {
        rg_i8_xwt(B, n0, n1, 0, x, ldx, w->w8, beta, y, ldy); /* K: the copy's own */
        return;
    }
    if (w->p16) {
        rg_kern->xwt_packed16(B, n0, n1, K, x, ldx, w->p16, beta, y, ldy);
        return;
    }
#endif
    if (w->p32)
        rg_kern->xwt_packed(B, n0, n1, K, x, ldx, w->p32, beta, y, ldy);
    else if (w->w16)
        rg_matmul_xwt_bf16(B, n1 - n0, K, x, ldx, w->w16 + (size_t)n0 * K, beta, y + n0, ldy);
    else if (w->rows)
        for (int r = 0; r < B; r++)
            rg_matmul_xwt(1, n1 - n0, K, x + (size_t)r * ldx, ldx, w->w32 + (size_t)n0 * K,
                          (rg_real)beta, y + n0 + (size_t)r * ldy, ldy);
    else
        rg_matmul_xwt(B, n1 - n0, K, x, ldx, w->w32 + (size_t)n0 * K, (rg_real)beta, y + n0,
                      ldy);
}

typedef struct dec_rows {
    dec_w w;
    int B, N, K, beta;
    const rg_real *x;   /* [B][K] */
    rg_real *y;         /* [B][N] */
} dec_rows;

/* Rows per chunk: N in ROW_CHUNKS chunks, a multiple of 16 rows each (4 for
 * the f32 GEMV's row groups, 16 for the int8 blocks of rg_i8_pack).  Few:
 * a claim moves a cache line between the cores, and a round trip between
 * this machine's two vCPUs measured 0.9 us (2, 4 and 8 chunks timed alike,
 * docs/performance.md "Step 4"). */
#define ROW_CHUNKS 4

static int rows_per_chunk(int N) { return ((N + ROW_CHUNKS - 1) / ROW_CHUNKS + 15) & ~15; }

static void dec_rows_part(void *arg, int chunk)
{
    const dec_rows *s = arg;
    int per = rows_per_chunk(s->N), r0 = chunk * per, r1 = r0 + per < s->N ? r0 + per : s->N;
    dec_xwt(&s->w, s->B, r0, r1, s->K, s->x, s->K, s->beta, s->y, s->N);
}

/* rows as chunks 0 .. n-1 and, when x_prev is set, the gates' x part as
 * chunk n: the helper, claiming from the high end, starts with it. */
typedef struct dec_task {
    dec_rows rows;
    int n;
    const rg_weights *w;
    const rg_dims *d;
    const gen_acts *a;
    const rg_real *x_prev;
    rg_real *z;
} dec_task;

static void dec_task_part(void *arg, int chunk)
{
    const dec_task *t = arg;
    if (chunk < t->n)
        dec_rows_part((void *)&t->rows, chunk);
    else
        decoder_input_x(t->w, t->d, t->a, t->rows.B, t->x_prev, t->z);
}

static void split_xwt(rg_par *par, const dec_w *w, int B, int N, int K, const rg_real *x,
                      int beta, rg_real *y, const dec_task *with_x)
{
    int per = rows_per_chunk(N);
    dec_task t = {.rows = {*w, B, N, K, beta, x, y}, .n = (N + per - 1) / per};
    if (with_x) {
        t.w = with_x->w, t.d = with_x->d, t.a = with_x->a;
        t.x_prev = with_x->x_prev, t.z = with_x->z;
    }
    rg_par_run(par, t.n + (with_x != NULL), dec_task_part, &t);
}

/* Whether this step's products split: f32 only where they are GEMVs (B <=
 * RG_GEMV_MAX_ROWS) or the packed kernel (SGEMM's blocking of a part of the
 * columns is not promised to sum as the whole does); bf16 is a GEMV or the
 * packed kernel at every B.  Both keep each output's sum whatever the
 * columns around it (kern.h). */
static int dec_split(const gen_acts *a, int B)
{
    return a->par && (a->bf16 || a->i8 || B <= RG_GEMV_MAX_ROWS || a->pk_whh);
}

/* The per-step weights of this forward pass.  For a batch of more than
 * RG_GEMV_MAX_ROWS (and a workspace that has room), packed for kern.h's
 * small-M kernel: f32 here, once per pass (700 k values at hh8's sizes,
 * against 40 steps' products of B x 1.4 MFLOP: SGEMM packed them at every
 * step), bf16 (W_hh, W_d and W_ih; W_out stays f32) with the model's
 * copies.  A few rows keep the GEMV, which
 * measured as fast at bf16 (1.20 against 1.22-1.27 ms for one sequence) and
 * keeps one sequence's results bit for bit what they were. */
typedef struct dec_ws {
    dec_w whh, wih, wd, out;
} dec_ws;

static void dec_ws_make(const rg_weights *w, const rg_dims *d, const gen_acts *a, int B,
                        dec_ws *o)
{
    const int G = 4 * d->hd, U = d->D + d->E;
    const rg_bf16_weights *b = a->bf16;
    const rg_i8_weights *q = a->i8;
    *o = (dec_ws){.whh = {w->dec.w_hh, NULL, b ? b->dec_whh : NULL, b ? b->dec_whh_p : NULL,
                          q ? &q->dec_whh : NULL, 0},
                  .wih = {w->dec.w_ih, NULL, NULL, b ? b->dec_wih_p : NULL, NULL, 0},
                  .wd = {w->att_wd, NULL, b ? b->att_wd : NULL, b ? b->att_wd_p : NULL,
                         q ? &q->att_wd : NULL, 0},
                  .out = {w->out_w, NULL, NULL, NULL, NULL, q != NULL}};
    if (B <= RG_GEMV_MAX_ROWS) { /* the GEMV: one sequence's results as before */
        o->whh.p16 = o->wd.p16 = o->wih.p16 = NULL;
        return;
    }
    if (!a->pk_whh)
        return;
    if (!b && !q) {
        rg_pack(G, d->hd, w->dec.w_hh, d->hd, a->pk_whh);
        rg_pack(d->ha, d->hd, w->att_wd, d->hd, a->pk_wd);
        o->whh.p32 = a->pk_whh, o->wd.p32 = a->pk_wd;
    }
    if (!b && !q) {
        rg_pack(G, U, w->dec.w_ih, U, a->pk_wih);
        o->wih.p32 = a->pk_wih;
    }
    if (q) /* int8: W_out row by row, as for a few rows (xwt_rows) */
        return;
    rg_pack(d->D, d->hd, w->out_w, d->hd, a->pk_out); /* f32 at both precisions */
    o->out.p32 = a->pk_out;
}

/* At int8 every step's gates are z = b + W_ih [x̂_{t-1} ; r_t] (+ zg) +
 * W_hh h_{t-1}, all three products from the int8 copies by the int8 GEMV,
 * row by row, at every batch size and the same in the stream (stream.c):
 * no enc_proj and wx_t (their once-per-sequence SGEMM was a quarter of a
 * sequence at int8), and a batch's rows are each one row's arithmetic.  The
 * pose x̂_{t-1} and the context r_t are quantized apart (their ranges
 * differ).  Rows [r0, r1) of z, each row's operations in the same order
 * whatever the range, so a split by rows (par.h) changes no bit. */
typedef struct i8_gates {
    const rg_weights *w;
    const rg_dims *d;
    const gen_acts *a;
    int B;
    const rg_real *u, *h_prev; /* [B][D+E], [B][Hd] (NULL at t = 0) */
    rg_real *z;                /* [B][4Hd] */
} i8_gates;

static void i8_gates_rows(const i8_gates *g, int r0, int r1)
{
    const rg_dims *d = g->d;
    const int D = d->D, U = D + d->E, Hd = d->hd, G = 4 * Hd, n = r1 - r0;
    const rg_i8_mat *wi = &g->a->i8->dec_wih, *wh = &g->a->i8->dec_whh;
    if (n <= 0)
        return;
    for (int b = 0; b < g->B; b++)
        memcpy(g->z + (size_t)b * G + r0, g->w->dec.b + r0, (size_t)n * sizeof *g->z);
    rg_i8_xwt(g->B, r0, r1, 0, g->u, U, wi, 1, g->z, G);     /* the pose x̂_{t-1} */
    rg_i8_xwt(g->B, r0, r1, 1, g->u + D, U, wi, 1, g->z, G); /* the context r_t */
    if (d->nz)
        for (int b = 0; b < g->B; b++)
            for (int r = r0; r < r1; r++)
                g->z[(size_t)b * G + r] += g->a->zg[(size_t)b * G + r];
    if (g->h_prev)
        rg_i8_xwt(g->B, r0, r1, 0, g->h_prev, Hd, wh, 1, g->z, G);
}

static void i8_gates_part(void *arg, int chunk)
{
    const i8_gates *g = arg;
    int G = 4 * g->d->hd, per = rows_per_chunk(G), r0 = chunk * per;
    i8_gates_rows(g, r0, r0 + per < G ? r0 + per : G);
}

static void i8_gates_run(const i8_gates *g)
{
    int G = 4 * g->d->hd, per = rows_per_chunk(G);
    if (g->a->par)
        rg_par_run(g->a->par, (G + per - 1) / per, i8_gates_part, (void *)g);
    else
        i8_gates_rows(g, 0, G);
}

/* The once-per-sequence blocks of decoder_input_few: enc_proj and wx_t. */
static void decoder_prep(const rg_weights *w, const rg_dims *d, gen_acts *a, int B, int T)
{
    const int D = d->D, E = d->E, U = D + E, G = 4 * d->hd;
    rg_gemm(0, 1, T * B, G, E, 1, a->henc, E, w->dec.w_ih + D, U, 0, a->enc_proj, G);
    for (int j = 0; j < G; j++)
        for (int i = 0; i < D; i++)
            a->wx_t[(size_t)i * G + j] = w->dec.w_ih[(size_t)j * U + i];
}

/* x̂_t from this step's h_t (rows row .. row + B - 1): the output layer,
 * then the residual, anchored or skip terms. */
static void decoder_output(const rg_weights *w, const rg_dims *d, gen_acts *a, int B, size_t row,
                           const rg_real *x_prev, const dec_ws *pw)
{
    const int D = d->D, Hd = d->hd;
    rg_real *x = a->xhat + row * D;
    for (int b = 0; b < B; b++)
        memcpy(x + (size_t)b * D, w->out_b, (size_t)D * sizeof *x);
    dec_xwt(&pw->out, B, 0, D, Hd, a->dec_h + row * Hd, Hd, 1, x, D);
    if (d->residual)
        for (size_t i = 0; i < (size_t)B * D; i++)
            x[i] += x_prev[i];
    else if (d->anchored)
        for (size_t i = 0; i < (size_t)B * D; i++)
            x[i] += a->x0[i];
    if (d->skip) /* + S (a_t - a_ref) */
        xwt_rows(a, B, D, D, a->adelta + row * D, D, w->out_skip, 1, x, D);
}

/* prepped: decoder_prep already ran (gen_forward, beside the keys). */
static void decoder_forward(const rg_weights *w, const rg_dims *d, gen_acts *a, int B, int T,
                            int causal, int prepped)
{
    const int D = d->D, E = d->E, U = D + E, Hd = d->hd, Ha = d->ha, G = 4 * Hd;
    const int few = B <= RG_GEMV_MAX_ROWS && !a->i8;
    if (few && !prepped)
        decoder_prep(w, d, a, B, T);
    dec_ws pw;
    dec_ws_make(w, d, a, B, &pw);
    for (int t = 0; t < T; t++) {
        size_t row = (size_t)t * B;
        rg_real *u = a->u + row * U, *q = a->q + row * Ha;
        const rg_real *h_prev = t ? a->dec_h + (row - B) * Hd : NULL;
        const rg_real *x_prev = t ? a->xhat + (row - B) * D : a->x0;
        if (t && a->force) { /* teacher forcing: some rows read the true pose */
            for (int b = 0; b < B; b++) {
                const rg_real *src = a->force[row - B + b] ? a->teacher + (row - B + b) * D
                                                           : x_prev + (size_t)b * D;
                memcpy(a->xin + (size_t)b * D, src, (size_t)D * sizeof *a->xin);
            }
            x_prev = a->xin;
        }
        const int split = h_prev && dec_split(a, B);
        rg_real *z = a->dec_gates + row * G;
        if (split) { /* q, and for a few rows the gates' x part beside it */
            dec_task x = {.w = w, .d = d, .a = a, .x_prev = x_prev, .z = z};
            split_xwt(a->par, &pw.wd, B, Ha, Hd, h_prev, 0, q, few ? &x : NULL);
        } else if (h_prev)
            dec_xwt(&pw.wd, B, 0, Ha, Hd, h_prev, Hd, 0, q, Ha);
        else
            memset(q, 0, (size_t)B * Ha * sizeof *q);
        att_dims ad = {T, B, causal ? t + 1 : T, Ha, E};
        att_step_forward(&ad, a->keys, a->henc, q, w->att_v, a->alpha + row * T, u + D, U);
        for (int b = 0; b < B; b++)
            memcpy(u + (size_t)b * U, x_prev + (size_t)b * D, (size_t)D * sizeof *u);
        const rg_real *c_prev = t ? a->dec_c + (row - B) * Hd : NULL;
        if (a->i8) { /* the gates' three products at once, then the cell */
            i8_gates g = {w, d, a, B, u, h_prev, z};
            i8_gates_run(&g);
            lstm_step_forward(&w->dec, Hd, B, z, NULL, Hd, c_prev, a->dec_c + row * Hd,
                              a->dec_h + row * Hd, Hd);
            decoder_output(w, d, a, B, row, x_prev, &pw);
            continue;
        }
        if (few)
            decoder_input_few(w, d, a, B, T, ad.S, a->alpha + row * T, x_prev, z, split);
        else if (pw.wih.p32 || pw.wih.p16) {
            for (int b = 0; b < B; b++)
                memcpy(z + (size_t)b * G, w->dec.b, (size_t)G * sizeof *z);
            dec_xwt(&pw.wih, B, 0, G, U, u, U, 1, z, G);
        } else
            lstm_input_forward(&w->dec, U, Hd, B, u, U, z);
        if (d->nz)
            for (size_t i = 0; i < (size_t)B * G; i++)
                z[i] += a->zg[i];
        /* z += W_hh h_prev (over the team when split), then the cell alone */
        if (split)
            split_xwt(a->par, &pw.whh, B, G, Hd, h_prev, 1, z, NULL);
        else if (h_prev)
            dec_xwt(&pw.whh, B, 0, G, Hd, h_prev, Hd, 1, z, G);
        lstm_step_forward(&w->dec, Hd, B, z, NULL, Hd, c_prev, a->dec_c + row * Hd,
                          a->dec_h + row * Hd, Hd);
        decoder_output(w, d, a, B, row, x_prev, &pw);
    }
}

/* The actor skip's input (docs/model.md §3.5): with ã the skip's view of
 * the actor (gen_skip_actor), ã_t - ã_{t-1} for a residual output (0 at the
 * first frame), so that the poses add up to S (ã_t - a_1); ã_t - a_1
 * otherwise. */
static void skip_input(const rg_dims *d, gen_acts *a, int B, int T, const rg_real *xa)
{
    const int D = d->D;
    const size_t stride = (size_t)B * D; /* one frame of a window to the next */
    for (int b = 0; b < B; b++)
        for (int i = 0; i < D; i++) {
            const rg_real *col = xa + (size_t)b * D + i;
            rg_real prev = col[0]; /* ã_0 = a_0 */
            for (int t = 0; t < T; t++) {
                rg_real cur = gen_skip_actor(d, col, stride, t);
                a->adelta[((size_t)t * B + b) * D + i] = cur - (d->residual ? prev : col[0]);
                prev = cur;
            }
        }
}

/* The encoder's parts are independent LSTMs: over a team each part is a
 * chunk, run exactly as alone (they write disjoint columns of henc). */
typedef struct enc_parts {
    const rg_weights *w;
    const rg_dims *d;
    gen_acts *a;
    int B, T;
    const rg_real *xa;
} enc_parts;

static void enc_parts_run(void *arg, int k)
{
    const enc_parts *e = arg;
    encoder_part_forward(&e->w->enc[k], e->d, e->a, k, e->B, e->T, e->xa);
}

/* keys = b_a + henc W_h^T, every frame. */
static void keys_forward(const rg_weights *w, const rg_dims *d, gen_acts *a, int B, int T)
{
    size_t tb = (size_t)T * B;
    for (size_t r = 0; r < tb; r++)
        memcpy(a->keys + r * d->ha, w->att_b, (size_t)d->ha * sizeof *a->keys);
    if (a->i8)
        win_xwt(B, T, d->ha, d->E, a->henc, d->E, w->att_wh, a->keys, d->ha);
    else
        rg_matmul_xwt((int)tb, d->ha, d->E, a->henc, d->E, w->att_wh, 1, a->keys, d->ha);
}

/* The caller makes the keys (2.2 MFLOP at hh8's sizes), the helper
 * decoder_prep (8.6 MFLOP, mostly enc_proj). */
static void keys_prep_run(void *arg, int chunk)
{
    const enc_parts *e = arg;
    if (chunk)
        decoder_prep(e->w, e->d, e->a, e->B, e->T);
    else
        keys_forward(e->w, e->d, e->a, e->B, e->T);
}

/* zg = W_z z for every window: the noise's share of the decoder's gates,
 * the same at every step. */
static void noise_forward(const rg_weights *w, const rg_dims *d, gen_acts *a, int B,
                          const rg_real *z)
{
    const int G = 4 * d->hd, Z = d->nz;
    if (z)
        memcpy(a->z, z, (size_t)B * Z * sizeof *a->z);
    else
        memset(a->z, 0, (size_t)B * Z * sizeof *a->z);
    xwt_rows(a, B, G, Z, a->z, Z, w->dec_wz, 0, a->zg, G);
}

void gen_forward(const rg_weights *w, const rg_dims *d, gen_acts *a, int B, int T,
                 const rg_real *xa, const rg_real *x0, const rg_real *z, int causal)
{
    if (d->nz)
        noise_forward(w, d, a, B, z);
    if (a->par) {
        enc_parts ep = {w, d, a, B, T, xa};
        rg_par_run(a->par, d->K, enc_parts_run, &ep);
    } else
        for (int k = 0; k < d->K; k++)
            encoder_part_forward(&w->enc[k], d, a, k, B, T, xa);
    /* the keys and the decoder's once-per-sequence blocks both read only
     * henc: over a team they are made side by side, each by its own call */
    const int prep = a->par && B <= RG_GEMV_MAX_ROWS && !a->i8;
    if (prep) {
        enc_parts ep = {w, d, a, B, T, xa};
        rg_par_run(a->par, 2, keys_prep_run, &ep);
    } else
        keys_forward(w, d, a, B, T);
    if (x0)
        memcpy(a->x0, x0, (size_t)B * d->D * sizeof *a->x0);
    else
        memset(a->x0, 0, (size_t)B * d->D * sizeof *a->x0);
    if (d->skip)
        skip_input(d, a, B, T, xa);
    decoder_forward(w, d, a, B, T, causal, prep);
}

static size_t gen_grads_walk(gen_grads *g, const rg_dims *d, int B, int T, rg_real *mem)
{
    size_t n = 0, tb = (size_t)T * B;
#define SLOT(ptr, count) RG_SLOT(mem, n, ptr, count)
    SLOT(g->dxhat, tb * d->D);
    SLOT(g->dz_dec, tb * 4 * d->hd);
    SLOT(g->du, (size_t)B * (d->D + d->E));
    SLOT(g->dh[0], (size_t)B * d->hd);
    SLOT(g->dh[1], (size_t)B * d->hd);
    SLOT(g->dc_dec, (size_t)B * d->hd);
    SLOT(g->dq, tb * d->ha);
    SLOT(g->dkeys, tb * d->ha);
    SLOT(g->dhenc, tb * d->E);
    for (int k = 0; k < d->K; k++)
        SLOT(g->dz_enc[k], tb * 4 * d->he);
    SLOT(g->dc_enc, (size_t)B * d->he);
    SLOT(g->dalpha, (size_t)T);
    SLOT(g->dzsum, d->nz ? (size_t)B * 4 * d->hd : 0);
    const int packed = B > RG_GEMV_MAX_ROWS, G = 4 * d->hd;
    SLOT(g->pk_whh_t, packed ? rg_pack_len(d->hd, G) : 0);
    SLOT(g->pk_wih_t, packed ? rg_pack_len(d->D + d->E, G) : 0);
    SLOT(g->pk_wd_t, packed ? rg_pack_len(d->hd, d->ha) : 0);
    SLOT(g->pk_out_t, packed ? rg_pack_len(d->hd, d->D) : 0);
    for (int k = 0; k < d->K; k++)
        SLOT(g->pk_enc_t[k], packed ? rg_pack_len(d->he, 4 * d->he) : 0);
#undef SLOT
    return n;
}

size_t gen_grads_size(const rg_dims *d, int max_b, int max_t)
{
    gen_grads g;
    return gen_grads_walk(&g, d, max_b, max_t, NULL);
}

void gen_grads_bind(gen_grads *g, const rg_dims *d, int max_b, int max_t, rg_real *mem)
{
    memset(g, 0, sizeof *g);
    gen_grads_walk(g, d, max_b, max_t, mem);
    if (max_b <= RG_GEMV_MAX_ROWS) {
        g->pk_whh_t = g->pk_wih_t = g->pk_wd_t = g->pk_out_t = NULL;
        memset(g->pk_enc_t, 0, sizeof g->pk_enc_t);
    }
}

/* The backward's per-step products, Y (+)= X W for a weight W [K][N] as
 * stored: by the packed kernel over W^T packed once per backward pass (B >
 * RG_GEMV_MAX_ROWS and a gen_grads that has room; weights change at every
 * optimizer step, so once per batch is as early as it can be done), else
 * SGEMM (which packs W at every call). */
typedef struct dec_bw {
    const rg_real *w; /* [K][N] */
    const rg_real *p; /* W^T packed, or NULL */
} dec_bw;

static void dec_xw(const dec_bw *w, int B, int N, int K, const rg_real *x, int ldx, int beta,
                   rg_real *y, int ldy)
{
    if (w->p)
        rg_kern->xwt_packed(B, 0, N, K, x, ldx, w->p, beta, y, ldy);
    else
        rg_gemm(0, 0, B, N, K, 1, x, ldx, w->w, N, (rg_real)beta, y, ldy);
}

typedef struct dec_bws {
    dec_bw whh, wih, wd, out;
} dec_bws;

static void dec_bws_make(const rg_weights *w, const rg_dims *d, const gen_grads *g, int B,
                         dec_bws *o)
{
    const int G = 4 * d->hd, U = d->D + d->E, Hd = d->hd;
    *o = (dec_bws){{w->dec.w_hh, NULL}, {w->dec.w_ih, NULL}, {w->att_wd, NULL}, {w->out_w, NULL}};
    if (B <= RG_GEMV_MAX_ROWS || !g->pk_whh_t)
        return;
    rg_pack_t(Hd, G, w->dec.w_hh, Hd, g->pk_whh_t);
    rg_pack_t(U, G, w->dec.w_ih, U, g->pk_wih_t);
    rg_pack_t(Hd, d->ha, w->att_wd, Hd, g->pk_wd_t);
    rg_pack_t(Hd, d->D, w->out_w, Hd, g->pk_out_t);
    o->whh.p = g->pk_whh_t, o->wih.p = g->pk_wih_t, o->wd.p = g->pk_wd_t, o->out.p = g->pk_out_t;
}

/* Weight gradients of the decoder that need no step order, each one
 * product over all T·B rows once the steps are done: the output layer
 * (x̂_t = W_out ĥ_t + b_out), the query (q_t = W_d ĥ_{t-1}) and W_hh.  By
 * then dxhat of row t is what step t used: later steps only add to t-1. */
static void decoder_weight_grads(rg_weights *gw, const rg_dims *d, const gen_acts *a,
                                 const gen_grads *g, int B, int T)
{
    const int D = d->D, Hd = d->hd, Ha = d->ha;
    size_t tb = (size_t)T * B, rest = tb - (size_t)B;
    rg_wgrad((int)tb, D, Hd, g->dxhat, D, a->dec_h, Hd, gw->out_w, Hd);
    if (d->skip)
        rg_wgrad((int)tb, D, D, g->dxhat, D, a->adelta, D, gw->out_skip, D);
    for (size_t r = 0; r < tb; r++)
        for (int i = 0; i < D; i++)
            gw->out_b[i] += g->dxhat[r * D + i];
    if (rest) {
        rg_wgrad((int)rest, Ha, Hd, g->dq + (size_t)B * Ha, Ha, a->dec_h, Hd, gw->att_wd, Hd);
        lstm_hh_backward(&gw->dec, Hd, (int)rest, g->dz_dec + (size_t)B * 4 * Hd, a->dec_h, Hd);
    }
}

static void decoder_backward(const rg_weights *w, rg_weights *gw, const rg_dims *d,
                             const gen_acts *a, gen_grads *g, int B, int T,
                             const rg_real *dalpha, int causal)
{
    const int D = d->D, E = d->E, U = D + E, Hd = d->hd, Ha = d->ha, G = 4 * Hd;
    size_t bh = (size_t)B * Hd;
    memset(g->dh[T & 1], 0, bh * sizeof(rg_real));
    memset(g->dc_dec, 0, bh * sizeof(rg_real));
    dec_bws pw;
    dec_bws_make(w, d, g, B, &pw);
    for (int t = T - 1; t >= 0; t--) {
        size_t row = (size_t)t * B;
        rg_real *dh = g->dh[(t + 1) & 1], *dh_prev = g->dh[t & 1];
        const rg_real *h_prev = t ? a->dec_h + (row - B) * Hd : NULL;
        /* dh = dx̂_t W_out (the recurrence's share comes below) */
        dec_xw(&pw.out, B, Hd, D, g->dxhat + row * D, D, 1, dh, Hd);
        if (d->residual && t) /* x̂_t = x̂_{t-1} + ...; a forced row's input is a constant */
            for (int b = 0; b < B; b++)
                for (int i = 0; !(a->force && a->force[row - B + b]) && i < D; i++)
                    g->dxhat[(row - B + b) * D + i] += g->dxhat[(row + b) * D + i];
        memset(dh_prev, 0, bh * sizeof(rg_real));
        /* the cell alone (no h_prev: no product), then dh_prev += dz W_hh */
        lstm_step_backward(&w->dec, NULL, Hd, B, a->dec_gates + row * G,
                           t ? a->dec_c + (row - B) * Hd : NULL, a->dec_c + row * Hd, NULL, Hd,
                           dh, Hd, g->dc_dec, g->dz_dec + row * G, dh_prev);
        if (h_prev)
            dec_xw(&pw.whh, B, Hd, G, g->dz_dec + row * G, G, 1, dh_prev, Hd);
        dec_xw(&pw.wih, B, U, G, g->dz_dec + row * G, G, 0, g->du, U);
        if (t) /* x̂_{t-1} was fed back as this step's input (unless forced) */
            for (int b = 0; b < B; b++)
                for (int i = 0; !(a->force && a->force[row - B + b]) && i < D; i++)
                    g->dxhat[(row - B + b) * D + i] += g->du[(size_t)b * U + i];
        att_dims ad = {T, B, causal ? t + 1 : T, Ha, E};
        rg_real *dq = g->dq + row * Ha;
        att_step_backward(&ad, a->keys, a->henc, a->q + row * Ha, w->att_v, a->alpha + row * T,
                          g->du + D, U, g->dkeys, g->dhenc, dq, gw->att_v, g->dalpha,
                          dalpha ? dalpha + (size_t)t * T : NULL);
        if (h_prev) /* q_t = W_d ĥ_{t-1} */
            dec_xw(&pw.wd, B, Hd, Ha, dq, Ha, 1, dh_prev, Hd);
    }
    decoder_weight_grads(gw, d, a, g, B, T);
    if (d->nz) { /* zg = W_z z enters every step: dW_z += (Σ_t dz_t)ᵀ z */
        memset(g->dzsum, 0, (size_t)B * G * sizeof(rg_real));
        for (int t = 0; t < T; t++)
            for (size_t i = 0; i < (size_t)B * G; i++)
                g->dzsum[i] += g->dz_dec[(size_t)t * B * G + i];
        rg_wgrad(B, G, d->nz, g->dzsum, G, a->z, d->nz, gw->dec_wz, d->nz);
    }
    lstm_input_backward(&w->dec, &gw->dec, U, Hd, T * B, a->u, U, g->dz_dec, NULL, 0, 0);
}

static void encoder_part_backward(const rg_lstm_w *w, rg_lstm_w *gw, const rg_dims *d,
                                  const gen_acts *a, gen_grads *g, int k, int B, int T)
{
    int in = d->part_in[k], H = d->he, G = 4 * H, E = d->E;
    memset(g->dc_enc, 0, (size_t)B * H * sizeof(rg_real));
    /* dh_prev += dz W_hh by the packed kernel over W_hh^T (gen_grads) */
    rg_real *pk = B > RG_GEMV_MAX_ROWS ? g->pk_enc_t[k] : NULL;
    if (pk)
        rg_pack_t(H, G, w->w_hh, H, pk);
    for (int t = T - 1; t >= 0; t--) {
        size_t row = (size_t)t * B;
        const rg_real *h_prev = t ? a->henc + (row - B) * E + (size_t)k * H : NULL;
        rg_real *dz = g->dz_enc[k] + row * G;
        rg_real *dh_prev = t ? g->dhenc + (row - B) * E + (size_t)k * H : NULL;
        /* dhenc of frame t is complete here: attention, keys and frame t+1. */
        lstm_step_backward(w, NULL, H, B, a->enc_gates[k] + row * G,
                           t ? a->enc_c[k] + (row - B) * H : NULL, a->enc_c[k] + row * H,
                           pk ? NULL : h_prev, E, g->dhenc + row * E + (size_t)k * H, E,
                           g->dc_enc, dz, dh_prev);
        if (pk && h_prev)
            rg_kern->xwt_packed(B, 0, H, G, dz, G, pk, 1, dh_prev, E);
    }
    lstm_hh_backward(gw, H, (T - 1) * B, g->dz_enc[k] + (size_t)B * G,
                     a->henc + (size_t)k * H, E);
    lstm_input_backward(w, gw, in, H, T * B, a->part_x[k], in, g->dz_enc[k], NULL, 0, 0);
}

void gen_backward(const rg_weights *w, rg_weights *gw, const rg_dims *d, const gen_acts *a,
                  gen_grads *g, int B, int T, const rg_real *dxhat, const rg_real *dalpha,
                  int causal)
{
    size_t tb = (size_t)T * B;
    memcpy(g->dxhat, dxhat, tb * d->D * sizeof(rg_real));
    memset(g->dkeys, 0, tb * d->ha * sizeof(rg_real));
    memset(g->dhenc, 0, tb * d->E * sizeof(rg_real));
    decoder_backward(w, gw, d, a, g, B, T, dalpha, causal);
    /* keys = henc W_h^T + b_a */
    rg_wgrad((int)tb, d->ha, d->E, g->dkeys, d->ha, a->henc, d->E, gw->att_wh, d->E);
    for (size_t r = 0; r < tb; r++)
        for (int j = 0; j < d->ha; j++)
            gw->att_b[j] += g->dkeys[r * d->ha + j];
    rg_xw((int)tb, d->E, d->ha, g->dkeys, d->ha, w->att_wh, d->E, 1, g->dhenc, d->E);
    for (int k = 0; k < d->K; k++)
        encoder_part_backward(&w->enc[k], &gw->enc[k], d, a, g, k, B, T);
}
