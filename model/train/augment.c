/* augment.c -- random, label-preserving transforms of training windows. */
#include "augment.h"

#include <ctype.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

int rg_augment_parse(const char *list, rg_augment *o, char *err, size_t errlen)
{
    memset(o, 0, sizeof *o);
    o->warp_lo = o->warp_hi = 1;
    if (!list || !*list || strcmp(list, "none") == 0)
        return 0;
    char buf[128];
    snprintf(buf, sizeof buf, "%s", list);
    for (char *save = NULL, *tok = strtok_r(buf, ",", &save); tok;
         tok = strtok_r(NULL, ",", &save)) {
        if (strcmp(tok, "swap") == 0)
            o->swap = 1;
        else if (strcmp(tok, "mirror") == 0)
            o->mirror = 1;
        else if (strcmp(tok, "warp") == 0)
            o->warp_lo = 0.8, o->warp_hi = 1.25;
        else if (strcmp(tok, "noise") == 0)
            o->actor_noise = 0.01;
        else if (strcmp(tok, "amp") == 0)
            o->amp_lo = 0.7, o->amp_hi = 1.4;
        else if (strcmp(tok, "shift") == 0)
            o->shift = 0.15;
        else if (strcmp(tok, "scale") == 0)
            o->scale_lo = 0.9, o->scale_hi = 1.1;
        else
            return rg_fail(err, errlen,
                           "--augment: unknown transform %s (swap, mirror, warp, noise, amp, shift, "
                           "scale)",
                           tok);
    }
    return 0;
}

static int amp_on(const rg_augment *o)
{
    return o->amp_lo > 0 && o->amp_hi >= o->amp_lo && (o->amp_lo != 1 || o->amp_hi != 1);
}

static int scale_on(const rg_augment *o)
{
    return o->scale_lo > 0 && o->scale_hi >= o->scale_lo && (o->scale_lo != 1 || o->scale_hi != 1);
}

int rg_augment_active(const rg_augment *o)
{
    return o->swap || o->mirror || o->actor_noise > 0 || amp_on(o) || o->shift > 0 || scale_on(o) ||
           (o->warp_lo > 0 && (o->warp_lo != 1 || o->warp_hi != 1));
}

/* The name with its side taken out ("hand_l" -> "hand_", "LEFT_HAND" ->
 * "_HAND"), lower case; side 0 left, 1 right, -1 none. */
static int side_of(const char *name, char *stem, size_t n)
{
    size_t len = strlen(name), i;
    char low[RG_NAME_LEN];
    for (i = 0; i < len && i + 1 < sizeof low; i++)
        low[i] = (char)tolower((unsigned char)name[i]);
    low[i] = 0;
    len = i;
    snprintf(stem, n, "%s", low);
    const char *words[2] = {"left", "right"};
    for (int side = 0; side < 2; side++) {
        char *at = strstr(low, words[side]);
        if (at) {
            snprintf(stem, n, "%.*s%s", (int)(at - low), low, at + strlen(words[side]));
            return side;
        }
    }
    if (len >= 2 && low[len - 2] == '_' && (low[len - 1] == 'l' || low[len - 1] == 'r')) {
        stem[len - 1] = 0;
        return low[len - 1] == 'r';
    }
    return -1;
}

int rg_skeleton_mirror_map(const rg_skeleton *s, int *map, char *err, size_t errlen)
{
    char stem[RG_MAX_JOINTS][RG_NAME_LEN];
    int side[RG_MAX_JOINTS];
    for (int j = 0; j < s->n_joints; j++) {
        side[j] = side_of(s->joints[j], stem[j], sizeof stem[j]);
        map[j] = j;
    }
    for (int j = 0; j < s->n_joints; j++) {
        if (side[j] < 0)
            continue;
        int partner = -1;
        for (int k = 0; k < s->n_joints && partner < 0; k++)
            if (side[k] == 1 - side[j] && strcmp(stem[k], stem[j]) == 0)
                partner = k;
        if (partner < 0)
            return rg_fail(err, errlen, "skeleton %s: joint %s has no partner on the other side",
                           s->name, s->joints[j]);
        map[j] = partner;
    }
    return 0;
}

/* Pose of src [frames][J][3] at fractional frame f (linear interpolation). */
static void sample(const rg_real *src, int frames, int J, double f, rg_real *out)
{
    int i = (int)floor(f);
    if (i < 0)
        i = 0;
    if (i > frames - 1)
        i = frames - 1;
    int k = i + 1 < frames ? i + 1 : i;
    double w = f - i;
    if (w < 0)
        w = 0;
    const rg_real *p = src + (size_t)i * J * 3, *q = src + (size_t)k * J * 3;
    for (int c = 0; c < 3 * J; c++)
        out[c] = (rg_real)((1 - w) * p[c] + w * q[c]);
}

static void mirror_window(int T, int J, const int *map, rg_real *x)
{
    rg_real frame[3 * RG_MAX_JOINTS];
    for (int t = 0; t < T; t++) {
        rg_real *p = x + (size_t)t * J * 3;
        for (int j = 0; j < J; j++) {
            const rg_real *q = p + 3 * map[j];
            frame[3 * j] = -q[0];
            frame[3 * j + 1] = q[1];
            frame[3 * j + 2] = q[2];
        }
        memcpy(p, frame, (size_t)J * 3 * sizeof *p);
    }
}

/* x[t] = x[0] + g (x[t] - x[0]) for the T frames of one person. */
static void scale_motion(int T, int J, double g, rg_real *x)
{
    for (int t = 1; t < T; t++)
        for (int c = 0; c < 3 * J; c++) {
            rg_real *v = x + (size_t)t * J * 3 + c;
            *v = (rg_real)(x[c] + g * (*v - x[c]));
        }
}

/* x = root + g (x - root) over the window, root the first frame's root
 * joint: one person's body and motion scaled about where they stand. */
static void scale_body(int T, int J, int root, double g, rg_real *x)
{
    rg_real r[3] = {x[3 * root], x[3 * root + 1], x[3 * root + 2]};
    for (size_t k = 0; k < (size_t)T * J * 3; k++)
        x[k] = (rg_real)(r[k % 3] + g * (x[k] - r[k % 3]));
}

int rg_window_extract(const rg_skeleton *sk, const int *mirror_map, const rg_sequence *s,
                      int start, int T, int swap, int mirror, double rate, rg_real *a,
                      rg_real *b, char *err, size_t errlen)
{
    const int J = sk->n_joints;
    if (s->frames < 1 || T < 1)
        return rg_fail(err, errlen, "%s: no frames to take a window from", s->source);
    if (!(rate > 0))
        rate = 1;
    if ((T - 1) * rate > s->frames - 1) /* slower than the recording allows */
        rate = T > 1 ? (double)(s->frames - 1) / (T - 1) : 1;
    double first = start;
    if (first + (T - 1) * rate > s->frames - 1)
        first = s->frames - 1 - (T - 1) * rate;
    if (first < 0)
        first = 0;
    const rg_real *src_a = swap ? s->b : s->a, *src_b = swap ? s->a : s->b;
    for (int t = 0; t < T; t++) {
        sample(src_a, s->frames, J, first + t * rate, a + (size_t)t * J * 3);
        sample(src_b, s->frames, J, first + t * rate, b + (size_t)t * J * 3);
    }
    rg_frame f;
    char why[160];
    if (rg_frame_from_pose(sk, a, &f, why, sizeof why) < 0)
        return rg_fail(err, errlen, "%s: frame %d%s: %s", s->source, start,
                       swap ? " (roles swapped)" : "", why);
    rg_frame_apply(&f, T * J, a, a);
    rg_frame_apply(&f, T * J, b, b);
    if (mirror) {
        mirror_window(T, J, mirror_map, a);
        mirror_window(T, J, mirror_map, b);
    }
    return 0;
}

int rg_windows_alloc_like(const rg_windows *base, int copies, rg_windows *out, char *err,
                          size_t errlen)
{
    memset(out, 0, sizeof *out);
    size_t n = (size_t)base->n * copies, per = (size_t)base->T * base->D;
    out->a = malloc(n * per * sizeof *out->a);
    out->b = malloc(n * per * sizeof *out->b);
    out->label = malloc(n * sizeof *out->label);
    out->seq = malloc(n * sizeof *out->seq);
    out->start = malloc(n * sizeof *out->start);
    if (!out->a || !out->b || !out->label || !out->seq || !out->start) {
        rg_windows_free(out);
        return rg_fail(err, errlen, "out of memory for %zu augmented windows", n);
    }
    out->n = (int)n;
    out->T = base->T;
    out->D = base->D;
    for (size_t i = 0; i < n; i++) {
        out->label[i] = base->label[i % base->n];
        out->seq[i] = base->seq[i % base->n];
        out->start[i] = base->start[i % base->n];
    }
    return 0;
}

static int skeleton_of(const rg_dataset *ds, const rg_skeleton **sk, int *map, char *err,
                       size_t errlen)
{
    if (!(*sk = rg_skeleton_builtin(ds->skeleton)))
        return rg_fail(err, errlen, "dataset: unknown skeleton %s", ds->skeleton);
    return rg_skeleton_mirror_map(*sk, map, err, errlen);
}

int rg_windows_augment(const rg_windows *base, const rg_dataset *ds, const rg_augment *o,
                       rg_rng *rng, rg_windows *out, char *err, size_t errlen)
{
    const rg_skeleton *sk;
    int map[RG_MAX_JOINTS];
    if (skeleton_of(ds, &sk, map, err, errlen) < 0)
        return -1;
    const size_t per = (size_t)base->T * base->D;
    const int warp = o->warp_lo > 0 && o->warp_hi >= o->warp_lo && (o->warp_lo != 1 || o->warp_hi != 1);
    for (int i = 0; i < base->n; i++) {
        /* every draw is made whether or not its transform is on, so that
         * turning one on does not change the others' random stream */
        int swap = rg_rng_uniform(rng) < 0.5, mirror = rg_rng_uniform(rng) < 0.5;
        double u = rg_rng_uniform(rng);
        /* log-uniform: as likely 20% faster as 20% slower */
        double rate = warp ? exp(log(o->warp_lo) + u * (log(o->warp_hi) - log(o->warp_lo))) : 1;
        if (rg_window_extract(sk, map, &ds->seq[base->seq[i]], base->start[i], base->T,
                              o->swap && swap, o->mirror && mirror, rate, out->a + i * per,
                              out->b + i * per, err, errlen) < 0)
            return -1;
        if (amp_on(o)) {
            /* drawn only when on, after the others: the recipes without
             * it keep their random stream, and so their bits */
            double g = exp(log(o->amp_lo) + rg_rng_uniform(rng) * (log(o->amp_hi) - log(o->amp_lo)));
            scale_motion(base->T, base->D / 3, g, out->a + i * per);
            scale_motion(base->T, base->D / 3, g, out->b + i * per);
        }
        if (o->shift > 0) { /* the reactor elsewhere on the floor */
            double dx = o->shift * rg_rng_normal(rng), dz = o->shift * rg_rng_normal(rng);
            for (size_t k = 0; k < per; k += 3) {
                out->b[i * per + k] += (rg_real)dx;
                out->b[i * per + k + 2] += (rg_real)dz;
            }
        }
        if (scale_on(o))
            for (int p = 0; p < 2; p++) {
                double g = o->scale_lo + rg_rng_uniform(rng) * (o->scale_hi - o->scale_lo);
                scale_body(base->T, base->D / 3, sk->root, g, (p ? out->b : out->a) + i * per);
            }
        for (size_t k = 0; o->actor_noise > 0 && k < per; k++)
            out->a[i * per + k] += (rg_real)(o->actor_noise * rg_rng_normal(rng));
    }
    return 0;
}

int rg_windows_variants(const rg_windows *base, const rg_dataset *ds, const rg_augment *o,
                        rg_windows *out, char *err, size_t errlen)
{
    const rg_skeleton *sk;
    int map[RG_MAX_JOINTS];
    if (skeleton_of(ds, &sk, map, err, errlen) < 0)
        return -1;
    int copies = (o->swap ? 2 : 1) * (o->mirror ? 2 : 1);
    if (rg_windows_alloc_like(base, copies, out, err, errlen) < 0)
        return -1;
    const size_t per = (size_t)base->T * base->D;
    for (int c = 0; c < copies; c++) {
        int swap = o->swap && (c & 1), mirror = o->mirror && (o->swap ? c >> 1 : c);
        for (int i = 0; i < base->n; i++) {
            size_t w = (size_t)c * base->n + i;
            if (rg_window_extract(sk, map, &ds->seq[base->seq[i]], base->start[i], base->T, swap,
                                  mirror, 1, out->a + w * per, out->b + w * per, err, errlen) < 0) {
                rg_windows_free(out);
                return -1;
            }
        }
    }
    return 0;
}
