/* stream.c -- the step API: one actor frame in, one reactor frame out, with
 * causal attention.  Frame by frame it computes what gen_forward computes for
 * the whole sequence; a session owns only its state, never the model. */
#include "attention.h"
#include "blas.h"
#include "lstm.h"
#include "mathx.h"
#include "model.h"
#include "norm.h"

#include <limits.h>
#include <stdlib.h>
#include <string.h>

struct rg_stream {
    const rg_model *m;
    int max_t, t; /* t counts the frames run, the pre-roll's included */
    int preroll;  /* the model's pre-roll when the stream was made (rg_model_set_preroll) */
    rg_frame frame;
    rg_real *henc;     /* [max_t][E] encoder states */
    rg_real *keys;     /* [max_t][Ha] */
    rg_real *xhat;     /* [max_t][D] generated, standardized */
    rg_real *enc_c[2]; /* [E] cell states, ping-pong by frame parity */
    rg_real *dec_h[2], *dec_c[2]; /* [Hd] */
    rg_real *disc_h[2], *disc_c[2]; /* [Hdisc] forward direction of D, run as we go */
    rg_real *bwd_h[2], *bwd_c[2];   /* [Hdisc] D's backward direction, for the summary */
    rg_real *x0;       /* [D] x̂_0 */
    rg_real *z;        /* [4 max(He, Hd, Hdisc)] gates scratch */
    rg_real *u;        /* [D+E] decoder input */
    rg_real *q;        /* [Ha] */
    rg_real *alpha;    /* [max_t] */
    rg_real *pose;     /* [D] */
    rg_real *v;        /* [D] x̂_t - x̂_{t-1}, D's velocity input (d->disc_vel) */
    rg_real *zg;       /* [4Hd] the noise's share of the decoder gates (noise models) */
    /* actor skip: [D] each, standardized; the skip's view ã (gen_skip_actor)
     * of frames 0, t-1 and t, and the actor's own frames t-1 and t-2 */
    rg_real *a_first, *a_prev, *a_skip, *a_raw1, *a_raw2;
    rg_real *mem;
};

static size_t stream_walk(rg_stream *st, const rg_dims *d, int T, rg_real *mem)
{
    size_t n = 0;
    int G = 4 * (d->he > d->hd ? d->he : d->hd);
    if (4 * d->hdisc > G)
        G = 4 * d->hdisc;
#define SLOT(ptr, count) RG_SLOT(mem, n, ptr, count)
    SLOT(st->henc, (size_t)T * d->E);
    SLOT(st->keys, (size_t)T * d->ha);
    SLOT(st->xhat, (size_t)T * d->D);
    for (int i = 0; i < 2; i++) {
        SLOT(st->enc_c[i], (size_t)d->E);
        SLOT(st->dec_h[i], (size_t)d->hd);
        SLOT(st->dec_c[i], (size_t)d->hd);
        SLOT(st->disc_h[i], (size_t)d->hdisc);
        SLOT(st->disc_c[i], (size_t)d->hdisc);
        SLOT(st->bwd_h[i], (size_t)d->hdisc);
        SLOT(st->bwd_c[i], (size_t)d->hdisc);
    }
    SLOT(st->x0, (size_t)d->D);
    SLOT(st->z, (size_t)G);
    SLOT(st->u, (size_t)d->D + d->E);
    SLOT(st->v, (size_t)d->D);
    SLOT(st->q, (size_t)d->ha);
    SLOT(st->alpha, (size_t)T);
    SLOT(st->pose, (size_t)d->D);
    SLOT(st->zg, d->nz ? (size_t)4 * d->hd : 0);
    SLOT(st->a_first, d->skip ? (size_t)d->D : 0);
    SLOT(st->a_prev, d->skip ? (size_t)d->D : 0);
    SLOT(st->a_skip, d->skip ? (size_t)d->D : 0);
    SLOT(st->a_raw1, d->skip_median ? (size_t)d->D : 0);
    SLOT(st->a_raw2, d->skip_median ? (size_t)d->D : 0);
#undef SLOT
    return n;
}

rg_stream *rg_stream_new(const rg_model *m, int max_frames, const rg_real *reactor_start, char *err,
                         size_t errlen)
{
    return rg_stream_new_ex(m, max_frames, reactor_start, 0, NULL, err, errlen);
}

rg_stream *rg_stream_new_sampled(const rg_model *m, int max_frames, const rg_real *reactor_start,
                                 unsigned long long seed, char *err, size_t errlen)
{
    return rg_stream_new_ex(m, max_frames, reactor_start, seed, NULL, err, errlen);
}

/* The arguments of a new stream; RG_EINVAL naming the first bad one. */
static int check_new(const rg_model *m, int max_frames, const rg_real *reactor_start,
                     char *err, size_t errlen)
{
    if (!m)
        return rg_fail(err, errlen, "stream: no model");
    if (max_frames < 1)
        return rg_fail(err, errlen, "max_frames: %d, expected at least 1", max_frames);
    if (max_frames > INT_MAX - m->preroll)
        return rg_errorf(err, errlen, RG_ERANGE, "max_frames: %d, more than a stream can count "
                         "with the model's pre-roll of %d", max_frames, m->preroll);
    if (m->cfg.start == RG_START_SEEDED && !reactor_start)
        return rg_fail(err, errlen, "reactor_start: required by this seeded model");
    if (m->cfg.start == RG_START_ZERO && reactor_start)
        return rg_fail(err, errlen, "reactor_start: not accepted by this model (zero start)");
    if (reactor_start)
        return rg_check_finite(reactor_start, (size_t)m->lay.d.D, "reactor_start", m->lay.d.J,
                               err, errlen);
    return 0;
}

rg_stream *rg_stream_new_ex(const rg_model *m, int max_frames, const rg_real *reactor_start,
                            unsigned long long seed, rg_status *status, char *err, size_t errlen)
{
    int rc = check_new(m, max_frames, reactor_start, err, errlen);
    if (rc < 0) {
        if (status)
            *status = (rg_status)rc;
        return NULL;
    }
    const rg_dims *d = &m->lay.d;
    const int K = m->preroll;
    rg_stream *st = calloc(1, sizeof *st);
    if (!st)
        goto oom;
    size_t n = stream_walk(st, d, max_frames + K, NULL);
    if (!(st->mem = calloc(n, sizeof *st->mem)))
        goto oom;
    stream_walk(st, d, max_frames + K, st->mem);
    st->m = m;
    st->max_t = max_frames;
    st->preroll = K;
    if (reactor_start) /* standardized once the first actor frame fixes the frame */
        memcpy(st->x0, reactor_start, (size_t)d->D * sizeof *st->x0);
    if (d->nz) {
        rg_real z[RG_MAX_NOISE];
        rg_noise_from_seed(seed, d->nz, z);
        rg_matmul_xwt(1, 4 * d->hd, d->nz, z, d->nz, m->w.dec_wz, 0, st->zg, 4 * d->hd);
    }
    if (status)
        *status = RG_OK;
    return st;
oom:
    free(st);
    rg_errorf(err, errlen, RG_ENOMEM, "out of memory for a stream of %d frames", max_frames);
    if (status)
        *status = RG_ENOMEM;
    return NULL;
}

void rg_stream_free(rg_stream *st)
{
    if (!st)
        return;
    free(st->mem);
    free(st);
}

/* the frames shown: the pre-roll's are not */
static int shown(const rg_stream *st) { return st->t > st->preroll ? st->t - st->preroll : 0; }

int rg_stream_frames(const rg_stream *st) { return shown(st); }

/* Encoder step: every part's LSTM reads this frame's features x [D]. */
static void stream_encode(rg_stream *st, const rg_real *x)
{
    const rg_dims *d = &st->m->lay.d;
    const rg_weights *w = &st->m->w;
    int t = st->t, E = d->E, H = d->he, cur = t & 1;
    rg_real px[3 * RG_MAX_JOINTS];
    for (int k = 0; k < d->K; k++) {
        for (int i = 0; i < d->part_in[k] / 3; i++)
            memcpy(px + 3 * i, x + 3 * d->part_joint[k][i], 3 * sizeof *px);
        lstm_input_forward(&w->enc[k], d->part_in[k], H, 1, px, d->part_in[k], st->z);
        const rg_real *h_prev = t ? st->henc + (size_t)(t - 1) * E + k * H : NULL;
        const rg_real *c_prev = t ? st->enc_c[!cur] + k * H : NULL;
        rg_real *c = st->enc_c[cur] + k * H, *h = st->henc + (size_t)t * E + k * H;
        if (st->m->precision == RG_PRECISION_INT8) /* as the offline encoder at int8 */
            lstm_step_forward_i8(&st->m->i8.enc_whh[k], H, 1, st->z, h_prev, E, c_prev, c, h, E);
        else
            lstm_step_forward(&w->enc[k], H, 1, st->z, h_prev, E, c_prev, c, h, E);
    }
    memcpy(st->keys + (size_t)t * d->ha, w->att_b, (size_t)d->ha * sizeof *st->keys);
    if (st->m->precision == RG_PRECISION_BF16)
        rg_matmul_xwt_bf16(1, d->ha, E, st->henc + (size_t)t * E, E, st->m->bf16.att_wh, 1,
                           st->keys + (size_t)t * d->ha, d->ha);
    else if (st->m->precision == RG_PRECISION_INT8)
        rg_i8_xwt(1, 0, d->ha, 0, st->henc + (size_t)t * E, E, &st->m->i8.att_wh, 1,
                  st->keys + (size_t)t * d->ha, d->ha);
    else
        rg_matmul_xwt(1, d->ha, E, st->henc + (size_t)t * E, E, w->att_wh, 1,
                      st->keys + (size_t)t * d->ha, d->ha);
}

/* Decoder step t over encoder states 0..t; writes x̂_t. */
static void stream_decode(rg_stream *st)
{
    const rg_dims *d = &st->m->lay.d;
    const rg_weights *w = &st->m->w;
    int t = st->t, D = d->D, U = D + d->E, Hd = d->hd, cur = t & 1;
    const rg_real *h_prev = t ? st->dec_h[!cur] : NULL;
    const rg_bf16_weights *lp = st->m->precision == RG_PRECISION_BF16 ? &st->m->bf16 : NULL;
    const rg_i8_weights *l8 = st->m->precision == RG_PRECISION_INT8 ? &st->m->i8 : NULL;
    if (h_prev && lp)
        rg_matmul_xwt_bf16(1, d->ha, Hd, h_prev, Hd, lp->att_wd, 0, st->q, d->ha);
    else if (h_prev && l8)
        rg_i8_xwt(1, 0, d->ha, 0, h_prev, Hd, &l8->att_wd, 0, st->q, d->ha);
    else if (h_prev)
        rg_matmul_xwt(1, d->ha, Hd, h_prev, Hd, w->att_wd, 0, st->q, d->ha);
    else
        memset(st->q, 0, (size_t)d->ha * sizeof *st->q);
    att_dims ad = {t + 1, 1, t + 1, d->ha, d->E};
    att_step_forward(&ad, st->keys, st->henc, st->q, w->att_v, st->alpha, st->u + D, U);
    memcpy(st->u, t ? st->xhat + (size_t)(t - 1) * D : st->x0, (size_t)D * sizeof *st->u);
    if (lp) {
        memcpy(st->z, w->dec.b, (size_t)4 * Hd * sizeof *st->z);
        rg_matmul_xwt_bf16(1, 4 * Hd, U, st->u, U, lp->dec_wih, 1, st->z, 4 * Hd);
    } else if (l8) {
        /* the pose x̂_{t-1} and the context r_t quantized apart: their
         * ranges differ (standardized poses against r in [-1, 1]), and one
         * scale for both would spend the context's few levels on the pose */
        memcpy(st->z, w->dec.b, (size_t)4 * Hd * sizeof *st->z);
        rg_i8_xwt(1, 0, 4 * Hd, 0, st->u, U, &l8->dec_wih, 1, st->z, 4 * Hd);
        rg_i8_xwt(1, 0, 4 * Hd, 1, st->u + D, U, &l8->dec_wih, 1, st->z, 4 * Hd);
    } else {
        lstm_input_forward(&w->dec, U, Hd, 1, st->u, U, st->z);
    }
    for (int i = 0; d->nz && i < 4 * Hd; i++)
        st->z[i] += st->zg[i];
    if (lp)
        lstm_step_forward_bf16(lp->dec_whh, Hd, 1, st->z, h_prev, Hd, t ? st->dec_c[!cur] : NULL,
                               st->dec_c[cur], st->dec_h[cur], Hd);
    else if (l8)
        lstm_step_forward_i8(&l8->dec_whh, Hd, 1, st->z, h_prev, Hd, t ? st->dec_c[!cur] : NULL,
                             st->dec_c[cur], st->dec_h[cur], Hd);
    else
        lstm_step_forward(&w->dec, Hd, 1, st->z, h_prev, Hd, t ? st->dec_c[!cur] : NULL,
                          st->dec_c[cur], st->dec_h[cur], Hd);
    rg_real *x = st->xhat + (size_t)t * D;
    memcpy(x, w->out_b, (size_t)D * sizeof *x);
    rg_matmul_xwt(1, D, Hd, st->dec_h[cur], Hd, w->out_w, 1, x, D);
    if (d->residual)
        for (int i = 0; i < D; i++)
            x[i] += st->u[i]; /* u starts with x̂_{t-1} */
    else if (d->anchored)
        for (int i = 0; i < D; i++)
            x[i] += st->x0[i];
    if (d->skip) { /* + S (ã_t - ã_ref), as generator.c's skip_input */
        const rg_real *ref = d->residual && t ? st->a_prev : st->a_first;
        rg_real delta[3 * RG_MAX_JOINTS];
        for (int i = 0; i < D; i++)
            delta[i] = st->a_skip[i] - ref[i];
        rg_matmul_xwt(1, D, D, delta, D, w->out_skip, 1, x, D);
    }
}

/* The actor skip's view of this frame (st->pose, standardized), as
 * gen_skip_actor over the frames seen so far; frame 0 also fills the
 * history, so that frames 0 and 1 read a_0 as the batched pass does. */
static void skip_view(rg_stream *st)
{
    const rg_dims *d = &st->m->lay.d;
    const size_t n = (size_t)d->D * sizeof *st->pose;
    if (st->t == 0) {
        memcpy(st->a_first, st->pose, n);
        if (d->skip_median) {
            memcpy(st->a_raw1, st->pose, n);
            memcpy(st->a_raw2, st->pose, n);
        }
    }
    for (int i = 0; i < d->D; i++)
        st->a_skip[i] = d->skip_median ? rg_median3(st->a_raw2[i], st->a_raw1[i], st->pose[i])
                                       : st->pose[i];
}

/* After the step: this frame's view becomes ã_{t-1}, and its pose a_{t-1}. */
static void skip_advance(rg_stream *st)
{
    const rg_dims *d = &st->m->lay.d;
    const size_t n = (size_t)d->D * sizeof *st->pose;
    memcpy(st->a_prev, st->a_skip, n);
    if (d->skip_median) {
        memcpy(st->a_raw2, st->a_raw1, n);
        memcpy(st->a_raw1, st->pose, n);
    }
}

/* One step of one direction of D over shown frame f of x̂ (frame
 * preroll + f of the pass); state slot by the parity of the direction's
 * step i.  A velocity D (docs/model.md §4) also reads x̂_f - x̂_{f-1}, 0 at
 * the first shown frame, as disc_forward does. */
static void disc_step(rg_stream *st, const rg_lstm_w *lw, const rg_real *wv, rg_real *const h[2],
                      rg_real *const c[2], int i, int f)
{
    const rg_dims *d = &st->m->lay.d;
    const rg_real *x = st->xhat + (size_t)(st->preroll + f) * d->D;
    int cur = i & 1;
    lstm_input_forward(lw, d->D, d->hdisc, 1, x, d->D, st->z);
    if (wv && f > 0) {
        for (int j = 0; j < d->D; j++)
            st->v[j] = x[j] - x[j - d->D];
        rg_matmul_xwt(1, 4 * d->hdisc, d->D, st->v, d->D, wv, 1, st->z, 4 * d->hdisc);
    }
    lstm_step_forward(lw, d->hdisc, 1, st->z, i ? h[!cur] : NULL, d->hdisc, i ? c[!cur] : NULL,
                      c[cur], h[cur], d->hdisc);
}

/* One frame of the pass from st->pose: the encoder, the decoder, the skip. */
static void stream_frame(rg_stream *st)
{
    const rg_dims *d = &st->m->lay.d;
    if (d->skip)
        skip_view(st);
    stream_encode(st, st->pose);
    stream_decode(st);
    if (d->skip)
        skip_advance(st);
}

rg_status rg_stream_step(rg_stream *st, const rg_real *actor_pose, rg_real *reactor_pose,
                         rg_real *attn, char *err, size_t errlen)
{
    const rg_model *m = st->m;
    const rg_dims *d = &m->lay.d;
    const rg_weights *w = &m->w;
    if (shown(st) >= st->max_t)
        return rg_errorf(err, errlen, RG_ERANGE,
                         "stream: the session's limit of %d frames is reached", st->max_t);
    if (rg_check_finite(actor_pose, (size_t)d->D, "pose", d->J, err, errlen) < 0)
        return -1;
    if (st->t == 0) {
        if (rg_frame_from_pose(&m->skel, actor_pose, &st->frame, err, errlen) < 0)
            return -1;
        if (m->cfg.start == RG_START_SEEDED) {
            rg_frame_apply(&st->frame, d->J, st->x0, st->x0);
            rg_standardize(1, d->D, w->b_mean, w->b_std, st->x0, st->x0);
        }
    }
    rg_frame_apply(&st->frame, d->J, actor_pose, st->pose);
    rg_standardize(1, d->D, w->a_mean, w->a_std, st->pose, st->pose);
    if (st->t == 0)
        for (int k = 0; k < st->preroll; k++) { /* the pre-roll: frame 0, unshown */
            stream_frame(st);
            st->t++;
        }
    stream_frame(st);
    const int f = shown(st);
    disc_step(st, &w->disc_fwd, w->disc_fwd_wv, st->disc_h, st->disc_c, f, f);
    rg_destandardize(1, d->D, w->b_mean, w->b_std, st->xhat + (size_t)st->t * d->D, reactor_pose);
    rg_frame_invert(&st->frame, d->J, reactor_pose, reactor_pose);
    if (attn)
        att_fold_preroll(st->preroll, f + 1, st->alpha, attn);
    st->t++;
    return 0;
}

rg_status rg_stream_summary(rg_stream *st, rg_real *probabilities, rg_real *realism, char *err,
                            size_t errlen)
{
    const rg_model *m = st->m;
    const rg_dims *d = &m->lay.d;
    const rg_weights *w = &m->w;
    int T = shown(st), H = d->hdisc, N1 = d->N + 1;
    if (T == 0)
        return rg_fail(err, errlen, "stream: no frames yet");
    /* D's backward LSTM reads x̂_T..x̂_1 from a zero state, in states of
     * the stream's own (not the stack: a session thread's is not large) */
    rg_real *const *h2 = st->bwd_h, *const *c2 = st->bwd_c;
    for (int i = 0; i < T; i++)
        disc_step(st, &w->disc_bwd, w->disc_bwd_wv, h2, c2, i, T - 1 - i);
    const rg_real *hf = st->disc_h[(T - 1) & 1], *hbk = h2[(T - 1) & 1];
    rg_real logits[RG_MAX_CLASSES];
    rg_real lb = w->db_b[0];
    for (int j = 0; j < H; j++)
        lb += w->db_w[j] * hf[j] + w->db_w[H + j] * hbk[j];
    for (int k = 0; k < N1; k++) {
        const rg_real *row = w->dm_w + (size_t)k * 2 * H;
        logits[k] = w->dm_b[k];
        for (int j = 0; j < H; j++)
            logits[k] += row[j] * hf[j] + row[H + j] * hbk[j];
    }
    rg_softmax(logits, N1, probabilities);
    *realism = rg_sigmoid(lb);
    return 0;
}
