/* cmd_eval.c -- reactgan eval: the paper's evaluation (docs/model.md §6)
 * over leave-one-subject-out folds, for trained model sets and baselines. */
#include "baselines.h"
#include "classifier.h"
#include "data.h"
#include "metrics.h"
#include "motion.h"
#include "opts.h"
#include "tool.h"
#include "windows.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* The 10 baselines and up to 16 model sets (a table row each). */
#define EV_MAX_ROWS 26

typedef struct ev_acc {
    double afd, mpjpe, bone, jitter; /* sums over windows */
    double afd_placed;               /* AFD with B's placement given (rg_afd_placed) */
    double afd_start_placed;         /* ... from its first frame only (rg_afd_start_placed) */
    long n, correct, scored;
    rg_motion motion; /* speeds of this row's B and of the real B, attention */
    /* noise models: mean AFD between the EV_SAMPLES samples of a window, and
     * the motion of those samples */
    double diversity;
    long n_div;
    rg_motion samples;
} ev_acc;

#define EV_SAMPLES 8

typedef struct ev_row {
    char name[64];
    char pattern[512]; /* model path with {k} for the fold; empty for a baseline */
    int trained_on_test; /* a fold's model lists its test subject in train.subjects */
    ev_acc acc[RG_MAX_CLASSES + 1]; /* per class, then overall */
    double *prof; /* --profile: [EV_PROF][T] sums over windows, else NULL */
} ev_row;

/* The per-frame profile (--profile): where in the window a row's error and
 * its hand's steps are, so that a first frame unlike the others shows. */
enum { PROF_AFD, PROF_AFD_ROOT, PROF_STEP, PROF_STEP_REAL, PROF_ROOT, PROF_ROOT_REAL, EV_PROF };

typedef struct ev_run {
    rg_dataset ds;
    int n_rows, window, stride, causal;
    rg_precision precision; /* of every generator loaded (--precision) */
    int preroll;            /* of every zero-start generator (--preroll); -1: each file's own */
    double *profile;        /* the rows' prof, one allocation; NULL without --profile */
    const char *classifier; /* path pattern with {k}, or NULL */
    rg_classifier *cls;     /* this fold's */
    ev_row rows[EV_MAX_ROWS];
    int folds[64], n_folds;
} ev_run;

/* Baselines: the first three see A only (fair against zero-start models),
 * the next four are also given B's first pose (fair against seeded ones). */
enum {
    ROW_MEAN, ROW_NN, ROW_NN_SEQ, ROW_STILL, ROW_NN_SEEDED, ROW_NN_SEQ_SEEDED, ROW_LINEAR_SEEDED,
    ROW_REAL,
    ROW_REAL_SMOOTH,   /* a reference: how a noiseless copy of real B scores */
    ROW_REAL_DESPIKED, /* one: real B without its one-frame glitches */
    N_BASE
};
_Static_assert(EV_MAX_ROWS - N_BASE == 16, "EV_MAX_ROWS: 16 model sets after the baselines");
static const char *base_names[N_BASE] = {"mean pose",         "nearest neighbour",
                                         "nn sequence",       "zero velocity",
                                         "seeded nn",         "seeded nn sequence",
                                         "seeded linear",     "real B",
                                         "real B smoothed",   "real B despiked"};
/* The linear baseline's ridge, in m^2: light, against the 44,000
 * training frames of an hh fold. */
#define EV_LINEAR_LAMBDA 1.0
/* The smoothed reference's Gaussian, in frames: 2 frames at 30 Hz (67 ms)
 * takes out the Kinect's frame-to-frame noise and keeps a hand's wave. */
#define EV_SMOOTH_SIGMA 2.0

static void fold_path(const char *pattern, int k, char *out, size_t n)
{
    const char *p = strstr(pattern, "{k}");
    if (p)
        snprintf(out, n, "%.*s%d%s", (int)(p - pattern), pattern, k, p + 3);
    else
        snprintf(out, n, "%s", pattern);
}

static int keep_not(int s, void *k) { return s != *(int *)k; }
static int keep_is(int s, void *k) { return s == *(int *)k; }

/* B's mean bone lengths over the training windows. */
static void bone_ref(const rg_windows *w, const rg_skeleton *s, rg_real *ref)
{
    size_t rows = (size_t)w->n * w->T;
    for (int k = 0; k < s->n_bones; k++) {
        double sum = 0;
        for (size_t r = 0; r < rows; r++) {
            const rg_real *p = w->b + r * w->D + 3 * s->bones[k][0],
                          *c = w->b + r * w->D + 3 * s->bones[k][1];
            sum += sqrt((c[0] - p[0]) * (c[0] - p[0]) + (c[1] - p[1]) * (c[1] - p[1]) +
                        (c[2] - p[2]) * (c[2] - p[2]));
        }
        ref[k] = (rg_real)(sum / rows);
    }
}

/* The AFDs of one window with B's placement given: over the window, and
 * from its first frame. */
typedef struct ev_placed {
    double window, start;
} ev_placed;

static void acc_add(ev_acc *a, const rg_metrics *m, ev_placed placed, double bone, double jitter,
                    const rg_motion *mo)
{
    rg_motion_merge(&a->motion, mo);
    a->afd += m->afd;
    a->afd_placed += placed.window;
    a->afd_start_placed += placed.start;
    a->mpjpe += m->mpjpe;
    a->bone += bone;
    a->jitter += jitter;
    a->n++;
}

/* Recognition: the fold's classifier on (real A, pred) for every window. */
static int recognize(ev_row *row, const rg_classifier *cls, const rg_windows *test,
                     const rg_real *pred, int n_classes, char *err, size_t errlen)
{
    int *guess = malloc((size_t)test->n * sizeof *guess);
    if (!guess)
        return rg_fail(err, errlen, "out of memory");
    if (rg_cls_predict(cls, test->n, test->T, test->a, pred, guess, err, errlen) < 0) {
        free(guess);
        return -1;
    }
    for (int i = 0; i < test->n; i++) {
        int y = test->label[i], ok = guess[i] == y;
        row->acc[n_classes].scored++;
        row->acc[n_classes].correct += ok;
        if (y >= 0 && y < n_classes) {
            row->acc[y].scored++;
            row->acc[y].correct += ok;
        }
    }
    free(guess);
    return 0;
}

/* ‖p + off − x‖ over one frame's J joints. */
static double frame_dist(int J, const rg_real *p, const rg_real *x, const double off[3])
{
    double sum = 0;
    for (int j = 0; j < 3 * J; j++) {
        double d = p[j] + off[j % 3] - x[j];
        sum += d * d;
    }
    return sqrt(sum);
}

/* One window into a row's profile: each frame's distance to the truth as
 * it is and with that frame's root put on the truth's (what is left is
 * the pose, not where it stands), the faster hand's step and the root's
 * (a hand that steps with its root is the whole body moving). */
static void profile_add(double *prof, const rg_skeleton *s, int T, const rg_real *p,
                        const rg_real *x)
{
    const int J = s->n_joints, D = 3 * J;
    int hands[RG_MAX_JOINTS], nh = rg_hand_joints(s, hands);
    for (int t = 0; t < T; t++) {
        const rg_real *pt = p + (size_t)t * D, *xt = x + (size_t)t * D;
        double none[3] = {0, 0, 0}, off[3];
        for (int a = 0; a < 3; a++)
            off[a] = (double)xt[3 * s->root + a] - pt[3 * s->root + a];
        prof[PROF_AFD * T + t] += frame_dist(J, pt, xt, none);
        prof[PROF_AFD_ROOT * T + t] += frame_dist(J, pt, xt, off);
        prof[PROF_STEP * T + t] += rg_hand_step(T, J, p, hands, nh, t);
        prof[PROF_STEP_REAL * T + t] += rg_hand_step(T, J, x, hands, nh, t);
        prof[PROF_ROOT * T + t] += rg_hand_step(T, J, p, &s->root, 1, t);
        prof[PROF_ROOT_REAL * T + t] += rg_hand_step(T, J, x, &s->root, 1, t);
    }
}

/* Measure pred [n][T][D] (and attn [n][T][T] when not NULL) against the
 * test windows into a row. */
static void score(ev_row *row, const rg_windows *test, const rg_skeleton *s, const rg_real *pred,
                  const rg_real *attn, int causal, const rg_real *ref, int n_classes)
{
    const size_t per = (size_t)test->T * test->D, T = (size_t)test->T;
    for (int i = 0; i < test->n; i++) {
        rg_metrics m = {0};
        rg_motion mo = {0};
        const rg_real *p = pred + i * per;
        rg_metrics_add(&m, test->T, s->n_joints, p, test->b + i * per);
        rg_motion_add(&mo, s, test->T, p, test->b + i * per, attn ? attn + i * T * T : NULL,
                      causal);
        ev_placed placed = {rg_afd_placed(test->T, s->n_joints, s->root, p, test->b + i * per),
                            rg_afd_start_placed(test->T, s->n_joints, s->root, p,
                                                test->b + i * per)};
        double bone = 1000 * rg_bone_error(s, test->T, p, ref);
        double jit = 1000 * rg_jitter(test->T, s->n_joints, p);
        acc_add(&row->acc[n_classes], &m, placed, bone, jit, &mo);
        if (test->label[i] >= 0 && test->label[i] < n_classes)
            acc_add(&row->acc[test->label[i]], &m, placed, bone, jit, &mo);
        if (row->prof)
            profile_add(row->prof, s, test->T, p, test->b + i * per);
    }
}

/* Noise models: EV_SAMPLES reactions per window (seeds 1..EV_SAMPLES), how
 * far apart they are (mean AFD over pairs) and how they move. */
static int score_samples(ev_row *row, const rg_model *m, const rg_windows *w,
                         const rg_windows *test, const rg_skeleton *s, int causal, int n_classes,
                         char *err, size_t errlen)
{
    const size_t per = (size_t)test->T * test->D;
    rg_real *p = malloc(EV_SAMPLES * test->n * per * sizeof *p);
    if (!p)
        return rg_fail(err, errlen, "out of memory for %d samples", EV_SAMPLES);
    for (int k = 0; k < EV_SAMPLES; k++)
        if (rg_generate_windows_sampled(m, w, causal, (unsigned long long)k + 1,
                                        p + (size_t)k * test->n * per, NULL, err, errlen) < 0) {
            free(p);
            return -1;
        }
    for (int i = 0; i < test->n; i++) {
        double div = 0;
        int pairs = 0;
        rg_motion mo = {0};
        for (int a = 0; a < EV_SAMPLES; a++) {
            const rg_real *pa = p + ((size_t)a * test->n + i) * per;
            rg_motion_add(&mo, s, test->T, pa, test->b + i * per, NULL, causal);
            for (int b = a + 1; b < EV_SAMPLES; b++, pairs++) {
                rg_metrics d = {0};
                rg_metrics_add(&d, test->T, s->n_joints, pa, p + ((size_t)b * test->n + i) * per);
                div += d.afd;
            }
        }
        int lab = test->label[i];
        for (int k = 0; k < 2; k++) {
            ev_acc *a = k ? (lab >= 0 && lab < n_classes ? &row->acc[lab] : NULL) : &row->acc[n_classes];
            if (!a)
                continue;
            a->diversity += div / pairs;
            a->n_div++;
            rg_motion_merge(&a->samples, &mo);
        }
    }
    free(p);
    return 0;
}

/* Whether a model's train.subjects (a JSON list of numbers) holds k. */
static int trained_on(const rg_model *m, int k)
{
    const char *s = rg_model_info(m, "train.subjects");
    while (s && *s) {
        if (*s >= '0' && *s <= '9') {
            char *end;
            long v = strtol(s, &end, 10);
            if (v == k)
                return 1;
            s = end;
        } else {
            s++;
        }
    }
    return 0;
}

static int eval_model(ev_row *row, int k, const rg_windows *test, const rg_skeleton *s,
                      const rg_real *ref, int causal_flag, rg_precision prec, int preroll,
                      rg_real *pred, rg_real *attn, int n_classes, char *err, size_t errlen)
{
    char path[600];
    fold_path(row->pattern, k, path, sizeof path);
    rg_model *m = rg_model_load(path, err, errlen);
    if (!m)
        return -1;
    if (rg_model_set_precision(m, prec, err, errlen) < 0 ||
        (preroll >= 0 && rg_model_config(m)->start == RG_START_ZERO &&
         rg_model_set_preroll(m, preroll, err, errlen) < 0)) {
        rg_model_free(m);
        return -1;
    }
    if (trained_on(m, k)) {
        fprintf(stderr, "eval: warning: %s (%s) was trained on subject %d, the fold it is tested "
                        "on: its numbers are not held-out results\n",
                row->name, path, k);
        row->trained_on_test = 1;
    }
    rg_windows w = *test;
    size_t bytes = (size_t)test->n * test->T * test->D * sizeof(rg_real);
    w.a = malloc(bytes);
    w.b = malloc(bytes);
    int rc = -1;
    if (!w.a || !w.b) {
        rg_fail(err, errlen, "out of memory");
        goto done;
    }
    memcpy(w.a, test->a, bytes);
    memcpy(w.b, test->b, bytes);
    rg_windows_standardize(&w, m);
    int causal = causal_flag || rg_model_config(m)->attention == RG_ATT_CAUSAL;
    if (rg_generate_windows_ex(m, &w, causal, pred, attn, err, errlen) < 0)
        goto done;
    score(row, test, s, pred, attn, causal, ref, n_classes);
    if (rg_model_config(m)->noise &&
        score_samples(row, m, &w, test, s, causal, n_classes, err, errlen) < 0)
        goto done;
    rc = 0;
done:
    free(w.a);
    free(w.b);
    rg_model_free(m);
    return rc;
}

static int eval_fold(ev_run *r, int k, char *err, size_t errlen)
{
    const rg_skeleton *s = rg_skeleton_builtin(r->ds.skeleton);
    rg_windows train, dense, test;
    rg_real ref[RG_MAX_BONES], *pred = NULL, *attn = NULL;
    int rc = -1, N = r->ds.n_classes;
    /* the sequence searches look among windows every few frames, not only
     * at the test stride */
    int dense_stride = r->stride < 5 ? r->stride : 5;
    memset(&train, 0, sizeof train);
    memset(&dense, 0, sizeof dense);
    memset(&test, 0, sizeof test);
    if (rg_windows_make(&r->ds, r->window, r->stride, keep_not, &k, &train, err, errlen) < 0 ||
        rg_windows_make(&r->ds, r->window, dense_stride, keep_not, &k, &dense, err, errlen) < 0 ||
        rg_windows_make(&r->ds, r->window, r->stride, keep_is, &k, &test, err, errlen) < 0)
        goto done;
    if (!(pred = malloc((size_t)test.n * test.T * test.D * sizeof *pred)) ||
        !(attn = malloc((size_t)test.n * test.T * test.T * sizeof *attn))) {
        rg_fail(err, errlen, "out of memory");
        goto done;
    }
    bone_ref(&train, s, ref);
    if (r->classifier) {
        char path[600];
        fold_path(r->classifier, k, path, sizeof path);
        if (!(r->cls = rg_cls_load(path, err, errlen)))
            goto done;
    }
#define RECOGNIZE(row, p)                                                                 \
    if (r->cls && recognize(row, r->cls, &test, p, N, err, errlen) < 0)                   \
        goto done;
#define BASELINE(row, call)                                                               \
    if ((call) < 0)                                                                       \
        goto done;                                                                        \
    score(&r->rows[row], &test, s, pred, NULL, 0, ref, N);                                \
    RECOGNIZE(&r->rows[row], pred);
    BASELINE(ROW_MEAN, rg_baseline_mean(&train, &test, pred, err, errlen));
    BASELINE(ROW_NN, rg_baseline_nn(&train, &test, pred, err, errlen));
    BASELINE(ROW_NN_SEQ, rg_baseline_nn_seq(&dense, &test, 0, pred, err, errlen));
    BASELINE(ROW_STILL, (rg_baseline_still(&test, pred), 0));
    BASELINE(ROW_NN_SEEDED, rg_baseline_nn_seeded(&train, &test, pred, err, errlen));
    BASELINE(ROW_NN_SEQ_SEEDED, rg_baseline_nn_seq(&dense, &test, 1, pred, err, errlen));
    BASELINE(ROW_LINEAR_SEEDED,
             rg_baseline_linear_seeded(&dense, &test, EV_LINEAR_LAMBDA, pred, err, errlen));
    BASELINE(ROW_REAL_SMOOTH, (rg_baseline_smoothed(&test, EV_SMOOTH_SIGMA, pred), 0));
    BASELINE(ROW_REAL_DESPIKED, (rg_baseline_despiked(&test, pred), 0));
#undef BASELINE
    score(&r->rows[ROW_REAL], &test, s, test.b, NULL, 0, ref, N);
    RECOGNIZE(&r->rows[ROW_REAL], test.b);
    for (int i = N_BASE; i < r->n_rows; i++) {
        fprintf(stderr, "eval: fold %d: %s\n", k, r->rows[i].name);
        if (eval_model(&r->rows[i], k, &test, s, ref, r->causal, r->precision, r->preroll, pred, attn,
                       N, err, errlen) < 0)
            goto done;
        RECOGNIZE(&r->rows[i], pred);
    }
#undef RECOGNIZE
    fprintf(stderr, "eval: fold %d: %d test windows, %d training windows\n", k, test.n, train.n);
    rc = 0;
done:
    rg_cls_free(r->cls);
    r->cls = NULL;
    free(pred);
    free(attn);
    rg_windows_free(&dense);
    rg_windows_free(&train);
    rg_windows_free(&test);
    return rc;
}

typedef double (*ev_get)(const ev_acc *);
static double get_afd(const ev_acc *a) { return a->n ? a->afd / a->n : NAN; }
static double get_afd_placed(const ev_acc *a) { return a->n ? a->afd_placed / a->n : NAN; }
static double get_afd_start_placed(const ev_acc *a)
{
    return a->n ? a->afd_start_placed / a->n : NAN;
}
static double get_mpjpe(const ev_acc *a) { return a->n ? a->mpjpe / a->n : NAN; }
static double get_bone(const ev_acc *a) { return a->n ? a->bone / a->n : NAN; }
static double get_jitter(const ev_acc *a) { return a->n ? a->jitter / a->n : NAN; }
static double get_accuracy(const ev_acc *a)
{
    return a->scored ? (double)a->correct / a->scored : NAN;
}
static double get_speed(const ev_acc *a) { return 1000 * rg_motion_mean(a->motion.speed_gen, a->motion.n); }
static double get_hand(const ev_acc *a) { return 1000 * rg_motion_mean(a->motion.hand_gen, a->motion.n); }
static double get_speed_ratio(const ev_acc *a) { return rg_motion_speed_ratio(&a->motion); }
static double get_hand_ratio(const ev_acc *a) { return rg_motion_hand_ratio(&a->motion); }
static double get_jitter_ratio(const ev_acc *a) { return rg_motion_jitter_ratio(&a->motion); }
static double get_slow_ratio(const ev_acc *a) { return rg_motion_slow_ratio(&a->motion); }
static double get_start_step(const ev_acc *a)
{
    return 1000 * rg_motion_mean(a->motion.start_gen, a->motion.n_start);
}
static double get_start_step_real(const ev_acc *a)
{
    return 1000 * rg_motion_mean(a->motion.start_real, a->motion.n_start);
}
static double get_start_ratio(const ev_acc *a) { return rg_motion_start_ratio(&a->motion); }
static double get_start_vs_later(const ev_acc *a) { return rg_motion_start_vs_later(&a->motion); }
static double get_att_entropy(const ev_acc *a)
{
    return rg_motion_mean(a->motion.att_entropy, a->motion.n_att);
}
static double get_att_variation(const ev_acc *a)
{
    return rg_motion_mean(a->motion.att_variation, a->motion.n_att);
}
static double get_diversity(const ev_acc *a) { return rg_motion_mean(a->diversity, a->n_div); }
static double get_sample_hand_ratio(const ev_acc *a)
{
    return a->n_div ? rg_motion_hand_ratio(&a->samples) : NAN;
}
static double get_sample_jitter_ratio(const ev_acc *a)
{
    return a->n_div ? rg_motion_jitter_ratio(&a->samples) : NAN;
}

/* Whether any row measured this (a table of only "nan" is left out). */
static int any_row(const ev_run *r, ev_get get)
{
    for (int i = 0; i < r->n_rows; i++)
        if (isfinite(get(&r->rows[i].acc[r->ds.n_classes])))
            return 1;
    return 0;
}

/* skip: 1 leaves out the real-B row (a measure against it is 0 by
 * definition), 2 every baseline (attention: only models have it). */
static void print_table(const ev_run *r, const char *title, ev_get get, int skip)
{
    int N = r->ds.n_classes;
    printf("\n%s\n%-22s", title, "method");
    for (int k = 0; k < N; k++)
        printf(" %10.10s", r->ds.classes[k]);
    printf(" %10s\n", "overall");
    for (int i = 0; i < r->n_rows; i++) {
        if ((skip == 1 && i == ROW_REAL) || (skip == 2 && i < N_BASE))
            continue;
        printf("%-22.22s", r->rows[i].name);
        for (int k = 0; k <= N; k++)
            printf(" %10.4f", get(&r->rows[i].acc[k]));
        printf("\n");
    }
}

static void json_num(FILE *f, double v)
{
    if (isfinite(v))
        fprintf(f, "%.6g", v);
    else
        fprintf(f, "null");
}

static void json_acc(FILE *f, const ev_acc *a)
{
    fprintf(f, "{\"windows\": %ld, \"afd_m\": ", a->n);
    json_num(f, get_afd(a));
    fprintf(f, ", \"afd_placed_m\": ");
    json_num(f, get_afd_placed(a));
    fprintf(f, ", \"afd_start_placed_m\": ");
    json_num(f, get_afd_start_placed(a));
    fprintf(f, ", \"mpjpe_mm\": ");
    json_num(f, get_mpjpe(a));
    fprintf(f, ", \"bone_error_mm\": ");
    json_num(f, get_bone(a));
    fprintf(f, ", \"jitter_mm\": ");
    json_num(f, get_jitter(a));
    fprintf(f, ", \"accuracy\": ");
    json_num(f, get_accuracy(a));
    static const struct {
        const char *key;
        ev_get get;
    } motion[] = {{"speed_mm", get_speed},           {"hand_speed_mm", get_hand},
                  {"speed_ratio", get_speed_ratio},  {"hand_ratio", get_hand_ratio},
                  {"jitter_ratio", get_jitter_ratio}, {"slow_hand_ratio", get_slow_ratio},
                  {"start_step_mm", get_start_step}, {"start_step_real_mm", get_start_step_real},
                  {"start_step_ratio", get_start_ratio},
                  {"start_step_vs_later", get_start_vs_later},
                  {"att_entropy", get_att_entropy},
                  {"att_variation", get_att_variation}, {"diversity_m", get_diversity},
                  {"sample_hand_ratio", get_sample_hand_ratio},
                  {"sample_jitter_ratio", get_sample_jitter_ratio}};
    for (size_t i = 0; i < sizeof motion / sizeof motion[0]; i++) {
        fprintf(f, ", \"%s\": ", motion[i].key);
        json_num(f, motion[i].get(a));
    }
    fprintf(f, "}");
}

static void emit_json(const ev_run *r, FILE *f)
{
    int N = r->ds.n_classes;
    fprintf(f, "{\"skeleton\": \"%s\", \"window\": %d, \"stride\": %d, \"folds\": [", r->ds.skeleton,
            r->window, r->stride);
    for (int i = 0; i < r->n_folds; i++)
        fprintf(f, "%s%d", i ? ", " : "", r->folds[i]);
    fprintf(f, "],\n \"rows\": [");
    for (int i = 0; i < r->n_rows; i++) {
        fprintf(f, "%s\n  {\"name\": \"%s\", \"model\": \"%s\", \"trained_on_test\": %s, "
                   "\"overall\": ",
                i ? "," : "", r->rows[i].name, r->rows[i].pattern,
                r->rows[i].trained_on_test ? "true" : "false");
        json_acc(f, &r->rows[i].acc[N]);
        fprintf(f, ", \"classes\": {");
        for (int k = 0; k < N; k++) {
            fprintf(f, "%s\"%s\": ", k ? ", " : "", r->ds.classes[k]);
            json_acc(f, &r->rows[i].acc[k]);
        }
        fprintf(f, "}}");
    }
    fprintf(f, "\n]}\n");
}

/* The per-frame profile as JSON: per row, each quantity's mean over the
 * windows at frames 0..T-1 (a step into frame 0 is null). */
static void emit_profile(const ev_run *r, FILE *f)
{
    static const char *keys[EV_PROF] = {"afd_m",        "afd_root_placed_m",
                                        "hand_step_mm", "hand_step_real_mm",
                                        "root_step_mm", "root_step_real_mm"};
    static const double scale[EV_PROF] = {1, 1, 1000, 1000, 1000, 1000};
    const int T = r->window;
    fprintf(f, "{\"window\": %d, \"stride\": %d, \"rows\": [", T, r->stride);
    for (int i = 0; i < r->n_rows; i++) {
        const ev_row *row = &r->rows[i];
        long n = row->acc[r->ds.n_classes].n;
        fprintf(f, "%s\n  {\"name\": \"%s\", \"windows\": %ld", i ? "," : "", row->name, n);
        for (int q = 0; q < EV_PROF; q++) {
            fprintf(f, ", \"%s\": [", keys[q]);
            for (int t = 0; t < T; t++) {
                int step = q >= PROF_STEP; /* a step into frame t >= 1 */
                fprintf(f, "%s", t ? ", " : "");
                json_num(f, n && !(step && t == 0) ? scale[q] * row->prof[q * T + t] / n : NAN);
            }
            fprintf(f, "]");
        }
        fprintf(f, "}");
    }
    fprintf(f, "\n]}\n");
}

/* emit's JSON into path by tool_write_file (its statuses: RG_ENOTFOUND,
 * RG_EIO; "-" is stdout), made in memory first. */
static int write_json_file(const ev_run *r, void (*emit)(const ev_run *, FILE *),
                           const char *path, char *err, size_t errlen)
{
    char *buf = NULL;
    size_t len = 0;
    FILE *f = open_memstream(&buf, &len);
    if (!f)
        return rg_errorf(err, errlen, RG_ENOMEM, "%s: out of memory", path);
    emit(r, f);
    if (fclose(f) != 0) {
        free(buf);
        return rg_errorf(err, errlen, RG_ENOMEM, "%s: out of memory", path);
    }
    int st = tool_write_file(path, buf, len, err, errlen);
    free(buf);
    return st;
}

/* Give every row its share of one profile allocation (--profile). */
static int profile_alloc(ev_run *r, char *err, size_t errlen)
{
    size_t per = (size_t)EV_PROF * r->window;
    r->profile = calloc((size_t)r->n_rows * per, sizeof *r->profile);
    if (!r->profile)
        return rg_fail(err, errlen, "out of memory for the per-frame profile");
    for (int i = 0; i < r->n_rows; i++)
        r->rows[i].prof = r->profile + i * per;
    return 0;
}

/* "gen=runs/gen/fold{k}.safetensors,l1=..." into rows after the baselines. */
static int parse_models(ev_run *r, const char *list, char *err, size_t errlen)
{
    char buf[4096];
    snprintf(buf, sizeof buf, "%s", list);
    for (char *save = NULL, *tok = strtok_r(buf, ",", &save); tok;
         tok = strtok_r(NULL, ",", &save)) {
        char *eq = strchr(tok, '=');
        if (!eq || eq == tok || !eq[1])
            return rg_fail(err, errlen, "--models: %s: expected NAME=PATH with {k} for the fold",
                           tok);
        if (r->n_rows == EV_MAX_ROWS)
            return rg_fail(err, errlen, "--models: at most %d model sets", EV_MAX_ROWS - N_BASE);
        ev_row *row = &r->rows[r->n_rows++];
        snprintf(row->name, sizeof row->name, "%.*s", (int)(eq - tok), tok);
        snprintf(row->pattern, sizeof row->pattern, "%s", eq + 1);
    }
    return 0;
}

static int parse_folds(ev_run *r, const char *list, char *err, size_t errlen)
{
    if (!list) { /* every subject present */
        for (int i = 0; i < r->ds.n; i++) {
            int s = r->ds.seq[i].subject, seen = 0;
            for (int j = 0; j < r->n_folds; j++)
                seen |= r->folds[j] == s;
            if (!seen && r->n_folds < 64)
                r->folds[r->n_folds++] = s;
        }
        for (int i = 1; i < r->n_folds; i++) /* insertion sort, few folds */
            for (int j = i; j > 0 && r->folds[j - 1] > r->folds[j]; j--) {
                int t = r->folds[j];
                r->folds[j] = r->folds[j - 1];
                r->folds[j - 1] = t;
            }
        return 0;
    }
    char buf[256];
    snprintf(buf, sizeof buf, "%s", list);
    for (char *save = NULL, *tok = strtok_r(buf, ",", &save); tok;
         tok = strtok_r(NULL, ",", &save)) {
        char *end;
        long k = strtol(tok, &end, 10);
        if (*end || k < 1 || k > 1000 || r->n_folds == 64)
            return rg_fail(err, errlen, "--folds: %s is not a subject number", tok);
        r->folds[r->n_folds++] = (int)k;
    }
    return 0;
}

int cmd_eval(int argc, char **argv)
{
    tool_opt o[] = {
        {"--data", NULL, "DIR", NULL, "dataset directory", NULL},
        {"--format", NULL, "hh|sbu", "hh", "dataset layout", NULL},
        {"--models", NULL, "NAME=PATH,...", NULL,
         "model sets to evaluate; {k} in PATH is the held-out subject", NULL},
        {"--folds", NULL, "K,...", NULL, "held-out subjects (default: every subject)", NULL},
        {"--window", NULL, "T", "40", "frames per test window", NULL},
        {"--stride", NULL, "S", "20", "frames between test windows", NULL},
        {"--classifier", NULL, "PATH", NULL,
         "recognition classifier per fold ({k}), from reactgan classifier train", NULL},
        {"--causal", NULL, NULL, NULL, "run every model with causal attention", NULL},
        {"--precision", NULL, "f32|bf16|int8", "f32", "the generators' step products from bf16 "
         "or int8 weights (as reactgan infer --precision)", NULL},
        {"--preroll", NULL, "K", NULL,
         "run every zero-start model with this pre-roll (0..32 frames of the first actor pose, "
         "unshown; docs/model.md §3.6) instead of its file's",
         NULL},
        {"--json", NULL, "FILE", NULL, "also write the results as JSON", NULL},
        {"--profile", NULL, "FILE", NULL, "also write each row's per-frame error and hand step "
         "(frames 0..T-1, over every window) as JSON", NULL},
        {0},
    };
    int rc = opts_parse("usage: reactgan eval --data DIR --format hh|sbu --models "
                        "gen='fold{k}.safetensors' [options]",
                        o, argc, argv);
    if (rc)
        return rc > 0 ? 0 : 2;
    if (!opts_get(o, "--data")) {
        fprintf(stderr, "reactgan: --data DIR is required\n");
        return 2;
    }
    ev_run *r = calloc(1, sizeof *r);
    char err[512];
    int status = 1;
    if (!r) {
        fprintf(stderr, "reactgan: out of memory\n");
        return 1;
    }
    r->n_rows = N_BASE;
    for (int i = 0; i < N_BASE; i++)
        snprintf(r->rows[i].name, sizeof r->rows[i].name, "%s", base_names[i]);
    r->causal = opts_get(o, "--causal") != NULL;
    if (rg_precision_parse(opts_get(o, "--precision"), &r->precision, err, sizeof err) < 0) {
        fprintf(stderr, "reactgan: --precision: %s\n", err);
        free(r);
        return 2;
    }
    r->classifier = opts_get(o, "--classifier");
    r->preroll = -1;
    if (opts_int(o, "--window", 2, 4096, &r->window) || opts_int(o, "--stride", 1, 4096, &r->stride) ||
        (opts_get(o, "--preroll") && opts_int(o, "--preroll", 0, RG_MAX_PREROLL, &r->preroll)))
        goto done_quiet;
    if (rg_data_load(opts_get(o, "--data"), opts_get(o, "--format"), NULL, &r->ds, err, sizeof err) <
            0 ||
        (opts_get(o, "--models") && parse_models(r, opts_get(o, "--models"), err, sizeof err) < 0) ||
        parse_folds(r, opts_get(o, "--folds"), err, sizeof err) < 0 ||
        (opts_get(o, "--profile") && profile_alloc(r, err, sizeof err) < 0))
        goto done;
    for (int i = 0; i < r->n_folds; i++)
        if (eval_fold(r, r->folds[i], err, sizeof err) < 0)
            goto done;
    print_table(r, "AFD (m, lower is better)", get_afd, 1);
    print_table(r, "AFD with B's placement given (m; the window-mean root moved onto the truth's)",
                get_afd_placed, 1);
    print_table(r, "AFD with B's place at the first frame given (m; the first frame's root moved onto "
                   "the truth's)",
                get_afd_start_placed, 1);
    print_table(r, "MPJPE (mm)", get_mpjpe, 1);
    print_table(r, "bone-length error (mm, vs the training mean bone lengths)", get_bone, 0);
    print_table(r, "jitter (mm/frame^2, mean acceleration)", get_jitter, 0);
    print_table(r, "mean joint speed (mm/frame)", get_speed, 0);
    print_table(r, "hand speed (mm/frame)", get_hand, 0);
    print_table(r, "hand-speed ratio (this B / real B; 1 = moves like the real reactor)",
                get_hand_ratio, 1);
    print_table(r, "hand-speed ratio over 5 frames (1/6 s: the motion without the sensor's tremble)",
                get_slow_ratio, 1);
    print_table(r, "joint-speed ratio (this B / real B)", get_speed_ratio, 1);
    print_table(r, "start step (mm: the faster hand's move from frame 0 to frame 1)",
                get_start_step, 0);
    print_table(r, "start-step ratio (this B / real B)", get_start_ratio, 1);
    print_table(r, "start step / mean later step (frames 2..T-1; 1 = the first step is a typical one)",
                get_start_vs_later, 0);
    print_table(r, "jitter ratio (this B / real B)", get_jitter_ratio, 1);
    print_table(r, "attention row entropy (1 = uniform rows)", get_att_entropy, 2);
    print_table(r, "attention row-to-mean variation (0 = every row the same)", get_att_variation, 2);
    if (any_row(r, get_diversity)) {
        print_table(r, "diversity (m): mean AFD between 8 samples of one window (noise models)",
                    get_diversity, 2);
        print_table(r, "hand-speed ratio of those samples", get_sample_hand_ratio, 2);
        print_table(r, "jitter ratio of those samples", get_sample_jitter_ratio, 2);
    }
    if (r->classifier)
        print_table(r, "recognition accuracy (real A + this B; real B = prototype)", get_accuracy,
                    0);
    /* a file that cannot be written exits with its kind (reactgan --help) */
    int st = 0;
    if ((opts_get(o, "--json") &&
         (st = write_json_file(r, emit_json, opts_get(o, "--json"), err, sizeof err)) < 0) ||
        (opts_get(o, "--profile") &&
         (st = write_json_file(r, emit_profile, opts_get(o, "--profile"), err, sizeof err)) < 0)) {
        status = tool_exit(st);
        goto done;
    }
    status = 0;
done:
    if (status)
        fprintf(stderr, "reactgan: %s\n", err);
done_quiet:
    rg_dataset_free(&r->ds);
    free(r->profile);
    free(r);
    return status;
}
