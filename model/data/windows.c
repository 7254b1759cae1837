/* windows.c -- canonical training windows and their statistics. */
#include "windows.h"
#include "norm.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

void rg_windows_free(rg_windows *w)
{
    if (!w)
        return;
    free(w->a);
    free(w->b);
    free(w->label);
    free(w->seq);
    free(w->start);
    memset(w, 0, sizeof *w);
}

static int count_windows(const rg_dataset *ds, int T, int stride,
                         int (*keep)(int, void *), void *ctx, char *err, size_t errlen)
{
    long n = 0;
    for (int i = 0; i < ds->n; i++) {
        const rg_sequence *s = &ds->seq[i];
        if (keep && !keep(s->subject, ctx))
            continue;
        if (s->frames < T)
            return rg_fail(err, errlen, "%s: %d frames, shorter than the window of %d", s->source,
                           s->frames, T);
        n += (s->frames - T) / stride + 1;
        if (n > 10000000)
            return rg_fail(err, errlen, "more than 10 million windows; raise --stride");
    }
    return (int)n;
}

int rg_windows_make(const rg_dataset *ds, int T, int stride, int (*keep)(int subject, void *ctx),
                    void *ctx, rg_windows *out, char *err, size_t errlen)
{
    const rg_skeleton *sk = rg_skeleton_builtin(ds->skeleton);
    memset(out, 0, sizeof *out);
    if (!sk)
        return rg_fail(err, errlen, "dataset: unknown skeleton %s", ds->skeleton);
    if (T < 2 || stride < 1)
        return rg_fail(err, errlen, "window %d and stride %d: expected >= 2 and >= 1", T, stride);
    int n = count_windows(ds, T, stride, keep, ctx, err, errlen);
    if (n < 0)
        return -1;
    if (n == 0)
        return rg_fail(err, errlen, "no windows: no sequence of the selected subjects");
    int D = 3 * sk->n_joints;
    size_t per = (size_t)T * D;
    out->n = n;
    out->T = T;
    out->D = D;
    out->a = malloc((size_t)n * per * sizeof *out->a);
    out->b = malloc((size_t)n * per * sizeof *out->b);
    out->label = malloc((size_t)n * sizeof *out->label);
    out->seq = malloc((size_t)n * sizeof *out->seq);
    out->start = malloc((size_t)n * sizeof *out->start);
    if (!out->a || !out->b || !out->label || !out->seq || !out->start) {
        rg_windows_free(out);
        return rg_errorf(err, errlen, RG_ENOMEM, "out of memory for %d windows", n);
    }
    int w = 0;
    int per_class[RG_MAX_CLASSES] = {0};
    for (int i = 0; i < ds->n; i++) {
        const rg_sequence *s = &ds->seq[i];
        if (keep && !keep(s->subject, ctx))
            continue;
        for (int t0 = 0; t0 + T <= s->frames; t0 += stride, w++) {
            rg_frame f;
            const rg_real *a = s->a + (size_t)t0 * D, *b = s->b + (size_t)t0 * D;
            char why[160];
            if (rg_frame_from_pose(sk, a, &f, why, sizeof why) < 0) {
                rg_windows_free(out);
                return rg_fail(err, errlen, "%s: frame %d: %s", s->source, t0, why);
            }
            rg_frame_apply(&f, T * sk->n_joints, a, out->a + (size_t)w * per);
            rg_frame_apply(&f, T * sk->n_joints, b, out->b + (size_t)w * per);
            out->label[w] = s->label;
            out->seq[w] = i;
            out->start[w] = t0;
            if (s->label >= 0 && s->label < RG_MAX_CLASSES)
                per_class[s->label]++;
        }
    }
    for (int k = 0; k < ds->n_classes; k++)
        if (per_class[k] == 0) {
            rg_windows_free(out);
            return rg_fail(err, errlen, "class %s has no windows of %d frames", ds->classes[k], T);
        }
    return 0;
}

void rg_windows_stats(const rg_windows *w, const rg_skeleton *s, rg_model *m)
{
    size_t rows = (size_t)w->n * w->T;
    rg_moments(w->a, rows, w->D, m->w.a_mean, m->w.a_std);
    rg_moments(w->b, rows, w->D, m->w.b_mean, m->w.b_std);
    for (int k = 0; k < s->n_bones; k++) {
        int p = s->bones[k][0], c = s->bones[k][1];
        double sum = 0;
        for (size_t r = 0; r < rows; r++) {
            const rg_real *q = w->b + r * w->D;
            double dx = q[3 * c] - q[3 * p], dy = q[3 * c + 1] - q[3 * p + 1],
                   dz = q[3 * c + 2] - q[3 * p + 2];
            sum += sqrt(dx * dx + dy * dy + dz * dz);
        }
        m->w.bone_ref[k] = (rg_real)(sum / rows);
    }
}

void rg_windows_standardize(rg_windows *w, const rg_model *m)
{
    size_t rows = (size_t)w->n * w->T;
    rg_standardize((int)rows, w->D, m->w.a_mean, m->w.a_std, w->a, w->a);
    rg_standardize((int)rows, w->D, m->w.b_mean, m->w.b_std, w->b, w->b);
}

void rg_windows_time_major(const rg_real *src, int first, int n, int T, int K, int D,
                           rg_real *dst)
{
    for (int b = 0; b < n; b++)
        for (int t = 0; t < K + T; t++)
            memcpy(dst + ((size_t)t * n + b) * D,
                   src + ((size_t)(first + b) * T + (t < K ? 0 : t - K)) * D,
                   (size_t)D * sizeof *dst);
}
