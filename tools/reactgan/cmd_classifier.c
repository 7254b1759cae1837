/* cmd_classifier.c -- reactgan classifier train | eval: the recognition
 * classifier of docs/model.md §6 (paper Tables 3-4), trained on real (A, B)
 * windows of the training folds and scored on the held-out fold. */
#include "augment.h"
#include "classifier.h"
#include "data_opts.h"
#include "rng.h"
#include "tool.h"
#include "windows.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static int keep_train(int subject, void *ctx) { return subject != *(int *)ctx; }
static int keep_test(int subject, void *ctx) { return subject == *(int *)ctx; }

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

/* Accuracy overall, per class and the confusion matrix of pred against the
 * windows' labels, on stdout. */
static void report(const rg_classifier *c, const rg_windows *w, const int *pred,
                   const char *what)
{
    int N = c->N, ok = 0;
    int *conf = calloc((size_t)N * N, sizeof *conf);
    if (!conf)
        return;
    for (int i = 0; i < w->n; i++) {
        ok += pred[i] == w->label[i];
        if (w->label[i] >= 0 && w->label[i] < N)
            conf[w->label[i] * N + pred[i]]++;
    }
    int cw = 12; /* width of the class column */
    for (int k = 0; k < N; k++)
        if ((int)strlen(c->classes[k]) > cw)
            cw = (int)strlen(c->classes[k]);
    printf("%s: accuracy %.1f%% (%d of %d windows)\n", what, 100.0 * ok / w->n, ok, w->n);
    printf("  %-*s %8s %8s\n", cw, "class", "accuracy", "windows");
    for (int k = 0; k < N; k++) {
        int row = 0;
        for (int j = 0; j < N; j++)
            row += conf[k * N + j];
        if (row)
            printf("  %-*s %7.1f%% %8d\n", cw, c->classes[k], 100.0 * conf[k * N + k] / row, row);
        else
            printf("  %-*s %8s %8d\n", cw, c->classes[k], "-", 0);
    }
    printf("  confusion (rows: true class, columns: predicted)\n  %-*s", cw, "");
    for (int j = 0; j < N; j++)
        printf(" %9.9s", c->classes[j]);
    printf("\n");
    for (int k = 0; k < N; k++) {
        printf("  %-*s", cw, c->classes[k]);
        for (int j = 0; j < N; j++)
            printf(" %9d", conf[k * N + j]);
        printf("\n");
    }
    fflush(stdout);
    free(conf);
}

static double accuracy(const rg_windows *w, const int *pred)
{
    int ok = 0;
    for (int i = 0; i < w->n; i++)
        ok += pred[i] == w->label[i];
    return w->n ? (double)ok / w->n : 0;
}

/* ---- train ------------------------------------------------------------- */

typedef struct cls_run {
    rg_dataset ds;
    rg_windows base;  /* training windows as made: what augmentation re-draws */
    rg_windows train, test;
    rg_augment aug;
    rg_rng aug_rng;
    rg_classifier *c;
    rg_cls_trainer *tr;
    rg_cls_train_opts to;
    int hidden, epochs, batch, window, stride, holdout;
    unsigned long long seed;
    int *order, *pred;
} cls_run;

static void run_free(cls_run *r)
{
    rg_cls_trainer_free(r->tr);
    rg_cls_free(r->c);
    rg_windows_free(&r->base);
    rg_windows_free(&r->train);
    rg_windows_free(&r->test);
    rg_dataset_free(&r->ds);
    free(r->order);
    free(r->pred);
}

static int setup(const tool_opt *o, cls_run *r, char *err, size_t errlen)
{
    rg_cls_train_opts_default(&r->to);
    if (opts_int(o, "--hidden", 1, 4096, &r->hidden) || opts_int(o, "--epochs", 0, 1000000, &r->epochs) ||
        opts_int(o, "--batch", 1, 4096, &r->batch) || opts_int(o, "--window", 2, 4096, &r->window) ||
        opts_int(o, "--stride", 1, 4096, &r->stride) ||
        opts_int(o, "--holdout", 0, 1000, &r->holdout) ||
        opts_int(o, "--threads", 1, RG_CLS_MAX_THREADS, &r->to.threads) ||
        opts_u64(o, "--seed", &r->seed) || opts_double(o, "--lr", 0, 10, &r->to.lr) ||
        opts_double(o, "--clip", 0, 1e9, &r->to.clip)) {
        snprintf(err, errlen, "bad option");
        return -1;
    }
    if (rg_augment_parse(opts_get(o, "--augment"), &r->aug, err, errlen) < 0 ||
        tool_data_load(o, &r->ds, err, errlen) < 0)
        return -1;
    if (rg_windows_make(&r->ds, r->window, r->stride, r->holdout ? keep_train : NULL, &r->holdout,
                        &r->train, err, errlen) < 0)
        return -1;
    if (r->holdout && rg_windows_make(&r->ds, r->window, r->stride, keep_test, &r->holdout,
                                      &r->test, err, errlen) < 0)
        return -1;
    const char *names[RG_MAX_CLASSES];
    for (int k = 0; k < r->ds.n_classes; k++)
        names[k] = r->ds.classes[k];
    r->c = rg_cls_new(rg_skeleton_builtin(r->ds.skeleton), names, r->ds.n_classes, r->hidden,
                      r->seed, err, errlen);
    if (!r->c)
        return -1;
    r->c->window = r->window;
    r->aug_rng.s = r->seed ^ 0xa0905eedULL;
    if (rg_augment_active(&r->aug)) {
        /* statistics over every role and side augmentation will draw */
        rg_windows all;
        r->base = r->train;
        memset(&r->train, 0, sizeof r->train);
        if (rg_windows_variants(&r->base, &r->ds, &r->aug, &all, err, errlen) < 0)
            return -1;
        rg_cls_set_norm(r->c, all.n, r->window, all.a, all.b);
        rg_windows_free(&all);
        if (rg_windows_alloc_like(&r->base, 1, &r->train, err, errlen) < 0)
            return -1;
    } else {
        rg_cls_set_norm(r->c, r->train.n, r->window, r->train.a, r->train.b);
    }
    if (!(r->tr = rg_cls_trainer_new(r->c, r->batch, r->window, &r->to, err, errlen)))
        return -1;
    r->order = malloc((size_t)r->train.n * sizeof *r->order);
    r->pred = malloc((size_t)(r->test.n > 0 ? r->test.n : 1) * sizeof *r->pred);
    if (!r->order || !r->pred) {
        snprintf(err, errlen, "out of memory");
        return -1;
    }
    return 0;
}

/* One epoch in a shuffled order; mean loss and training accuracy (of the
 * weights before each step, as they went). */
static int train_epoch(cls_run *r, rg_rng *shuffle, double *loss, double *acc, char *err,
                       size_t errlen)
{
    int n = r->train.n;
    if (rg_augment_active(&r->aug) &&
        rg_windows_augment(&r->base, &r->ds, &r->aug, &r->aug_rng, &r->train, err, errlen) < 0)
        return -1;
    for (int i = 0; i < n; i++)
        r->order[i] = i;
    for (int i = n - 1; i > 0; i--) { /* Fisher-Yates */
        int j = (int)(rg_rng_uniform(shuffle) * (i + 1));
        int t = r->order[i];
        r->order[i] = r->order[j];
        r->order[j] = t;
    }
    double sum = 0;
    long ok = 0;
    for (int first = 0; first < n; first += r->batch) {
        int B = n - first < r->batch ? n - first : r->batch, correct = 0;
        rg_cls_batch bt = {B, r->window, r->train.a, r->train.b, r->order + first, r->train.label};
        double l = rg_cls_step(r->tr, &bt, &correct);
        if (!(l == l)) {
            snprintf(err, errlen, "the loss is not a number at step %ld (lower --lr or set --clip)",
                     rg_cls_steps(r->tr));
            return -1;
        }
        sum += l * B;
        ok += correct;
    }
    *loss = sum / n;
    *acc = (double)ok / n;
    return 0;
}

static int cls_train(int argc, char **argv)
{
    tool_opt o[] = {
        TOOL_DATA_OPTS,
        {"--holdout", NULL, "K", "0", "subject (hh pair, SBU fold) left out and scored; 0 none", NULL},
        {"--out", "-o", "FILE", NULL, "the trained classifier (written after every epoch)", NULL},
        {"--hidden", NULL, "H", "512", "units of each LSTM layer (the paper's 512)", NULL},
        {"--epochs", NULL, "N", "30", "epochs", NULL},
        {"--batch", NULL, "B", "32", "windows per batch", NULL},
        {"--lr", NULL, "LR", "1e-3", "Adam learning rate", NULL},
        {"--clip", NULL, "NORM", "5", "clip each step's gradient norm (0: off)", NULL},
        {"--window", NULL, "T", "40", "frames per window", NULL},
        {"--stride", NULL, "S", "5", "frames between window starts", NULL},
        TOOL_AUGMENT_OPT,
        {"--seed", NULL, "S", "1", "seed of the weights, the shuffling and the augmentation", NULL},
        {"--threads", NULL, "N", "2", "threads (the batch is split between them)", NULL},
        {0},
    };
    int rc = opts_parse("usage: reactgan classifier train --data DIR --format hh|sbu --out FILE "
                        "[--holdout K] [options]",
                        o, argc, argv);
    if (rc)
        return rc > 0 ? 0 : 2;
    if (!opts_get(o, "--data") || !opts_get(o, "--out")) {
        fprintf(stderr, "reactgan: --data DIR and --out FILE are required\n");
        return 2;
    }
    char err[512];
    const char *out = opts_get(o, "--out");
    cls_run r;
    memset(&r, 0, sizeof r);
    int status = 1;
    if (setup(o, &r, err, sizeof err) < 0)
        goto done;
    fprintf(stderr, "classifier: %d training windows of %d frames (%d held out), hidden %d, "
                    "batch %d, %d threads, %zu parameters\n",
            r.train.n, r.window, r.test.n, r.hidden, r.batch, r.to.threads, r.c->n_params);
    rg_rng shuffle = {r.seed ^ 0x5eedULL};
    double t_start = now();
    for (int e = 0; e < r.epochs; e++) {
        double t0 = now(), loss, acc, test_acc = -1;
        if (train_epoch(&r, &shuffle, &loss, &acc, err, sizeof err) < 0)
            goto done;
        if (r.test.n) {
            if (rg_cls_logits(r.c, r.test.n, r.window, r.test.a, r.test.b, r.to.threads, NULL,
                              r.pred, err, sizeof err) < 0)
                goto done;
            test_acc = accuracy(&r.test, r.pred);
        }
        if (rg_cls_save(r.c, out, err, sizeof err) < 0)
            goto done;
        double secs = now() - t0, eta = (now() - t_start) / (e + 1) * (r.epochs - e - 1);
        fprintf(stderr, "epoch %d/%d  loss %.4f  train acc %.1f%%  ", e + 1, r.epochs, loss,
                100 * acc);
        if (test_acc >= 0)
            fprintf(stderr, "holdout acc %.1f%%  ", 100 * test_acc);
        fprintf(stderr, "%.2f s/epoch  ETA %dm%02ds\n", secs, (int)(eta / 60), (int)eta % 60);
    }
    if (r.epochs == 0 && rg_cls_save(r.c, out, err, sizeof err) < 0)
        goto done;
    if (r.test.n) {
        char what[64];
        snprintf(what, sizeof what, "prototype (real A + real B), subject %d", r.holdout);
        report(r.c, &r.test, r.pred, what);
    }
    status = 0;
done:
    if (status)
        fprintf(stderr, "reactgan: %s\n", err);
    run_free(&r);
    return status;
}

/* ---- eval -------------------------------------------------------------- */

static int cls_eval(int argc, char **argv)
{
    tool_opt o[] = {
        TOOL_DATA_OPTS,
        {"--holdout", NULL, "K", "0", "score the windows of this subject only; 0 all", NULL},
        {"--classifier", "-c", "FILE", NULL, "the classifier (reactgan classifier train)", NULL},
        {"--window", NULL, "T", NULL, "frames per window (default: the classifier's)", NULL},
        {"--stride", NULL, "S", "5", "frames between window starts", NULL},
        {"--threads", NULL, "N", "2", "threads", NULL},
        {0},
    };
    int rc = opts_parse("usage: reactgan classifier eval --data DIR --format hh|sbu -c FILE "
                        "[--holdout K] [options]",
                        o, argc, argv);
    if (rc)
        return rc > 0 ? 0 : 2;
    if (!opts_get(o, "--data") || !opts_get(o, "--classifier")) {
        fprintf(stderr, "reactgan: --data DIR and --classifier FILE are required\n");
        return 2;
    }
    int holdout, stride, threads, window = 40;
    if (opts_int(o, "--holdout", 0, 1000, &holdout) || opts_int(o, "--stride", 1, 4096, &stride) ||
        opts_int(o, "--threads", 1, RG_CLS_MAX_THREADS, &threads))
        return 2;
    char err[512];
    rg_dataset ds = {0};
    rg_windows w = {0};
    int *pred = NULL, status = 1;
    rg_classifier *c = rg_cls_load(opts_get(o, "--classifier"), err, sizeof err);
    if (!c)
        goto done;
    if (opts_get(o, "--window")) {
        if (opts_int(o, "--window", 2, 4096, &window))
            goto quiet;
    } else if (c->window > 0)
        window = c->window;
    if (tool_data_load(o, &ds, err, sizeof err) < 0)
        goto done;
    if (strcmp(ds.skeleton, c->skeleton) != 0) {
        snprintf(err, sizeof err, "the classifier is for skeleton %s, the data is %s", c->skeleton,
                 ds.skeleton);
        goto done;
    }
    if (ds.n_classes != c->N) {
        snprintf(err, sizeof err, "the classifier has %d classes, the data %d", c->N, ds.n_classes);
        goto done;
    }
    for (int k = 0; k < c->N; k++)
        if (strcmp(ds.classes[k], c->classes[k]) != 0) {
            snprintf(err, sizeof err, "class %d: \"%s\" in the classifier, \"%s\" in the data", k,
                     c->classes[k], ds.classes[k]);
            goto done;
        }
    if (rg_windows_make(&ds, window, stride, holdout ? keep_test : NULL, &holdout, &w, err,
                        sizeof err) < 0)
        goto done;
    if (!(pred = malloc((size_t)w.n * sizeof *pred))) {
        snprintf(err, sizeof err, "out of memory");
        goto done;
    }
    double t0 = now();
    if (rg_cls_logits(c, w.n, window, w.a, w.b, threads, NULL, pred, err, sizeof err) < 0)
        goto done;
    fprintf(stderr, "classifier: %d windows of %d frames scored in %.2f s\n", w.n, window,
            now() - t0);
    char what[64];
    if (holdout)
        snprintf(what, sizeof what, "prototype (real A + real B), subject %d", holdout);
    else
        snprintf(what, sizeof what, "prototype (real A + real B), all subjects");
    report(c, &w, pred, what);
    status = 0;
done:
    if (status)
        fprintf(stderr, "reactgan: %s\n", err);
quiet:
    free(pred);
    rg_windows_free(&w);
    rg_dataset_free(&ds);
    rg_cls_free(c);
    return status;
}

int cmd_classifier(int argc, char **argv)
{
    const char *usage = "usage: reactgan classifier train|eval [options]   (--help after the "
                        "subcommand for its options)\n"
                        "  train  train the recognition classifier on real (A, B) windows\n"
                        "  eval   score it on a dataset's windows (the prototype accuracy)";
    if (argc < 1) {
        fprintf(stderr, "%s\n", usage);
        return 2;
    }
    if (strcmp(argv[0], "--help") == 0 || strcmp(argv[0], "-h") == 0) {
        printf("%s\n", usage);
        return 0;
    }
    if (strcmp(argv[0], "train") == 0)
        return cls_train(argc - 1, argv + 1);
    if (strcmp(argv[0], "eval") == 0)
        return cls_eval(argc - 1, argv + 1);
    fprintf(stderr, "reactgan: classifier: unknown subcommand %s\n%s\n", argv[0], usage);
    return 2;
}
