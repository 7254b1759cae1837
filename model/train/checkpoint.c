/* checkpoint.c -- training checkpoints on top of the model file. */
#include "checkpoint.h"
#include "model_io.h"
#include "safetensors.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

int rg_ckpt_save(const rg_model *m, const rg_ckpt *ck, const char *path, char *err,
                 size_t errlen)
{
    char epoch[32], shuffle[32], aug[32], best_epoch[32], best_score[40];
    snprintf(epoch, sizeof epoch, "%d", ck->epoch);
    snprintf(shuffle, sizeof shuffle, "%llu", ck->shuffle);
    snprintf(aug, sizeof aug, "%llu", ck->augment);
    snprintf(best_epoch, sizeof best_epoch, "%d", ck->best_epoch);
    snprintf(best_score, sizeof best_score, "%.17g", ck->best_score);
    float *rms = malloc((ck->n_rms ? ck->n_rms : 1) * sizeof *rms);
    if (!rms)
        return rg_errorf(err, errlen, RG_ENOMEM, "out of memory for the optimizer state");
    for (size_t i = 0; i < ck->n_rms; i++)
        rms[i] = (float)ck->rms[i];
    st_meta meta[] = {{"train.epoch", epoch},           {"train.shuffle", shuffle},
                      {"train.augment", aug},           {"train.best_epoch", best_epoch},
                      {"train.best_score", best_score}};
    st_out_tensor t = {.name = "optim.rms", .ndim = 1, .shape = {ck->n_rms}, .data = rms};
    rg_save_extra x = {meta, 5, &t, 1};
    int rc = rg_model_save_ex(m, &x, path, err, errlen);
    free(rms);
    return rc;
}

void rg_ckpt_free(rg_ckpt *ck)
{
    free(ck->rms);
    memset(ck, 0, sizeof *ck);
}

static int read_state(const st_file *f, const rg_model *m, rg_ckpt *ck, char *err, size_t errlen)
{
    const char *e = st_meta_get(f, "train.epoch"), *s = st_meta_get(f, "train.shuffle");
    const st_tensor *t = st_find(f, "optim.rms");
    char *end;
    if (!e || !s || !t)
        return rg_fail(err, errlen, "not a checkpoint: train.epoch, train.shuffle or optim.rms missing");
    errno = 0;
    long ep = strtol(e, &end, 10);
    if (errno || *end || ep < 0 || ep > 100000000)
        return rg_fail(err, errlen, "train.epoch: %s is not an epoch count", e);
    ck->epoch = (int)ep;
    ck->shuffle = strtoull(s, &end, 10);
    if (errno || *end)
        return rg_fail(err, errlen, "train.shuffle: %s is not a number", s);
    const char *a = st_meta_get(f, "train.augment"), *be = st_meta_get(f, "train.best_epoch"),
               *bs = st_meta_get(f, "train.best_score");
    if (a) {
        ck->augment = strtoull(a, &end, 10);
        if (errno || *end)
            return rg_fail(err, errlen, "train.augment: %s is not a number", a);
    }
    if (be) {
        long v = strtol(be, &end, 10);
        if (errno || *end || v < 0 || v > ep)
            return rg_fail(err, errlen, "train.best_epoch: %s is not an epoch up to %ld", be, ep);
        ck->best_epoch = (int)v;
    }
    if (bs) {
        ck->best_score = strtod(bs, &end);
        if (errno || *end)
            return rg_fail(err, errlen, "train.best_score: %s is not a number", bs);
    }
    if (t->ndim != 1 || t->shape[0] != m->lay.total)
        return rg_fail(err, errlen, "tensor optim.rms: expected [%zu] values", m->lay.total);
    if (!(ck->rms = malloc((m->lay.total ? m->lay.total : 1) * sizeof *ck->rms)))
        return rg_errorf(err, errlen, RG_ENOMEM, "out of memory for the optimizer state");
    ck->n_rms = m->lay.total;
    for (size_t i = 0; i < ck->n_rms; i++)
        ck->rms[i] = st_f32_at(t, i);
    return 0;
}

/* One read of the file: the model and the optimizer state come from the
 * same bytes. */
rg_model *rg_ckpt_load(const char *path, rg_ckpt *ck, char *err, size_t errlen)
{
    char msg[512] = "";
    size_t len = 0;
    st_file f;
    memset(ck, 0, sizeof *ck);
    unsigned char *buf = rg_model_file_read(path, &len, msg, sizeof msg);
    rg_model *m = buf ? rg_model_from_memory(buf, len, msg, sizeof msg) : NULL;
    if (m) {
        if (st_parse(buf, len, &f, msg, sizeof msg) == 0) {
            if (read_state(&f, m, ck, msg, sizeof msg) < 0) {
                rg_model_free(m);
                m = NULL;
            }
            st_free(&f);
        } else {
            rg_model_free(m);
            m = NULL;
        }
    }
    free(buf);
    if (!m) {
        rg_ckpt_free(ck);
        rg_fail(err, errlen, "%s: %s", path, msg);
    }
    return m;
}
