/* react.c -- whole-sequence inference in the caller's world frame:
 * canonicalize, standardize, run G (and D for the class probabilities),
 * then bring the reaction back. */
#include "attention.h"
#include "discriminator.h"
#include "generator.h"
#include "mathx.h"
#include "norm.h"
#include "rng.h"

#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

struct rg_workspace {
    const rg_model *m;
    int max_b, max_t;
    int preroll; /* the model's pre-roll when the workspace was made: room for max_t + preroll */
    gen_acts g;
    disc_acts dsc;
    rg_real *xa;  /* [T][B][D] standardized canonical actor */
    rg_real *x0;  /* [B][D] */
    rg_real *z;   /* [B][Z] noise (noise models) */
    rg_real *mem; /* the one allocation behind all of the above */
    rg_par *par;  /* the helper of --intra-threads 2, or NULL */
};

rg_workspace *rg_workspace_new(const rg_model *m, int max_batch, int max_frames)
{
    return rg_workspace_new_ex(m, max_batch, max_frames, NULL, NULL, 0);
}

/* Far beyond any workspace that fits in memory (the activations of G grow
 * with frames squared): sizes past it are refused before their products
 * could overflow size_t. */
#define WS_MAX_VALUES ((size_t)1 << 40)

rg_workspace *rg_workspace_new_ex(const rg_model *m, int max_batch, int max_frames,
                                  rg_status *status, char *err, size_t errlen)
{
    rg_status st = RG_OK;
    rg_workspace *ws = NULL;
    if (!m) {
        st = rg_fail(err, errlen, "workspace: no model");
        goto out;
    }
    if (max_batch < 1 || max_frames < 1) {
        st = rg_fail(err, errlen, "workspace: %d sequences of %d frames, expected at least 1 of 1",
                     max_batch, max_frames);
        goto out;
    }
    const rg_dims *d = &m->lay.d;
    /* the generator runs the pre-roll's frames too (rg_model_set_preroll) */
    const int K = m->preroll, TT = max_frames > INT_MAX - K ? INT_MAX : max_frames + K;
    /* the attention's values per (sequence, frame pair), the layers' per
     * (sequence, frame): well above what the _size functions add up, and
     * computed in double, so that it cannot overflow itself */
    double bound = (double)max_batch * TT *
                   (4.0 * TT + 16.0 * (d->E + d->ha + d->hd + d->hdisc + d->D + 1));
    if (bound > (double)WS_MAX_VALUES) {
        st = rg_errorf(err, errlen, RG_ERANGE,
                       "workspace: %d sequences of %d frames need more memory than a process "
                       "can address",
                       max_batch, max_frames);
        goto out;
    }
    size_t ng = gen_acts_size(d, max_batch, TT);
    size_t nd = disc_acts_size(d, max_batch, max_frames);
    size_t nx = (size_t)TT * max_batch * d->D, n0 = (size_t)max_batch * d->D,
           nz = (size_t)max_batch * d->nz;
    size_t total = ng + nd + nx + n0 + nz + 1;
    if (!(ws = calloc(1, sizeof *ws)) || !(ws->mem = malloc(total * sizeof *ws->mem))) {
        free(ws);
        ws = NULL;
        st = rg_errorf(err, errlen, RG_ENOMEM,
                       "out of memory for a workspace of %d sequences of %d frames (%zu MiB)",
                       max_batch, max_frames, total * sizeof(rg_real) >> 20);
        goto out;
    }
    ws->m = m;
    ws->max_b = max_batch;
    ws->max_t = max_frames;
    ws->preroll = K;
    gen_acts_bind(&ws->g, d, max_batch, TT, ws->mem);
    disc_acts_bind(&ws->dsc, d, max_batch, max_frames, ws->mem + ng);
    ws->xa = ws->mem + ng + nd;
    ws->x0 = ws->xa + nx;
    ws->z = ws->x0 + n0;
out:
    if (status)
        *status = st;
    return ws;
}

void rg_workspace_free(rg_workspace *ws)
{
    if (!ws)
        return;
    rg_par_free(ws->par);
    free(ws->mem);
    free(ws);
}

rg_status rg_workspace_set_intra_threads(rg_workspace *ws, int n, char *err, size_t errlen)
{
    if (!ws)
        return rg_fail(err, errlen, "intra-op threads: no workspace");
    if (n != 1 && n != 2)
        return rg_fail(err, errlen, "intra-op threads: %d, expected 1 or 2", n);
    if ((n == 2) == (ws->par != NULL))
        return RG_OK;
    if (n == 1) {
        rg_par_free(ws->par);
        ws->par = NULL;
        return RG_OK;
    }
    return rg_par_new(&ws->par, err, errlen);
}

int rg_workspace_intra_threads(const rg_workspace *ws) { return ws && ws->par ? 2 : 1; }

void rg_reaction_free(rg_reaction *r)
{
    if (!r)
        return;
    free(r->reaction);
    free(r->probabilities);
    free(r->attention);
    memset(r, 0, sizeof *r);
}

/* Checks of one sequence's arguments; each message names the input (aname,
 * rname: "actor" and "reactor_start" alone, "actor 3" ... in a batch). */
static int check_inputs(const rg_model *m, const rg_workspace *ws, int T, const rg_real *actor,
                        const rg_real *reactor_start, const char *aname, const char *rname,
                        char *err, size_t errlen)
{
    int J = m->skel.n_joints;
    if (ws->m != m)
        return rg_fail(err, errlen, "workspace: made for another model");
    if (T < 1)
        return rg_fail(err, errlen, "%s: expected at least one frame", aname);
    if (T > ws->max_t)
        return rg_errorf(err, errlen, RG_ERANGE, "%s: %d frames, more than the workspace's %d",
                         aname, T, ws->max_t);
    if (!actor)
        return rg_fail(err, errlen, "%s: missing", aname);
    if (rg_check_finite(actor, (size_t)T * J * 3, aname, J, err, errlen) < 0)
        return -1;
    if (m->cfg.start == RG_START_SEEDED && !reactor_start)
        return rg_fail(err, errlen, "%s: required by this seeded model", rname);
    if (m->cfg.start == RG_START_ZERO && reactor_start)
        return rg_fail(err, errlen, "%s: not accepted by this model (zero start)", rname);
    if (reactor_start && rg_check_finite(reactor_start, (size_t)J * 3, rname, J, err,
                                         errlen) < 0)
        return -1;
    return 0;
}

/* Sequence i of n: check it, fix its canonical frame, and write its
 * standardized canonical features into row t * n + i of ws->xa (and row i
 * of ws->x0 when seeded). */
static int prepare_one(const rg_model *m, rg_workspace *ws, int n, int i, int T,
                       const rg_real *actor, const rg_real *reactor_start, rg_frame *f,
                       char *err, size_t errlen)
{
    const int K = ws->preroll; /* rows 0..K-1: the pre-roll, copies of frame 0 */
    const rg_dims *d = &m->lay.d;
    const rg_weights *w = &m->w;
    const int D = d->D;
    char aname[32], rname[48], why[200];
    if (n == 1) {
        snprintf(aname, sizeof aname, "actor");
        snprintf(rname, sizeof rname, "reactor_start");
    } else {
        snprintf(aname, sizeof aname, "actor %d", i);
        snprintf(rname, sizeof rname, "reactor_start %d", i);
    }
    int rc = check_inputs(m, ws, T, actor, reactor_start, aname, rname, err, errlen);
    if (rc < 0)
        return rc;
    if (rg_frame_from_pose(&m->skel, actor, f, why, sizeof why) < 0)
        return rg_fail(err, errlen, "%s[0]: %s", aname, why);
    for (int t = 0; t < K + T; t++) {
        rg_real *row = ws->xa + ((size_t)t * n + i) * D;
        rg_frame_apply(f, d->J, actor + (size_t)(t < K ? 0 : t - K) * D, row);
        rg_standardize(1, D, w->a_mean, w->a_std, row, row);
    }
    if (reactor_start) {
        rg_real *row = ws->x0 + (size_t)i * D;
        rg_frame_apply(f, d->J, reactor_start, row);
        rg_standardize(1, D, w->b_mean, w->b_std, row, row);
    }
    return 0;
}

/* Sequence i of n's result from the forward passes: the reaction back in
 * its world frame, its class probabilities and realism, its attention. */
static int finish_one(const rg_model *m, const rg_workspace *ws, int n, int i, int T,
                      const rg_frame *f, int want, rg_reaction *out, char *err, size_t errlen)
{
    const rg_dims *d = &m->lay.d;
    const rg_weights *w = &m->w;
    const int D = d->D, N1 = d->N + 1;
    out->frames = T;
    out->joints = d->J;
    out->n_labels = N1;
    out->reaction = malloc((size_t)T * D * sizeof *out->reaction);
    if ((want & RG_WANT_CLASSES) && !(out->probabilities = malloc(N1 * sizeof(rg_real))))
        goto oom;
    if ((want & RG_WANT_ATTENTION) &&
        !(out->attention = malloc((size_t)T * T * sizeof *out->attention)))
        goto oom;
    if (!out->reaction)
        goto oom;
    const int K = ws->preroll, TT = T + K; /* shown: frames K.. of the pass */
    for (int t = 0; t < T; t++)
        rg_destandardize(1, D, w->b_mean, w->b_std, ws->g.xhat + ((size_t)(t + K) * n + i) * D,
                         out->reaction + (size_t)t * D);
    rg_frame_invert(f, T * d->J, out->reaction, out->reaction);
    if (want & RG_WANT_CLASSES) {
        rg_softmax(ws->dsc.logit_m + (size_t)i * N1, N1, out->probabilities);
        out->realism = rg_sigmoid(ws->dsc.logit_b[i]);
    }
    if (want & RG_WANT_ATTENTION)
        for (int t = 0; t < T; t++)
            att_fold_preroll(K, T, ws->g.alpha + ((size_t)(t + K) * n + i) * TT,
                              out->attention + (size_t)t * T);
    return 0;
oom:
    rg_reaction_free(out);
    return rg_errorf(err, errlen, RG_ENOMEM, "out of memory for a reaction of %d frames", T);
}

/* The common path of rg_react (n = 1) and rg_react_batch. */
void rg_noise_from_seed(unsigned long long seed, int Z, rg_real *z)
{
    rg_rng r = {seed};
    for (int i = 0; i < Z; i++)
        z[i] = seed ? (rg_real)rg_rng_normal(&r) : 0;
}

static int react_n(const rg_model *m, rg_workspace *ws, int n, int T,
                   const rg_real *const *actors, const rg_real *const *reactor_starts,
                   int causal, int want, const unsigned long long *seeds, rg_reaction *out,
                   char *err, size_t errlen)
{
    const rg_dims *d = &m->lay.d;
    const rg_weights *w = &m->w;
    rg_frame one, *f = &one;
    int seeded = 0, rc;
    if (n < 1)
        return rg_fail(err, errlen, "batch: expected at least one sequence, got %d", n);
    for (int i = 0; i < n; i++)
        memset(&out[i], 0, sizeof out[i]);
    if (ws->m != m)
        return rg_fail(err, errlen, "workspace: made for another model");
    if (ws->preroll != m->preroll)
        return rg_fail(err, errlen, "workspace: made before the model's preroll was set");
    if (n > ws->max_b)
        return rg_errorf(err, errlen, RG_ERANGE,
                         "batch: %d sequences, more than the workspace's %d", n, ws->max_b);
    if (n > 1 && !(f = malloc((size_t)n * sizeof *f)))
        return rg_errorf(err, errlen, RG_ENOMEM, "out of memory for a batch of %d", n);
    if (ws->par) /* a helper asleep since the last request wakes while we prepare */
        rg_par_warm(ws->par);
    for (int i = 0; i < n; i++) {
        const rg_real *rs = reactor_starts ? reactor_starts[i] : NULL;
        if ((rc = prepare_one(m, ws, n, i, T, actors[i], rs, &f[i], err, errlen)) < 0)
            goto out;
        seeded |= rs != NULL;
    }
    if (causal < 0)
        causal = m->cfg.attention == RG_ATT_CAUSAL;
    for (int i = 0; d->nz && i < n; i++)
        rg_noise_from_seed(seeds ? seeds[i] : 0, d->nz, ws->z + (size_t)i * d->nz);
    ws->g.bf16 = m->precision == RG_PRECISION_BF16 ? &m->bf16 : NULL;
    ws->g.i8 = m->precision == RG_PRECISION_INT8 ? &m->i8 : NULL;
    ws->g.par = ws->par;
    const int K = ws->preroll;
    gen_forward(w, d, &ws->g, n, T + K, ws->xa, seeded ? ws->x0 : NULL, d->nz ? ws->z : NULL,
                causal);
    if (want & RG_WANT_CLASSES) /* D judges the frames shown */
        disc_forward(w, d, &ws->dsc, n, T, ws->g.xhat + (size_t)K * n * d->D);
    for (int i = 0; i < n; i++)
        if ((rc = finish_one(m, ws, n, i, T, &f[i], want, &out[i], err, errlen)) < 0) {
            for (int k = 0; k < i; k++)
                rg_reaction_free(&out[k]);
            goto out;
        }
    rc = 0;
out:
    if (f != &one)
        free(f);
    return rc;
}

rg_status rg_react(const rg_model *m, rg_workspace *ws, int T, const rg_real *actor,
                   const rg_real *reactor_start, int causal, int want, rg_reaction *out, char *err,
                   size_t errlen)
{
    return react_n(m, ws, 1, T, &actor, &reactor_start, causal, want, NULL, out, err, errlen);
}

rg_status rg_react_sampled(const rg_model *m, rg_workspace *ws, int T, const rg_real *actor,
                           const rg_real *reactor_start, int causal, int want,
                           unsigned long long seed, rg_reaction *out, char *err, size_t errlen)
{
    return react_n(m, ws, 1, T, &actor, &reactor_start, causal, want, &seed, out, err, errlen);
}

rg_status rg_react_batch_sampled(const rg_model *m, rg_workspace *ws, int n, int frames,
                                 const rg_real *const *actors, const rg_real *const *reactor_starts,
                                 int causal, int want, const unsigned long long *seeds,
                                 rg_reaction *out, char *err, size_t errlen)
{
    return react_n(m, ws, n, frames, actors, reactor_starts, causal, want, seeds, out, err,
                   errlen);
}

rg_status rg_react_batch(const rg_model *m, rg_workspace *ws, int n, int frames,
                         const rg_real *const *actors, const rg_real *const *reactor_starts,
                         int causal, int want, rg_reaction *out, char *err, size_t errlen)
{
    return react_n(m, ws, n, frames, actors, reactor_starts, causal, want, NULL, out, err,
                   errlen);
}
