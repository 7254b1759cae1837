/* test_classifier.c -- the recognition classifier (model/train/classifier.h):
 * its forward pass against a scalar reference written here, its gradients
 * against finite differences (4th-order central differences in the double
 * build, make f64: max relative error <= 1e-6 on every tensor), that a
 * wrong gradient is caught, the file round trip and the rejection of
 * corrupt files, determinism, and that a small classifier learns a
 * synthetic problem whose class lies in how B moves relative to A. */
#include "classifier.h"
#include "mathx.h"
#include "model.h"
#include "rng.h"
#include "safetensors.h"
#include "test.h"

#include <stdint.h>
#include <stdlib.h>
#include <unistd.h>

#ifdef RG_DOUBLE
#define FD_STEP 3e-4
#define FD_TOL 1e-6
#define FWD_TOL 1e-12
#else
#define FD_STEP 1e-2 /* unused: the float build skips the finite differences */
#define FD_TOL 1
#define FWD_TOL 2e-5
#endif

static const char *names[] = {"waving", "shaking", "rocket", "parachute", "hug"};

/* A classifier for hh8 (D = 24) with random normalization and weights
 * scaled by wscale (bigger than the default init, so that no gradient is
 * negligible). */
static rg_classifier *make(int H, int N, unsigned long long seed, double wscale)
{
    char err[256];
    rg_classifier *c = rg_cls_new(rg_skeleton_builtin("hh8"), names, N, H, seed, err, sizeof err);
    if (!c) {
        fprintf(stderr, "%s\n", err);
        exit(1);
    }
    rg_rng r = {seed + 1000};
    for (int i = 0; i < c->D; i++) {
        c->w.a_mean[i] = (rg_real)rg_rng_range(&r, -0.3, 0.3);
        c->w.a_std[i] = (rg_real)rg_rng_range(&r, 0.2, 0.6);
        c->w.b_mean[i] = (rg_real)rg_rng_range(&r, -0.3, 0.3);
        c->w.b_std[i] = (rg_real)rg_rng_range(&r, 0.2, 0.6);
    }
    for (size_t i = 0; i < c->n_params; i++)
        c->buf[i] *= (rg_real)wscale;
    return c;
}

static void random_windows(int n, int T, int D, unsigned long long seed, rg_real *a, rg_real *b)
{
    rg_rng r = {seed};
    for (size_t i = 0; i < (size_t)n * T * D; i++) {
        a[i] = (rg_real)(0.3 * rg_rng_normal(&r));
        b[i] = (rg_real)(0.3 * rg_rng_normal(&r));
    }
}

/* ---- the scalar reference --------------------------------------------- */

static double sig(double x) { return 1 / (1 + exp(-x)); }

/* One LSTM step, gate order i, f, g, o, in double and plain loops. */
static void ref_step(const rg_lstm_w *w, int in, int H, const double *x, double *h, double *c)
{
    double z[4 * 16], hn[16];
    for (int r = 0; r < 4 * H; r++) {
        z[r] = w->b[r];
        for (int k = 0; k < in; k++)
            z[r] += (double)w->w_ih[r * in + k] * x[k];
        for (int k = 0; k < H; k++)
            z[r] += (double)w->w_hh[r * H + k] * h[k];
    }
    for (int j = 0; j < H; j++) {
        double i = sig(z[j]), f = sig(z[H + j]), g = tanh(z[2 * H + j]), o = sig(z[3 * H + j]);
        c[j] = f * c[j] + i * g;
        hn[j] = o * tanh(c[j]);
    }
    memcpy(h, hn, (size_t)H * sizeof *h);
}

static void ref_logits(const rg_classifier *c, int T, const rg_real *a, const rg_real *b,
                       double *logits)
{
    int D = c->D, H = c->H;
    double h0[16] = {0}, c0[16] = {0}, h1[16] = {0}, c1[16] = {0}, x[2 * 3 * RG_MAX_JOINTS];
    for (int t = 0; t < T; t++) {
        for (int k = 0; k < D; k++) {
            x[k] = ((double)a[t * D + k] - c->w.a_mean[k]) / c->w.a_std[k];
            x[D + k] = ((double)b[t * D + k] - c->w.b_mean[k]) / c->w.b_std[k];
        }
        ref_step(&c->w.l0, 2 * D, H, x, h0, c0);
        ref_step(&c->w.l1, H, H, h0, h1, c1);
    }
    for (int k = 0; k < c->N; k++) {
        logits[k] = c->w.out_b[k];
        for (int j = 0; j < H; j++)
            logits[k] += (double)c->w.out_w[k * H + j] * h1[j];
    }
}

static void test_forward_matches_reference(void)
{
    enum { n = 5, T = 7, H = 5, N = 4 };
    rg_classifier *c = make(H, N, 11, 2.0);
    int D = c->D;
    rg_real *a = malloc(sizeof(rg_real) * n * T * D), *b = malloc(sizeof(rg_real) * n * T * D);
    random_windows(n, T, D, 5, a, b);
    rg_real logits[n * N], logits2[n * N];
    int pred[n], pred1[n];
    char err[256];
    CHECK(rg_cls_logits(c, n, T, a, b, 1, logits, pred, err, sizeof err) == 0, "%s", err);
    CHECK(rg_cls_logits(c, n, T, a, b, 2, logits2, NULL, err, sizeof err) == 0, "%s", err);
    CHECK(rg_cls_predict(c, n, T, a, b, pred1, err, sizeof err) == 0, "%s", err);
    double worst = 0;
    for (int w = 0; w < n; w++) {
        double ref[N];
        ref_logits(c, T, a + (size_t)w * T * D, b + (size_t)w * T * D, ref);
        int best = 0;
        for (int k = 0; k < N; k++) {
            worst = fmax(worst, fabs(ref[k] - logits[w * N + k]));
            CHECK(fabs(logits[w * N + k] - logits2[w * N + k]) <= FWD_TOL,
                  "threads change logit %d of window %d", k, w);
            if (ref[k] > ref[best])
                best = k;
        }
        CHECK(pred[w] == best && pred1[w] == best, "window %d: predicted %d and %d, argmax %d", w,
              pred[w], pred1[w], best);
    }
    printf("     logits: max |library - reference| %.2e\n", worst);
    CHECK(worst <= FWD_TOL, "logits differ from the reference by %g", worst);
    /* a hand-checkable case: all weights zero gives i = f = o = 1/2, g = 0,
     * so c = h = 0 and the logits are the output bias */
    memset(c->buf, 0, c->n_params * sizeof *c->buf);
    for (int k = 0; k < N; k++)
        c->w.out_b[k] = (rg_real)(0.25 * k - 0.3);
    c->w.out_b[2] = 5;
    CHECK(rg_cls_logits(c, n, T, a, b, 1, logits, pred, err, sizeof err) == 0, "%s", err);
    for (int w = 0; w < n; w++) {
        CHECK(pred[w] == 2, "window %d: predicted %d", w, pred[w]);
        for (int k = 0; k < N; k++)
            CHECK(logits[w * N + k] == c->w.out_b[k], "logit %d = %g", k, (double)logits[w * N + k]);
    }
    free(a);
    free(b);
    rg_cls_free(c);
}

/* ---- gradients ---------------------------------------------------------- */

enum { GB = 3, GT = 5, GH = 4, GN = 3, SAMPLES = 24 };

typedef struct fixture {
    rg_classifier *c;
    rg_cls_trainer *tr;
    rg_real a[GB * GT * 24], b[GB * GT * 24];
    int y[GB];
    rg_cls_batch batch;
} fixture;

static void fixture_init(fixture *f, int threads)
{
    f->c = make(GH, GN, 77, 3.0);
    random_windows(GB, GT, f->c->D, 123, f->a, f->b);
    for (int i = 0; i < GB; i++)
        f->y[i] = (i + 1) % GN;
    rg_cls_train_opts o;
    rg_cls_train_opts_default(&o);
    o.threads = threads;
    char err[256];
    f->tr = rg_cls_trainer_new(f->c, GB, GT, &o, err, sizeof err);
    if (!f->tr) {
        fprintf(stderr, "%s\n", err);
        exit(1);
    }
    f->batch = (rg_cls_batch){GB, GT, f->a, f->b, NULL, f->y};
}

static void fixture_free(fixture *f)
{
    rg_cls_trainer_free(f->tr);
    rg_cls_free(f->c);
}

/* Largest relative error over sampled entries of every trainable tensor
 * (first, last and random entries), against 4th-order central differences
 * of the loss; grad is the analytic gradient (maybe corrupted by the
 * caller).  Entries far below the tensor's largest gradient are judged
 * against a thousandth of it: their rounding noise is not a wrong
 * gradient.  per_tensor (may be NULL) gets each tensor's own maximum. */
static double check_tensors(fixture *f, const rg_real *grad, char *worst, size_t wlen,
                            double *per_tensor)
{
    const rg_classifier *c = f->c;
    double max_rel = 0;
    rg_rng r = {99};
    for (int i = 0; i < c->n_tensors; i++) {
        const rg_tensor_spec *t = &c->t[i];
        if (t->group != 0)
            continue;
        size_t n = (size_t)t->rows * (t->cols ? t->cols : 1);
        double scale = 0, tmax = 0;
        for (size_t j = 0; j < n; j++)
            scale = fmax(scale, fabs(grad[t->offset + j]));
        for (int s = 0; s < SAMPLES; s++) {
            size_t j = t->offset + (s == 0 ? 0 : s == 1 ? n - 1 : (size_t)rg_rng_int(&r, (int)n));
            rg_real keep = f->c->buf[j];
            double lv[4];
            static const int steps[4] = {1, -1, 2, -2};
            for (int k = 0; k < 4; k++) {
                f->c->buf[j] = keep + (rg_real)(steps[k] * FD_STEP);
                lv[k] = rg_cls_loss(f->tr, &f->batch, 0, NULL);
            }
            f->c->buf[j] = keep;
            double num = (8 * (lv[0] - lv[1]) - (lv[2] - lv[3])) / (12 * FD_STEP), ana = grad[j];
            double rel = fabs(num - ana) /
                         fmax(fmax(fabs(num), fabs(ana)), fmax(1e-3 * scale, 1e-12));
            tmax = fmax(tmax, rel);
            if (rel > max_rel) {
                max_rel = rel;
                snprintf(worst, wlen, "%s[%zu]: analytic %.10g, numeric %.10g", t->name,
                         j - t->offset, ana, num);
            }
        }
        if (per_tensor)
            per_tensor[i] = tmax;
    }
    return max_rel;
}

static rg_real *analytic(fixture *f)
{
    rg_cls_loss(f->tr, &f->batch, 1, NULL);
    rg_real *g = malloc(f->c->total * sizeof *g);
    memcpy(g, rg_cls_grad(f->tr), f->c->total * sizeof *g);
    return g;
}

static void test_gradients(void)
{
    fixture f;
    fixture_init(&f, 1);
    rg_real *grad = analytic(&f);
    char worst[256] = "";
    double per[RG_CLS_N_TENSORS] = {0};
    double rel = check_tensors(&f, grad, worst, sizeof worst, per);
    for (int i = 0; i < f.c->n_tensors; i++)
        if (f.c->t[i].group == 0) {
            printf("     %-20s max relative error %.2e\n", f.c->t[i].name, per[i]);
            CHECK(per[i] <= FD_TOL, "%s: %.3g", f.c->t[i].name, per[i]);
        }
    CHECK(rel <= FD_TOL, "%s", worst);
    /* the norm range of the gradient stays zero */
    for (size_t j = f.c->n_params; j < f.c->total; j++)
        CHECK(grad[j] == 0, "norm gradient %zu = %g", j, (double)grad[j]);
    free(grad);
    fixture_free(&f);
}

/* One entry of each tensor off by 1%: the check names that tensor. */
static void test_wrong_gradient_is_caught(void)
{
    fixture f;
    fixture_init(&f, 1);
    rg_real *grad = analytic(&f);
    for (int i = 0; i < f.c->n_tensors; i++) {
        const rg_tensor_spec *t = &f.c->t[i];
        if (t->group != 0)
            continue;
        rg_real keep = grad[t->offset];
        grad[t->offset] = keep * (rg_real)1.01 + (rg_real)(keep == 0 ? 1e-3 : 0); /* entry 0 is sampled */
        char worst[256] = "";
        double rel = check_tensors(&f, grad, worst, sizeof worst, NULL);
        CHECK(rel > FD_TOL && strstr(worst, t->name), "%s: not caught: %.3g %s", t->name, rel,
              worst);
        grad[t->offset] = keep;
    }
    free(grad);
    fixture_free(&f);
}

/* The batch split over two threads gives the one-thread loss and gradient. */
static void test_threads_agree(void)
{
    fixture f1, f2;
    fixture_init(&f1, 1);
    fixture_init(&f2, 2);
    int c1 = -1, c2 = -2;
    double l1 = rg_cls_loss(f1.tr, &f1.batch, 1, &c1), l2 = rg_cls_loss(f2.tr, &f2.batch, 1, &c2);
    CHECK_NEAR(l1, l2, 1e-6);
    CHECK(c1 == c2, "correct %d and %d", c1, c2);
    double worst = 0;
    for (size_t j = 0; j < f1.c->total; j++)
        worst = fmax(worst, fabs(rg_cls_grad(f1.tr)[j] - rg_cls_grad(f2.tr)[j]));
    CHECK(worst < 1e-5, "gradients differ by %g", worst);
    /* a batch given through idx is the same batch */
    int idx[GB] = {2, 0, 1};
    rg_real a[GB * GT * 24], b[GB * GT * 24];
    int y[GB];
    size_t per = (size_t)GT * 24;
    for (int i = 0; i < GB; i++) {
        memcpy(a + i * per, f1.a + idx[i] * per, per * sizeof *a);
        memcpy(b + i * per, f1.b + idx[i] * per, per * sizeof *b);
        y[i] = f1.y[idx[i]];
    }
    rg_cls_batch viaidx = {GB, GT, f1.a, f1.b, idx, f1.y}, copied = {GB, GT, a, b, NULL, y};
    CHECK_NEAR(rg_cls_loss(f1.tr, &viaidx, 0, NULL), rg_cls_loss(f1.tr, &copied, 0, NULL), 1e-6);
    /* batches that do not fit the trainer give NAN */
    int bad[GB] = {0, GN, 1};
    rg_cls_batch badlabel = {GB, GT, f1.a, f1.b, NULL, bad}, big = {GB + 1, GT, f1.a, f1.b, NULL, f1.y};
    CHECK(isnan(rg_cls_loss(f1.tr, &badlabel, 1, NULL)), "a label out of range was accepted");
    CHECK(isnan(rg_cls_loss(f1.tr, &big, 1, NULL)), "a batch above max_b was accepted");
    fixture_free(&f1);
    fixture_free(&f2);
}

/* The same seed and thread count give the same weights, bit for bit. */
static void test_deterministic(void)
{
    rg_real *after[2];
    for (int run = 0; run < 2; run++) {
        fixture f;
        fixture_init(&f, 2);
        for (int s = 0; s < 4; s++)
            rg_cls_step(f.tr, &f.batch, NULL);
        CHECK(rg_cls_steps(f.tr) == 4, "%ld steps", rg_cls_steps(f.tr));
        after[run] = malloc(f.c->total * sizeof(rg_real));
        memcpy(after[run], f.c->buf, f.c->total * sizeof(rg_real));
        fixture_free(&f);
    }
    fixture f;
    fixture_init(&f, 2);
    CHECK(memcmp(after[0], after[1], f.c->total * sizeof(rg_real)) == 0, "two runs differ");
    CHECK(memcmp(after[0], f.c->buf, f.c->n_params * sizeof(rg_real)) != 0, "no step was taken");
    fixture_free(&f);
    free(after[0]);
    free(after[1]);
}

/* ---- files -------------------------------------------------------------- */

static void tmp_path(char *buf, size_t n, const char *tag)
{
    snprintf(buf, n, "/tmp/test_classifier_%d_%s.safetensors", (int)getpid(), tag);
}

static void test_save_load_round_trip(void)
{
    enum { n = 4, T = 6 };
    rg_classifier *c = make(6, 5, 3, 1.0);
    c->window = 6;
    char path[256], err[256];
    tmp_path(path, sizeof path, "rt");
    CHECK(rg_cls_save(c, path, err, sizeof err) == 0, "%s", err);
    rg_classifier *d = rg_cls_load(path, err, sizeof err);
    CHECK(d != NULL, "%s", err);
    if (d) {
        CHECK(d->D == c->D && d->H == c->H && d->N == c->N && d->window == 6, "sizes %d %d %d %d",
              d->D, d->H, d->N, d->window);
        CHECK(strcmp(d->skeleton, "hh8") == 0, "skeleton %s", d->skeleton);
        for (int k = 0; k < c->N; k++)
            CHECK(strcmp(d->classes[k], names[k]) == 0, "class %d: %s", k, d->classes[k]);
        CHECK(d->total == c->total, "%zu values, expected %zu", d->total, c->total);
        size_t diff = 0;
        for (size_t i = 0; i < c->total; i++)
            diff += d->buf[i] != (rg_real)(float)c->buf[i];
        CHECK(diff == 0, "%zu values changed", diff);
        rg_real a[n * T * 24], b[n * T * 24], l1[n * 5], l2[n * 5];
        random_windows(n, T, 24, 8, a, b);
        for (size_t i = 0; i < c->total; i++) /* the F32 the file holds */
            c->buf[i] = (rg_real)(float)c->buf[i];
        CHECK(rg_cls_logits(c, n, T, a, b, 1, l1, NULL, err, sizeof err) == 0, "%s", err);
        CHECK(rg_cls_logits(d, n, T, a, b, 1, l2, NULL, err, sizeof err) == 0, "%s", err);
        CHECK(memcmp(l1, l2, sizeof l1) == 0, "the loaded classifier scores differently");
    }
    /* an unknown window is not written, and reads back as 0 */
    c->window = 0;
    CHECK(rg_cls_save(c, path, err, sizeof err) == 0, "%s", err);
    rg_cls_free(d);
    d = rg_cls_load(path, err, sizeof err);
    CHECK(d && d->window == 0, "window %d", d ? d->window : -1);
    /* a non-finite weight is refused on save */
    c->w.l1.w_hh[3] = (rg_real)NAN;
    CHECK(rg_cls_save(c, path, err, sizeof err) < 0 && strstr(err, "cls.l1.weight_hh"), "%s", err);
    CHECK(rg_cls_load("/nonexistent/cls.safetensors", err, sizeof err) == NULL &&
              strstr(err, "/nonexistent/cls.safetensors"), "%s", err);
    remove(path);
    rg_cls_free(d);
    rg_cls_free(c);
}

enum {
    M_NONE, M_MISSING, M_SHAPE, M_L0_IH, M_NAN, M_INF_NORM, M_STD0, M_EXTRA, M_FORMAT,
    M_NO_FORMAT, M_NO_SKELETON, M_D_SKELETON, M_CLASSES_N, M_CLASSES_JSON, M_CLASSES_ONE,
    M_CLASSES_DUP, M_WINDOW, M_HH_SHAPE, M_COUNT
};

/* The classifier's file with one thing wrong. */
static unsigned char *build(const rg_classifier *c, int m, size_t *len)
{
    float *v = calloc(c->total + 64, sizeof *v);
    for (size_t i = 0; i < c->total; i++)
        v[i] = (float)c->buf[i];
    st_out_tensor t[RG_CLS_N_TENSORS + 1];
    int nt = 0;
    for (int i = 0; i < c->n_tensors; i++) {
        const rg_tensor_spec *s = &c->t[i];
        if (m == M_MISSING && strcmp(s->name, "cls.l1.bias") == 0)
            continue;
        st_out_tensor o = {s->name, s->cols ? 2 : 1, {(uint64_t)s->rows, (uint64_t)s->cols},
                           v + s->offset};
        if (m == M_SHAPE && strcmp(s->name, "cls.out.weight") == 0)
            o.shape[0] = (uint64_t)s->rows + 1; /* the extra row reads into the next tensor */
        if (m == M_L0_IH && strcmp(s->name, "cls.l0.weight_ih") == 0)
            o.shape[1] = (uint64_t)s->cols / 2;
        if (m == M_HH_SHAPE && strcmp(s->name, "cls.l0.weight_hh") == 0)
            o.ndim = 1, o.shape[0] = (uint64_t)s->rows * s->cols;
        t[nt++] = o;
    }
    if (m == M_NAN)
        v[rg_cls_find(c, "cls.l1.weight_hh")->offset + 5] = NAN;
    if (m == M_INF_NORM)
        v[rg_cls_find(c, "cls.norm.a_mean")->offset + 2] = INFINITY;
    if (m == M_STD0)
        v[rg_cls_find(c, "cls.norm.b_std")->offset + 1] = 0;
    if (m == M_EXTRA)
        t[nt++] = (st_out_tensor){"cls.extra", 1, {4}, v};
    const char *fmt = m == M_FORMAT ? "reactgan-1" : RG_CLS_FORMAT;
    const char *skel = m == M_D_SKELETON ? "sbu15" : "hh8";
    const char *cls = m == M_CLASSES_N       ? "[\"waving\",\"shaking\",\"rocket\",\"parachute\"]"
                      : m == M_CLASSES_JSON  ? "waving,shaking,rocket"
                      : m == M_CLASSES_ONE   ? "[\"waving\"]"
                      : m == M_CLASSES_DUP   ? "[\"waving\",\"shaking\",\"waving\"]"
                                             : "[\"waving\",\"shaking\",\"rocket\"]";
    st_meta meta[4];
    int nm = 0;
    if (m != M_NO_FORMAT)
        meta[nm++] = (st_meta){"format", fmt};
    if (m != M_NO_SKELETON)
        meta[nm++] = (st_meta){"skeleton", skel};
    meta[nm++] = (st_meta){"classes", cls};
    meta[nm++] = (st_meta){"window", m == M_WINDOW ? "forty" : "40"};
    unsigned char *out = NULL;
    char err[256];
    if (st_build(meta, nm, t, nt, &out, len, err, sizeof err) < 0) {
        fprintf(stderr, "st_build: %s\n", err);
        exit(1);
    }
    free(v);
    return out;
}

static void test_corrupt_files_rejected(void)
{
    static const char *want[M_COUNT] = {
        [M_MISSING] = "missing tensor cls.l1.bias",
        [M_SHAPE] = "tensor cls.out.weight: shape [4, 4], expected [3, 4]",
        [M_L0_IH] = "tensor cls.l0.weight_ih",
        [M_NAN] = "tensor cls.l1.weight_hh: value 5 is not finite",
        [M_INF_NORM] = "tensor cls.norm.a_mean: value 2 is not finite",
        [M_STD0] = "tensor cls.norm.b_std: value 1",
        [M_EXTRA] = "unexpected tensor cls.extra",
        [M_FORMAT] = "format",
        [M_NO_FORMAT] = "missing format",
        [M_NO_SKELETON] = "missing skeleton",
        [M_D_SKELETON] = "cls.norm.a_mean",
        [M_CLASSES_N] = "tensor cls.out.weight",
        [M_CLASSES_JSON] = "classes",
        [M_CLASSES_ONE] = "classes",
        [M_CLASSES_DUP] = "appears twice",
        [M_WINDOW] = "window",
        [M_HH_SHAPE] = "tensor cls.l0.weight_hh",
    };
    rg_classifier *c = make(4, 3, 9, 1.0);
    for (int m = 0; m < M_COUNT; m++) {
        size_t len;
        unsigned char *buf = build(c, m, &len);
        char err[256] = "";
        rg_classifier *d = rg_cls_from_memory(buf, len, err, sizeof err);
        if (m == M_NONE)
            CHECK(d && d->window == 40, "the valid file was refused: %s", err);
        else
            CHECK(!d && strstr(err, want[m]), "case %d: %s (expected \"%s\")", m,
                  d ? "accepted" : err, want[m]);
        if (m == M_NONE && d) {
            /* every proper prefix of the file is refused */
            int refused = 1;
            for (size_t cut = 0; cut < len; cut += 1 + cut / 8) {
                rg_classifier *e = rg_cls_from_memory(buf, cut, err, sizeof err);
                refused &= e == NULL;
                rg_cls_free(e);
            }
            CHECK(refused, "a truncated file was accepted");
            /* random byte flips: refused or loaded, never a crash (ASan build) */
            rg_rng r = {5};
            unsigned char *mut = malloc(len);
            for (int k = 0; k < 300; k++) {
                memcpy(mut, buf, len);
                for (int f = 0; f < 1 + k % 4; f++)
                    mut[rg_rng_int(&r, (int)len)] ^= (unsigned char)(1 + rg_rng_int(&r, 255));
                rg_cls_free(rg_cls_from_memory(mut, len, err, sizeof err));
            }
            free(mut);
        }
        rg_cls_free(d);
        free(buf);
    }
    char err[256];
    CHECK(rg_cls_from_memory(NULL, 0, err, sizeof err) == NULL, "NULL accepted");
    rg_cls_free(c);
}

static void test_predict_rejects_bad_input(void)
{
    enum { n = 2, T = 3 };
    rg_classifier *c = make(3, 3, 1, 1.0);
    rg_real a[n * T * 24], b[n * T * 24];
    int pred[n];
    char err[256];
    random_windows(n, T, 24, 2, a, b);
    b[(1 * T + 2) * 24 + 7] = (rg_real)NAN;
    CHECK(rg_cls_predict(c, n, T, a, b, pred, err, sizeof err) < 0 &&
              strstr(err, "B: window 1, frame 2, value 7"), "%s", err);
    CHECK(rg_cls_predict(c, 0, T, a, b, pred, err, sizeof err) < 0, "0 windows accepted");
    CHECK(rg_cls_predict(c, n, T, a, NULL, pred, err, sizeof err) < 0, "no B accepted");
    CHECK(rg_cls_predict(c, n, T, a, b, NULL, err, sizeof err) < 0, "no output accepted");
    CHECK(rg_cls_new(rg_skeleton_builtin("hh8"), names, 1, 8, 1, err, sizeof err) == NULL,
          "a classifier of one class");
    CHECK(rg_cls_new(rg_skeleton_builtin("hh8"), names, 3, 0, 1, err, sizeof err) == NULL,
          "hidden size 0");
    rg_cls_free(c);
}

/* Normalization: per-value mean and std over all frames, std floored. */
static void test_norm_statistics(void)
{
    enum { n = 3, T = 4, R = n * T };
    rg_classifier *c = make(2, 2, 1, 1.0);
    rg_real a[R * 24], b[R * 24];
    for (int r = 0; r < R; r++)
        for (int i = 0; i < 24; i++) {
            a[r * 24 + i] = (rg_real)(r * (i + 1));
            b[r * 24 + i] = (rg_real)(i == 5 ? 2.5 : -r);
        }
    rg_cls_set_norm(c, n, T, a, b);
    double sd = sqrt((R * R - 1) / 12.0); /* of 0, 1, .., R-1 */
    for (int i = 0; i < 24; i++) {
        CHECK_NEAR(c->w.a_mean[i], (R - 1) / 2.0 * (i + 1), 1e-6);
        CHECK_NEAR(c->w.a_std[i], sd * (i + 1), 1e-6);
        CHECK_NEAR(c->w.b_mean[i], i == 5 ? 2.5 : -(R - 1) / 2.0, 1e-6);
        CHECK_NEAR(c->w.b_std[i], i == 5 ? 1e-3 : sd, 1e-6);
    }
    rg_cls_free(c);
}

/* ---- learnability ------------------------------------------------------- */

/* Windows whose class is in how B's right hand moves relative to A's: A
 * waves its right hand along x with a random frequency, amplitude and
 * phase; B's hand follows in phase (class 0), in anti-phase (1), moves
 * along y instead (2) or stays still (3).  Classes 0 and 1 differ only in
 * the relation between A and B, so the classifier has to use both.  Both
 * stand in one fixed pose with a little noise: no window can be told apart
 * by where it stands. */
static void synth_windows(int n, int T, rg_rng *r, rg_real *a, rg_real *b, int *y)
{
    const int D = 24, hand = 7;
    rg_rng base = {12345};
    double pose[24];
    for (int i = 0; i < D; i++)
        pose[i] = rg_rng_range(&base, -0.5, 0.5);
    for (int w = 0; w < n; w++) {
        int k = y[w] = rg_rng_int(r, 4);
        double om = rg_rng_range(r, 0.35, 0.7), ph = rg_rng_range(r, 0, 6.283185307179586);
        double amp = rg_rng_range(r, 0.15, 0.3), ampb = rg_rng_range(r, 0.15, 0.3);
        for (int t = 0; t < T; t++) {
            rg_real *pa = a + ((size_t)w * T + t) * D, *pb = b + ((size_t)w * T + t) * D;
            for (int i = 0; i < D; i++) {
                pa[i] = (rg_real)(pose[i] + 0.03 * rg_rng_normal(r));
                pb[i] = (rg_real)(-pose[i] + 0.03 * rg_rng_normal(r));
            }
            double s = sin(om * t + ph);
            pa[3 * hand] += (rg_real)(amp * s);
            if (k == 0)
                pb[3 * hand] += (rg_real)(ampb * s);
            else if (k == 1)
                pb[3 * hand] -= (rg_real)(ampb * s);
            else if (k == 2)
                pb[3 * hand + 1] += (rg_real)(ampb * s);
        }
    }
}

/* Fresh windows every step (so that it cannot memorize windows), scored on
 * windows it never saw. */
static void test_learns_synthetic_classes(void)
{
    enum { NTE = 256, T = 16, H = 16, BATCH = 16, STEPS = 400 };
    const int D = 24;
    rg_real *a = malloc(sizeof(rg_real) * BATCH * T * D), *b = malloc(sizeof(rg_real) * BATCH * T * D);
    rg_real *ta = malloc(sizeof(rg_real) * NTE * T * D), *tb = malloc(sizeof(rg_real) * NTE * T * D);
    int y[BATCH], ty[NTE], pred[NTE];
    rg_rng train_rng = {1}, test_rng = {2};
    synth_windows(NTE, T, &test_rng, ta, tb, ty);
    char err[256];
    rg_classifier *c = rg_cls_new(rg_skeleton_builtin("hh8"), names, 4, H, 3, err, sizeof err);
    rg_cls_set_norm(c, NTE, T, ta, tb); /* the same distribution as the training windows */
    rg_cls_train_opts o;
    rg_cls_train_opts_default(&o);
    o.lr = 1e-2;
    o.clip = 5;
    o.threads = 2;
    rg_cls_trainer *tr = rg_cls_trainer_new(c, BATCH, T, &o, err, sizeof err);
    double first = 0, recent[16] = {0};
    int step = 0, acc = 0;
    for (; step < STEPS; step++) {
        synth_windows(BATCH, T, &train_rng, a, b, y);
        rg_cls_batch bt = {BATCH, T, a, b, NULL, y};
        double l = rg_cls_step(tr, &bt, NULL);
        if (step < 16)
            first += l / 16;
        recent[step % 16] = l;
        if ((step + 1) % 50 == 0) { /* stop early once it has learnt */
            CHECK(rg_cls_predict(c, NTE, T, ta, tb, pred, err, sizeof err) == 0, "%s", err);
            acc = 0;
            for (int i = 0; i < NTE; i++)
                acc += pred[i] == ty[i];
            if (acc > 0.95 * NTE) {
                step++;
                break;
            }
        }
    }
    double last = 0;
    for (int i = 0; i < 16; i++)
        last += recent[i] / 16;
    printf("     %d steps: loss %.3f -> %.3f (means of 16 steps), held-out accuracy %.1f%%\n",
           step, first, last, 100.0 * acc / NTE);
    CHECK(acc > 0.9 * NTE, "held-out accuracy %d of %d", acc, NTE);
    rg_cls_trainer_free(tr);
    rg_cls_free(c);
    free(a);
    free(b);
    free(ta);
    free(tb);
}

int main(void)
{
    RUN(test_forward_matches_reference);
#ifdef RG_DOUBLE
    RUN(test_gradients);
    RUN(test_wrong_gradient_is_caught);
#else
    /* float rounding swamps a finite difference; the checks run in build-f64 */
    printf("     finite-difference checks run in the double build (make f64)\n");
#endif
    RUN(test_threads_agree);
    RUN(test_deterministic);
    RUN(test_save_load_round_trip);
    RUN(test_corrupt_files_rejected);
    RUN(test_predict_rejects_bad_input);
    RUN(test_norm_statistics);
    RUN(test_learns_synthetic_classes);
    TEST_END();
}
