/* classifier.c -- the recognition classifier of docs/model.md §6: two
 * stacked LSTMs and a linear layer over [a_t ; b_t], its training (cross-
 * entropy, backpropagation through time, Adam, the batch split over
 * threads) and its file (see classifier.h). */
#include "classifier.h"
#include "blas.h"
#include "losses.h"
#include "lstm.h"
#include "mathx.h"
#include "names.h"
#include "norm.h"
#include "pool.h"
#include "rng.h"
#include "skeleton.h"
#include "tensor_file.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Values of activations one inference worker may hold: bounds the chunk of
 * windows that rg_cls_logits runs at once. */
#define CLS_INFER_BUDGET ((size_t)8 << 20)

/* ---- layout ------------------------------------------------------------ */

static void add(rg_classifier *c, const char *name, int rows, int cols, int group)
{
    rg_spec_add(c->t, &c->n_tensors, &c->total, name, rows, cols, group);
}

static void add_lstm(rg_classifier *c, const char *prefix, int in, int H)
{
    rg_spec_add_lstm(c->t, &c->n_tensors, &c->total, prefix, in, H, 0);
}

/* The size table of c->D, c->H, c->N. */
static void make_layout(rg_classifier *c)
{
    c->n_tensors = 0;
    c->total = 0;
    add_lstm(c, "cls.l0", 2 * c->D, c->H);
    add_lstm(c, "cls.l1", c->H, c->H);
    add(c, "cls.out.weight", c->N, c->H, 0);
    add(c, "cls.out.bias", c->N, 0, 0);
    c->n_params = c->total;
    add(c, "cls.norm.a_mean", c->D, 0, RG_GROUP_NORM);
    add(c, "cls.norm.a_std", c->D, 0, RG_GROUP_NORM);
    add(c, "cls.norm.b_mean", c->D, 0, RG_GROUP_NORM);
    add(c, "cls.norm.b_std", c->D, 0, RG_GROUP_NORM);
}

const rg_tensor_spec *rg_cls_find(const rg_classifier *c, const char *name)
{
    return rg_spec_find(c->t, c->n_tensors, name);
}

static rg_real *at(const rg_classifier *c, rg_real *buf, const char *name)
{
    return rg_spec_at(c->t, c->n_tensors, buf, name);
}

void rg_cls_bind(const rg_classifier *c, rg_real *buf, rg_cls_weights *w)
{
    w->l0 = rg_spec_lstm(c->t, c->n_tensors, buf, "cls.l0");
    w->l1 = rg_spec_lstm(c->t, c->n_tensors, buf, "cls.l1");
    w->out_w = at(c, buf, "cls.out.weight");
    w->out_b = at(c, buf, "cls.out.bias");
    w->a_mean = at(c, buf, "cls.norm.a_mean");
    w->a_std = at(c, buf, "cls.norm.a_std");
    w->b_mean = at(c, buf, "cls.norm.b_mean");
    w->b_std = at(c, buf, "cls.norm.b_std");
}

/* Sizes in range; -1 with a message naming the size. */
static int check_sizes(int D, int H, int N, char *err, size_t errlen)
{
    if (D < 3 || D > 3 * RG_MAX_JOINTS || D % 3)
        return rg_fail(err, errlen, "classifier: D = %d values per frame, expected 3 J with J in "
                                    "1..%d", D, RG_MAX_JOINTS);
    if (H < 1 || H > RG_MAX_HIDDEN)
        return rg_fail(err, errlen, "classifier: hidden size %d, expected 1..%d", H,
                       RG_MAX_HIDDEN);
    if (N < 2 || N > RG_MAX_CLASSES)
        return rg_fail(err, errlen, "classifier: %d classes, expected 2..%d", N, RG_MAX_CLASSES);
    return 0;
}

/* A classifier with its layout and a zeroed buffer. */
static rg_classifier *cls_alloc(const char *skeleton, int D, int H, const char *const *classes,
                                int N, char *err, size_t errlen)
{
    rg_blas_single_thread(); /* as rg_model_alloc: BLAS on the caller */
    if (rg_kernels_init(err, errlen) < 0 || check_sizes(D, H, N, err, errlen) < 0 ||
        rg_name_check("skeleton", skeleton, err, errlen) < 0 ||
        rg_names_check("classes", classes, N, err, errlen) < 0)
        return NULL;
    rg_classifier *c = calloc(1, sizeof *c);
    if (!c) {
        rg_errorf(err, errlen, RG_ENOMEM, "out of memory for a classifier");
        return NULL;
    }
    snprintf(c->skeleton, sizeof c->skeleton, "%s", skeleton);
    c->D = D;
    c->H = H;
    c->N = N;
    for (int k = 0; k < N; k++)
        snprintf(c->classes[k], RG_NAME_LEN, "%s", classes[k]);
    make_layout(c);
    if (!(c->buf = calloc(c->total, sizeof *c->buf))) {
        rg_errorf(err, errlen, RG_ENOMEM, "out of memory for %zu classifier values", c->total);
        free(c);
        return NULL;
    }
    rg_cls_bind(c, c->buf, &c->w);
    return c;
}

static void identity_norm(rg_classifier *c)
{
    for (int i = 0; i < c->D; i++) {
        c->w.a_mean[i] = c->w.b_mean[i] = 0;
        c->w.a_std[i] = c->w.b_std[i] = 1;
    }
}

rg_classifier *rg_cls_new(const rg_skeleton *s, const char *const *classes, int n_classes,
                          int hidden, unsigned long long seed, char *err, size_t errlen)
{
    if (!s || !classes) {
        rg_fail(err, errlen, "classifier: no skeleton or no classes");
        return NULL;
    }
    if (rg_skeleton_check(s, err, errlen) < 0)
        return NULL;
    rg_classifier *c = cls_alloc(s->name, 3 * s->n_joints, hidden, classes, n_classes, err,
                                 errlen);
    if (!c)
        return NULL;
    /* PyTorch's nn.LSTM and nn.Linear(H, N): every value U(-1/sqrt(H), 1/sqrt(H)). */
    rg_rng r = {seed};
    double a = 1.0 / sqrt((double)hidden);
    for (size_t i = 0; i < c->n_params; i++)
        c->buf[i] = (rg_real)rg_rng_range(&r, -a, a);
    identity_norm(c);
    return c;
}

void rg_cls_free(rg_classifier *c)
{
    if (!c)
        return;
    free(c->buf);
    free(c);
}

void rg_cls_set_norm(rg_classifier *c, int n, int T, const rg_real *a, const rg_real *b)
{
    if (n < 1 || T < 1) {
        identity_norm(c);
        return;
    }
    size_t rows = (size_t)n * T;
    rg_moments(a, rows, c->D, c->w.a_mean, c->w.a_std);
    rg_moments(b, rows, c->D, c->w.b_mean, c->w.b_std);
}

/* ---- file -------------------------------------------------------------- */

int rg_cls_save(const rg_classifier *c, const char *path, char *err, size_t errlen)
{
    if (!c || !path)
        return rg_fail(err, errlen, "no classifier or no path to save to");
    st_out_tensor t[RG_CLS_N_TENSORS];
    char *classes = rg_names_to_json(c->classes, c->N);
    float *v = NULL;
    int rc;
    if (!classes) {
        rc = rg_errorf(err, errlen, RG_ENOMEM, "out of memory saving the classifier");
        goto done;
    }
    if ((rc = rg_tf_to_f32(c->t, c->n_tensors, c->total, c->buf, &v, t, err, errlen)) < 0)
        goto done;
    char window[24];
    snprintf(window, sizeof window, "%d", c->window);
    st_meta meta[4] = {{"format", RG_CLS_FORMAT},
                       {"skeleton", c->skeleton},
                       {"classes", classes},
                       {"window", window}};
    rc = st_write(path, meta, c->window > 0 ? 4 : 3, t, c->n_tensors, err, errlen);
done:
    free(v);
    free(classes);
    return rc;
}

/* H off cls.l0.weight_hh [4H, H] and D off cls.norm.a_mean [D]. */
static int read_sizes(const st_file *f, int *D, int *H, char *err, size_t errlen)
{
    char s[96];
    const st_tensor *t = rg_tf_tensor_need(f, "cls.l0.weight_hh", err, errlen);
    if (!t)
        return RG_EINVAL;
    uint64_t h = t->ndim == 2 ? t->shape[1] : 0;
    if (t->ndim != 2 || t->shape[0] != 4 * h || h < 1 || h > RG_MAX_HIDDEN)
        return rg_fail(err, errlen,
                       "tensor cls.l0.weight_hh: shape %s, expected [4H, H] with H "
                       "in 1..%d",
                       rg_tf_shape_str(t->ndim, t->shape, s, sizeof s), RG_MAX_HIDDEN);
    if (!(t = rg_tf_tensor_need(f, "cls.norm.a_mean", err, errlen)))
        return RG_EINVAL;
    uint64_t d = t->ndim == 1 ? t->shape[0] : 0;
    if (t->ndim != 1 || d < 3 || d > 3 * RG_MAX_JOINTS || d % 3)
        return rg_fail(err, errlen,
                       "tensor cls.norm.a_mean: shape %s, expected [D] with D = 3 J, "
                       "J in 1..%d",
                       rg_tf_shape_str(t->ndim, t->shape, s, sizeof s), RG_MAX_JOINTS);
    *H = (int)h;
    *D = (int)d;
    return 0;
}

static int parse_window(const st_file *f, int *window, char *err, size_t errlen)
{
    const char *v = st_meta_get(f, "window");
    *window = 0;
    if (!v)
        return 0;
    char *end, buf[80];
    errno = 0;
    long w = strtol(v, &end, 10);
    if (end == v || *end || errno || w < 1 || w > 1000000)
        return rg_fail(err, errlen, "metadata window: \"%s\", expected frames in 1..1000000",
                       st_printable(v, buf, sizeof buf));
    *window = (int)w;
    return 0;
}

/* What the metadata says, and the sizes the tensors show. */
typedef struct cls_meta {
    const char *skeleton;
    char classes[RG_MAX_CLASSES][RG_NAME_LEN];
    int N, D, H, window;
} cls_meta;

static int read_meta(const st_file *f, cls_meta *cm, char *err, size_t errlen)
{
    char pbuf[80];
    const char *v = rg_tf_meta_need(f, "format", err, errlen);
    if (!v)
        return RG_EINVAL;
    if (strcmp(v, RG_CLS_FORMAT) != 0)
        return rg_fail(err, errlen, "metadata format: \"%s\", expected \"%s\"",
                       st_printable(v, pbuf, sizeof pbuf), RG_CLS_FORMAT);
    if (!(cm->skeleton = rg_tf_meta_need(f, "skeleton", err, errlen)) ||
        rg_name_check("metadata skeleton", cm->skeleton, err, errlen) < 0)
        return RG_EINVAL;
    const char *cls = rg_tf_meta_need(f, "classes", err, errlen);
    if (!cls ||
        rg_names_from_json(cls, "metadata classes", 2, RG_MAX_CLASSES, cm->classes, &cm->N, err,
                           errlen) < 0 ||
        parse_window(f, &cm->window, err, errlen) < 0 ||
        read_sizes(f, &cm->D, &cm->H, err, errlen) < 0)
        return RG_EINVAL;
    const rg_skeleton *known = rg_skeleton_builtin(cm->skeleton);
    if (known && 3 * known->n_joints != cm->D)
        return rg_fail(err, errlen, "tensor cls.norm.a_mean: %d values, but skeleton %s has D = %d",
                       cm->D, cm->skeleton, 3 * known->n_joints);
    return check_sizes(cm->D, cm->H, cm->N, err, errlen);
}

rg_classifier *rg_cls_from_memory(const unsigned char *buf, size_t len, char *err, size_t errlen)
{
    st_file f;
    cls_meta cm;
    rg_classifier *c = NULL, *lay = NULL;
    const char *names[RG_MAX_CLASSES];
    memset(&cm, 0, sizeof cm);
    if (!buf) {
        rg_fail(err, errlen, "no classifier data");
        return NULL;
    }
    if (st_parse(buf, len, &f, err, errlen) < 0)
        return NULL;
    if (read_meta(&f, &cm, err, errlen) < 0)
        goto done;
    /* The layout alone first: the buffer is allocated only once the file
     * has shown tensors of all its sizes. */
    if (!(lay = calloc(1, sizeof *lay))) {
        rg_errorf(err, errlen, RG_ENOMEM, "out of memory");
        goto done;
    }
    lay->D = cm.D, lay->H = cm.H, lay->N = cm.N;
    make_layout(lay);
    if (rg_tf_check(&f, lay->t, lay->n_tensors, RG_TF_EXACT, err, errlen) < 0)
        goto done;
    for (int k = 0; k < cm.N; k++)
        names[k] = cm.classes[k];
    if (!(c = cls_alloc(cm.skeleton, cm.D, cm.H, names, cm.N, err, errlen)))
        goto done;
    c->window = cm.window;
    if (rg_tf_load(&f, c->t, c->n_tensors, c->buf, RG_TF_STD_POSITIVE, err, errlen) < 0) {
        rg_cls_free(c);
        c = NULL;
    }
done:
    free(lay);
    st_free(&f);
    return c;
}

rg_classifier *rg_cls_load(const char *path, char *err, size_t errlen)
{
    char msg[512] = "";
    size_t len = 0;
    if (!path) {
        rg_fail(err, errlen, "no classifier path");
        return NULL;
    }
    unsigned char *buf = rg_tf_read(path, RG_MAX_FILE, &len, NULL, msg, sizeof msg);
    rg_classifier *c = buf ? rg_cls_from_memory(buf, len, msg, sizeof msg) : NULL;
    free(buf);
    if (!c)
        rg_fail(err, errlen, "%s: %s", path, msg);
    return c;
}

/* ---- forward and backward of one slice -------------------------------- */

/* What a pool of workers is asked to do with one batch. */
typedef struct cls_job {
    const rg_cls_batch *batch;
    int want_grad;
    rg_real *logits; /* [B][N] out, or NULL */
    int *pred;       /* [B] out, or NULL */
} cls_job;

typedef struct cls_worker {
    /* activations, time-major: row (t, i) is frame t of window i of the slice */
    rg_real *x;              /* [T][b][2D] standardized [a ; b] */
    rg_real *g0, *c0, *h0;   /* layer 0: gates [T][b][4H], c, h [T][b][H] */
    rg_real *g1, *c1, *h1;   /* layer 1 */
    rg_real *logits, *dlog;  /* [b][N] */
    /* gradients (trainers only) */
    rg_real *dz0, *dz1;      /* [T][b][4H] */
    rg_real *dh0, *dh1;      /* [T][b][H] */
    rg_real *dc;             /* [b][H] */
    rg_real *grad;           /* c->total values */
    rg_cls_weights gw;
    rg_real *mem;
    /* the job */
    const rg_classifier *c;
    const cls_job *job;
    int first, count;
    double loss;
    int correct;
} cls_worker;

typedef struct cls_pool {
    const rg_classifier *c;
    int n_workers, max_b, T;
    cls_worker w[RG_CLS_MAX_THREADS];
} cls_pool;

/* Activation values of one window of T frames. */
static size_t acts_per_window(const rg_classifier *c, int T)
{
    size_t H = (size_t)c->H;
    return (size_t)T * (2 * (size_t)c->D + 2 * 4 * H + 4 * H) + 2 * (size_t)c->N;
}

static int worker_alloc(cls_worker *wk, const rg_classifier *c, int b, int T, int with_grad)
{
    size_t tb = (size_t)T * b, H = (size_t)c->H, G = 4 * H;
    size_t n = (size_t)b * acts_per_window(c, T);
    if (with_grad)
        n += 2 * tb * G + 2 * tb * H + (size_t)b * H + c->total;
    if (!(wk->mem = calloc(n, sizeof *wk->mem)))
        return -1;
    rg_real *p = wk->mem;
    wk->x = p, p += tb * 2 * c->D;
    wk->g0 = p, p += tb * G;
    wk->c0 = p, p += tb * H;
    wk->h0 = p, p += tb * H;
    wk->g1 = p, p += tb * G;
    wk->c1 = p, p += tb * H;
    wk->h1 = p, p += tb * H;
    wk->logits = p, p += (size_t)b * c->N;
    wk->dlog = p, p += (size_t)b * c->N;
    if (with_grad) {
        wk->dz0 = p, p += tb * G;
        wk->dz1 = p, p += tb * G;
        wk->dh0 = p, p += tb * H;
        wk->dh1 = p, p += tb * H;
        wk->dc = p, p += (size_t)b * H;
        wk->grad = p;
        rg_cls_bind(c, wk->grad, &wk->gw);
    }
    return 0;
}

static void pool_free(cls_pool *p)
{
    for (int i = 0; i < RG_CLS_MAX_THREADS; i++)
        free(p->w[i].mem);
    memset(p, 0, sizeof *p);
}

static int pool_init(cls_pool *p, const rg_classifier *c, int max_b, int T, int threads,
                     int with_grad)
{
    memset(p, 0, sizeof *p);
    p->c = c;
    p->max_b = max_b;
    p->T = T;
    int nt = threads < 1 ? 1 : threads > RG_CLS_MAX_THREADS ? RG_CLS_MAX_THREADS : threads;
    p->n_workers = nt > max_b ? max_b : nt;
    int per = (max_b + p->n_workers - 1) / p->n_workers;
    for (int i = 0; i < p->n_workers; i++)
        if (worker_alloc(&p->w[i], c, per, T, with_grad) < 0) {
            pool_free(p);
            return -1;
        }
    return 0;
}

/* The slice's windows, standardized and concatenated, time-major. */
static void fill_x(cls_worker *wk)
{
    const rg_classifier *c = wk->c;
    const rg_cls_batch *bt = wk->job->batch;
    const rg_cls_weights *w = &c->w;
    int n = wk->count, T = bt->T, D = c->D;
    for (int i = 0; i < n; i++) {
        int win = bt->idx ? bt->idx[wk->first + i] : wk->first + i;
        for (int t = 0; t < T; t++) {
            const rg_real *a = bt->a + ((size_t)win * T + t) * D;
            const rg_real *b = bt->b + ((size_t)win * T + t) * D;
            rg_real *x = wk->x + ((size_t)t * n + i) * 2 * D;
            for (int k = 0; k < D; k++) {
                x[k] = (a[k] - w->a_mean[k]) / w->a_std[k];
                x[D + k] = (b[k] - w->b_mean[k]) / w->b_std[k];
            }
        }
    }
}

/* One LSTM layer over T steps of n rows: gates already hold the input half. */
static void layer_forward(const rg_lstm_w *w, int H, int n, int T, rg_real *gates, rg_real *c,
                          rg_real *h)
{
    size_t bh = (size_t)n * H, bg = 4 * bh;
    for (int t = 0; t < T; t++)
        lstm_step_forward(w, H, n, gates + t * bg, t ? h + (t - 1) * bh : NULL, H,
                          t ? c + (t - 1) * bh : NULL, c + t * bh, h + t * bh, H);
}

static void cls_forward(const rg_classifier *c, cls_worker *wk, int n, int T)
{
    const rg_cls_weights *w = &c->w;
    int D2 = 2 * c->D, H = c->H, N = c->N;
    lstm_input_forward(&w->l0, D2, H, T * n, wk->x, D2, wk->g0);
    layer_forward(&w->l0, H, n, T, wk->g0, wk->c0, wk->h0);
    lstm_input_forward(&w->l1, H, H, T * n, wk->h0, H, wk->g1);
    layer_forward(&w->l1, H, n, T, wk->g1, wk->c1, wk->h1);
    for (int i = 0; i < n; i++)
        memcpy(wk->logits + (size_t)i * N, w->out_b, (size_t)N * sizeof *wk->logits);
    rg_matmul_xwt(n, N, H, wk->h1 + (size_t)(T - 1) * n * H, H, w->out_w, 1, wk->logits, N);
}

/* Backpropagation through time of one layer.  dh [T][n][H] holds the
 * gradient reaching each h_t from outside the layer and gains the recurrent
 * part on the way back; dz [T][n][4H] receives the gates' gradients.  dW_hh
 * is one product over all steps rather than one per step. */
static void layer_backward(const rg_lstm_w *w, rg_lstm_w *g, int H, int n, int T,
                           const rg_real *gates, const rg_real *c, const rg_real *h, rg_real *dh,
                           rg_real *dz, rg_real *dc)
{
    size_t bh = (size_t)n * H, bg = 4 * bh;
    memset(dc, 0, bh * sizeof *dc);
    for (int t = T - 1; t >= 0; t--)
        lstm_step_backward(w, NULL, H, n, gates + t * bg, t ? c + (t - 1) * bh : NULL,
                           c + t * bh, t ? h + (t - 1) * bh : NULL, H, dh + t * bh, H, dc,
                           dz + t * bg, t ? dh + (t - 1) * bh : NULL);
    /* dW_hh += Σ_{t >= 1} dz_t^T h_{t-1} */
    if (T > 1)
        rg_gemm(1, 0, 4 * H, H, (T - 1) * n, 1, dz + bg, 4 * H, h, H, 1, g->w_hh, H);
}

/* Gradient of the slice's share of the loss (dlog, already scaled) into
 * the worker's gradient buffer (zeroed by the caller). */
static void cls_backward(const rg_classifier *c, cls_worker *wk, int n, int T)
{
    const rg_cls_weights *w = &c->w;
    rg_cls_weights *g = &wk->gw;
    int D2 = 2 * c->D, H = c->H, N = c->N;
    size_t bh = (size_t)n * H;
    const rg_real *hT = wk->h1 + (size_t)(T - 1) * bh;
    rg_gemm(1, 0, N, H, n, 1, wk->dlog, N, hT, H, 1, g->out_w, H);
    for (int i = 0; i < n; i++)
        for (int k = 0; k < N; k++)
            g->out_b[k] += wk->dlog[(size_t)i * N + k];
    memset(wk->dh1, 0, (size_t)T * bh * sizeof *wk->dh1);
    rg_gemm(0, 0, n, H, N, 1, wk->dlog, N, w->out_w, H, 0, wk->dh1 + (size_t)(T - 1) * bh, H);
    layer_backward(&w->l1, &g->l1, H, n, T, wk->g1, wk->c1, wk->h1, wk->dh1, wk->dz1, wk->dc);
    /* dh0 = dz1 W_ih1 (overwritten), plus dW_ih1 and db1 */
    lstm_input_backward(&w->l1, &g->l1, H, H, T * n, wk->h0, H, wk->dz1, wk->dh0, H, 0);
    layer_backward(&w->l0, &g->l0, H, n, T, wk->g0, wk->c0, wk->h0, wk->dh0, wk->dz0, wk->dc);
    lstm_input_backward(&w->l0, &g->l0, D2, H, T * n, wk->x, D2, wk->dz0, NULL, 0, 0);
}

static int argmax(const rg_real *v, int n)
{
    int k = 0;
    for (int i = 1; i < n; i++)
        if (v[i] > v[k])
            k = i;
    return k;
}

static void *worker_run(void *arg)
{
    cls_worker *wk = arg;
    const rg_classifier *c = wk->c;
    const cls_job *job = wk->job;
    const rg_cls_batch *bt = job->batch;
    int n = wk->count, T = bt->T, N = c->N;
    rg_real scale = (rg_real)(1.0 / bt->B);
    wk->loss = 0;
    wk->correct = 0;
    fill_x(wk);
    cls_forward(c, wk, n, T);
    for (int i = 0; i < n; i++) {
        const rg_real *lg = wk->logits + (size_t)i * N;
        rg_real *dl = wk->dlog + (size_t)i * N;
        int p = argmax(lg, N), j = wk->first + i;
        if (job->pred)
            job->pred[j] = p;
        if (job->logits)
            memcpy(job->logits + (size_t)j * N, lg, (size_t)N * sizeof *lg);
        if (!bt->y)
            continue;
        int y = bt->y[bt->idx ? bt->idx[j] : j];
        wk->loss += loss_ce(lg, N, y, job->want_grad ? dl : NULL);
        wk->correct += p == y;
        if (job->want_grad)
            for (int k = 0; k < N; k++)
                dl[k] *= scale;
    }
    if (job->want_grad) {
        memset(wk->grad, 0, c->n_params * sizeof *wk->grad);
        cls_backward(c, wk, n, T);
    }
    return NULL;
}

/* Splits the batch over the workers in contiguous slices and runs them
 * (thread 0's slice on the calling thread); with want_grad, grad gets the
 * sum of their gradients in thread order. */
static void pool_run(cls_pool *p, const cls_job *job, rg_real *grad, double *loss, int *correct)
{
    const rg_cls_batch *b = job->batch;
    int nw = p->n_workers < b->B ? p->n_workers : b->B;
    for (int i = 0; i < nw; i++) {
        cls_worker *wk = &p->w[i];
        wk->c = p->c;
        wk->job = job;
        rg_pool_slice(b->B, nw, i, &wk->first, &wk->count);
    }
    rg_pool_run(p->w, sizeof p->w[0], rg_pool_busy(b->B, nw), worker_run);
    double l = 0;
    int ok = 0;
    if (job->want_grad)
        memset(grad, 0, p->c->total * sizeof *grad);
    for (int i = 0; i < nw; i++) {
        const cls_worker *wk = &p->w[i];
        if (wk->count <= 0)
            continue;
        l += wk->loss;
        ok += wk->correct;
        if (job->want_grad)
            for (size_t j = 0; j < p->c->n_params; j++)
                grad[j] += wk->grad[j];
    }
    if (loss)
        *loss = l / b->B;
    if (correct)
        *correct = ok;
}

/* ---- scoring ----------------------------------------------------------- */

static int check_windows(const rg_classifier *c, int n, int T, const rg_real *x, const char *what,
                         char *err, size_t errlen)
{
    if (!x)
        return rg_fail(err, errlen, "classifier: no %s windows", what);
    size_t per = (size_t)T * c->D;
    for (size_t i = 0; i < (size_t)n * per; i++)
        if (!isfinite(x[i]))
            return rg_fail(err, errlen, "%s: window %zu, frame %zu, value %zu is not a finite "
                                        "number", what, i / per, i % per / c->D, i % c->D);
    return 0;
}

int rg_cls_logits(const rg_classifier *c, int n, int T, const rg_real *a, const rg_real *b,
                  int threads, rg_real *logits, int *pred, char *err, size_t errlen)
{
    if (!c)
        return rg_fail(err, errlen, "no classifier");
    if (n < 1 || T < 1)
        return rg_fail(err, errlen, "classifier: %d windows of %d frames, expected >= 1 of >= 1",
                       n, T);
    if (check_windows(c, n, T, a, "A", err, errlen) < 0 ||
        check_windows(c, n, T, b, "B", err, errlen) < 0)
        return -1;
    if (threads < 1)
        threads = 1;
    if (threads > RG_CLS_MAX_THREADS)
        threads = RG_CLS_MAX_THREADS;
    /* chunks of windows small enough for each worker's budget */
    size_t fit = CLS_INFER_BUDGET / acts_per_window(c, T);
    long chunk = (long)(fit ? fit : 1) * threads;
    if (chunk > n)
        chunk = n;
    cls_pool p;
    if (pool_init(&p, c, (int)chunk, T, threads, 0) < 0)
        return rg_errorf(err, errlen, RG_ENOMEM, "out of memory scoring %ld windows of %d frames",
                         chunk, T);
    size_t per = (size_t)T * c->D;
    for (int first = 0; first < n; first += (int)chunk) {
        int cnt = n - first < chunk ? n - first : (int)chunk;
        rg_cls_batch bt = {cnt, T, a + (size_t)first * per, b + (size_t)first * per, NULL, NULL};
        cls_job job = {&bt, 0, logits ? logits + (size_t)first * c->N : NULL,
                       pred ? pred + first : NULL};
        pool_run(&p, &job, NULL, NULL, NULL);
    }
    pool_free(&p);
    return 0;
}

int rg_cls_predict(const rg_classifier *c, int n, int T, const rg_real *a, const rg_real *b,
                   int *pred, char *err, size_t errlen)
{
    if (!pred)
        return rg_fail(err, errlen, "classifier: no output for the predictions");
    return rg_cls_logits(c, n, T, a, b, 1, NULL, pred, err, errlen);
}

/* ---- training ---------------------------------------------------------- */

struct rg_cls_trainer {
    rg_classifier *c;
    rg_cls_train_opts o;
    cls_pool pool;
    rg_real *grad, *m, *v; /* c->total values each */
    long steps;
};

void rg_cls_train_opts_default(rg_cls_train_opts *o)
{
    memset(o, 0, sizeof *o);
    o->lr = 1e-3;
    o->beta1 = 0.9;
    o->beta2 = 0.999;
    o->eps = 1e-8;
    o->clip = 0;
    o->threads = 1;
}

rg_cls_trainer *rg_cls_trainer_new(rg_classifier *c, int max_b, int T,
                                   const rg_cls_train_opts *o, char *err, size_t errlen)
{
    if (!c || !o) {
        rg_fail(err, errlen, "classifier trainer: no classifier or no options");
        return NULL;
    }
    if (max_b < 1 || T < 1) {
        rg_fail(err, errlen, "classifier trainer: batch %d and window %d, expected >= 1", max_b,
                T);
        return NULL;
    }
    rg_cls_trainer *tr = calloc(1, sizeof *tr);
    if (!tr)
        goto oom;
    tr->c = c;
    tr->o = *o;
    if (pool_init(&tr->pool, c, max_b, T, o->threads, 1) < 0)
        goto oom;
    tr->grad = calloc(c->total, sizeof *tr->grad);
    tr->m = calloc(c->total, sizeof *tr->m);
    tr->v = calloc(c->total, sizeof *tr->v);
    if (!tr->grad || !tr->m || !tr->v)
        goto oom;
    return tr;
oom:
    rg_cls_trainer_free(tr);
    rg_errorf(err, errlen, RG_ENOMEM,
              "out of memory for a classifier trainer of batch %d, window %d", max_b, T);
    return NULL;
}

void rg_cls_trainer_free(rg_cls_trainer *tr)
{
    if (!tr)
        return;
    pool_free(&tr->pool);
    free(tr->grad);
    free(tr->m);
    free(tr->v);
    free(tr);
}

rg_real *rg_cls_grad(rg_cls_trainer *tr) { return tr->grad; }
long rg_cls_steps(const rg_cls_trainer *tr) { return tr->steps; }

double rg_cls_loss(rg_cls_trainer *tr, const rg_cls_batch *b, int want_grad, int *correct)
{
    if (!b || b->B < 1 || b->B > tr->pool.max_b || b->T < 1 || b->T > tr->pool.T || !b->a ||
        !b->b || !b->y)
        return NAN;
    for (int i = 0; i < b->B; i++) {
        int y = b->y[b->idx ? b->idx[i] : i];
        if (y < 0 || y >= tr->c->N)
            return NAN;
    }
    cls_job job = {b, want_grad, NULL, NULL};
    double loss;
    pool_run(&tr->pool, &job, tr->grad, &loss, correct);
    return loss;
}

/* Adam with bias correction over the trainable values, after optional
 * clipping of the gradient's norm. */
static void adam(rg_cls_trainer *tr)
{
    const rg_cls_train_opts *o = &tr->o;
    rg_real *p = tr->c->buf, *g = tr->grad, *m = tr->m, *v = tr->v;
    size_t n = tr->c->n_params;
    double scale = 1;
    if (o->clip > 0) {
        double n2 = 0;
        for (size_t i = 0; i < n; i++)
            n2 += (double)g[i] * g[i];
        if (n2 > o->clip * o->clip)
            scale = o->clip / sqrt(n2);
    }
    tr->steps++;
    double c1 = 1 / (1 - pow(o->beta1, (double)tr->steps));
    double c2 = 1 / (1 - pow(o->beta2, (double)tr->steps));
    for (size_t i = 0; i < n; i++) {
        double gi = g[i] * scale;
        double mi = o->beta1 * m[i] + (1 - o->beta1) * gi;
        double vi = o->beta2 * v[i] + (1 - o->beta2) * gi * gi;
        m[i] = (rg_real)mi;
        v[i] = (rg_real)vi;
        p[i] -= (rg_real)(o->lr * (mi * c1) / (sqrt(vi * c2) + o->eps));
    }
}

double rg_cls_step(rg_cls_trainer *tr, const rg_cls_batch *b, int *correct)
{
    double loss = rg_cls_loss(tr, b, 1, correct);
    if (isfinite(loss))
        adam(tr);
    return loss;
}
