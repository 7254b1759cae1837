/* metrics.c -- AFD and MPJPE (docs/model.md §6) over windows. */
#include "metrics.h"
#include "attention.h"
#include "generator.h"
#include "norm.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* AFD of one window of pred + off (the same offset on every joint of every
 * frame; 0 for the plain AFD): (1/T) sum_t ||pred_t + off - truth_t|| over
 * the whole pose vector. */
static double afd_moved(int T, int J, const double off[3], const rg_real *pred,
                        const rg_real *truth)
{
    double afd = 0;
    for (int t = 0; t < T; t++) {
        double frame = 0;
        for (int j = 0; j < J; j++) {
            double e2 = 0;
            for (int a = 0; a < 3; a++) {
                double e = (double)pred[(t * J + j) * 3 + a] + off[a] - truth[(t * J + j) * 3 + a];
                e2 += e * e;
            }
            frame += e2;
        }
        afd += sqrt(frame);
    }
    return T > 0 ? afd / T : 0;
}

void rg_metrics_add(rg_metrics *acc, int T, int J, const rg_real *pred, const rg_real *truth)
{
    static const double none[3] = {0, 0, 0};
    double mpjpe = 0;
    for (int t = 0; t < T; t++)
        for (int j = 0; j < J; j++) {
            double e2 = 0;
            for (int a = 0; a < 3; a++) {
                double e = (double)pred[(t * J + j) * 3 + a] - truth[(t * J + j) * 3 + a];
                e2 += e * e;
            }
            mpjpe += sqrt(e2);
        }
    acc->afd += afd_moved(T, J, none, pred, truth);
    acc->mpjpe += 1000.0 * mpjpe / ((double)T * J);
    acc->n++;
}

void rg_metrics_finish(rg_metrics *acc)
{
    if (acc->n) {
        acc->afd /= acc->n;
        acc->mpjpe /= acc->n;
    }
}

double rg_afd_placed(int T, int J, int root, const rg_real *pred, const rg_real *truth)
{
    double off[3] = {0, 0, 0};
    for (int t = 0; t < T; t++)
        for (int a = 0; a < 3; a++)
            off[a] += (double)truth[(t * J + root) * 3 + a] - pred[(t * J + root) * 3 + a];
    for (int a = 0; a < 3; a++)
        off[a] = T > 0 ? off[a] / T : 0;
    return afd_moved(T, J, off, pred, truth);
}

double rg_afd_start_placed(int T, int J, int root, const rg_real *pred, const rg_real *truth)
{
    double off[3];
    for (int a = 0; a < 3; a++)
        off[a] = T > 0 ? (double)truth[root * 3 + a] - pred[root * 3 + a] : 0;
    return afd_moved(T, J, off, pred, truth);
}

static void add_both(rg_metrics *all, rg_metrics *per_class, int label, int T, int J,
                     const rg_real *pred, const rg_real *truth)
{
    rg_metrics_add(all, T, J, pred, truth);
    if (per_class && label >= 0)
        rg_metrics_add(&per_class[label], T, J, pred, truth);
}

static void finish_all(rg_metrics *all, rg_metrics *per_class, int n_classes)
{
    rg_metrics_finish(all);
    for (int k = 0; per_class && k < n_classes; k++)
        rg_metrics_finish(&per_class[k]);
}

int rg_generate_windows(const rg_model *m, const rg_windows *w, int causal, rg_real *pred,
                        char *err, size_t errlen)
{
    return rg_generate_windows_ex(m, w, causal, pred, NULL, err, errlen);
}

int rg_generate_windows_ex(const rg_model *m, const rg_windows *w, int causal, rg_real *pred,
                           rg_real *attn, char *err, size_t errlen)
{
    return rg_generate_windows_sampled(m, w, causal, 0, pred, attn, err, errlen);
}

int rg_generate_windows_sampled(const rg_model *m, const rg_windows *w, int causal,
                                unsigned long long seed, rg_real *pred, rg_real *attn, char *err,
                                size_t errlen)
{
    const rg_dims *d = &m->lay.d;
    /* a model with a pre-roll (rg_model_set_preroll) runs K copies of each
     * window's first actor frame first, and only the T after are scored */
    const int K = m->preroll, T = w->T, TT = T + K, D = d->D, BMAX = 32, Z = d->nz;
    size_t na = gen_acts_size(d, BMAX, TT);
    rg_real *mem = malloc((na + (size_t)BMAX * TT * D + (size_t)BMAX * D + (size_t)BMAX * Z) *
                          sizeof *mem);
    if (!mem)
        return rg_fail(err, errlen, "out of memory generating %d windows", w->n);
    gen_acts a;
    gen_acts_bind(&a, d, BMAX, TT, mem);
    /* reactgan eval --precision bf16: the model's copies, as rg_react reads them */
    a.bf16 = m->precision == RG_PRECISION_BF16 ? &m->bf16 : NULL;
    a.i8 = m->precision == RG_PRECISION_INT8 ? &m->i8 : NULL;
    rg_real *xa = mem + na, *x0 = xa + (size_t)BMAX * TT * D, *z = x0 + (size_t)BMAX * D;
    for (int first = 0; first < w->n; first += BMAX) {
        int B = w->n - first < BMAX ? w->n - first : BMAX;
        rg_windows_time_major(w->a, first, B, T, K, D, xa);
        for (int b = 0; b < B; b++) {
            memcpy(x0 + (size_t)b * D, w->b + (size_t)(first + b) * T * D, D * sizeof *x0);
            /* window i of sample `seed` draws its own noise */
            if (Z)
                rg_noise_from_seed(seed ? seed * 1000003ULL + (unsigned long long)(first + b) : 0,
                                   Z, z + (size_t)b * Z);
        }
        gen_forward(&m->w, d, &a, B, TT, xa, m->cfg.start == RG_START_SEEDED ? x0 : NULL,
                    Z ? z : NULL, causal);
        for (int b = 0; b < B; b++) {
            rg_real *p = pred + (size_t)(first + b) * T * D;
            for (int t = 0; t < T; t++)
                memcpy(p + (size_t)t * D, a.xhat + ((size_t)(t + K) * B + b) * D,
                       D * sizeof *pred);
            rg_destandardize(T, D, m->w.b_mean, m->w.b_std, p, p);
            /* alpha holds row t of window b at (t * B + b) * TT */
            for (int t = 0; attn && t < T; t++)
                att_fold_preroll(K, T, a.alpha + ((size_t)(t + K) * B + b) * TT,
                                 attn + ((size_t)(first + b) * T + t) * T);
        }
    }
    free(mem);
    return 0;
}

int rg_eval_windows(const rg_model *m, const rg_windows *w, int causal, rg_metrics *all,
                    rg_metrics *per_class, char *err, size_t errlen)
{
    const rg_dims *d = &m->lay.d;
    const int T = w->T, D = d->D;
    memset(all, 0, sizeof *all);
    if (per_class)
        memset(per_class, 0, (size_t)d->N * sizeof *per_class);
    rg_real *pred = malloc(((size_t)w->n + 1) * T * D * sizeof *pred);
    if (!pred)
        return rg_fail(err, errlen, "out of memory evaluating %d windows", w->n);
    rg_real *truth = pred + (size_t)w->n * T * D;
    if (rg_generate_windows(m, w, causal, pred, err, errlen) < 0) {
        free(pred);
        return -1;
    }
    for (int i = 0; i < w->n; i++) {
        rg_destandardize(T, D, m->w.b_mean, m->w.b_std, w->b + (size_t)i * T * D, truth);
        add_both(all, per_class, w->label[i], T, d->J, pred + (size_t)i * T * D, truth);
    }
    free(pred);
    finish_all(all, per_class, d->N);
    return 0;
}

double rg_bone_error(const rg_skeleton *s, int T, const rg_real *pose, const rg_real *ref)
{
    double sum = 0;
    int J = s->n_joints;
    for (int t = 0; t < T; t++)
        for (int k = 0; k < s->n_bones; k++) {
            const rg_real *p = pose + ((size_t)t * J + s->bones[k][0]) * 3,
                          *c = pose + ((size_t)t * J + s->bones[k][1]) * 3;
            double dx = c[0] - p[0], dy = c[1] - p[1], dz = c[2] - p[2];
            sum += fabs(sqrt(dx * dx + dy * dy + dz * dz) - ref[k]);
        }
    return s->n_bones ? sum / ((double)T * s->n_bones) : 0;
}

double rg_jitter(int T, int J, const rg_real *pose)
{
    if (T < 3)
        return 0;
    double sum = 0;
    for (int t = 1; t + 1 < T; t++)
        for (int j = 0; j < J; j++) {
            double a2 = 0;
            for (int c = 0; c < 3; c++) {
                size_t i = ((size_t)t * J + j) * 3 + c;
                double acc = pose[i + 3 * J] - 2.0 * pose[i] + pose[i - 3 * J];
                a2 += acc * acc;
            }
            sum += sqrt(a2);
        }
    return sum / ((double)(T - 2) * J);
}

/* A pose held at every frame of each window: B's mean (still = 0) or the
 * window's own first frame (still = 1). */
static int eval_constant(const rg_model *m, const rg_windows *w, int still, rg_metrics *all,
                         rg_metrics *per_class, char *err, size_t errlen)
{
    const rg_dims *d = &m->lay.d;
    const int T = w->T, D = d->D;
    memset(all, 0, sizeof *all);
    if (per_class)
        memset(per_class, 0, (size_t)d->N * sizeof *per_class);
    rg_real *pred = malloc(2 * (size_t)T * D * sizeof *pred);
    if (!pred)
        return rg_fail(err, errlen, "out of memory evaluating %d windows", w->n);
    rg_real *truth = pred + (size_t)T * D;
    for (int i = 0; i < w->n; i++) {
        rg_destandardize(T, D, m->w.b_mean, m->w.b_std, w->b + (size_t)i * T * D, truth);
        for (int t = 0; t < T; t++)
            memcpy(pred + (size_t)t * D, still ? truth : m->w.b_mean, D * sizeof *pred);
        add_both(all, per_class, w->label[i], T, d->J, pred, truth);
    }
    free(pred);
    finish_all(all, per_class, d->N);
    return 0;
}

int rg_eval_mean_pose(const rg_model *m, const rg_windows *w, rg_metrics *all,
                      rg_metrics *per_class, char *err, size_t errlen)
{
    return eval_constant(m, w, 0, all, per_class, err, errlen);
}

int rg_eval_zero_velocity(const rg_model *m, const rg_windows *w, rg_metrics *all,
                          rg_metrics *per_class, char *err, size_t errlen)
{
    return eval_constant(m, w, 1, all, per_class, err, errlen);
}
