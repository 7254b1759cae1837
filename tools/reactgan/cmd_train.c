/* cmd_train.c -- reactgan train (reactgan synth: cmd_synth.c). */
#include "augment.h"
#include "baselines.h"
#include "checkpoint.h"
#include "data_opts.h"
#include "dist.h"
#include "metrics.h"
#include "motion.h"
#include "rng.h"
#include "tool.h"
#include "train.h"
#include "windows.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

/* ---- train ------------------------------------------------------------- */

enum { SEL_AFD = 0, SEL_MOTION = 1 };
enum { LR_CONSTANT = 0, LR_COSINE = 1 };

typedef struct train_run {
    rg_dataset ds;
    rg_model *m;
    rg_trainer *tr;
    rg_windows base;  /* training windows, canonical metres: what augmentation re-draws */
    rg_windows train; /* this epoch's windows, standardized */
    rg_windows val;   /* selection (and the curve), standardized; n = 0 without */
    rg_windows test;  /* --holdout beside --val: reported in the curve, never selected on */
    rg_train_opts to;
    rg_augment aug;
    int epochs, batch, window, stride, val_stride, holdout, val_subject, every, first_epoch;
    int lr_schedule, warmup, keep_best, select;
    int stop_after; /* stop (with a checkpoint) after this epoch; 0: run to --epochs */
    int exact_reduce; /* distributed: add the ranks' gradients in rank order (dist.h); else
                         MPI_Allreduce (--allreduce) */
    int stopped;
    double lr, lr_d, lr_min;
    unsigned long long seed;
    rg_rng shuffle, aug_rng;
    int best_epoch;
    double best_score;
    const char *out;
    char ckpt_path[1024], curve_path[1024];
    FILE *curve;
    int *order;
    rg_real *x0;
    int noise_k;          /* noise models: candidates per window (variety loss) */
    double teacher;       /* scheduled sampling: the first epoch's teacher-forcing probability */
    double teacher_now;   /* this epoch's */
    unsigned char *force; /* [batch][T] */
    rg_real *cand, *z;    /* [K][batch][Z], [batch][Z] */
} train_run;

typedef struct subject_sel {
    int holdout, val;
} subject_sel;

static int keep_train(int subject, void *ctx)
{
    const subject_sel *s = ctx;
    return subject != s->holdout && subject != s->val;
}
static int keep_is(int subject, void *ctx) { return subject == *(int *)ctx; }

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
    if (opts_int(o, "--noise", 0, RG_MAX_NOISE, &c.noise)) {
        snprintf(err, errlen, "bad --noise");
        return NULL;
    }
    if (tool_parse_output(opts_get(o, "--output"), &c.output) < 0 ||
        tool_parse_skip(opts_get(o, "--skip"), &c.output) < 0 ||
        tool_parse_disc_input(opts_get(o, "--disc-input"), &c.output) < 0) {
        snprintf(err, errlen, "bad --output, --skip or --disc-input");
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
             {"con", RG_TERM_CON}, {"l1", RG_TERM_L1},   {"vel", RG_TERM_VEL},
             {"speed", RG_TERM_SPD}, {"att", RG_TERM_ATT}};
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
            return rg_fail(err, errlen,
                           "--terms: unknown term %s (adv, cls, bone, con, l1, vel, speed, att)", tok);
        *terms |= t[i].bit;
    }
    return *terms ? 0 : rg_fail(err, errlen, "--terms: no term given");
}

/* One of a few words into its index; -1 with a message otherwise. */
static int parse_word(const char *opt, const char *v, const char *const *words, int n, int *out,
                      char *err, size_t errlen)
{
    for (int i = 0; i < n; i++)
        if (strcmp(v, words[i]) == 0) {
            *out = i;
            return 0;
        }
    return rg_fail(err, errlen, "%s %s: expected %s%s%s", opt, v, words[0], n > 1 ? " or " : "",
                   n > 1 ? words[1] : "");
}

static int read_train_opts(const tool_opt *o, train_run *r, char *err, size_t errlen)
{
    static const char *const schedules[] = {"constant", "cosine"}, *const keeps[] = {"last", "best"},
                             *const selects[] = {"afd", "motion"}, *const reduces[] = {"sum", "mean"},
                             *const pools[] = {"frame", "window"},
                             *const reals[] = {"recorded", "despiked"};
    rg_train_opts_default(&r->to);
    if (opts_int(o, "--epochs", 0, 1000000, &r->epochs) ||
        opts_int(o, "--batch", 1, 4096, &r->batch) || opts_int(o, "--window", 2, 4096, &r->window) ||
        opts_int(o, "--stride", 1, 4096, &r->stride) ||
        opts_int(o, "--val-stride", 1, 4096, &r->val_stride) ||
        opts_int(o, "--holdout", 0, 1000, &r->holdout) ||
        opts_int(o, "--val", 0, 1000, &r->val_subject) ||
        opts_int(o, "--checkpoint-every", 0, 1000000, &r->every) ||
        opts_int(o, "--warmup", 0, 1000000, &r->warmup) ||
        opts_int(o, "--noise-k", 1, 64, &r->noise_k) ||
        opts_int(o, "--stop-after", 0, 1000000, &r->stop_after) ||
        opts_int(o, "--threads", 1, 16, &r->to.threads) || opts_u64(o, "--seed", &r->seed) ||
        opts_double(o, "--lr", 0, 10, &r->lr) || opts_double(o, "--lr-d", 0, 10, &r->lr_d) ||
        opts_double(o, "--lr-min", 0, 1, &r->lr_min) ||
        opts_double(o, "--rho", 0, 1, &r->to.rho) || opts_double(o, "--eps", 0, 1, &r->to.eps) ||
        opts_double(o, "--clip", 0, 1e9, &r->to.clip) ||
        opts_double(o, "--alpha", 0, 1e6, &r->to.alpha) ||
        opts_double(o, "--beta", 0, 1e6, &r->to.beta) ||
        opts_double(o, "--gamma", 0, 1e6, &r->to.gamma) ||
        opts_double(o, "--adv", 0, 1e6, &r->to.adv) ||
        opts_double(o, "--vel", 0, 1e6, &r->to.vel) ||
        opts_double(o, "--speed", 0, 1e6, &r->to.speed) ||
        opts_int(o, "--speed-lag", 1, 4096, &r->to.speed_lag) ||
        opts_double(o, "--out-decay", 0, 1e6, &r->to.out_decay) ||
        opts_double(o, "--teacher", 0, 1, &r->teacher) ||
        opts_double(o, "--guide", 0, 1e6, &r->to.guide) ||
        opts_double(o, "--guide-width", 0.01, 10, &r->to.guide_width))
        return rg_fail(err, errlen, "bad option");
    if (r->to.speed_lag >= r->window)
        return rg_fail(err, errlen, "--speed-lag %d: expected 1 to %d (--window %d)", r->to.speed_lag,
                       r->window - 1, r->window);
    if (r->holdout && r->holdout == r->val_subject)
        return rg_fail(err, errlen, "--val %d is the --holdout subject; choose another", r->val_subject);
    if (parse_word("--lr-schedule", opts_get(o, "--lr-schedule"), schedules, 2, &r->lr_schedule, err,
                   errlen) < 0 ||
        parse_word("--keep", opts_get(o, "--keep"), keeps, 2, &r->keep_best, err, errlen) < 0 ||
        parse_word("--select", opts_get(o, "--select"), selects, 2, &r->select, err, errlen) < 0 ||
        parse_word("--reduce", opts_get(o, "--reduce"), reduces, 2, &r->to.mean_terms, err, errlen) <
            0 ||
        parse_word("--speed-pool", opts_get(o, "--speed-pool"), pools, 2, &r->to.speed_window, err,
                   errlen) < 0 ||
        parse_word("--disc-real", opts_get(o, "--disc-real"), reals, 2, &r->to.disc_real_despiked,
                   err, errlen) < 0 ||
        rg_augment_parse(opts_get(o, "--augment"), &r->aug, err, errlen) < 0)
        return -1;
    if (opts_get(o, "--actor-noise") &&
        opts_double(o, "--actor-noise", 0, 1, &r->aug.actor_noise))
        return rg_fail(err, errlen, "bad option");
    r->to.lr = r->lr;
    r->to.lr_d = r->lr_d;
    if (parse_terms(opts_get(o, "--terms"), &r->to.terms, err, errlen) < 0)
        return -1;
    if (r->to.vel > 0)
        r->to.terms |= RG_TERM_VEL;
    if (r->to.speed > 0)
        r->to.terms |= RG_TERM_SPD;
    if (r->to.guide > 0)
        r->to.terms |= RG_TERM_ATT;
    return 0;
}

/* Learning rate of epoch e (0-based): linear warm-up from lr/10, then the
 * schedule; cosine decays to lr_min * lr at the last epoch. */
static double lr_at(const train_run *r, int e, double lr)
{
    if (e < r->warmup)
        return lr * (0.1 + 0.9 * e / r->warmup);
    if (r->lr_schedule == LR_CONSTANT || r->epochs - r->warmup <= 1)
        return lr;
    double x = (double)(e - r->warmup) / (r->epochs - r->warmup - 1);
    return lr * (r->lr_min + (1 - r->lr_min) * 0.5 * (1 + cos(3.141592653589793 * x)));
}

/* This epoch's windows: the base set re-drawn with random transforms, or the
 * base set itself, standardized with the model's statistics. */
static int epoch_windows(train_run *r, char *err, size_t errlen)
{
    const size_t bytes = (size_t)r->base.n * r->base.T * r->base.D * sizeof(rg_real);
    if (rg_augment_active(&r->aug)) {
        if (rg_windows_augment(&r->base, &r->ds, &r->aug, &r->aug_rng, &r->train, err, errlen) < 0)
            return -1;
    } else {
        memcpy(r->train.a, r->base.a, bytes);
        memcpy(r->train.b, r->base.b, bytes);
    }
    rg_windows_standardize(&r->train, r->m);
    return 0;
}

/* One epoch over the training windows in a shuffled order. */
static int train_epoch(train_run *r, rg_losses *mean, char *err, size_t errlen)
{
    const int n = r->train.n, T = r->window, D = r->train.D;
    const size_t per = (size_t)T * D;
    if (epoch_windows(r, err, errlen) < 0)
        return -1;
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
    int batches = 0, rc = -1;
    if (!xa || !xb || !y) {
        rg_fail(err, errlen, "out of memory for a batch of %d windows", r->batch);
        goto done;
    }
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
        rg_batch bt = {B, T, xa, xb, seeded ? r->x0 : NULL, y, NULL, NULL};
        if (r->teacher_now > 0) { /* each step of each window forced with this probability */
            for (int i = 0; i < B * T; i++)
                r->force[i] = rg_rng_uniform(&r->aug_rng) < r->teacher_now;
            bt.force = r->force;
        }
        const int Z = rg_model_config(r->m)->noise;
        if (Z) { /* K draws per window, drawn here so that threads do not change them */
            for (size_t i = 0; i < (size_t)r->noise_k * B * Z; i++)
                r->cand[i] = (rg_real)rg_rng_normal(&r->aug_rng);
            /* candidates are [K][B][Z] for this batch's B */
            rg_trainer_pick_noise(r->tr, &bt, r->noise_k, r->cand, r->z);
            bt.z = r->z;
        }
        rg_losses l;
        if (rg_trainer_step(r->tr, &bt, &l) < 0) {
            rg_fail(err, errlen, "rank %d of %d: the job lost a rank (see the MPI message above); "
                    "the last checkpoint is %s", dist_rank(), dist_size(), r->ckpt_path);
            goto done;
        }
        mean->d_adv += l.d_adv, mean->d_cls += l.d_cls, mean->total_d += l.total_d;
        mean->g_adv += l.g_adv, mean->g_cls += l.g_cls, mean->skl += l.skl;
        mean->con += l.con, mean->l1 += l.l1, mean->vel += l.vel, mean->spd += l.spd, mean->att += l.att;
        mean->total_g += l.total_g;
    }
    if (batches) {
        double k = 1.0 / batches;
        mean->d_adv *= k, mean->d_cls *= k, mean->total_d *= k, mean->g_adv *= k;
        mean->g_cls *= k, mean->skl *= k, mean->con *= k, mean->l1 *= k, mean->vel *= k;
        mean->spd *= k, mean->att *= k;
        mean->total_g *= k;
    }
    rc = 0;
done:
    free(xa);
    free(xb);
    free(y);
    return rc;
}

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

/* The number the kept epoch minimizes: validation AFD, or (select motion)
 * AFD times 1 + |ln(hand-speed ratio)|, so that a still reaction that
 * happens to score well loses to one that moves like the real reactor. */
static double score_of(const train_run *r, const rg_val_report *v)
{
    if (r->select == SEL_AFD)
        return v->afd;
    double hr = rg_motion_hand_ratio(&v->motion);
    return v->afd * (1 + (isfinite(hr) && hr > 0 ? fabs(log(hr)) : 10));
}

static void progress(const train_run *r, int epoch, double lr, const rg_losses *l,
                     const rg_val_report *v, int best, double secs, double eta)
{
    fprintf(stderr,
            "epoch %d/%d  lr %.3g  L_D %.4f (adv %.4f cls %.4f)  L_G %.4f (adv %.4f cls %.4f bone "
            "%.4f con %.4f l1 %.4f",
            epoch, r->epochs, lr, l->total_d, l->d_adv, l->d_cls, l->total_g, l->g_adv, l->g_cls,
            l->skl, l->con, l->l1);
    if (r->to.terms & RG_TERM_VEL)
        fprintf(stderr, " vel %.4f", l->vel);
    if (r->to.terms & RG_TERM_SPD)
        fprintf(stderr, " speed %.4f", l->spd);
    if (r->to.terms & RG_TERM_ATT)
        fprintf(stderr, " att %.4f", l->att);
    fprintf(stderr, ")  ");
    if (v)
        fprintf(stderr, "val AFD %.4f m hand %.2fx jitter %.2fx%s  ", v->afd,
                rg_motion_hand_ratio(&v->motion), rg_motion_jitter_ratio(&v->motion),
                best ? " *" : "");
    fprintf(stderr, "%.2f s/epoch  ETA %dm%02ds\n", secs, (int)(eta / 60), (int)eta % 60);
}

static void json_num(FILE *f, const char *key, double v)
{
    if (isfinite(v))
        fprintf(f, "\"%s\": %.6g", key, v);
    else
        fprintf(f, "\"%s\": null", key);
}

static void curve_report(FILE *f, const char *name, const rg_val_report *v)
{
    const rg_motion *m = &v->motion;
    fprintf(f, ", \"%s\": {", name);
    json_num(f, "afd_m", v->afd);
    fputs(", ", f);
    json_num(f, "mpjpe_mm", v->mpjpe);
    fputs(", ", f);
    json_num(f, "speed_ratio", rg_motion_speed_ratio(m));
    fputs(", ", f);
    json_num(f, "hand_ratio", rg_motion_hand_ratio(m));
    fputs(", ", f);
    json_num(f, "jitter_ratio", rg_motion_jitter_ratio(m));
    fputs(", ", f);
    json_num(f, "slow_hand_ratio", rg_motion_slow_ratio(m));
    fputs(", ", f);
    json_num(f, "att_entropy", rg_motion_mean(m->att_entropy, m->n_att));
    fputs(", ", f);
    json_num(f, "att_variation", rg_motion_mean(m->att_variation, m->n_att));
    fputs("}", f);
}

/* One JSON line per epoch: every loss term, the learning rate, the
 * validation (and test) measures, whether it was kept. */
static void curve_line(const train_run *r, int epoch, double lr, double secs, const rg_losses *l,
                       const rg_val_report *val, const rg_val_report *test, int best)
{
    FILE *f = r->curve;
    if (!f)
        return;
    fprintf(f, "{\"epoch\": %d, ", epoch);
    json_num(f, "lr", lr);
    fputs(", ", f);
    json_num(f, "secs", secs);
    const struct {
        const char *k;
        double v;
    } t[] = {{"l_d", l->total_d}, {"d_adv", l->d_adv}, {"d_cls", l->d_cls}, {"l_g", l->total_g},
             {"g_adv", l->g_adv}, {"g_cls", l->g_cls}, {"bone", l->skl},    {"con", l->con},
             {"l1", l->l1},       {"vel", l->vel},     {"speed", l->spd}, {"att", l->att}};
    for (size_t i = 0; i < sizeof t / sizeof t[0]; i++) {
        fputs(", ", f);
        json_num(f, t[i].k, t[i].v);
    }
    if (val)
        curve_report(f, "val", val);
    if (test)
        curve_report(f, "test", test);
    fprintf(f, ", \"kept\": %s}\n", best ? "true" : "false");
    fflush(f);
}

static int save_ckpt(train_run *r, int epoch, char *err, size_t errlen)
{
    rg_ckpt ck = {.epoch = epoch,
                  .shuffle = r->shuffle.s,
                  .rms = rg_trainer_rms(r->tr),
                  .n_rms = rg_trainer_rms_len(r->tr),
                  .augment = r->aug_rng.s,
                  .best_epoch = r->best_epoch,
                  .best_score = r->best_score};
    return rg_ckpt_save(r->m, &ck, r->ckpt_path, err, errlen);
}

/* Records which epoch the saved model is, then saves it. */
static int save_kept(train_run *r, int epoch, const char *why, char *err, size_t errlen)
{
    char kept[256];
    snprintf(kept, sizeof kept, "epoch %d of %d (%s)", epoch, r->epochs, why);
    if (rg_model_set_info(r->m, "train.kept", kept, err, errlen) < 0)
        return -1;
    return rg_model_save(r->m, r->out, err, errlen);
}

/* In a distributed job, rank 0 alone validates, writes files and prints:
 * every rank holds the same weights. */
static int leader(void) { return dist_rank() == 0; }

static int run_epochs(train_run *r, char *err, size_t errlen)
{
    int causal = r->to.causal;
    double t_start = now();
    for (int e = r->first_epoch; e < r->epochs; e++) {
        double t0 = now(), lr = lr_at(r, e, r->lr);
        /* scheduled sampling (Bengio et al. 2015): linearly down to 0 by the last epoch */
        r->teacher_now = r->epochs > 1 ? r->teacher * (1 - (double)e / (r->epochs - 1)) : 0;
        rg_trainer_set_lr(r->tr, lr, r->lr_d > 0 ? lr_at(r, e, r->lr_d) : 0);
        rg_losses l;
        if (train_epoch(r, &l, err, errlen) < 0)
            return -1;
        rg_val_report val, test;
        int have_val = leader() && r->val.n > 0, have_test = leader() && r->test.n > 0, best = 0;
        if (have_val && rg_validate(r->m, &r->val, causal, &val, err, errlen) < 0)
            return -1;
        if (have_test && rg_validate(r->m, &r->test, causal, &test, err, errlen) < 0)
            return -1;
        if (have_val && r->keep_best) {
            double sc = score_of(r, &val);
            if (r->best_epoch == 0 || sc < r->best_score) {
                r->best_epoch = e + 1;
                r->best_score = sc;
                best = 1;
                char why[128];
                snprintf(why, sizeof why, "best validation %s %.4f on subject %d",
                         r->select == SEL_AFD ? "AFD" : "motion score", sc,
                         r->val_subject ? r->val_subject : r->holdout);
                if (save_kept(r, e + 1, why, err, errlen) < 0)
                    return -1;
            }
        }
        double secs = now() - t0, per = (now() - t_start) / (e + 1 - r->first_epoch);
        if (leader()) {
            progress(r, e + 1, lr, &l, have_val ? &val : NULL, best, secs,
                     per * (r->epochs - e - 1));
            curve_line(r, e + 1, lr, secs, &l, have_val ? &val : NULL, have_test ? &test : NULL,
                       best);
        }
        int stop = r->stop_after && e + 1 == r->stop_after && e + 1 < r->epochs;
        if (leader() && ((r->every && (e + 1) % r->every == 0) || e + 1 == r->epochs || stop) &&
            save_ckpt(r, e + 1, err, errlen) < 0)
            return -1;
        if (stop && leader()) {
            fprintf(stderr, "train: stopped after epoch %d of %d; continue with --resume %s\n",
                    e + 1, r->epochs, r->ckpt_path);
            r->stopped = 1;
            return 0;
        }
        if (stop) {
            r->stopped = 1;
            return 0;
        }
    }
    if (!leader() || (r->keep_best && r->best_epoch))
        return 0; /* the kept epoch is already in OUT */
    return save_kept(r, r->epochs, "the last", err, errlen);
}

static void report_baseline(const train_run *r)
{
    const rg_windows *w = r->test.n ? &r->test : &r->val;
    if (!w->n)
        return;
    rg_metrics mp, gm, zv;
    char err[256];
    rg_model *kept = rg_model_load(r->out, err, sizeof err);
    const rg_model *m = kept ? kept : r->m;
    if (rg_eval_mean_pose(m, w, &mp, NULL, err, sizeof err) == 0 &&
        rg_eval_zero_velocity(m, w, &zv, NULL, err, sizeof err) == 0 &&
        rg_eval_windows(m, w, r->to.causal, &gm, NULL, err, sizeof err) == 0)
        fprintf(stderr, "%s (%d windows): AFD %.4f m, MPJPE %.1f mm%s; mean-pose baseline "
                        "AFD %.4f m, MPJPE %.1f mm; zero-velocity AFD %.4f m\n",
                r->test.n ? "held out" : "validation", w->n, gm.afd, gm.mpjpe,
                /* rg_validate judged the epochs on a drawn sample */
                m->lay.d.nz ? " (the mean reaction, noise 0; the epochs were judged on a drawn "
                              "sample)"
                            : "",
                mp.afd, mp.mpjpe, zv.afd);
    rg_model_free(kept);
}

static void run_free(train_run *r)
{
    rg_trainer_free(r->tr);
    rg_model_free(r->m);
    rg_windows_free(&r->base);
    rg_windows_free(&r->train);
    rg_windows_free(&r->val);
    rg_windows_free(&r->test);
    rg_dataset_free(&r->ds);
    if (r->curve)
        fclose(r->curve);
    free(r->order);
    free(r->x0);
    free(r->cand);
    free(r->z);
    free(r->force);
}

/* The normalization statistics of the training set as augmentation will
 * draw it (both roles, both sides), so that a swapped or mirrored window is
 * not standardized with statistics that never saw it. */
static int set_stats(train_run *r, char *err, size_t errlen)
{
    if (!r->aug.swap && !r->aug.mirror) {
        rg_windows_stats(&r->base, rg_model_skeleton(r->m), r->m);
        return 0;
    }
    rg_windows all;
    if (rg_windows_variants(&r->base, &r->ds, &r->aug, &all, err, errlen) < 0)
        return -1;
    rg_windows_stats(&all, rg_model_skeleton(r->m), r->m);
    rg_windows_free(&all);
    return 0;
}

/* A new model with the actor skip starts from the seeded linear baseline
 * (--skip-init ridge, the default): its S is the ridge fit of B's motion on
 * A's over the training windows, its output layer zero, so epoch 0 is that
 * baseline and training learns what the LSTM adds to it. */
static int skip_init(const tool_opt *o, train_run *r, char *err, size_t errlen)
{
    const char *how = opts_get(o, "--skip-init");
    if (how && strcmp(how, "zero") != 0 && strcmp(how, "ridge") != 0)
        return rg_fail(err, errlen, "--skip-init %s: expected ridge or zero", how);
    if (!(rg_model_config(r->m)->output & RG_OUTPUT_ACTOR_SKIP) || (how && strcmp(how, "zero") == 0))
        return 0;
    return rg_baseline_skip_init(&r->base, 1.0, r->m, err, errlen);
}

/* Provenance in the model file: what it was trained on, and how. */
static int set_provenance(train_run *r, const tool_opt *o, int argc, char **argv, char *err,
                          size_t errlen)
{
    char subjects[256] = "[", recipe[RG_INFO_LEN] = "reactgan train", data[RG_INFO_LEN];
    int seen[1001] = {0}, n = 0;
    for (int i = 0; i < r->base.n; i++) {
        int s = r->ds.seq[r->base.seq[i]].subject;
        if (s >= 0 && s <= 1000 && !seen[s]) {
            seen[s] = 1;
            n++;
        }
    }
    for (int s = 0, k = 0; s <= 1000; s++)
        if (seen[s]) {
            size_t at = strlen(subjects);
            snprintf(subjects + at, sizeof subjects - at, "%s%d", k++ ? "," : "", s);
        }
    size_t at = strlen(subjects);
    snprintf(subjects + at, sizeof subjects - at, "]");
    for (int i = 0; i < argc; i++) {
        at = strlen(recipe);
        if (at + strlen(argv[i]) + 2 < sizeof recipe)
            snprintf(recipe + at, sizeof recipe - at, " %s", argv[i]);
    }
    snprintf(data, sizeof data, "%s:%s", opts_get(o, "--format"), opts_get(o, "--data"));
    (void)n;
    if (rg_model_set_info(r->m, "train.subjects", subjects, err, errlen) < 0 ||
        rg_model_set_info(r->m, "train.data", data, err, errlen) < 0 ||
        rg_model_set_info(r->m, "train.recipe", recipe, err, errlen) < 0)
        return -1;
    return 0;
}

static int make_sets(train_run *r, char *err, size_t errlen)
{
    subject_sel sel = {r->holdout, r->val_subject};
    int vs = r->val_subject ? r->val_subject : r->holdout;
    if (rg_windows_make(&r->ds, r->window, r->stride, (r->holdout || r->val_subject) ? keep_train : NULL,
                        &sel, &r->base, err, errlen) < 0)
        return -1;
    if (vs && rg_windows_make(&r->ds, r->window, r->val_stride, keep_is, &vs, &r->val, err,
                              errlen) < 0)
        return -1;
    if (r->val_subject && r->holdout &&
        rg_windows_make(&r->ds, r->window, r->val_stride, keep_is, &r->holdout, &r->test, err,
                        errlen) < 0)
        return -1;
    return rg_windows_alloc_like(&r->base, 1, &r->train, err, errlen);
}

static int open_curve(train_run *r, const char *path, int resume, char *err, size_t errlen)
{
    snprintf(r->curve_path, sizeof r->curve_path, "%s", path);
    if (!resume) {
        if (!(r->curve = fopen(path, "w")))
            return rg_fail(err, errlen, "%s: cannot write the training curve", path);
        return 0;
    }
    /* keep the lines of the epochs the checkpoint holds, drop any after */
    FILE *in = fopen(path, "r");
    char *keep = NULL, line[8192];
    size_t len = 0, cap = 0;
    while (in && fgets(line, sizeof line, in)) {
        int ep = 0;
        if (sscanf(line, "{\"epoch\": %d", &ep) == 1 && ep > r->first_epoch)
            break;
        size_t n = strlen(line);
        if (len + n + 1 > cap) {
            char *k = realloc(keep, cap = 2 * (len + n + 1));
            if (!k) {
                free(keep);
                fclose(in);
                return rg_fail(err, errlen, "out of memory reading %s", path);
            }
            keep = k;
        }
        memcpy(keep + len, line, n + 1);
        len += n;
    }
    if (in)
        fclose(in);
    r->curve = fopen(path, "w");
    int ok = r->curve && (len == 0 || fwrite(keep, 1, len, r->curve) == len);
    free(keep);
    return ok ? 0 : rg_fail(err, errlen, "%s: cannot write the training curve", path);
}

static int setup(const tool_opt *o, train_run *r, int argc, char **argv, char *err,
                 size_t errlen)
{
    const char *resume = opts_get(o, "--resume");
    if (read_train_opts(o, r, err, errlen) < 0 || tool_data_load(o, &r->ds, err, errlen) < 0)
        return -1;
    rg_ckpt ck = {0};
    if (resume)
        r->m = rg_ckpt_load(resume, &ck, err, errlen);
    else
        r->m = make_model(o, &r->ds, r->seed, err, errlen);
    if (!r->m)
        return -1;
    if (opts_get(o, "--preroll")) {
        int k = 0;
        if (opts_int(o, "--preroll", 0, RG_MAX_PREROLL, &k))
            return rg_fail(err, errlen, "bad --preroll");
        if (resume && k != rg_model_preroll(r->m)) /* a resumed run is the run it was */
            return rg_fail(err, errlen, "--preroll %d: the checkpoint's model has %d; a resumed "
                           "run keeps its pre-roll", k, rg_model_preroll(r->m));
        if (rg_model_set_preroll(r->m, k, err, errlen) < 0)
            return -1;
    }
    if (rg_model_preroll(r->m) && r->teacher > 0) /* the option's, or --model's or the checkpoint's */
        return rg_fail(err, errlen, "--teacher %g with a pre-roll of %d: teacher forcing is not "
                       "run with a pre-roll", r->teacher, rg_model_preroll(r->m));
    r->to.causal = rg_model_config(r->m)->attention == RG_ATT_CAUSAL;
    if (dist_size() > 1) { /* every rank its slice of every batch (dist.h) */
        r->to.rank = dist_rank();
        r->to.n_ranks = dist_size();
        r->to.reduce = dist_reduce;
        r->exact_reduce = opts_get(o, "--allreduce") == NULL;
        r->to.reduce_ctx = &r->exact_reduce;
        if (r->batch < dist_size())
            return rg_fail(err, errlen, "--batch %d: fewer windows than the job's %d ranks",
                           r->batch, dist_size());
    }
    if (make_sets(r, err, errlen) < 0)
        return -1;
    if (!resume && !opts_get(o, "--model") && set_stats(r, err, errlen) < 0)
        return -1;
    if (!resume && !opts_get(o, "--model") && skip_init(o, r, err, errlen) < 0)
        return -1;
    if (!resume && set_provenance(r, o, argc, argv, err, errlen) < 0)
        return -1;
    if (r->val.n)
        rg_windows_standardize(&r->val, r->m);
    if (r->test.n)
        rg_windows_standardize(&r->test, r->m);
    if (!(r->tr = rg_trainer_new(r->m, r->batch, r->window, &r->to, err, errlen)))
        return -1;
    r->order = malloc((size_t)r->train.n * sizeof *r->order);
    r->x0 = malloc((size_t)r->batch * r->train.D * sizeof *r->x0);
    r->force = malloc((size_t)r->batch * r->window);
    if (!r->order || !r->x0 || !r->force)
        return rg_fail(err, errlen, "out of memory");
    const int Z = rg_model_config(r->m)->noise;
    if (Z && (!(r->cand = malloc((size_t)r->noise_k * r->batch * Z * sizeof *r->cand)) ||
              !(r->z = malloc((size_t)r->batch * Z * sizeof *r->z))))
        return rg_fail(err, errlen, "out of memory");
    r->shuffle.s = r->seed ^ 0x5eedULL;
    r->aug_rng.s = r->seed ^ 0xa0905eedULL;
    if (resume) {
        if (ck.n_rms != rg_trainer_rms_len(r->tr)) {
            rg_ckpt_free(&ck);
            return rg_fail(err, errlen, "%s: optimizer state does not fit the model", resume);
        }
        memcpy(rg_trainer_rms(r->tr), ck.rms, ck.n_rms * sizeof *ck.rms);
        r->first_epoch = ck.epoch;
        r->shuffle.s = ck.shuffle;
        if (ck.augment)
            r->aug_rng.s = ck.augment;
        r->best_epoch = ck.best_epoch;
        r->best_score = ck.best_score;
        rg_ckpt_free(&ck);
    }
    char curve[1024];
    const char *cp = opts_get(o, "--curve");
    if (!cp) {
        snprintf(curve, sizeof curve, "%s.curve.jsonl", r->out);
        cp = curve;
    }
    if (leader() && strcmp(cp, "none") != 0 && open_curve(r, cp, resume != NULL, err, errlen) < 0)
        return -1;
    return 0;
}

int cmd_train(int argc, char **argv)
{
    tool_opt o[] = {
        TOOL_DATA_OPTS,
        {"--model", NULL, "FILE", NULL, "start from this model (its normalization is kept)", NULL},
        {"--resume", NULL, "CKPT", NULL, "continue a run from its checkpoint (OUT.ckpt of that run)", NULL},
        {"--out", "-o", "FILE", NULL, "the trained model; the checkpoint goes to FILE.ckpt", NULL},
        {"--epochs", NULL, "N", "100", "total epochs", NULL},
        {"--batch", NULL, "B", "32", "windows per batch", NULL},
        {"--lr", NULL, "LR", "0.01", "RMSprop learning rate (the paper's)", NULL},
        {"--lr-d", NULL, "LR", "0", "the discriminator's learning rate (0: --lr)", NULL},
        {"--lr-schedule", NULL, "constant|cosine", "constant",
         "learning rate over the epochs: constant, or a cosine decay to --lr-min x LR", NULL},
        {"--lr-min", NULL, "FRAC", "0.05", "cosine: the last epoch's fraction of --lr", NULL},
        {"--warmup", NULL, "N", "0", "epochs of linear warm-up from LR/10", NULL},
        {"--rho", NULL, "R", "0.9", "RMSprop decay", NULL},
        {"--eps", NULL, "E", "1e-7", "RMSprop epsilon", NULL},
        {"--clip", NULL, "NORM", "0", "clip each step's gradient norm (0: off)", NULL},
        {"--alpha", NULL, "A", "0.01", "weight of the bone loss", NULL},
        {"--beta", NULL, "B", "0.01", "weight of the continuity loss", NULL},
        {"--gamma", NULL, "G", "1", "weight of the L1 loss", NULL},
        {"--adv", NULL, "W", "1",
         "weight of the adversarial and class terms in the generator's loss (the discriminator's "
         "own loss is unweighted)",
         NULL},
        {"--vel", NULL, "W", "0", "weight of the velocity loss (L1 on first differences; 0: off)", NULL},
        {"--speed", NULL, "W", "0",
         "weight of the speed loss (L1 on each joint's speed, whichever way it moves; 0: off)", NULL},
        {"--speed-lag", NULL, "N", "1", "frames the speed loss measures a speed over", NULL},
        {"--speed-pool", NULL, "frame|window", "frame",
         "the speed loss frame by frame, or each joint's speed summed over the window (moving as "
         "much as the real reactor did, whenever it moves; with --vel, which keeps it from buying "
         "speed with a tremble)",
         NULL},
        {"--disc-real", NULL, "recorded|despiked", "recorded",
         "the real reactions the discriminator is shown: as recorded, or through a 3-frame median "
         "(the sensor's one-frame glitches taken out, so that a generator does not win by "
         "wobbling like them)",
         NULL},
        {"--out-decay", NULL, "W", "0",
         "decoupled weight decay of the output layer alone (with --skip actor: keeps the decoder's "
         "correction of the linear reaction small; 0: off)", NULL},
        {"--guide", NULL, "W", "0",
         "weight of the guided-attention term (attention far from the concurrent actor frame costs; 0: off)",
         NULL},
        {"--guide-width", NULL, "G", "0.2", "guided attention: the free band, as a fraction of the window", NULL},
        {"--teacher", NULL, "P", "0",
         "scheduled sampling: feed the decoder B's true previous pose with probability P, "
         "decaying to 0 at the last epoch (0: its own output always, model.md)",
         NULL},
        {"--reduce", NULL, "sum|mean", "sum",
         "reconstruction terms summed over a window (docs/model.md §5) or divided by their count", NULL},
        {"--terms", NULL, "LIST", "adv,cls,bone,con,l1", "loss terms in use (ablations; vel: --vel, speed: --speed)", NULL},
        TOOL_AUGMENT_OPT,
        {"--actor-noise", NULL, "M", NULL, "std of the actor noise in metres, with --augment noise (default: 0.01)", NULL},
        {"--window", NULL, "T", "40", "frames per training window", NULL},
        {"--stride", NULL, "S", "5", "frames between window starts", NULL},
        {"--val-stride", NULL, "S", "10", "frames between validation window starts", NULL},
        {"--holdout", NULL, "SUBJECT", "0",
         "subject (hh pair, SBU fold) left out of training (0 none); the validation set unless --val",
         NULL},
        {"--val", NULL, "SUBJECT", "0",
         "subject left out of training for validation and the kept epoch (then --holdout is only "
         "reported)",
         NULL},
        {"--keep", NULL, "best|last", "best", "save the best validation epoch, or the last", NULL},
        {"--select", NULL, "afd|motion", "afd",
         "what best means: validation AFD, or AFD x (1 + |ln hand-speed ratio|)", NULL},
        {"--curve", NULL, "FILE", NULL, "training curve, a JSON line per epoch (none: off) (default: OUT.curve.jsonl)", NULL},
        {"--causal", NULL, NULL, NULL, "new model: causal attention (streaming)", NULL},
        {"--start", NULL, "zero|seeded", "zero", "new model: x̂_0 zero or B's first pose", NULL},
        {"--skeleton", NULL, "NAME", NULL, "new model: checked against the data's skeleton", NULL},
        {"--output", NULL, "absolute|residual|anchored", "absolute",
         "new model: absolute pose, residual x̂_t = x̂_{t-1} + W ĥ_t + b, or anchored "
         "x̂_t = x̂_0 + W ĥ_t + b (docs/model.md §3.5)",
         NULL},
        {"--skip", NULL, "none|actor|actor-median3", "none",
         "new model: a linear skip from the actor's motion to the pose; actor-median3 reads the "
         "actor through a causal 3-frame median, so one-frame tracking glitches do not pass "
         "through (docs/model.md §3.5)",
         NULL},
        {"--skip-init", NULL, "ridge|zero", "ridge",
         "the skip's start: the ridge fit of the reactor's motion on the actor's over the "
         "training windows (the seeded linear baseline), or 0",
         NULL},
        {"--preroll", NULL, "K", NULL,
         "zero-start models: train (and validate) with K frames of the actor's first pose run "
         "before each window, unshown, and write the model with that pre-roll (docs/model.md §3.6)",
         NULL},
        {"--disc-input", NULL, "pose|pose+velocity", "pose",
         "new model: what the discriminator reads; pose+velocity adds the reactor's frame-to-frame "
         "velocity, so that a reaction slower than real ones can be told from them (docs/model.md "
         "§4.1)",
         NULL},
        {"--noise", NULL, "Z", "0",
         "new model: a noise input of Z values, one reaction per draw (docs/model.md §3.7)", NULL},
        {"--noise-k", NULL, "K", "4",
         "noise models: draws per window, the best-reconstructing one trained (variety loss)", NULL},
        {"--he", NULL, "N", "60", "new model: encoder size per part", NULL},
        {"--ha", NULL, "N", "300", "new model: attention size", NULL},
        {"--hd", NULL, "N", "300", "new model: decoder size", NULL},
        {"--hdisc", NULL, "N", "64", "new model: discriminator size", NULL},
        {"--checkpoint-every", NULL, "K", "10", "write the checkpoint every K epochs (0: at the end)", NULL},
        {"--stop-after", NULL, "E", "0",
         "stop after epoch E with a checkpoint, to go on later with --resume (0: run to --epochs)", NULL},
        {"--seed", NULL, "S", "1", "seed of the weights, the shuffling and the augmentation", NULL},
        {"--threads", NULL, "N", "2", "threads (the batch is split between them)", NULL},
        {"--allreduce", NULL, NULL, NULL,
         "MPI jobs: sum the ranks' gradients with MPI_Allreduce (less traffic for many ranks; "
         "reproducible for a given rank count) instead of in rank order (exactly one process with "
         "as many threads)",
         NULL},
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
    if (dist_init(NULL, NULL, err, sizeof err) < 0) {
        fprintf(stderr, "reactgan: %s\n", err);
        return 1;
    }
    if (setup(o, &r, argc, argv, err, sizeof err) < 0)
        goto done;
    const char *sk = opts_get(o, "--skeleton");
    if (sk && strcmp(sk, r.ds.skeleton)) {
        snprintf(err, sizeof err, "--skeleton %s, but the data is %s", sk, r.ds.skeleton);
        goto done;
    }
    if (leader())
        fprintf(stderr, "train: %d windows of %d frames (%d validation%s), batch %d, %d threads, %zu "
                        "parameters%s\n",
                r.train.n, r.window, r.val.n, r.test.n ? ", held-out test reported" : "", r.batch,
                r.to.threads, rg_model_param_count(r.m),
                rg_augment_active(&r.aug) ? ", augmented every epoch" : "");
    if (leader() && dist_size() > 1)
        fprintf(stderr, "train: %d ranks (%s), each %d thread%s on its slice of every batch; "
                        "gradients summed by %s\n",
                dist_size(), dist_library(), r.to.threads, r.to.threads == 1 ? "" : "s",
                r.exact_reduce ? "rank order (exact)" : "MPI_Allreduce");
    if (run_epochs(&r, err, sizeof err) < 0)
        goto done;
    if (r.stopped) {
        status = 0;
        goto done;
    }
    if (leader() && r.keep_best && r.best_epoch)
        fprintf(stderr, "train: kept epoch %d (best validation %s %.4f)\n", r.best_epoch,
                r.select == SEL_AFD ? "AFD" : "motion score", r.best_score);
    if (leader())
        report_baseline(&r);
    status = 0;
done:
    if (status)
        fprintf(stderr, "reactgan: %s%s\n", dist_size() > 1 ? "rank failed: " : "", err);
    run_free(&r);
    if (status && dist_size() > 1)
        dist_abort(status); /* the other ranks would wait for this one forever */
    dist_finalize();
    return status;
}
