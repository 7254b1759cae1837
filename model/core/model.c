/* model.c -- allocation, random initialization and accessors of rg_model. */
#include "blas.h"
#include "model.h"
#include "names.h"
#include "rng.h"

#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* The config's choices and the class names; RG_EINVAL naming the first bad one. */
static int check_config(const rg_config *c, const char *const *classes, char *err,
                        size_t errlen)
{
    if (c->attention != RG_ATT_OFFLINE && c->attention != RG_ATT_CAUSAL)
        return rg_fail(err, errlen, "attention: expected offline or causal");
    if (c->start != RG_START_ZERO && c->start != RG_START_SEEDED)
        return rg_fail(err, errlen, "start: expected zero or seeded");
    const int mode = RG_OUTPUT_MODE(c->output);
    if ((mode != RG_OUTPUT_ABSOLUTE && mode != RG_OUTPUT_RESIDUAL && mode != RG_OUTPUT_ANCHORED) ||
        (c->output & ~(15 | RG_OUTPUT_ACTOR_SKIP | RG_OUTPUT_SKIP_MEDIAN | RG_OUTPUT_DISC_VELOCITY)) ||
        ((c->output & RG_OUTPUT_SKIP_MEDIAN) && !(c->output & RG_OUTPUT_ACTOR_SKIP)))
        return rg_fail(err, errlen,
                       "output: expected absolute, residual or anchored, with or without the "
                       "actor skip (its median filter only with the skip) and D's velocity input");
    if (!(c->fps > 0 && c->fps <= 1000))
        return rg_fail(err, errlen, "fps: %g, expected a number in (0, 1000]", c->fps);
    if (c->n_classes > 0 && !classes)
        return rg_fail(err, errlen, "classes: missing, expected %d names", c->n_classes);
    return rg_names_check("classes", classes, c->n_classes, err, errlen);
}

rg_model *rg_model_alloc(const rg_skeleton *s, const char *const *classes, const rg_config *c,
                         rg_status *status, char *err, size_t errlen)
{
    rg_blas_single_thread();
    rg_dims d;
    int rc;
    rg_model *m = NULL;
    if ((rc = rg_kernels_init(err, errlen)) < 0)
        goto fail;
    if (!s || !c) {
        rc = rg_fail(err, errlen, "model: no skeleton or no config");
        goto fail;
    }
    if ((rc = rg_skeleton_check(s, err, errlen)) < 0 ||
        (rc = rg_dims_make(s, c, &d, err, errlen)) < 0 ||
        (rc = check_config(c, classes, err, errlen)) < 0)
        goto fail;
    if (!(m = calloc(1, sizeof *m))) {
        rc = rg_errorf(err, errlen, RG_ENOMEM, "out of memory for a model");
        goto fail;
    }
    m->skel = *s;
    m->cfg = *c;
    for (int k = 0; k < c->n_classes; k++)
        snprintf(m->classes[k], RG_NAME_LEN, "%s", classes[k]);
    rg_layout_make(&d, &m->lay);
    m->buf = calloc(m->lay.total, sizeof *m->buf);
    if (!m->buf) {
        rc = rg_errorf(err, errlen, RG_ENOMEM, "out of memory for %zu parameters", m->lay.total);
        free(m);
        m = NULL;
        goto fail;
    }
    rg_weights_bind(&m->lay, m->buf, &m->w);
    rc = RG_OK;
fail:
    if (status)
        *status = (rg_status)rc;
    return m;
}

/* PyTorch's defaults: U(-1/sqrt(fan), 1/sqrt(fan)), fan the hidden size for
 * LSTM tensors and the input size for linear layers; bias vectors take the
 * fan of their weight.  Normalization starts as the identity. */
static double init_fan(const rg_tensor_spec *t, const rg_dims *d)
{
    static const char *lstm[] = {"enc.", "dec.", "disc.fwd.", "disc.bwd."};
    for (int i = 0; i < 4; i++)
        if (strncmp(t->name, lstm[i], strlen(lstm[i])) == 0)
            return t->rows / 4.0;
    if (t->cols)
        return t->cols;
    if (strcmp(t->name, "att.b") == 0)
        return d->E;
    if (strcmp(t->name, "att.v") == 0)
        return d->ha;
    if (strcmp(t->name, "out.bias") == 0)
        return d->hd;
    return 2.0 * d->hdisc; /* disc.b.bias, disc.m.bias */
}

static void init_tensor(const rg_tensor_spec *t, const rg_dims *d, rg_real *p, rg_rng *r)
{
    size_t n = (size_t)t->rows * (size_t)(t->cols ? t->cols : 1);
    double a = 1.0 / sqrt(init_fan(t, d));
    for (size_t i = 0; i < n; i++)
        p[i] = (rg_real)rg_rng_range(r, -a, a);
}

rg_model *rg_model_init(const rg_skeleton *s, const char *const *classes, const rg_config *c,
                        unsigned long long seed, char *err, size_t errlen)
{
    return rg_model_init_ex(s, classes, c, seed, NULL, err, errlen);
}

rg_model *rg_model_init_ex(const rg_skeleton *s, const char *const *classes, const rg_config *c,
                           unsigned long long seed, rg_status *status, char *err, size_t errlen)
{
    rg_model *m = rg_model_alloc(s, classes, c, status, err, errlen);
    if (!m)
        return NULL;
    rg_rng r = {seed};
    for (int i = 0; i < m->lay.n_tensors; i++) {
        const rg_tensor_spec *t = &m->lay.t[i];
        if (t->group != RG_GROUP_NORM)
            init_tensor(t, &m->lay.d, m->buf + t->offset, &r);
    }
    for (int i = 0; i < m->lay.d.D; i++) {
        m->w.a_std[i] = 1;
        m->w.b_std[i] = 1;
    }
    /* A residual or anchored output layer starts at zero, so that a new
     * seeded model holds the reactor's first pose (the zero-velocity
     * baseline) and training only has to learn the motion on top of it. */
    if (RG_OUTPUT_MODE(c->output) == RG_OUTPUT_RESIDUAL ||
        RG_OUTPUT_MODE(c->output) == RG_OUTPUT_ANCHORED) {
        memset(m->w.out_w, 0, (size_t)m->lay.d.D * m->lay.d.hd * sizeof *m->w.out_w);
        memset(m->w.out_b, 0, (size_t)m->lay.d.D * sizeof *m->w.out_b);
    }
    /* The actor skip starts at zero too: a new model is the plain one. */
    if (m->w.out_skip)
        memset(m->w.out_skip, 0, (size_t)m->lay.d.D * m->lay.d.D * sizeof *m->w.out_skip);
    return m;
}

void rg_model_free(rg_model *m)
{
    if (!m)
        return;
    free(m->bf16_buf);
    free(m->i8_buf);
    free(m->buf);
    free(m);
}

const char *rg_precision_name(rg_precision p)
{
    return p == RG_PRECISION_BF16 ? "bf16" : p == RG_PRECISION_INT8 ? "int8" : "f32";
}

rg_status rg_precision_parse(const char *name, rg_precision *p, char *err, size_t errlen)
{
    if (name && strcmp(name, "f32") == 0)
        *p = RG_PRECISION_F32;
    else if (name && strcmp(name, "bf16") == 0)
        *p = RG_PRECISION_BF16;
    else if (name && strcmp(name, "int8") == 0)
        *p = RG_PRECISION_INT8;
    else
        return rg_fail(err, errlen, "unknown precision \"%.40s\", expected f32, bf16 or int8",
                       name ? name : "");
    return RG_OK;
}

rg_precision rg_model_precision(const rg_model *m) { return m->precision; }

int rg_model_preroll(const rg_model *m) { return m->preroll; }

rg_status rg_model_set_preroll(rg_model *m, int frames, char *err, size_t errlen)
{
    if (frames < 0 || frames > RG_MAX_PREROLL)
        return rg_fail(err, errlen, "preroll: %d frames, expected 0..%d", frames, RG_MAX_PREROLL);
    if (frames && m->cfg.start == RG_START_SEEDED)
        return rg_fail(err, errlen, "preroll: %d frames for a seeded model, which starts from the "
                       "given pose (0 only)", frames);
    m->preroll = frames;
    return RG_OK;
}

/* rows x cols values of src as bf16 at *dst; *dst moves past them */
static rg_bf16 *bf16_copy(rg_bf16 **dst, const rg_real *src, size_t n)
{
    rg_bf16 *out = *dst;
    for (size_t i = 0; i < n; i++)
        out[i] = rg_bf16_from_f32((float)src[i]);
    *dst += n;
    return out;
}

#ifndef RG_DOUBLE
/* Row by row, N rows of K values at src into an int8 copy (kern.h): s[n] =
 * max |row| / 127 and q = nearest(w / s[n]) (ties to even, in double, so
 * that w = +-max is exactly +-127), stored as q + 128; a zero row has s 0
 * and every q 0.  RG_EINVAL, naming the matrix and row, for a NaN or an
 * infinity, which one scale cannot represent. */
static rg_status i8_quantize(const rg_real *src, int N, int K, rg_i8_mat *dst, const char *what,
                             char *err, size_t errlen)
{
    for (int n = 0; n < N; n++) {
        const rg_real *w = src + (size_t)n * K;
        rg_q8 *q = dst->q + (size_t)n * K;
        double amax = 0;
        for (int k = 0; k < K; k++) {
            double a = fabs((double)w[k]);
            if (!(a <= DBL_MAX))
                return rg_fail(err, errlen, "int8 weights: %s row %d has a non-finite value",
                               what, n);
            amax = a > amax ? a : amax;
        }
        dst->s[n] = (float)(amax / 127);
        for (int k = 0; k < K; k++) {
            double v = amax > 0 ? nearbyint((double)w[k] * 127 / amax) : 0;
            v = v > 127 ? 127 : v < -127 ? -127 : v;
            q[k] = (rg_q8)((int)v + 128);
        }
    }
    return RG_OK;
}

/* One matrix to copy at int8: N rows of K values at w, its column
 * segments split at split (rg_i8_mat). */
typedef struct i8_src {
    const rg_real *w;
    int N, K, split;
    rg_i8_mat *o;
    const char *what;
} i8_src;

/* The int8 copies in one allocation, 64-byte aligned: the kernels'
 * layouts first (rg_i8_pack, each a multiple of 64 bytes, so each starts
 * aligned), then the values as stored, then the scales. */
static rg_status set_int8(rg_model *m, char *err, size_t errlen)
{
    const rg_dims *d = &m->lay.d;
    const int G = 4 * d->hd, U = d->D + d->E;
    i8_src mats[4 + RG_MAX_PARTS] = {
        {m->w.dec.w_hh, G, d->hd, d->hd, &m->i8.dec_whh, "decoder W_hh"},
        {m->w.att_wd, d->ha, d->hd, d->hd, &m->i8.att_wd, "attention W_d"},
        {m->w.dec.w_ih, G, U, d->D, &m->i8.dec_wih, "decoder W_ih"},
        {m->w.att_wh, d->ha, d->E, d->E, &m->i8.att_wh, "attention W_h"}};
    const int n = 4 + d->K;
    for (int k = 0; k < d->K; k++)
        mats[4 + k] = (i8_src){m->w.enc[k].w_hh, 4 * d->he, d->he, d->he, &m->i8.enc_whh[k],
                               "encoder W_hh"};
    size_t np = 0, nq = 0, ns = 0;
    for (int i = 0; i < n; i++) {
        np += rg_i8_pack_len(mats[i].N, mats[i].split) +
              rg_i8_pack_len(mats[i].N, mats[i].K - mats[i].split);
        nq += (size_t)mats[i].N * mats[i].K, ns += (size_t)mats[i].N;
    }
    nq = (nq + 15) & ~(size_t)15; /* the scales after the values, aligned */
    void *mem = NULL;
    if (posix_memalign(&mem, 64, np + nq + ns * sizeof(float)))
        return rg_errorf(err, errlen, RG_ENOMEM, "out of memory for the int8 weights");
    unsigned char *pk = m->i8_buf = mem, *buf = pk + np;
    float *s = (float *)(void *)(buf + nq);
    for (int i = 0; i < n; i++) {
        rg_i8_mat *o = mats[i].o;
        int N = mats[i].N, K = mats[i].K, split = mats[i].split;
        *o = (rg_i8_mat){buf, s, pk, N, K, split};
        buf += (size_t)N * K, s += N;
        rg_status rc = i8_quantize(mats[i].w, N, K, o, mats[i].what, err, errlen);
        if (rc < 0) {
            free(m->i8_buf);
            m->i8_buf = NULL;
            memset(&m->i8, 0, sizeof m->i8);
            return rc;
        }
        rg_i8_pack(o->q, N, K, split, pk);
        pk += rg_i8_pack_len(N, split);
        rg_i8_pack(o->q + split, N, K, K - split, pk);
        pk += rg_i8_pack_len(N, K - split);
    }
    m->precision = RG_PRECISION_INT8;
    return RG_OK;
}
#endif

rg_status rg_model_set_precision(rg_model *m, rg_precision p, char *err, size_t errlen)
{
    if (p != RG_PRECISION_F32 && p != RG_PRECISION_BF16 && p != RG_PRECISION_INT8)
        return rg_fail(err, errlen, "unknown precision %d", (int)p);
    free(m->bf16_buf);
    m->bf16_buf = NULL;
    memset(&m->bf16, 0, sizeof m->bf16);
    free(m->i8_buf);
    m->i8_buf = NULL;
    memset(&m->i8, 0, sizeof m->i8);
    m->precision = RG_PRECISION_F32;
    if (p == RG_PRECISION_F32)
        return RG_OK;
#ifdef RG_DOUBLE
    return rg_fail(err, errlen, "%s weights need the float build (this one is double)",
                   rg_precision_name(p));
#else
    if (p == RG_PRECISION_INT8)
        return set_int8(m, err, errlen);
    const rg_dims *d = &m->lay.d;
    size_t G = 4 * (size_t)d->hd, whh = G * d->hd, wd = (size_t)d->ha * d->hd;
    size_t wih = G * (size_t)(d->D + d->E), wh = (size_t)d->ha * d->E;
    size_t pwhh = rg_pack16_len((int)G, d->hd), pwd = rg_pack16_len(d->ha, d->hd);
    size_t pwih = rg_pack16_len((int)G, d->D + d->E);
    rg_bf16 *q = m->bf16_buf = malloc((whh + wd + wih + wh + pwhh + pwd + pwih) * sizeof *q);
    if (!q)
        return rg_errorf(err, errlen, RG_ENOMEM, "out of memory for the bf16 weights");
    m->bf16.dec_whh = bf16_copy(&q, m->w.dec.w_hh, whh);
    m->bf16.att_wd = bf16_copy(&q, m->w.att_wd, wd);
    m->bf16.dec_wih = bf16_copy(&q, m->w.dec.w_ih, wih);
    m->bf16.att_wh = bf16_copy(&q, m->w.att_wh, wh);
    rg_pack16((int)G, d->hd, m->w.dec.w_hh, d->hd, m->bf16.dec_whh_p = q);
    rg_pack16(d->ha, d->hd, m->w.att_wd, d->hd, m->bf16.att_wd_p = q + pwhh);
    rg_pack16((int)G, d->D + d->E, m->w.dec.w_ih, d->D + d->E,
              m->bf16.dec_wih_p = q + pwhh + pwd);
    m->precision = RG_PRECISION_BF16;
    return RG_OK;
#endif
}

const rg_skeleton *rg_model_skeleton(const rg_model *m) { return &m->skel; }
const rg_config *rg_model_config(const rg_model *m) { return &m->cfg; }

const char *rg_model_class(const rg_model *m, int k)
{
    if (k >= 0 && k < m->cfg.n_classes)
        return m->classes[k];
    return k == m->cfg.n_classes ? "synthesized" : NULL;
}

size_t rg_model_param_count(const rg_model *m) { return m->lay.norm_begin; }

const char *const rg_info_keys[RG_INFO_KEYS] = {"train.subjects", "train.data", "train.recipe",
                                                "train.kept"};

static int info_slot(const char *key)
{
    for (int i = 0; key && i < RG_INFO_KEYS; i++)
        if (strcmp(key, rg_info_keys[i]) == 0)
            return i;
    return -1;
}

const char *rg_model_info(const rg_model *m, const char *key)
{
    int i = info_slot(key);
    return i >= 0 && m->info[i][0] ? m->info[i] : NULL;
}

rg_status rg_model_set_info(rg_model *m, const char *key, const char *value, char *err,
                            size_t errlen)
{
    int i = info_slot(key);
    if (i < 0)
        return rg_fail(err, errlen, "model info: unknown key %s", key ? key : "(null)");
    size_t n = value ? strlen(value) : 0;
    if (n >= RG_INFO_LEN)
        return rg_errorf(err, errlen, RG_ERANGE, "model info %s: %zu bytes, at most %d", key, n,
                         RG_INFO_LEN - 1);
    memcpy(m->info[i], value ? value : "", n + 1);
    return 0;
}
