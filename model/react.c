/* react.c -- whole-sequence inference in the caller's world frame:
 * canonicalize, standardize, run G (and D for the class probabilities),
 * then bring the reaction back. */
#include "discriminator.h"
#include "generator.h"
#include "mathx.h"
#include "norm.h"

#include <stdlib.h>
#include <string.h>

struct rg_workspace {
    const rg_model *m;
    int max_b, max_t;
    gen_acts g;
    disc_acts dsc;
    rg_real *xa;  /* [T][B][D] standardized canonical actor */
    rg_real *x0;  /* [B][D] */
    rg_real *mem; /* the one allocation behind all of the above */
};

rg_workspace *rg_workspace_new(const rg_model *m, int max_batch, int max_frames)
{
    if (max_batch < 1 || max_frames < 1)
        return NULL;
    const rg_dims *d = &m->lay.d;
    size_t ng = gen_acts_size(d, max_batch, max_frames);
    size_t nd = disc_acts_size(d, max_batch, max_frames);
    size_t nx = (size_t)max_frames * max_batch * d->D, n0 = (size_t)max_batch * d->D;
    rg_workspace *ws = calloc(1, sizeof *ws);
    if (!ws)
        return NULL;
    ws->mem = malloc((ng + nd + nx + n0) * sizeof *ws->mem);
    if (!ws->mem) {
        free(ws);
        return NULL;
    }
    ws->m = m;
    ws->max_b = max_batch;
    ws->max_t = max_frames;
    gen_acts_bind(&ws->g, d, max_batch, max_frames, ws->mem);
    disc_acts_bind(&ws->dsc, d, max_batch, max_frames, ws->mem + ng);
    ws->xa = ws->mem + ng + nd;
    ws->x0 = ws->xa + nx;
    return ws;
}

void rg_workspace_free(rg_workspace *ws)
{
    if (!ws)
        return;
    free(ws->mem);
    free(ws);
}

void rg_reaction_free(rg_reaction *r)
{
    if (!r)
        return;
    free(r->reaction);
    free(r->probabilities);
    free(r->attention);
    memset(r, 0, sizeof *r);
}

/* Checks of the caller's arguments; each message names the input. */
static int check_inputs(const rg_model *m, const rg_workspace *ws, int T, const rg_real *actor,
                        const rg_real *reactor_start, char *err, size_t errlen)
{
    int J = m->skel.n_joints;
    if (ws->m != m)
        return rg_fail(err, errlen, "workspace: made for another model");
    if (T < 1)
        return rg_fail(err, errlen, "actor: expected at least one frame");
    if (T > ws->max_t)
        return rg_fail(err, errlen, "actor: %d frames, more than the workspace's %d", T,
                       ws->max_t);
    if (rg_check_finite(actor, (size_t)T * J * 3, "actor", J, err, errlen) < 0)
        return -1;
    if (m->cfg.start == RG_START_SEEDED && !reactor_start)
        return rg_fail(err, errlen, "reactor_start: required by this seeded model");
    if (m->cfg.start == RG_START_ZERO && reactor_start)
        return rg_fail(err, errlen, "reactor_start: not accepted by this model (zero start)");
    if (reactor_start && rg_check_finite(reactor_start, (size_t)J * 3, "reactor_start", J, err,
                                         errlen) < 0)
        return -1;
    return 0;
}

int rg_react(const rg_model *m, rg_workspace *ws, int T, const rg_real *actor,
             const rg_real *reactor_start, int causal, int want, rg_reaction *out, char *err,
             size_t errlen)
{
    const rg_dims *d = &m->lay.d;
    const rg_weights *w = &m->w;
    const int D = d->D, N1 = d->N + 1;
    rg_frame f;
    memset(out, 0, sizeof *out);
    if (check_inputs(m, ws, T, actor, reactor_start, err, errlen) < 0)
        return -1;
    char why[200];
    if (rg_frame_from_pose(&m->skel, actor, &f, why, sizeof why) < 0)
        return rg_fail(err, errlen, "actor[0]: %s", why);
    if (causal < 0)
        causal = m->cfg.attention == RG_ATT_CAUSAL;
    rg_frame_apply(&f, T * d->J, actor, ws->xa);
    rg_standardize(T, D, w->a_mean, w->a_std, ws->xa, ws->xa);
    if (reactor_start) {
        rg_frame_apply(&f, d->J, reactor_start, ws->x0);
        rg_standardize(1, D, w->b_mean, w->b_std, ws->x0, ws->x0);
    }
    gen_forward(w, d, &ws->g, 1, T, ws->xa, reactor_start ? ws->x0 : NULL, causal);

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
    rg_destandardize(T, D, w->b_mean, w->b_std, ws->g.xhat, out->reaction);
    rg_frame_invert(&f, T * d->J, out->reaction, out->reaction);
    if (want & RG_WANT_CLASSES) {
        disc_forward(w, d, &ws->dsc, 1, T, ws->g.xhat);
        rg_softmax(ws->dsc.logit_m, N1, out->probabilities);
        out->realism = rg_sigmoid(ws->dsc.logit_b[0]);
    }
    if (want & RG_WANT_ATTENTION)
        memcpy(out->attention, ws->g.alpha, (size_t)T * T * sizeof *out->attention);
    return 0;
oom:
    rg_reaction_free(out);
    return rg_fail(err, errlen, "out of memory for a reaction of %d frames", T);
}
