/* motion.c -- speed, hand speed, jitter and attention sharpness (motion.h). */
#include "motion.h"
#include "metrics.h"
#include "norm.h"

#include <ctype.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

double rg_speed_lag(int T, int J, const rg_real *pose, const int *joints, int n_joints, int lag)
{
    if (lag < 1 || T <= lag || n_joints < 1)
        return 0;
    double sum = 0;
    for (int t = lag; t < T; t++)
        for (int k = 0; k < n_joints; k++) {
            const rg_real *p = pose + ((size_t)t * J + joints[k]) * 3,
                          *q = p - 3 * (size_t)J * lag;
            double dx = p[0] - q[0], dy = p[1] - q[1], dz = p[2] - q[2];
            sum += sqrt(dx * dx + dy * dy + dz * dz);
        }
    return sum / ((double)(T - lag) * n_joints * lag);
}

double rg_speed(int T, int J, const rg_real *pose, const int *joints, int n_joints)
{
    return rg_speed_lag(T, J, pose, joints, n_joints, 1);
}

double rg_hand_step(int T, int J, const rg_real *pose, const int *joints, int n_joints, int t)
{
    double best = 0;
    if (t < 1 || t >= T)
        return 0;
    for (int k = 0; k < n_joints; k++) {
        const rg_real *p = pose + ((size_t)t * J + joints[k]) * 3, *q = p - 3 * (size_t)J;
        double dx = p[0] - q[0], dy = p[1] - q[1], dz = p[2] - q[2],
               d = sqrt(dx * dx + dy * dy + dz * dz);
        if (d > best)
            best = d;
    }
    return best;
}

double rg_start_step(int T, int J, const rg_real *pose, const int *joints, int n_joints)
{
    return rg_hand_step(T, J, pose, joints, n_joints, 1);
}

double rg_later_step_mean(int T, int J, const rg_real *pose, const int *joints, int n_joints)
{
    if (T < 3)
        return NAN;
    double sum = 0;
    for (int t = 2; t < T; t++)
        sum += rg_hand_step(T, J, pose, joints, n_joints, t);
    return sum / (T - 2);
}

/* The start and later steps of one window, generated and real; a window
 * without a later step (T < 3) is left out of all four sums alike. */
static void add_start(rg_motion *acc, int T, int J, const rg_real *gen, const rg_real *real,
                      const int *hands, int nh)
{
    double lg = rg_later_step_mean(T, J, gen, hands, nh),
           lr = rg_later_step_mean(T, J, real, hands, nh);
    if (!isfinite(lg) || !isfinite(lr))
        return;
    acc->start_gen += rg_start_step(T, J, gen, hands, nh);
    acc->start_real += rg_start_step(T, J, real, hands, nh);
    acc->later_gen += lg;
    acc->later_real += lr;
    acc->n_start++;
}

static int name_has_hand(const char *name)
{
    char low[RG_NAME_LEN];
    size_t i = 0;
    for (; name[i] && i + 1 < sizeof low; i++)
        low[i] = (char)tolower((unsigned char)name[i]);
    low[i] = 0;
    return strstr(low, "hand") != NULL;
}

int rg_hand_joints(const rg_skeleton *s, int *out)
{
    int n = 0;
    for (int j = 0; j < s->n_joints; j++)
        if (name_has_hand(s->joints[j]))
            out[n++] = j;
    if (n)
        return n;
    for (int k = 0; k < s->n_parts; k++) /* end effectors of the limbs */
        if (s->part_len[k] >= 3)
            out[n++] = s->parts[k][s->part_len[k] - 1];
    return n;
}

void rg_attention_sharpness(int T, int causal, const rg_real *alpha, double *entropy,
                            double *variation)
{
    double *mean = calloc((size_t)T, sizeof *mean);
    double h = 0, tv = 0;
    int rows_h = 0;
    if (!mean) { /* the measure is optional: say "not measured" */
        *entropy = *variation = NAN;
        return;
    }
    for (int t = 0; t < T; t++)
        for (int s = 0; s < T; s++)
            mean[s] += alpha[(size_t)t * T + s] / T;
    for (int t = 0; t < T; t++) {
        const rg_real *row = alpha + (size_t)t * T;
        int span = causal ? t + 1 : T;
        double ht = 0, d = 0;
        for (int s = 0; s < T; s++) {
            if (row[s] > 0)
                ht -= row[s] * log(row[s]);
            d += fabs(row[s] - mean[s]);
        }
        if (span >= 2) {
            h += ht / log((double)span);
            rows_h++;
        }
        tv += 0.5 * d;
    }
    *entropy = rows_h ? h / rows_h : NAN;
    *variation = tv / T;
    free(mean);
}

void rg_motion_add(rg_motion *acc, const rg_skeleton *s, int T, const rg_real *gen,
                   const rg_real *real, const rg_real *alpha, int causal)
{
    int J = s->n_joints, all[RG_MAX_JOINTS], hands[RG_MAX_JOINTS];
    for (int j = 0; j < J; j++)
        all[j] = j;
    int nh = rg_hand_joints(s, hands);
    acc->speed_gen += rg_speed(T, J, gen, all, J);
    acc->speed_real += rg_speed(T, J, real, all, J);
    acc->hand_gen += rg_speed(T, J, gen, hands, nh);
    acc->hand_real += rg_speed(T, J, real, hands, nh);
    acc->slow_gen += rg_speed_lag(T, J, gen, hands, nh, RG_SLOW_LAG);
    acc->slow_real += rg_speed_lag(T, J, real, hands, nh, RG_SLOW_LAG);
    acc->jitter_gen += rg_jitter(T, J, gen);
    acc->jitter_real += rg_jitter(T, J, real);
    add_start(acc, T, J, gen, real, hands, nh);
    acc->n++;
    if (alpha) {
        double e, v;
        rg_attention_sharpness(T, causal, alpha, &e, &v);
        if (isfinite(e) && isfinite(v)) {
            acc->att_entropy += e;
            acc->att_variation += v;
            acc->n_att++;
        }
    }
}

void rg_motion_merge(rg_motion *into, const rg_motion *from)
{
    into->speed_gen += from->speed_gen;
    into->speed_real += from->speed_real;
    into->hand_gen += from->hand_gen;
    into->hand_real += from->hand_real;
    into->slow_gen += from->slow_gen;
    into->slow_real += from->slow_real;
    into->jitter_gen += from->jitter_gen;
    into->jitter_real += from->jitter_real;
    into->start_gen += from->start_gen;
    into->start_real += from->start_real;
    into->later_gen += from->later_gen;
    into->later_real += from->later_real;
    into->n_start += from->n_start;
    into->att_entropy += from->att_entropy;
    into->att_variation += from->att_variation;
    into->n += from->n;
    into->n_att += from->n_att;
}

static double ratio(double a, double b) { return b > 0 ? a / b : NAN; }

double rg_motion_speed_ratio(const rg_motion *m) { return ratio(m->speed_gen, m->speed_real); }
double rg_motion_hand_ratio(const rg_motion *m) { return ratio(m->hand_gen, m->hand_real); }
double rg_motion_jitter_ratio(const rg_motion *m) { return ratio(m->jitter_gen, m->jitter_real); }
double rg_motion_slow_ratio(const rg_motion *m) { return ratio(m->slow_gen, m->slow_real); }
double rg_motion_start_ratio(const rg_motion *m) { return ratio(m->start_gen, m->start_real); }
double rg_motion_start_vs_later(const rg_motion *m) { return ratio(m->start_gen, m->later_gen); }
double rg_motion_mean(double sum, long n) { return n > 0 ? sum / n : NAN; }

int rg_validate(const rg_model *m, const rg_windows *w, int causal, rg_val_report *out,
                char *err, size_t errlen)
{
    const int T = w->T, D = w->D;
    const size_t per = (size_t)T * D;
    memset(out, 0, sizeof *out);
    rg_real *pred = malloc(((size_t)w->n * per + per) * sizeof *pred);
    rg_real *attn = malloc((size_t)w->n * T * T * sizeof *attn);
    int rc = -1;
    if (!pred || !attn) {
        rg_fail(err, errlen, "out of memory validating %d windows", w->n);
        goto done;
    }
    /* a noise model is judged by a drawn sample, what a caller asking for
     * samples gets, not by its zero-noise centre */
    if (rg_generate_windows_sampled(m, w, causal, m->lay.d.nz ? 1 : 0, pred, attn, err, errlen) <
        0)
        goto done;
    rg_real *truth = pred + (size_t)w->n * per;
    rg_metrics mm = {0};
    for (int i = 0; i < w->n; i++) {
        rg_destandardize(T, D, m->w.b_mean, m->w.b_std, w->b + i * per, truth);
        rg_metrics_add(&mm, T, D / 3, pred + i * per, truth);
        rg_motion_add(&out->motion, &m->skel, T, pred + i * per, truth,
                      attn + (size_t)i * T * T, causal);
    }
    rg_metrics_finish(&mm);
    out->afd = mm.afd;
    out->mpjpe = mm.mpjpe;
    rc = 0;
done:
    free(pred);
    free(attn);
    return rc;
}
