/* classifier.c -- the recognition classifier of docs/model.md §6: two
 * stacked LSTMs and a linear layer over [a_t ; b_t], its training (cross-
 * entropy, backpropagation through time, Adam, the batch split over
 * threads) and its file (see classifier.h). */
#include "classifier.h"
#include "blas.h"
#include "losses.h"
#include "lstm.h"
#include "mathx.h"
#include "model.h"
#include "rng.h"
#include "safetensors.h"

#include <cjson/cJSON.h>

#include <errno.h>
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

/* Far above any classifier of sensible size (H = 512 is 13 MB). */
#define CLS_MAX_FILE ((size_t)2 << 30)
/* Values of activations one inference worker may hold: bounds the chunk of
 * windows that rg_cls_logits runs at once. */
#define CLS_INFER_BUDGET ((size_t)8 << 20)

/* ---- layout ------------------------------------------------------------ */

static void add(rg_classifier *c, const char *name, int rows, int cols, int group)
{
    rg_tensor_spec *t = &c->t[c->n_tensors++];
    snprintf(t->name, sizeof t->name, "%s", name);
    t->rows = rows;
    t->cols = cols;
    t->group = group;
    t->offset = c->total;
    c->total += (size_t)rows * (size_t)(cols ? cols : 1);
}

static void add_lstm(rg_classifier *c, const char *prefix, int in, int H)
{
    char name[64];
    snprintf(name, sizeof name, "%s.weight_ih", prefix);
    add(c, name, 4 * H, in, 0);
    snprintf(name, sizeof name, "%s.weight_hh", prefix);
    add(c, name, 4 * H, H, 0);
    snprintf(name, sizeof name, "%s.bias", prefix);
    add(c, name, 4 * H, 0, 0);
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
    for (int i = 0; i < c->n_tensors; i++)
        if (strcmp(c->t[i].name, name) == 0)
            return &c->t[i];
    return NULL;
}

static rg_real *at(const rg_classifier *c, rg_real *buf, const char *name)
{
    const rg_tensor_spec *t = rg_cls_find(c, name);
    return t ? buf + t->offset : NULL;
}

void rg_cls_bind(const rg_classifier *c, rg_real *buf, rg_cls_weights *w)
{
    w->l0 = (rg_lstm_w){at(c, buf, "cls.l0.weight_ih"), at(c, buf, "cls.l0.weight_hh"),
                        at(c, buf, "cls.l0.bias")};
    w->l1 = (rg_lstm_w){at(c, buf, "cls.l1.weight_ih"), at(c, buf, "cls.l1.weight_hh"),
                        at(c, buf, "cls.l1.bias")};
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

static int check_name(const char *what, const char *s, char *err, size_t errlen)
{
    size_t n = s ? strlen(s) : 0;
    if (n == 0 || n >= RG_NAME_LEN)
        return rg_fail(err, errlen, "%s: expected a name of 1..%d characters", what,
                       RG_NAME_LEN - 1);
    for (size_t i = 0; i < n; i++)
        if ((unsigned char)s[i] < 0x20 || s[i] == 0x7f)
            return rg_fail(err, errlen, "%s: control character in the name", what);
    return 0;
}

static void blas_single_thread(void) { openblas_set_num_threads(1); }

/* A classifier with its layout and a zeroed buffer. */
static rg_classifier *cls_alloc(const char *skeleton, int D, int H, const char *const *classes,
                                int N, char *err, size_t errlen)
{
    static pthread_once_t once = PTHREAD_ONCE_INIT;
    pthread_once(&once, blas_single_thread); /* as rg_model_alloc: BLAS on the caller */
    if (check_sizes(D, H, N, err, errlen) < 0 || check_name("skeleton", skeleton, err, errlen) < 0)
        return NULL;
    for (int k = 0; k < N; k++) {
        char what[32];
        snprintf(what, sizeof what, "classes[%d]", k);
        if (check_name(what, classes[k], err, errlen) < 0)
            return NULL;
        for (int j = 0; j < k; j++)
            if (strcmp(classes[j], classes[k]) == 0) {
                rg_fail(err, errlen, "classes[%d]: \"%s\" appears twice", k, classes[k]);
                return NULL;
            }
    }
    rg_classifier *c = calloc(1, sizeof *c);
    if (!c) {
        rg_fail(err, errlen, "out of memory");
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
        rg_fail(err, errlen, "out of memory for %zu classifier values", c->total);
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

static void moments(size_t rows, int D, const rg_real *x, rg_real *mean, rg_real *std)
{
    for (int i = 0; i < D; i++) {
        double s = 0, s2 = 0;
        for (size_t r = 0; r < rows; r++)
            s += x[r * D + i];
        double mu = s / rows;
        for (size_t r = 0; r < rows; r++)
            s2 += (x[r * D + i] - mu) * (x[r * D + i] - mu);
        mean[i] = (rg_real)mu;
        std[i] = (rg_real)fmax(sqrt(s2 / rows), 1e-3);
    }
}

void rg_cls_set_norm(rg_classifier *c, int n, int T, const rg_real *a, const rg_real *b)
{
    if (n < 1 || T < 1) {
        identity_norm(c);
        return;
    }
    size_t rows = (size_t)n * T;
    moments(rows, c->D, a, c->w.a_mean, c->w.a_std);
    moments(rows, c->D, b, c->w.b_mean, c->w.b_std);
}

/* ---- file -------------------------------------------------------------- */

static char *classes_json(const rg_classifier *c)
{
    cJSON *a = cJSON_CreateArray();
    char *txt = NULL;
    for (int k = 0; a && k < c->N; k++) {
        cJSON *s = cJSON_CreateString(c->classes[k]);
        if (!s || !cJSON_AddItemToArray(a, s)) {
            cJSON_Delete(s);
            goto err;
        }
    }
    txt = a ? cJSON_PrintUnformatted(a) : NULL;
err:
    cJSON_Delete(a);
    return txt; /* freed with cJSON_free */
}

int rg_cls_save(const rg_classifier *c, const char *path, char *err, size_t errlen)
{
    if (!c || !path)
        return rg_fail(err, errlen, "no classifier or no path to save to");
    float *v = malloc(c->total * sizeof *v);
    char *classes = classes_json(c);
    int rc = -1;
    if (!v || !classes) {
        rg_fail(err, errlen, "out of memory saving the classifier");
        goto done;
    }
    st_out_tensor t[RG_CLS_N_TENSORS];
    for (int i = 0; i < c->n_tensors; i++) {
        const rg_tensor_spec *s = &c->t[i];
        size_t n = (size_t)s->rows * (size_t)(s->cols ? s->cols : 1);
        for (size_t k = 0; k < n; k++) {
            v[s->offset + k] = (float)c->buf[s->offset + k];
            if (!isfinite(v[s->offset + k])) {
                rg_fail(err, errlen, "tensor %s: value %zu is not finite as F32", s->name, k);
                goto done;
            }
        }
        t[i] = (st_out_tensor){.name = s->name,
                               .ndim = s->cols ? 2 : 1,
                               .shape = {(uint64_t)s->rows, (uint64_t)s->cols},
                               .data = v + s->offset};
    }
    char window[24];
    snprintf(window, sizeof window, "%d", c->window);
    st_meta meta[4] = {
        {"format", RG_CLS_FORMAT}, {"skeleton", c->skeleton}, {"classes", classes}, {"window", window}};
    rc = st_write(path, meta, c->window > 0 ? 4 : 3, t, c->n_tensors, err, errlen);
done:
    free(v);
    cJSON_free(classes);
    return rc;
}

static const char *meta_need(const st_file *f, const char *key, char *err, size_t errlen)
{
    const char *v = st_meta_get(f, key);
    if (!v)
        rg_fail(err, errlen, "metadata: missing %s", key);
    return v;
}

/* classes into names[] (pointing into the parsed JSON *tree). */
static int parse_classes(const char *json, cJSON **tree, const char **names, int *n, char *err,
                         size_t errlen)
{
    cJSON *a = *tree = cJSON_Parse(json);
    int k = 0;
    *n = cJSON_IsArray(a) ? cJSON_GetArraySize(a) : -1;
    if (*n < 0)
        return rg_fail(err, errlen, "metadata classes: not a JSON list of names");
    if (*n < 2 || *n > RG_MAX_CLASSES)
        return rg_fail(err, errlen, "metadata classes: %d classes, expected 2..%d", *n,
                       RG_MAX_CLASSES);
    for (const cJSON *v = a->child; v; v = v->next, k++) {
        if (!cJSON_IsString(v))
            return rg_fail(err, errlen, "metadata classes[%d]: not a string", k);
        names[k] = v->valuestring;
    }
    return 0;
}

static const char *shape_str(int ndim, const uint64_t *shape, char *buf, size_t n)
{
    size_t at_ = (size_t)snprintf(buf, n, "[");
    for (int i = 0; i < ndim && at_ < n; i++)
        at_ += (size_t)snprintf(buf + at_, n - at_, "%s%llu", i ? ", " : "",
                                (unsigned long long)shape[i]);
    if (at_ < n)
        snprintf(buf + at_, n - at_, "]");
    return buf;
}

static const st_tensor *need_tensor(const st_file *f, const char *name, char *err, size_t errlen)
{
    const st_tensor *t = st_find(f, name);
    if (!t)
        rg_fail(err, errlen, "missing tensor %s", name);
    return t;
}

/* H off cls.l0.weight_hh [4H, H] and D off cls.norm.a_mean [D]. */
static int read_sizes(const st_file *f, int *D, int *H, char *err, size_t errlen)
{
    char s[96];
    const st_tensor *t = need_tensor(f, "cls.l0.weight_hh", err, errlen);
    if (!t)
        return -1;
    uint64_t h = t->ndim == 2 ? t->shape[1] : 0;
    if (t->ndim != 2 || t->shape[0] != 4 * h || h < 1 || h > RG_MAX_HIDDEN)
        return rg_fail(err, errlen, "tensor cls.l0.weight_hh: shape %s, expected [4H, H] with H "
                                    "in 1..%d", shape_str(t->ndim, t->shape, s, sizeof s),
                       RG_MAX_HIDDEN);
    if (!(t = need_tensor(f, "cls.norm.a_mean", err, errlen)))
        return -1;
    uint64_t d = t->ndim == 1 ? t->shape[0] : 0;
    if (t->ndim != 1 || d < 3 || d > 3 * RG_MAX_JOINTS || d % 3)
        return rg_fail(err, errlen, "tensor cls.norm.a_mean: shape %s, expected [D] with D = 3 J, "
                                    "J in 1..%d", shape_str(t->ndim, t->shape, s, sizeof s),
                       RG_MAX_JOINTS);
    *H = (int)h;
    *D = (int)d;
    return 0;
}

/* Every tensor of the layout there with its exact shape, nothing else. */
static int check_tensors(const st_file *f, const rg_classifier *lay, char *err, size_t errlen)
{
    for (int i = 0; i < f->n_tensors; i++)
        if (!rg_cls_find(lay, f->tensors[i].name)) {
            char buf[80];
            return rg_fail(err, errlen, "unexpected tensor %s",
                           st_printable(f->tensors[i].name, buf, sizeof buf));
        }
    for (int i = 0; i < lay->n_tensors; i++) {
        const rg_tensor_spec *s = &lay->t[i];
        const st_tensor *t = need_tensor(f, s->name, err, errlen);
        if (!t)
            return -1;
        int ndim = s->cols ? 2 : 1;
        uint64_t want[2] = {(uint64_t)s->rows, (uint64_t)s->cols};
        int same = t->ndim == ndim;
        for (int k = 0; k < ndim && same; k++)
            same = t->shape[k] == want[k];
        if (!same) {
            char a[96], b[96];
            return rg_fail(err, errlen, "tensor %s: shape %s, expected %s", s->name,
                           shape_str(t->ndim, t->shape, a, sizeof a),
                           shape_str(ndim, want, b, sizeof b));
        }
    }
    return 0;
}

static int load_values(const st_file *f, rg_classifier *c, char *err, size_t errlen)
{
    for (int i = 0; i < c->n_tensors; i++) {
        const rg_tensor_spec *s = &c->t[i];
        const st_tensor *t = st_find(f, s->name);
        int is_std = strstr(s->name, "_std") != NULL;
        rg_real *p = c->buf + s->offset;
        for (uint64_t k = 0; k < t->numel; k++) {
            float v = st_f32_at(t, k);
            if (!isfinite(v))
                return rg_fail(err, errlen, "tensor %s: value %llu is not finite", s->name,
                               (unsigned long long)k);
            if (is_std && !(v > 0))
                return rg_fail(err, errlen, "tensor %s: value %llu is %g, expected a positive std",
                               s->name, (unsigned long long)k, v);
            p[k] = (rg_real)v;
        }
    }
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

rg_classifier *rg_cls_from_memory(const unsigned char *buf, size_t len, char *err, size_t errlen)
{
    st_file f;
    cJSON *tree = NULL;
    rg_classifier *c = NULL, *lay = NULL;
    const char *names[RG_MAX_CLASSES];
    char pbuf[80];
    int N = 0, D = 0, H = 0, window = 0;
    if (!buf) {
        rg_fail(err, errlen, "no classifier data");
        return NULL;
    }
    if (st_parse(buf, len, &f, err, errlen) < 0)
        return NULL;
    const char *v = meta_need(&f, "format", err, errlen);
    if (!v)
        goto done;
    if (strcmp(v, RG_CLS_FORMAT) != 0) {
        rg_fail(err, errlen, "metadata format: \"%s\", expected \"%s\"",
                st_printable(v, pbuf, sizeof pbuf), RG_CLS_FORMAT);
        goto done;
    }
    const char *skel = meta_need(&f, "skeleton", err, errlen);
    if (!skel || check_name("metadata skeleton", skel, err, errlen) < 0)
        goto done;
    const char *cls = meta_need(&f, "classes", err, errlen);
    if (!cls || parse_classes(cls, &tree, names, &N, err, errlen) < 0 ||
        parse_window(&f, &window, err, errlen) < 0 || read_sizes(&f, &D, &H, err, errlen) < 0)
        goto done;
    const rg_skeleton *known = rg_skeleton_builtin(skel);
    if (known && 3 * known->n_joints != D) {
        rg_fail(err, errlen, "tensor cls.norm.a_mean: %d values, but skeleton %s has D = %d", D,
                skel, 3 * known->n_joints);
        goto done;
    }
    if (check_sizes(D, H, N, err, errlen) < 0)
        goto done;
    /* The layout alone first: the buffer is allocated only once the file
     * has shown tensors of all its sizes. */
    if (!(lay = calloc(1, sizeof *lay))) {
        rg_fail(err, errlen, "out of memory");
        goto done;
    }
    lay->D = D, lay->H = H, lay->N = N;
    make_layout(lay);
    if (check_tensors(&f, lay, err, errlen) < 0)
        goto done;
    if (!(c = cls_alloc(skel, D, H, names, N, err, errlen)))
        goto done;
    c->window = window;
    if (load_values(&f, c, err, errlen) < 0) {
        rg_cls_free(c);
        c = NULL;
    }
done:
    free(lay);
    cJSON_Delete(tree);
    st_free(&f);
    return c;
}

rg_classifier *rg_cls_load(const char *path, char *err, size_t errlen)
{
    char msg[512] = "";
    unsigned char *buf = NULL;
    rg_classifier *c = NULL;
    struct stat sb;
    if (!path) {
        rg_fail(err, errlen, "no classifier path");
        return NULL;
    }
    FILE *f = fopen(path, "rb");
    if (!f) {
        rg_fail(err, errlen, "%s: %s", path, strerror(errno));
        return NULL;
    }
    size_t len = 0;
    if (fstat(fileno(f), &sb) != 0)
        rg_fail(msg, sizeof msg, "%s", strerror(errno));
    else if (!S_ISREG(sb.st_mode) || sb.st_size < 0 ||
             (unsigned long long)sb.st_size > CLS_MAX_FILE)
        rg_fail(msg, sizeof msg, "not a regular file of at most %zu bytes", CLS_MAX_FILE);
    else if (!(buf = malloc((len = (size_t)sb.st_size) ? len : 1)))
        rg_fail(msg, sizeof msg, "out of memory for %zu bytes", len);
    else if (fread(buf, 1, len, f) != len || ferror(f))
        rg_fail(msg, sizeof msg, "read failed (%zu bytes expected)", len);
    else
        c = rg_cls_from_memory(buf, len, msg, sizeof msg);
    fclose(f);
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
    int per = (b->B + nw - 1) / nw;
    pthread_t th[RG_CLS_MAX_THREADS];
    int started[RG_CLS_MAX_THREADS] = {0};
    for (int i = 0; i < nw; i++) {
        cls_worker *wk = &p->w[i];
        wk->c = p->c;
        wk->job = job;
        wk->first = i * per;
        wk->count = b->B - wk->first < per ? b->B - wk->first : per;
        if (wk->count <= 0 || i == 0)
            continue;
        /* a failed create falls back to running the slice inline */
        started[i] = pthread_create(&th[i], NULL, worker_run, wk) == 0;
        if (!started[i])
            worker_run(wk);
    }
    if (p->w[0].count > 0)
        worker_run(&p->w[0]);
    for (int i = 1; i < nw; i++)
        if (started[i])
            pthread_join(th[i], NULL);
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
        return rg_fail(err, errlen, "out of memory scoring %ld windows of %d frames", chunk, T);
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
    rg_fail(err, errlen, "out of memory for a classifier trainer of batch %d, window %d", max_b,
            T);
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
