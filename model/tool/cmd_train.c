/* cmd_train.c -- reactgan synth and reactgan train. */
#include "checkpoint.h"
#include "data.h"
#include "metrics.h"
#include "opts.h"
#include "rng.h"
#include "tool.h"
#include "train.h"
#include "windows.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

int cmd_synth(int argc, char **argv)
{
    tool_opt o[] = {
        {"--skeleton", NULL, "NAME", "hh8", "hh8 (hh layout) or sbu15 (SBU layout)", NULL},
        {"--out", "-o", "DIR", NULL, "the dataset directory to write", NULL},
        {"--per-class", NULL, "N", "10", "recordings per class", NULL},
        {"--seed", NULL, "S", "1", "random seed", NULL},
        {0},
    };
    int rc = opts_parse("usage: reactgan synth --skeleton hh8|sbu15 --out DIR [--per-class N] "
                        "[--seed S]",
                        o, argc, argv);
    if (rc)
        return rc > 0 ? 0 : 2;
    int per;
    unsigned long long seed;
    const char *dir = opts_get(o, "--out");
    if (!dir) {
        fprintf(stderr, "reactgan: --out DIR is required\n");
        return 2;
    }
    if (opts_int(o, "--per-class", 1, 10000, &per) || opts_u64(o, "--seed", &seed))
        return 2;
    char err[512];
    if (rg_synth_write(opts_get(o, "--skeleton"), dir, per, seed, err, sizeof err) < 0) {
        fprintf(stderr, "reactgan: %s\n", err);
        return 1;
    }
    fprintf(stderr, "reactgan: wrote %d recordings per class to %s\n", per, dir);
    return 0;
}

/* ---- train ------------------------------------------------------------- */

typedef struct train_run {
    rg_dataset ds;
    rg_model *m;
    rg_trainer *tr;
    rg_windows train, val;
    rg_train_opts to;
    int epochs, batch, window, stride, holdout, every, first_epoch;
    unsigned long long seed;
    rg_rng shuffle;
    const char *out;
    char ckpt_path[1024];
    int *order;
    rg_real *x0;
} train_run;

static int keep_train(int subject, void *ctx) { return subject != *(int *)ctx; }
static int keep_val(int subject, void *ctx) { return subject == *(int *)ctx; }

/* A new model for the dataset from the size options, or the given one. */
static rg_model *make_model(const tool_opt *o, const rg_dataset *ds, unsigned long long seed,
                            char *err, size_t errlen)
{
    const char *path = opts_get(o, "--model");
    if (path) {
        rg_model *m = rg_model_load(path, err, errlen);
        if (m && strcmp(rg_model_skeleton(m)->name, ds->skeleton) != 0) {
            snprintf(err, errlen, "%s: skeleton %s, but the data is %s", path,
                     rg_model_skeleton(m)->name, ds->skeleton);
            rg_model_free(m);
            return NULL;
        }
        if (m && rg_model_config(m)->n_classes != ds->n_classes) {
            snprintf(err, errlen, "%s: %d classes, but the data has %d", path,
                     rg_model_config(m)->n_classes, ds->n_classes);
            rg_model_free(m);
            return NULL;
        }
        return m;
    }
    rg_config c = {.n_classes = ds->n_classes, .fps = ds->fps};
    const char *start = opts_get(o, "--start");
    if (opts_int(o, "--he", 1, RG_MAX_HIDDEN, &c.he) || opts_int(o, "--ha", 1, RG_MAX_HIDDEN, &c.ha) ||
        opts_int(o, "--hd", 1, RG_MAX_HIDDEN, &c.hd) ||
        opts_int(o, "--hdisc", 1, RG_MAX_HIDDEN, &c.hdisc)) {
        snprintf(err, errlen, "bad model size");
        return NULL;
    }
    if (strcmp(start, "zero") && strcmp(start, "seeded")) {
        snprintf(err, errlen, "--start %s: expected zero or seeded", start);
        return NULL;
    }
    c.start = strcmp(start, "seeded") == 0 ? RG_START_SEEDED : RG_START_ZERO;
    c.attention = opts_get(o, "--causal") ? RG_ATT_CAUSAL : RG_ATT_OFFLINE;
    if (tool_parse_output(opts_get(o, "--output"), &c.output) < 0) {
        snprintf(err, errlen, "bad --output");
        return NULL;
    }
    const char *names[RG_MAX_CLASSES];
    for (int k = 0; k < ds->n_classes; k++)
        names[k] = ds->classes[k];
    return rg_model_init(rg_skeleton_builtin(ds->skeleton), names, &c, seed, err, errlen);
}

static int parse_terms(const char *s, int *terms, char *err, size_t errlen)
{
    static const struct {
        const char *name;
        int bit;
    } t[] = {{"adv", RG_TERM_ADV}, {"cls", RG_TERM_CLS}, {"bone", RG_TERM_SKL},
             {"con", RG_TERM_CON}, {"l1", RG_TERM_L1}};
    char buf[128];
    snprintf(buf, sizeof buf, "%s", s);
    *terms = 0;
    for (char *save = NULL, *tok = strtok_r(buf, ",", &save); tok;
         tok = strtok_r(NULL, ",", &save)) {
        size_t i = 0;
        for (; i < sizeof t / sizeof t[0]; i++)
            if (strcmp(tok, t[i].name) == 0)
                break;
        if (i == sizeof t / sizeof t[0])
            return rg_fail(err, errlen, "--terms: unknown term %s (adv, cls, bone, con, l1)", tok);
        *terms |= t[i].bit;
    }
    return *terms ? 0 : rg_fail(err, errlen, "--terms: no term given");
}

static int read_train_opts(const tool_opt *o, train_run *r, char *err, size_t errlen)
{
    rg_train_opts_default(&r->to);
    if (opts_int(o, "--epochs", 0, 1000000, &r->epochs) ||
        opts_int(o, "--batch", 1, 4096, &r->batch) || opts_int(o, "--window", 2, 4096, &r->window) ||
        opts_int(o, "--stride", 1, 4096, &r->stride) || opts_int(o, "--holdout", 0, 1000, &r->holdout) ||
        opts_int(o, "--checkpoint-every", 0, 1000000, &r->every) ||
        opts_int(o, "--threads", 1, 16, &r->to.threads) || opts_u64(o, "--seed", &r->seed) ||
        opts_double(o, "--lr", 0, 10, &r->to.lr) || opts_double(o, "--rho", 0, 1, &r->to.rho) ||
        opts_double(o, "--eps", 0, 1, &r->to.eps) || opts_double(o, "--clip", 0, 1e9, &r->to.clip) ||
        opts_double(o, "--alpha", 0, 1e6, &r->to.alpha) ||
        opts_double(o, "--beta", 0, 1e6, &r->to.beta) ||
        opts_double(o, "--gamma", 0, 1e6, &r->to.gamma))
        return rg_fail(err, errlen, "bad option");
    return parse_terms(opts_get(o, "--terms"), &r->to.terms, err, errlen);
}

/* One epoch over the training windows in a shuffled order. */
static void train_epoch(train_run *r, rg_losses *mean)
{
    const int n = r->train.n, T = r->window, D = r->train.D;
    const size_t per = (size_t)T * D;
    /* Each epoch's order depends on the rng state alone, so that a resumed
     * run shuffles exactly as the uninterrupted one. */
    for (int i = 0; i < n; i++)
        r->order[i] = i;
    for (int i = n - 1; i > 0; i--) { /* Fisher-Yates */
        int j = (int)(rg_rng_uniform(&r->shuffle) * (i + 1));
        int tmp = r->order[i];
        r->order[i] = r->order[j];
        r->order[j] = tmp;
    }
    rg_real *xa = malloc((size_t)r->batch * per * sizeof *xa);
    rg_real *xb = malloc((size_t)r->batch * per * sizeof *xb);
    int *y = malloc((size_t)r->batch * sizeof *y);
    memset(mean, 0, sizeof *mean);
    int batches = 0;
    if (!xa || !xb || !y)
        goto done;
    int seeded = rg_model_config(r->m)->start == RG_START_SEEDED;
    for (int first = 0; first < n; first += r->batch, batches++) {
        int B = n - first < r->batch ? n - first : r->batch;
        for (int b = 0; b < B; b++) {
            int w = r->order[first + b];
            memcpy(xa + b * per, r->train.a + w * per, per * sizeof *xa);
            memcpy(xb + b * per, r->train.b + w * per, per * sizeof *xb);
            memcpy(r->x0 + (size_t)b * D, r->train.b + w * per, D * sizeof *xb);
            y[b] = r->train.label[w];
        }
        rg_batch bt = {B, T, xa, xb, seeded ? r->x0 : NULL, y};
        rg_losses l;
        rg_trainer_step(r->tr, &bt, &l);
        mean->d_adv += l.d_adv, mean->d_cls += l.d_cls, mean->total_d += l.total_d;
        mean->g_adv += l.g_adv, mean->g_cls += l.g_cls, mean->skl += l.skl;
        mean->con += l.con, mean->l1 += l.l1, mean->total_g += l.total_g;
    }
done:
    if (batches) {
        double k = 1.0 / batches;
        mean->d_adv *= k, mean->d_cls *= k, mean->total_d *= k, mean->g_adv *= k;
        mean->g_cls *= k, mean->skl *= k, mean->con *= k, mean->l1 *= k, mean->total_g *= k;
    }
    free(xa);
    free(xb);
    free(y);
}

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

static void progress(const train_run *r, int epoch, const rg_losses *l, double val_afd,
                     double secs, double eta)
{
    fprintf(stderr,
            "epoch %d/%d  L_D %.4f (adv %.4f cls %.4f)  L_G %.4f (adv %.4f cls %.4f bone %.4f "
            "con %.4f l1 %.4f)  ",
            epoch, r->epochs, l->total_d, l->d_adv, l->d_cls, l->total_g, l->g_adv, l->g_cls, l->skl,
            l->con, l->l1);
    if (val_afd >= 0)
        fprintf(stderr, "val AFD %.4f m  ", val_afd);
    fprintf(stderr, "%.2f s/epoch  ETA %dm%02ds\n", secs, (int)(eta / 60), (int)eta % 60);
}

static int run_epochs(train_run *r, char *err, size_t errlen)
{
    int causal = r->to.causal;
    double t_start = now();
    for (int e = r->first_epoch; e < r->epochs; e++) {
        double t0 = now();
        rg_losses l;
        train_epoch(r, &l);
        double val = -1;
        if (r->val.n) {
            rg_metrics vm;
            if (rg_eval_windows(r->m, &r->val, causal, &vm, NULL, err, errlen) < 0)
                return -1;
            val = vm.afd;
        }
        double secs = now() - t0, per = (now() - t_start) / (e + 1 - r->first_epoch);
        progress(r, e + 1, &l, val, secs, per * (r->epochs - e - 1));
        if ((r->every && (e + 1) % r->every == 0) || e + 1 == r->epochs) {
            rg_ckpt ck = {.epoch = e + 1, .shuffle = r->shuffle.s,
                          .rms = rg_trainer_rms(r->tr), .n_rms = rg_trainer_rms_len(r->tr)};
            if (rg_ckpt_save(r->m, &ck, r->ckpt_path, err, errlen) < 0)
                return -1;
        }
    }
    return rg_model_save(r->m, r->out, err, errlen);
}

static void report_baseline(const train_run *r)
{
    if (!r->val.n)
        return;
    rg_metrics mp, gm, zv;
    char err[256];
    if (rg_eval_mean_pose(r->m, &r->val, &mp, NULL, err, sizeof err) == 0 &&
        rg_eval_zero_velocity(r->m, &r->val, &zv, NULL, err, sizeof err) == 0 &&
        rg_eval_windows(r->m, &r->val, r->to.causal, &gm, NULL, err, sizeof err) == 0)
        fprintf(stderr, "validation (%d windows): AFD %.4f m, MPJPE %.1f mm; mean-pose baseline "
                        "AFD %.4f m, MPJPE %.1f mm; zero-velocity AFD %.4f m\n",
                r->val.n, gm.afd, gm.mpjpe, mp.afd, mp.mpjpe, zv.afd);
}

static void run_free(train_run *r)
{
    rg_trainer_free(r->tr);
    rg_model_free(r->m);
    rg_windows_free(&r->train);
    rg_windows_free(&r->val);
    rg_dataset_free(&r->ds);
    free(r->order);
    free(r->x0);
}

static int setup(const tool_opt *o, train_run *r, char *err, size_t errlen)
{
    const char *resume = opts_get(o, "--resume");
    rg_data_opts dopt = {0};
    if (opts_get(o, "--actor-travel"))
        dopt.actor_rule = RG_ACTOR_TRAVEL;
    if (read_train_opts(o, r, err, errlen) < 0 ||
        rg_data_load(opts_get(o, "--data"), opts_get(o, "--format"), &dopt, &r->ds, err, errlen) < 0)
        return -1;
    rg_ckpt ck = {0};
    if (resume)
        r->m = rg_ckpt_load(resume, &ck, err, errlen);
    else
        r->m = make_model(o, &r->ds, r->seed, err, errlen);
    if (!r->m)
        return -1;
    r->to.causal = rg_model_config(r->m)->attention == RG_ATT_CAUSAL;
    if (rg_windows_make(&r->ds, r->window, r->stride, r->holdout ? keep_train : NULL, &r->holdout,
                        &r->train, err, errlen) < 0)
        return -1;
    if (r->holdout && rg_windows_make(&r->ds, r->window, r->stride, keep_val, &r->holdout, &r->val,
                                      err, errlen) < 0)
        return -1;
    if (!resume && !opts_get(o, "--model"))
        rg_windows_stats(&r->train, rg_model_skeleton(r->m), r->m);
    rg_windows_standardize(&r->train, r->m);
    if (r->val.n)
        rg_windows_standardize(&r->val, r->m);
    if (!(r->tr = rg_trainer_new(r->m, r->batch, r->window, &r->to, err, errlen)))
        return -1;
    r->order = malloc((size_t)r->train.n * sizeof *r->order);
    r->x0 = malloc((size_t)r->batch * r->train.D * sizeof *r->x0);
    if (!r->order || !r->x0)
        return rg_fail(err, errlen, "out of memory");
    r->shuffle.s = r->seed ^ 0x5eedULL;
    if (resume) {
        if (ck.n_rms != rg_trainer_rms_len(r->tr))
            return rg_fail(err, errlen, "%s: optimizer state does not fit the model", resume);
        memcpy(rg_trainer_rms(r->tr), ck.rms, ck.n_rms * sizeof *ck.rms);
        r->first_epoch = ck.epoch;
        r->shuffle.s = ck.shuffle;
        rg_ckpt_free(&ck);
    }
    return 0;
}

int cmd_train(int argc, char **argv)
{
    tool_opt o[] = {
        {"--data", NULL, "DIR", NULL, "dataset directory", NULL},
        {"--format", NULL, "hh|sbu", "hh", "dataset layout", NULL},
        {"--model", NULL, "FILE", NULL, "start from this model (its normalization is kept)", NULL},
        {"--resume", NULL, "CKPT", NULL, "continue a run from its checkpoint (OUT.ckpt of that run)", NULL},
        {"--out", "-o", "FILE", NULL, "the trained model; the checkpoint goes to FILE.ckpt", NULL},
        {"--epochs", NULL, "N", "100", "total epochs", NULL},
        {"--batch", NULL, "B", "32", "windows per batch", NULL},
        {"--lr", NULL, "LR", "0.01", "RMSprop learning rate (the paper's)", NULL},
        {"--rho", NULL, "R", "0.9", "RMSprop decay", NULL},
        {"--eps", NULL, "E", "1e-7", "RMSprop epsilon", NULL},
        {"--clip", NULL, "NORM", "0", "clip each step's gradient norm (0: off)", NULL},
        {"--alpha", NULL, "A", "0.01", "weight of the bone loss", NULL},
        {"--beta", NULL, "B", "0.01", "weight of the continuity loss", NULL},
        {"--gamma", NULL, "G", "1", "weight of the L1 loss", NULL},
        {"--terms", NULL, "LIST", "adv,cls,bone,con,l1", "loss terms in use (ablations)", NULL},
        {"--window", NULL, "T", "40", "frames per training window", NULL},
        {"--stride", NULL, "S", "5", "frames between window starts", NULL},
        {"--holdout", NULL, "SUBJECT", "0", "subject (hh pair, SBU fold) held out for validation; 0 none", NULL},
        {"--causal", NULL, NULL, NULL, "new model: causal attention (streaming)", NULL},
        {"--start", NULL, "zero|seeded", "zero", "new model: x̂_0 zero or B's first pose", NULL},
        {"--skeleton", NULL, "NAME", NULL, "new model: checked against the data's skeleton", NULL},
        {"--output", NULL, "absolute|residual", "absolute",
         "new model: absolute pose or residual x̂_t = x̂_{t-1} + W ĥ_t + b (docs/model.md §3.5)", NULL},
        {"--he", NULL, "N", "60", "new model: encoder size per part", NULL},
        {"--ha", NULL, "N", "300", "new model: attention size", NULL},
        {"--hd", NULL, "N", "300", "new model: decoder size", NULL},
        {"--hdisc", NULL, "N", "64", "new model: discriminator size", NULL},
        {"--actor-travel", NULL, NULL, NULL, "SBU: the person who travels farther is A", NULL},
        {"--checkpoint-every", NULL, "K", "10", "write the checkpoint every K epochs (0: at the end)", NULL},
        {"--seed", NULL, "S", "1", "seed of the weights and the shuffling", NULL},
        {"--threads", NULL, "N", "2", "threads (the batch is split between them)", NULL},
        {0},
    };
    int rc = opts_parse("usage: reactgan train --data DIR --format hh|sbu [--model FILE | "
                        "--skeleton NAME] --out FILE [options]",
                        o, argc, argv);
    if (rc)
        return rc > 0 ? 0 : 2;
    if (!opts_get(o, "--data") || !opts_get(o, "--out")) {
        fprintf(stderr, "reactgan: --data DIR and --out FILE are required\n");
        return 2;
    }
    char err[512];
    train_run r;
    memset(&r, 0, sizeof r);
    r.out = opts_get(o, "--out");
    snprintf(r.ckpt_path, sizeof r.ckpt_path, "%s.ckpt", r.out);
    int status = 1;
    if (setup(o, &r, err, sizeof err) < 0)
        goto done;
    const char *sk = opts_get(o, "--skeleton");
    if (sk && strcmp(sk, r.ds.skeleton)) {
        snprintf(err, sizeof err, "--skeleton %s, but the data is %s", sk, r.ds.skeleton);
        goto done;
    }
    fprintf(stderr, "train: %d windows of %d frames (%d validation), batch %d, %d threads, %zu "
                    "parameters\n",
            r.train.n, r.window, r.val.n, r.batch, r.to.threads, rg_model_param_count(r.m));
    if (run_epochs(&r, err, sizeof err) < 0)
        goto done;
    report_baseline(&r);
    status = 0;
done:
    if (status)
        fprintf(stderr, "reactgan: %s\n", err);
    run_free(&r);
    return status;
}
