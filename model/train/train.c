/* train.c -- losses, gradients and RMSprop steps over a batch (docs/model.md §5). */
#include "train.h"
#include "blas.h"
#include "discriminator.h"
#include "generator.h"
#include "mathx.h"
#include "pool.h"
#include "windows.h"

#include <math.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

/* Everything one thread needs for its slice of the batch. */
typedef struct worker {
    gen_acts ga;
    gen_grads gg;
    disc_acts da;
    disc_grads dg;
    /* TT = T + the model's pre-roll K (rg_model_set_preroll): G runs K
     * copies of the actor's first frame first; every loss and D see the T
     * frames after them */
    rg_real *xa, *xb, *x0; /* time-major slices [TT][b][D], [T][b][D], [b][D] */
    rg_real *xd;           /* xb through the 3-frame median, [T][b][D] (disc_real_despiked) */
    rg_real *dx;           /* [TT][b][D] gradient reaching x̂ (0 over the pre-roll) */
    rg_real *dlb, *dlm;    /* [b], [b][N+1] */
    rg_real *guide;        /* [TT][TT] the guided-attention gradient of one window */
    unsigned char *force;  /* [T][b] time-major slice of the batch's teacher forcing */
    rg_real *grad;         /* a full parameter layout */
    rg_weights gw;
    rg_real *mem;
    /* the job */
    rg_trainer *tr;
    const rg_batch *batch;
    int first, count, which, want_grad; /* which: 0 D, 1 G, 2 noise pick */
    int g_fresh; /* ga holds G's forward pass of this very slice and weights */
    rg_losses loss; /* sums over the slice */
    /* noise pick: K candidates [K][B][Z] for the whole batch, the choice [B][Z] */
    const rg_real *cand;
    int K;
    rg_real *pick, *best; /* best: [b] lowest reconstruction so far, scratch */
} worker;

struct rg_trainer {
    rg_model *m;
    rg_train_opts o;
    int max_b, T, n_workers;
    int preroll; /* the model's, when the trainer was made */
    worker w[RG_MAX_THREADS];
    rg_real *grad, *rms; /* full layout */
    int lost;            /* a distributed reduce failed */
};

void rg_train_opts_default(rg_train_opts *o)
{
    memset(o, 0, sizeof *o);
    o->lr = 0.01;
    o->rho = 0.9;
    o->eps = 1e-7;
    o->alpha = 0.01;
    o->beta = 0.01;
    o->gamma = 1;
    o->adv = 1;
    o->con.delta = 1;
    o->con.k = 5;
    o->con.lambda = 0.1;
    o->terms = RG_TERM_ALL;
    o->guide_width = 0.2;
    o->speed_lag = 1;
    o->threads = 1;
}

static int worker_alloc(worker *wk, const rg_model *m, int b, int T)
{
    const rg_dims *d = &m->lay.d;
    const int TT = T + m->preroll;
    size_t tbd = (size_t)T * b * d->D, ttbd = (size_t)TT * b * d->D;
    size_t ng = gen_acts_size(d, b, TT), ngg = gen_grads_size(d, b, TT);
    size_t nd = disc_acts_size(d, b, T), ndg = disc_grads_size(d, b, T);
    size_t n = ng + ngg + nd + ndg + 2 * tbd + 2 * ttbd + (size_t)b * d->D + (size_t)b * (d->N + 2) +
               m->lay.total + (size_t)b + (size_t)TT * TT;
    if (!(wk->mem = calloc(n, sizeof *wk->mem)) || !(wk->force = calloc((size_t)T * b, 1)))
        return -1;
    rg_real *p = wk->mem;
    gen_acts_bind(&wk->ga, d, b, TT, p);
    p += ng;
    gen_grads_bind(&wk->gg, d, b, TT, p);
    p += ngg;
    disc_acts_bind(&wk->da, d, b, T, p);
    p += nd;
    disc_grads_bind(&wk->dg, d, b, T, p);
    p += ndg;
    wk->xa = p, p += ttbd;
    wk->xb = p, p += tbd;
    wk->xd = p, p += tbd;
    wk->dx = p, p += ttbd;
    wk->x0 = p, p += (size_t)b * d->D;
    wk->dlb = p, p += b;
    wk->dlm = p, p += (size_t)b * (d->N + 1);
    wk->grad = p, p += m->lay.total;
    wk->best = p, p += b;
    wk->guide = p;
    rg_weights_bind(&m->lay, wk->grad, &wk->gw);
    return 0;
}

rg_trainer *rg_trainer_new(rg_model *m, int max_b, int T, const rg_train_opts *o, char *err,
                           size_t errlen)
{
    if (max_b < 1 || T < 2) {
        rg_fail(err, errlen, "trainer: batch %d and window %d, expected >= 1 and >= 2", max_b, T);
        return NULL;
    }
    if ((o->terms & RG_TERM_SPD) && (o->speed_lag < 1 || o->speed_lag >= T)) {
        rg_fail(err, errlen, "trainer: speed lag %d, expected 1 to %d (window %d)", o->speed_lag,
                T - 1, T);
        return NULL;
    }
    if (!(o->out_decay >= 0 && o->out_decay * o->lr < 1)) { /* NaN fails too */
        rg_fail(err, errlen, "trainer: output decay %g at learning rate %g, expected 0 <= decay·lr < 1",
                o->out_decay, o->lr);
        return NULL;
    }
    rg_trainer *tr = calloc(1, sizeof *tr);
    if (!tr)
        goto oom;
    tr->m = m;
    tr->o = *o;
    tr->preroll = m->preroll;
    tr->max_b = max_b;
    tr->T = T;
    int nt = o->threads < 1 ? 1 : o->threads > RG_MAX_THREADS ? RG_MAX_THREADS : o->threads;
    tr->n_workers = nt > max_b ? max_b : nt;
    int per = (max_b + tr->n_workers - 1) / tr->n_workers;
    for (int i = 0; i < tr->n_workers; i++)
        if (worker_alloc(&tr->w[i], m, per, T) < 0)
            goto oom;
    tr->grad = calloc(m->lay.total, sizeof *tr->grad);
    tr->rms = calloc(m->lay.total, sizeof *tr->rms);
    if (!tr->grad || !tr->rms)
        goto oom;
    return tr;
oom:
    rg_trainer_free(tr);
    rg_errorf(err, errlen, RG_ENOMEM, "out of memory for a trainer of batch %d, window %d", max_b,
              T);
    return NULL;
}

void rg_trainer_free(rg_trainer *tr)
{
    if (!tr)
        return;
    for (int i = 0; i < RG_MAX_THREADS; i++) {
        free(tr->w[i].mem);
        free(tr->w[i].force);
    }
    free(tr->grad);
    free(tr->rms);
    free(tr);
}

rg_real *rg_trainer_grad(rg_trainer *tr) { return tr->grad; }
rg_real *rg_trainer_rms(rg_trainer *tr) { return tr->rms; }
size_t rg_trainer_rms_len(const rg_trainer *tr) { return tr->m->lay.total; }

/* D on x for the slice, with the adversarial target and class; gradient
 * of the (scaled) loss into dlb/dlm.  Returns the two loss sums. */
static void disc_head_loss(const rg_trainer *tr, worker *wk, int n, rg_real target,
                           const int *cls, int fixed_cls, rg_real scale, double *adv,
                           double *ce)
{
    const rg_dims *d = &tr->m->lay.d;
    int N1 = d->N + 1;
    for (int b = 0; b < n; b++) {
        rg_real g;
        rg_real *dlm = wk->dlm + (size_t)b * N1;
        *adv += loss_bce_logits(wk->da.logit_b[b], target, &g);
        wk->dlb[b] = (tr->o.terms & RG_TERM_ADV) ? g * scale : 0;
        *ce += loss_ce(wk->da.logit_m + (size_t)b * N1, N1, cls ? cls[b] : fixed_cls, dlm);
        for (int k = 0; k < N1; k++)
            dlm[k] = (tr->o.terms & RG_TERM_CLS) ? dlm[k] * scale : 0;
    }
}

/* The slice's inputs in time-major order (xb also serves as the teacher),
 * and the teacher forcing of the batch, if any, pointed at by ga. */
static void slice_inputs(worker *wk, const rg_dims *d)
{
    const rg_batch *bt = wk->batch;
    int n = wk->count, T = bt->T, K = wk->tr->preroll;
    rg_windows_time_major(bt->xa, wk->first, n, T, K, d->D, wk->xa); /* with the pre-roll */
    rg_windows_time_major(bt->xb, wk->first, n, T, 0, d->D, wk->xb);
    if (bt->x0)
        memcpy(wk->x0, bt->x0 + (size_t)wk->first * d->D, (size_t)n * d->D * sizeof *wk->x0);
    wk->ga.teacher = NULL;
    wk->ga.force = NULL;
    if (!bt->force || K) /* no teacher forcing with a pre-roll (rg_batch) */
        return;
    for (int b = 0; b < n; b++)
        for (int t = 0; t < T; t++)
            wk->force[(size_t)t * n + b] = bt->force[(size_t)(wk->first + b) * T + t];
    wk->ga.teacher = wk->xb;
    wk->ga.force = wk->force;
}

/* This worker's rows of the batch's noise, or NULL. */
static const rg_real *slice_z(const rg_dims *d, const rg_batch *bt, const worker *wk)
{
    return d->nz && bt->z ? bt->z + (size_t)wk->first * d->nz : NULL;
}

/* The frames of G's pass that the losses and D see: after the pre-roll. */
static rg_real *shown(const worker *wk, const rg_dims *d, int K)
{
    return wk->ga.xhat + (size_t)K * wk->count * d->D;
}

/* The real windows D is shown: B's as recorded, or through a 3-frame median
 * in time with the ends kept (disc_real_despiked).  xb is [T][n][D], so
 * frame t's values are the row t * n * D. */
static const rg_real *real_for_d(worker *wk, int n, int T, int D)
{
    if (!wk->tr->o.disc_real_despiked)
        return wk->xb;
    rg_despike3(wk->xb, T, (size_t)n * D, wk->xd);
    return wk->xd;
}

static void worker_loss_d(worker *wk)
{
    rg_trainer *tr = wk->tr;
    const rg_model *m = tr->m;
    const rg_dims *d = &m->lay.d;
    const rg_batch *bt = wk->batch;
    int n = wk->count, T = bt->T, K = tr->preroll;
    rg_real scale = (rg_real)(1.0 / bt->B);
    rg_weights *gw = wk->want_grad ? &wk->gw : NULL;
    slice_inputs(wk, d);
    gen_forward(&m->w, d, &wk->ga, n, T + K, wk->xa, bt->x0 ? wk->x0 : NULL, slice_z(d, bt, wk),
                tr->o.causal);
    double real_adv = 0, real_ce = 0, fake_adv = 0, fake_ce = 0;
    disc_forward(&m->w, d, &wk->da, n, T, real_for_d(wk, n, T, d->D));
    disc_head_loss(tr, wk, n, (rg_real)0.9, bt->y + wk->first, 0, scale, &real_adv, &real_ce);
    if (gw)
        disc_backward(&m->w, gw, d, &wk->da, &wk->dg, n, T, wk->dlb, wk->dlm, NULL);
    disc_forward(&m->w, d, &wk->da, n, T, shown(wk, d, K));
    disc_head_loss(tr, wk, n, 0, NULL, d->N, scale, &fake_adv, &fake_ce);
    if (gw)
        disc_backward(&m->w, gw, d, &wk->da, &wk->dg, n, T, wk->dlb, wk->dlm, NULL);
    wk->loss.d_adv = real_adv + fake_adv;
    wk->loss.d_cls = real_ce + fake_ce;
}

/* What each reconstruction term is divided by: 1 for docs/model.md §5's sums, the
 * number of values summed per window with mean_terms. */
typedef struct term_counts {
    double skl, con, l1, vel, spd, att;
} term_counts;

static void counts_of(const rg_dims *d, const rg_train_opts *o, int T, term_counts *c)
{
    *c = (term_counts){1, 1, 1, 1, 1, 1};
    if (!o->mean_terms)
        return;
    int span = o->con.k * o->con.delta;
    c->skl = (double)T * (d->n_bones > 0 ? d->n_bones : 1);
    c->con = T > span ? T - span : 1;
    c->l1 = (double)T * d->D;
    c->vel = (double)(T > 1 ? T - 1 : 1) * d->D;
    c->spd = (double)(T > o->speed_lag ? T - o->speed_lag : 1) * (d->D / 3);
    c->att = T;
}

/* The guided-attention term of the slice: Σ_b Σ_t Σ_s α W, and W * scale
 * (the gradient on α, the same for every window) into guide [T][T]. */
static double guided_attention(const rg_train_opts *o, int n, int T, const rg_real *alpha,
                               rg_real scale, rg_real *guide)
{
    const double g2 = 2 * o->guide_width * o->guide_width;
    double total = 0;
    for (int t = 0; t < T; t++)
        for (int s = 0; s < T; s++) {
            double x = (double)(s - t) / T, wst = 1 - exp(-x * x / g2);
            guide[(size_t)t * T + s] = (rg_real)(scale * wst);
            for (int b = 0; b < n; b++)
                total += alpha[((size_t)t * n + b) * T + s] * wst;
        }
    return total;
}

static void worker_loss_g(worker *wk)
{
    rg_trainer *tr = wk->tr;
    const rg_model *m = tr->m;
    const rg_dims *d = &m->lay.d;
    const rg_batch *bt = wk->batch;
    const rg_train_opts *o = &tr->o;
    int n = wk->count, T = bt->T, K = tr->preroll;
    rg_real scale = (rg_real)(1.0 / bt->B);
    slice_inputs(wk, d);
    if (!wk->g_fresh) /* the D step before this G step left the same pass */
        gen_forward(&m->w, d, &wk->ga, n, T + K, wk->xa, bt->x0 ? wk->x0 : NULL,
                    slice_z(d, bt, wk), o->causal);
    rg_real *xs = shown(wk, d, K);
    disc_forward(&m->w, d, &wk->da, n, T, xs);
    double adv = 0, ce = 0;
    disc_head_loss(tr, wk, n, 1, bt->y + wk->first, 0, (rg_real)(o->adv * scale), &adv, &ce);
    wk->loss.g_adv = adv;
    wk->loss.g_cls = ce;
    /* dx over the whole pass; the losses write its shown rows only */
    rg_real *dx_all = wk->want_grad ? wk->dx : NULL, *dx = dx_all ? dx_all + (size_t)K * n * d->D : NULL;
    if (dx) {
        memset(dx_all, 0, (size_t)K * n * d->D * sizeof *dx_all);
        if (o->terms & (RG_TERM_ADV | RG_TERM_CLS))
            disc_backward(&m->w, NULL, d, &wk->da, &wk->dg, n, T, wk->dlb, wk->dlm, dx);
        else
            memset(dx, 0, (size_t)T * n * d->D * sizeof *dx);
    }
    rg_real *dsk = (o->terms & RG_TERM_SKL) ? dx : NULL;
    rg_real *dco = (o->terms & RG_TERM_CON) ? dx : NULL;
    rg_real *dl1 = (o->terms & RG_TERM_L1) ? dx : NULL;
    rg_real *dve = (o->terms & RG_TERM_VEL) ? dx : NULL;
    term_counts c;
    counts_of(d, o, T, &c);
    if (o->mean_terms) /* guided attention runs over the pre-roll's rows too */
        c.att = T + K;
    wk->loss.skl = loss_bone(d, &m->w, n, T, xs, (rg_real)(o->alpha * scale / c.skl), dsk) / c.skl;
    wk->loss.con = loss_continuity(d, &o->con, n, T, xs, (rg_real)(o->beta * scale / c.con), dco) /
                   c.con;
    wk->loss.l1 = loss_l1(d, n, T, xs, wk->xb, (rg_real)(o->gamma * scale / c.l1), dl1) / c.l1;
    wk->loss.vel = loss_velocity(d, n, T, xs, wk->xb, (rg_real)(o->vel * scale / c.vel), dve) /
                   c.vel;
    wk->loss.spd = 0;
    if (o->terms & RG_TERM_SPD) {
        rg_real w = (rg_real)(o->speed * scale / c.spd);
        int lag = o->speed_lag;
        wk->loss.spd = (o->speed_window ? loss_speed_window(d, n, T, lag, xs, wk->xb, w, dx)
                                        : loss_speed(d, n, T, lag, xs, wk->xb, w, dx)) /
                       c.spd;
    }
    /* guided attention over the whole pass: the pre-roll's rows too */
    int guided = (o->terms & RG_TERM_ATT) && o->guide_width > 0;
    if (guided)
        wk->loss.att = guided_attention(o, n, T + K, wk->ga.alpha,
                                        (rg_real)(o->guide * scale / c.att), wk->guide) / c.att;
    if (dx)
        gen_backward(&m->w, &wk->gw, d, &wk->ga, &wk->gg, n, T + K, dx_all,
                     guided ? wk->guide : NULL, o->causal);
}

/* The reconstruction a noise draw is judged by: γ L_1 + vel L_vel of one
 * window b of the slice (the terms in use, unreduced: only the order of the
 * candidates matters). */
static double window_recon(const rg_dims *d, const rg_train_opts *o, int n, int T,
                           const rg_real *x, const rg_real *y, int b)
{
    const int D = d->D;
    double l1 = 0, vel = 0;
    for (int t = 0; t < T; t++) {
        const rg_real *xt = x + ((size_t)t * n + b) * D, *yt = y + ((size_t)t * n + b) * D;
        for (int i = 0; i < D; i++) {
            l1 += fabs((double)xt[i] - yt[i]);
            if (t)
                vel += fabs(((double)xt[i] - xt[i - (ptrdiff_t)n * D]) -
                            ((double)yt[i] - yt[i - (ptrdiff_t)n * D]));
        }
    }
    return ((o->terms & RG_TERM_L1) ? o->gamma * l1 : 0) +
           ((o->terms & RG_TERM_VEL) ? o->vel * vel : 0);
}

/* Best of K noise draws for each window of the slice. */
static void worker_pick(worker *wk)
{
    rg_trainer *tr = wk->tr;
    const rg_model *m = tr->m;
    const rg_dims *d = &m->lay.d;
    const rg_batch *bt = wk->batch;
    int n = wk->count, T = bt->T, Z = d->nz, P = tr->preroll;
    slice_inputs(wk, d);
    for (int k = 0; k < wk->K; k++) {
        const rg_real *zk = wk->cand + ((size_t)k * bt->B + wk->first) * Z;
        gen_forward(&m->w, d, &wk->ga, n, T + P, wk->xa, bt->x0 ? wk->x0 : NULL, zk,
                    tr->o.causal);
        for (int b = 0; b < n; b++) {
            double r = window_recon(d, &tr->o, n, T, shown(wk, d, P), wk->xb, b);
            if (k == 0 || r < wk->best[b]) {
                wk->best[b] = (rg_real)r;
                memcpy(wk->pick + ((size_t)wk->first + b) * Z, zk + (size_t)b * Z,
                       (size_t)Z * sizeof *zk);
            }
        }
    }
}

static void *worker_run(void *arg)
{
    worker *wk = arg;
    memset(&wk->loss, 0, sizeof wk->loss);
    if (wk->which == 2) {
        worker_pick(wk);
        return NULL;
    }
    if (wk->want_grad) {
        const rg_layout *l = &wk->tr->m->lay;
        size_t lo = wk->which ? l->g_begin : l->d_begin, hi = wk->which ? l->g_end : l->d_end;
        memset(wk->grad + lo, 0, (hi - lo) * sizeof *wk->grad);
    }
    if (wk->which)
        worker_loss_g(wk);
    else
        worker_loss_d(wk);
    return NULL;
}

/* The loss sums a distributed reduce carries after the gradient. */
enum { N_LOSS = 10 };

static void losses_pack(const rg_losses *l, double *v)
{
    const double t[N_LOSS] = {l->d_adv, l->d_cls, l->g_adv, l->g_cls, l->skl,
                              l->con,   l->l1,    l->vel,   l->spd, l->att};
    memcpy(v, t, sizeof t);
}

static void losses_unpack(const double *v, rg_losses *l)
{
    l->d_adv = v[0], l->d_cls = v[1], l->g_adv = v[2], l->g_cls = v[3], l->skl = v[4];
    l->con = v[5], l->l1 = v[6], l->vel = v[7], l->spd = v[8], l->att = v[9];
}

/* The passes over the whole parameter layout after the workers (their
 * gradients summed; the RMSprop update) run over the trainer's threads
 * too: on one thread the other waited through them (RMSprop alone was 4%
 * of a two-thread epoch; docs/performance.md, step 11).  Each
 * element's arithmetic is the serial one (the workers' gradients added in
 * worker order, the same update), so the split does not change a bit. */
typedef struct slice_job {
    rg_trainer *tr;
    size_t lo, hi;
    int op;           /* SLICE_SUM or SLICE_RMSPROP */
    int nw;           /* SLICE_SUM: the workers to add */
    double lr, scale; /* SLICE_RMSPROP */
} slice_job;
enum { SLICE_SUM, SLICE_RMSPROP };
/* Below this many values one thread does it: a thread costs tens of µs. */
#define SLICE_MIN 65536

static void sum_grads(rg_trainer *tr, int nw, size_t lo, size_t hi)
{
    memset(tr->grad + lo, 0, (hi - lo) * sizeof *tr->grad);
    for (int i = 0; i < nw; i++) {
        const rg_real *g = tr->w[i].grad;
        if (tr->w[i].count <= 0)
            continue;
        for (size_t j = lo; j < hi; j++)
            tr->grad[j] += g[j];
    }
}

/* RMSprop (ρ, ε outside the root, as Keras) over [lo, hi), the gradient
 * times scale (the clipping's). */
static void rmsprop_update(rg_trainer *tr, size_t lo, size_t hi, double lr, double scale)
{
    const double rho = tr->o.rho, eps = tr->o.eps;
    rg_real *p = tr->m->buf, *g = tr->grad, *v = tr->rms;
    for (size_t i = lo; i < hi; i++) {
        double gi = g[i] * scale;
        v[i] = (rg_real)(rho * v[i] + (1 - rho) * gi * gi);
        p[i] -= (rg_real)(lr * gi / (sqrt((double)v[i]) + eps));
    }
}

static void *slice_run(void *arg)
{
    slice_job *j = arg;
    if (j->op == SLICE_SUM)
        sum_grads(j->tr, j->nw, j->lo, j->hi);
    else
        rmsprop_update(j->tr, j->lo, j->hi, j->lr, j->scale);
    return NULL;
}

/* job's op over [lo, hi), cut into one slice a thread (a multiple of 16
 * values each, the last one shorter). */
static void run_slices(rg_trainer *tr, slice_job job, size_t lo, size_t hi)
{
    slice_job jobs[RG_MAX_THREADS];
    int n = hi - lo < SLICE_MIN ? 1 : tr->n_workers;
    size_t per = ((hi - lo + (size_t)n - 1) / n + 15) & ~(size_t)15;
    for (int i = 0; i < n; i++) {
        jobs[i] = job;
        jobs[i].lo = lo + (size_t)i * per < hi ? lo + (size_t)i * per : hi;
        jobs[i].hi = jobs[i].lo + per < hi ? jobs[i].lo + per : hi;
    }
    rg_pool_run(jobs, sizeof jobs[0], n, slice_run);
}

/* Splits this rank's share of the batch over the workers, runs them, sums
 * losses and gradients (over the ranks too, when distributed).  -1 when a
 * distributed reduce failed. */
static int run_workers(rg_trainer *tr, const rg_batch *b, int which, int want_grad,
                       int g_fresh, rg_losses *sum)
{
    int first = 0, count = b->B;
    if (tr->o.n_ranks > 1) /* the rank's slice, then the threads' slices of it */
        rg_pool_slice(b->B, tr->o.n_ranks, tr->o.rank, &first, &count);
    if (count < 0)
        count = 0;
    int nw = tr->n_workers < count ? tr->n_workers : count;
    for (int i = 0; i < nw; i++) {
        worker *wk = &tr->w[i];
        wk->tr = tr;
        wk->batch = b;
        rg_pool_slice(count, nw, i, &wk->first, &wk->count);
        wk->first += first;
        wk->which = which;
        wk->want_grad = want_grad;
        wk->g_fresh = g_fresh;
    }
    for (int i = nw; i < tr->n_workers; i++)
        tr->w[i].count = 0;
    if (nw > 0)
        rg_pool_run(tr->w, sizeof tr->w[0], rg_pool_busy(count, nw), worker_run);
    if (which == 2)
        return 0;
    const rg_layout *l = &tr->m->lay;
    size_t lo = which ? l->g_begin : l->d_begin, hi = which ? l->g_end : l->d_end;
    memset(sum, 0, sizeof *sum);
    if (want_grad)
        run_slices(tr, (slice_job){.tr = tr, .op = SLICE_SUM, .nw = nw}, lo, hi);
    for (int i = 0; i < nw; i++) {
        const worker *wk = &tr->w[i];
        if (wk->count <= 0)
            continue;
        sum->d_adv += wk->loss.d_adv;
        sum->d_cls += wk->loss.d_cls;
        sum->g_adv += wk->loss.g_adv;
        sum->g_cls += wk->loss.g_cls;
        sum->skl += wk->loss.skl;
        sum->con += wk->loss.con;
        sum->l1 += wk->loss.l1;
        sum->vel += wk->loss.vel;
        sum->spd += wk->loss.spd;
        sum->att += wk->loss.att;
    }
    if (tr->o.n_ranks > 1) {
        double v[N_LOSS];
        losses_pack(sum, v);
        if (tr->o.reduce(tr->o.reduce_ctx, want_grad ? tr->grad + lo : NULL,
                         want_grad ? hi - lo : 0, v, N_LOSS) < 0) {
            tr->lost = 1;
            return -1;
        }
        losses_unpack(v, sum);
    }
    double inv = 1.0 / b->B;
    sum->d_adv *= inv, sum->d_cls *= inv, sum->g_adv *= inv, sum->g_cls *= inv;
    sum->skl *= inv, sum->con *= inv, sum->l1 *= inv, sum->vel *= inv, sum->spd *= inv, sum->att *= inv;
    return 0;
}

static double total_d(const rg_train_opts *o, const rg_losses *l)
{
    return ((o->terms & RG_TERM_ADV) ? l->d_adv : 0) + ((o->terms & RG_TERM_CLS) ? l->d_cls : 0);
}

static double total_g(const rg_train_opts *o, const rg_losses *l)
{
    return o->adv * (((o->terms & RG_TERM_ADV) ? l->g_adv : 0) + ((o->terms & RG_TERM_CLS) ? l->g_cls : 0)) +
           ((o->terms & RG_TERM_SKL) ? o->alpha * l->skl : 0) +
           ((o->terms & RG_TERM_CON) ? o->beta * l->con : 0) +
           ((o->terms & RG_TERM_L1) ? o->gamma * l->l1 : 0) +
           ((o->terms & RG_TERM_VEL) ? o->vel * l->vel : 0) +
           ((o->terms & RG_TERM_SPD) ? o->speed * l->spd : 0) +
           ((o->terms & RG_TERM_ATT) ? o->guide * l->att : 0);
}

/* NAN when a distributed reduce failed. */
double rg_trainer_loss_d(rg_trainer *tr, const rg_batch *b, int want_grad, rg_losses *out)
{
    rg_losses l;
    if (run_workers(tr, b, 0, want_grad, 0, &l) < 0)
        return NAN;
    l.total_d = total_d(&tr->o, &l);
    if (out)
        *out = l;
    return l.total_d;
}

static double loss_g(rg_trainer *tr, const rg_batch *b, int want_grad, int g_fresh,
                     rg_losses *out)
{
    rg_losses l;
    if (run_workers(tr, b, 1, want_grad, g_fresh, &l) < 0)
        return NAN;
    l.total_g = total_g(&tr->o, &l);
    if (out)
        *out = l;
    return l.total_g;
}

double rg_trainer_loss_g(rg_trainer *tr, const rg_batch *b, int want_grad, rg_losses *out)
{
    return loss_g(tr, b, want_grad, 0, out);
}

/* RMSprop over [lo, hi) (rmsprop_update), after optional clipping of the
 * range's gradient norm (its sum in order, on this thread). */
static void rmsprop(rg_trainer *tr, size_t lo, size_t hi, double lr)
{
    const rg_train_opts *o = &tr->o;
    const rg_real *g = tr->grad;
    double scale = 1;
    if (o->clip > 0) {
        double n2 = 0;
        for (size_t i = lo; i < hi; i++)
            n2 += (double)g[i] * g[i];
        if (n2 > o->clip * o->clip)
            scale = o->clip / sqrt(n2);
    }
    run_slices(tr, (slice_job){.tr = tr, .op = SLICE_RMSPROP, .lr = lr, .scale = scale}, lo, hi);
}

/* The output layer's decoupled weight decay (rg_train_opts.out_decay). */
static void decay_output(rg_trainer *tr, double lr)
{
    const rg_dims *d = &tr->m->lay.d;
    rg_weights *w = &tr->m->w;
    double keep = fmax(0, 1 - lr * tr->o.out_decay); /* a schedule may raise lr */
    if (tr->o.out_decay <= 0)
        return;
    for (size_t i = 0; i < (size_t)d->D * d->hd; i++)
        w->out_w[i] = (rg_real)(w->out_w[i] * keep);
    for (int i = 0; i < d->D; i++)
        w->out_b[i] = (rg_real)(w->out_b[i] * keep);
}

void rg_trainer_pick_noise(rg_trainer *tr, const rg_batch *b, int K, const rg_real *cand,
                           rg_real *z)
{
    if (!tr->m->lay.d.nz || K < 1)
        return;
    for (int i = 0; i < tr->n_workers; i++) {
        tr->w[i].cand = cand;
        tr->w[i].K = K;
        tr->w[i].pick = z;
    }
    rg_losses unused;
    run_workers(tr, b, 2, 0, 0, &unused);
}

void rg_trainer_set_lr(rg_trainer *tr, double lr, double lr_d)
{
    tr->o.lr = lr;
    tr->o.lr_d = lr_d;
}

int rg_trainer_step(rg_trainer *tr, const rg_batch *b, rg_losses *out)
{
    rg_losses ld, lg;
    const rg_layout *l = &tr->m->lay;
    rg_trainer_loss_d(tr, b, 1, &ld);
    if (tr->lost)
        return -1;
    rmsprop(tr, l->d_begin, l->d_end, tr->o.lr_d > 0 ? tr->o.lr_d : tr->o.lr);
    loss_g(tr, b, 1, 1, &lg); /* G is unchanged since the D step's forward pass */
    if (tr->lost)
        return -1;
    rmsprop(tr, l->g_begin, l->g_end, tr->o.lr);
    decay_output(tr, tr->o.lr);
    if (out) {
        *out = lg;
        out->d_adv = ld.d_adv;
        out->d_cls = ld.d_cls;
        out->total_d = ld.total_d;
    }
    return 0;
}
