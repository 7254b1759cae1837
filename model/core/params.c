/* params.c -- the parameter table of docs/model.md §7. */
#include "params.h"

#include <stdio.h>
#include <string.h>

int rg_dims_make(const rg_skeleton *s, const rg_config *c, rg_dims *d, char *err, size_t errlen)
{
    memset(d, 0, sizeof *d);
    if (c->n_classes < 1 || c->n_classes > RG_MAX_CLASSES - 1)
        return rg_fail(err, errlen, "classes: %d classes, expected 1..%d", c->n_classes,
                       RG_MAX_CLASSES - 1);
    const int h[4] = {c->he, c->ha, c->hd, c->hdisc};
    const char *hn[4] = {"he", "ha", "hd", "hdisc"};
    for (int i = 0; i < 4; i++)
        if (h[i] < 1 || h[i] > RG_MAX_HIDDEN)
            return rg_fail(err, errlen, "%s = %d, expected 1..%d", hn[i], h[i], RG_MAX_HIDDEN);
    d->J = s->n_joints;
    d->D = 3 * s->n_joints;
    d->K = s->n_parts;
    d->E = s->n_parts * c->he;
    d->N = c->n_classes;
    d->n_bones = s->n_bones;
    d->he = c->he;
    d->ha = c->ha;
    d->hd = c->hd;
    d->hdisc = c->hdisc;
    d->residual = RG_OUTPUT_MODE(c->output) == RG_OUTPUT_RESIDUAL;
    d->anchored = RG_OUTPUT_MODE(c->output) == RG_OUTPUT_ANCHORED;
    d->skip = (c->output & RG_OUTPUT_ACTOR_SKIP) != 0;
    d->skip_median = d->skip && (c->output & RG_OUTPUT_SKIP_MEDIAN) != 0;
    d->disc_vel = (c->output & RG_OUTPUT_DISC_VELOCITY) != 0;
    if (c->noise < 0 || c->noise > RG_MAX_NOISE)
        return rg_fail(err, errlen, "noise = %d, expected 0..%d", c->noise, RG_MAX_NOISE);
    d->nz = c->noise;
    for (int k = 0; k < s->n_parts; k++) {
        d->part_in[k] = 3 * s->part_len[k];
        memcpy(d->part_joint[k], s->parts[k], sizeof d->part_joint[k]);
    }
    memcpy(d->bones, s->bones, sizeof d->bones);
    return 0;
}

/* ---- tensor tables ------------------------------------------------------------ */

void rg_spec_add(rg_tensor_spec *t, int *n, size_t *total, const char *name, int rows, int cols,
                 int group)
{
    rg_tensor_spec *s = &t[(*n)++];
    snprintf(s->name, sizeof s->name, "%s", name);
    s->rows = rows;
    s->cols = cols;
    s->group = group;
    s->offset = *total;
    *total += rg_spec_numel(s);
}

void rg_spec_add_lstm(rg_tensor_spec *t, int *n, size_t *total, const char *prefix, int in,
                      int H, int group)
{
    char name[64];
    snprintf(name, sizeof name, "%s.weight_ih", prefix);
    rg_spec_add(t, n, total, name, 4 * H, in, group);
    snprintf(name, sizeof name, "%s.weight_hh", prefix);
    rg_spec_add(t, n, total, name, 4 * H, H, group);
    snprintf(name, sizeof name, "%s.bias", prefix);
    rg_spec_add(t, n, total, name, 4 * H, 0, group);
}

const rg_tensor_spec *rg_spec_find(const rg_tensor_spec *t, int n, const char *name)
{
    for (int i = 0; i < n; i++)
        if (strcmp(t[i].name, name) == 0)
            return &t[i];
    return NULL;
}

size_t rg_spec_numel(const rg_tensor_spec *s)
{
    return (size_t)s->rows * (size_t)(s->cols ? s->cols : 1);
}

rg_real *rg_spec_at(const rg_tensor_spec *t, int n, rg_real *buf, const char *name)
{
    const rg_tensor_spec *s = rg_spec_find(t, n, name);
    return s ? buf + s->offset : NULL;
}

rg_lstm_w rg_spec_lstm(const rg_tensor_spec *t, int n, rg_real *buf, const char *prefix)
{
    char ih[64], hh[64], b[64];
    snprintf(ih, sizeof ih, "%s.weight_ih", prefix);
    snprintf(hh, sizeof hh, "%s.weight_hh", prefix);
    snprintf(b, sizeof b, "%s.bias", prefix);
    return (rg_lstm_w){rg_spec_at(t, n, buf, ih), rg_spec_at(t, n, buf, hh),
                       rg_spec_at(t, n, buf, b)};
}

/* ---- the model's layout ----------------------------------------------------------- */

static void add(rg_layout *l, const char *name, int rows, int cols, int group)
{
    rg_spec_add(l->t, &l->n_tensors, &l->total, name, rows, cols, group);
}

static void add_lstm(rg_layout *l, const char *prefix, int in, int H, int group)
{
    rg_spec_add_lstm(l->t, &l->n_tensors, &l->total, prefix, in, H, group);
}

void rg_layout_make(const rg_dims *d, rg_layout *l)
{
    memset(l, 0, sizeof *l);
    l->d = *d;
    l->g_begin = 0;
    for (int k = 0; k < d->K; k++) {
        char prefix[32];
        snprintf(prefix, sizeof prefix, "enc.part%d", k);
        add_lstm(l, prefix, d->part_in[k], d->he, RG_GROUP_G);
    }
    add(l, "att.w_h", d->ha, d->E, RG_GROUP_G);
    add(l, "att.w_d", d->ha, d->hd, RG_GROUP_G);
    add(l, "att.b", d->ha, 0, RG_GROUP_G);
    add(l, "att.v", d->ha, 0, RG_GROUP_G);
    add_lstm(l, "dec", d->D + d->E, d->hd, RG_GROUP_G);
    add(l, "out.weight", d->D, d->hd, RG_GROUP_G);
    add(l, "out.bias", d->D, 0, RG_GROUP_G);
    /* the noise extension: last of G, so that a file without it keeps
     * the original contract's layout exactly (docs/model.md §7.2) */
    if (d->nz)
        add(l, "dec.weight_z", 4 * d->hd, d->nz, RG_GROUP_G);
    if (d->skip) /* likewise, after it */
        add(l, "out.weight_skip", d->D, d->D, RG_GROUP_G);
    l->g_end = l->d_begin = l->total;
    add_lstm(l, "disc.fwd", d->D, d->hdisc, RG_GROUP_D);
    add_lstm(l, "disc.bwd", d->D, d->hdisc, RG_GROUP_D);
    add(l, "disc.b.weight", 1, 2 * d->hdisc, RG_GROUP_D);
    add(l, "disc.b.bias", 1, 0, RG_GROUP_D);
    add(l, "disc.m.weight", d->N + 1, 2 * d->hdisc, RG_GROUP_D);
    add(l, "disc.m.bias", d->N + 1, 0, RG_GROUP_D);
    if (d->disc_vel) { /* the velocity input: last of D, as the noise is last of G */
        add(l, "disc.fwd.weight_vel", 4 * d->hdisc, d->D, RG_GROUP_D);
        add(l, "disc.bwd.weight_vel", 4 * d->hdisc, d->D, RG_GROUP_D);
    }
    l->d_end = l->norm_begin = l->total;
    add(l, "norm.a_mean", d->D, 0, RG_GROUP_NORM);
    add(l, "norm.a_std", d->D, 0, RG_GROUP_NORM);
    add(l, "norm.b_mean", d->D, 0, RG_GROUP_NORM);
    add(l, "norm.b_std", d->D, 0, RG_GROUP_NORM);
    add(l, "norm.bone_ref", d->n_bones, 0, RG_GROUP_NORM);
}

const rg_tensor_spec *rg_layout_find(const rg_layout *l, const char *name)
{
    return rg_spec_find(l->t, l->n_tensors, name);
}

static rg_real *at(const rg_layout *l, rg_real *buf, const char *name)
{
    return rg_spec_at(l->t, l->n_tensors, buf, name);
}

static void bind_lstm(const rg_layout *l, rg_real *buf, const char *prefix, rg_lstm_w *w)
{
    *w = rg_spec_lstm(l->t, l->n_tensors, buf, prefix);
}

void rg_weights_bind(const rg_layout *l, rg_real *buf, rg_weights *w)
{
    memset(w, 0, sizeof *w);
    for (int k = 0; k < l->d.K; k++) {
        char prefix[32];
        snprintf(prefix, sizeof prefix, "enc.part%d", k);
        bind_lstm(l, buf, prefix, &w->enc[k]);
    }
    w->att_wh = at(l, buf, "att.w_h");
    w->att_wd = at(l, buf, "att.w_d");
    w->att_b = at(l, buf, "att.b");
    w->att_v = at(l, buf, "att.v");
    bind_lstm(l, buf, "dec", &w->dec);
    w->out_w = at(l, buf, "out.weight");
    w->out_b = at(l, buf, "out.bias");
    w->dec_wz = at(l, buf, "dec.weight_z");
    w->out_skip = at(l, buf, "out.weight_skip");
    bind_lstm(l, buf, "disc.fwd", &w->disc_fwd);
    bind_lstm(l, buf, "disc.bwd", &w->disc_bwd);
    w->db_w = at(l, buf, "disc.b.weight");
    w->db_b = at(l, buf, "disc.b.bias");
    w->dm_w = at(l, buf, "disc.m.weight");
    w->dm_b = at(l, buf, "disc.m.bias");
    w->disc_fwd_wv = at(l, buf, "disc.fwd.weight_vel");
    w->disc_bwd_wv = at(l, buf, "disc.bwd.weight_vel");
    w->a_mean = at(l, buf, "norm.a_mean");
    w->a_std = at(l, buf, "norm.a_std");
    w->b_mean = at(l, buf, "norm.b_mean");
    w->b_std = at(l, buf, "norm.b_std");
    w->bone_ref = at(l, buf, "norm.bone_ref");
}
