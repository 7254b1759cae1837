/* model_io.c -- model files (docs/model.md §7): rg_model_load,
 * rg_model_from_memory and rg_model_save over safetensors.c.
 *
 * Loading checks the whole file against the layout before it allocates the
 * parameter buffer, so that the allocation is bounded by the file's size
 * whatever sizes the file claims. */
#include "model.h"
#include "model_io.h"
#include "names.h"
#include "safetensors.h"
#include "tensor_file.h"

#include <cjson/cJSON.h>

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define RG_FORMAT "reactgan-1"

/* What the metadata says, before the model exists. */
typedef struct model_meta {
    rg_skeleton skel;
    rg_config cfg;
    char classes[RG_MAX_CLASSES][RG_NAME_LEN];
    int preroll; /* metadata "preroll", 0 when absent */
} model_meta;

/* ---- metadata ------------------------------------------------------------ */

/* 1..N names: the last label of the N + 1 is "synthesized". */
static int parse_classes(const char *json, model_meta *mm, char *err, size_t errlen)
{
    return rg_names_from_json(json, "metadata classes", 1, RG_MAX_CLASSES - 1, mm->classes,
                              &mm->cfg.n_classes, err, errlen);
}

/* One of two words, or the default when absent (dflt < 0: required). */
static int parse_choice(const st_file *f, const char *key, const char *w0, const char *w1,
                        int dflt, int *out, char *err, size_t errlen)
{
    const char *v = st_meta_get(f, key);
    char buf[80];
    if (!v && dflt >= 0)
        *out = dflt;
    else if (!v)
        return rg_fail(err, errlen, "metadata: missing %s", key);
    else if (strcmp(v, w0) == 0)
        *out = 0;
    else if (strcmp(v, w1) == 0)
        *out = 1;
    else
        return rg_fail(err, errlen, "metadata %s: \"%s\", expected %s or %s", key,
                       st_printable(v, buf, sizeof buf), w0, w1);
    return 0;
}

static int parse_fps(const st_file *f, double *fps, char *err, size_t errlen)
{
    const char *v = rg_tf_meta_need(f, "fps", err, errlen);
    if (!v)
        return -1;
    char *end, buf[80];
    errno = 0;
    *fps = strtod(v, &end);
    if (end == v || *end || errno || !isfinite(*fps))
        return rg_fail(err, errlen, "metadata fps: \"%s\" is not a number",
                       st_printable(v, buf, sizeof buf));
    return 0;
}

/* "output" (docs/model.md §3.5): absent = absolute. */
static int parse_output(const st_file *f, int *out, char *err, size_t errlen)
{
    static const char *const words[] = {"absolute", "residual", "anchored"};
    const char *v = st_meta_get(f, "output");
    char buf[80];
    *out = RG_OUTPUT_ABSOLUTE;
    if (!v)
        return 0;
    for (int i = 0; i < 3; i++)
        if (strcmp(v, words[i]) == 0) {
            *out = i;
            return 0;
        }
    return rg_fail(err, errlen, "metadata output: \"%s\", expected absolute, residual or anchored",
                   st_printable(v, buf, sizeof buf));
}

/* A decimal integer lo..hi under key (absent: *out = 0); what is expected
 * is named in the refusal ("a size 1..256"). */
static int meta_int(const st_file *f, const char *key, long lo, long hi, const char *expected,
                    int *out, char *err, size_t errlen)
{
    const char *v = st_meta_get(f, key);
    char *end, buf[80];
    *out = 0;
    if (!v)
        return 0;
    errno = 0;
    long n = strtol(v, &end, 10);
    if (end == v || *end || errno || n < lo || n > hi)
        return rg_fail(err, errlen, "metadata %s: \"%s\", expected %s %ld..%ld", key,
                       st_printable(v, buf, sizeof buf), expected, lo, hi);
    *out = (int)n;
    return 0;
}

/* "noise": the size of the noise input (docs/model.md §3.7); absent = 0. */
static int parse_noise(const st_file *f, int *noise, char *err, size_t errlen)
{
    return meta_int(f, "noise", 1, RG_MAX_NOISE, "a size", noise, err, errlen);
}

/* "skip" (docs/model.md §3.5): "actor" ORs RG_OUTPUT_ACTOR_SKIP into the
 * output, "actor-median3" that and RG_OUTPUT_SKIP_MEDIAN; absent = none. */
static int parse_skip(const st_file *f, int *output, char *err, size_t errlen)
{
    const char *v = st_meta_get(f, "skip");
    char buf[80];
    if (!v)
        return 0;
    if (strcmp(v, "actor") == 0)
        *output |= RG_OUTPUT_ACTOR_SKIP;
    else if (strcmp(v, "actor-median3") == 0)
        *output |= RG_OUTPUT_ACTOR_SKIP | RG_OUTPUT_SKIP_MEDIAN;
    else
        return rg_fail(err, errlen, "metadata skip: \"%s\", expected actor or actor-median3",
                       st_printable(v, buf, sizeof buf));
    return 0;
}

/* "disc_input" (docs/model.md §4.1): "pose+velocity" ORs
 * RG_OUTPUT_DISC_VELOCITY into the output; absent or "pose" = the paper's D. */
static int parse_disc_input(const st_file *f, int *output, char *err, size_t errlen)
{
    const char *v = st_meta_get(f, "disc_input");
    char buf[80];
    if (!v || strcmp(v, "pose") == 0)
        return 0;
    if (strcmp(v, "pose+velocity") != 0)
        return rg_fail(err, errlen, "metadata disc_input: \"%s\", expected pose or pose+velocity",
                       st_printable(v, buf, sizeof buf));
    *output |= RG_OUTPUT_DISC_VELOCITY;
    return 0;
}

/* "preroll" (docs/model.md §3.6): frames of the actor's first pose a
 * zero-start model settles on before frame 0; absent = 0. */
static int parse_preroll(const st_file *f, int start, int *preroll, char *err, size_t errlen)
{
    if (meta_int(f, "preroll", 0, RG_MAX_PREROLL, "frames", preroll, err, errlen) < 0)
        return -1;
    if (*preroll && start == RG_START_SEEDED)
        return rg_fail(err, errlen, "metadata preroll: %d frames for a seeded model (0 only)",
                       *preroll);
    return 0;
}

/* Every key write_model can write; rg_model_meta_key and the provenance
 * (rg_info_keys) are the rest. */
static const char *const model_keys[] = {"format", "skeleton", "classes", "attention", "fps",
                                         "start",  "output",   "noise",   "skip",      "disc_input",
                                         "preroll"};

int rg_model_meta_key(const char *key)
{
    for (size_t i = 0; i < sizeof model_keys / sizeof model_keys[0]; i++)
        if (strcmp(key, model_keys[i]) == 0)
            return 1;
    for (int i = 0; i < RG_INFO_KEYS; i++)
        if (strcmp(key, rg_info_keys[i]) == 0)
            return 1;
    return 0;
}

static int read_meta(const st_file *f, model_meta *mm, char *err, size_t errlen)
{
    char buf[80];
    const char *v = rg_tf_meta_need(f, "format", err, errlen);
    if (!v)
        return -1;
    if (strcmp(v, RG_FORMAT) != 0)
        return rg_fail(err, errlen, "metadata format: \"%s\", expected \"%s\"",
                       st_printable(v, buf, sizeof buf), RG_FORMAT);
    const char *skel = rg_tf_meta_need(f, "skeleton", err, errlen);
    if (!skel || rg_skeleton_from_json(skel, &mm->skel, err, errlen) < 0)
        return -1;
    const char *classes = rg_tf_meta_need(f, "classes", err, errlen);
    if (!classes || parse_classes(classes, mm, err, errlen) < 0)
        return -1;
    if (parse_choice(f, "attention", "offline", "causal", -1, &mm->cfg.attention, err, errlen) <
            0 ||
        parse_choice(f, "start", "zero", "seeded", RG_START_ZERO, &mm->cfg.start, err, errlen) <
            0 ||
        parse_output(f, &mm->cfg.output, err, errlen) < 0)
        return -1;
    if (parse_noise(f, &mm->cfg.noise, err, errlen) < 0 || parse_skip(f, &mm->cfg.output, err, errlen) < 0 ||
        parse_disc_input(f, &mm->cfg.output, err, errlen) < 0 ||
        parse_preroll(f, mm->cfg.start, &mm->preroll, err, errlen) < 0)
        return -1;
    return parse_fps(f, &mm->cfg.fps, err, errlen);
}

/* ---- sizes and shapes ---------------------------------------------------- */


/* A hidden size read off a tensor: [4H, H] when square_gates, else [H]. */
static int hidden_of(const st_file *f, const char *name, int square_gates, int *h, char *err,
                     size_t errlen)
{
    const st_tensor *t = rg_tf_tensor_need(f, name, err, errlen);
    if (!t)
        return -1;
    uint64_t H = t->ndim >= 1 ? t->shape[t->ndim - 1] : 0;
    int ok = square_gates ? t->ndim == 2 && t->shape[0] == 4 * H : t->ndim == 1;
    if (!ok || H < 1 || H > RG_MAX_HIDDEN) {
        char s[96];
        return rg_fail(err, errlen, "tensor %s: shape %s, expected %s with H in 1..%d", name,
                       rg_tf_shape_str(t->ndim, t->shape, s, sizeof s),
                       square_gates ? "[4H, H]" : "[H]", RG_MAX_HIDDEN);
    }
    *h = (int)H;
    return 0;
}

static int read_sizes(const st_file *f, rg_config *c, char *err, size_t errlen)
{
    if (hidden_of(f, "enc.part0.weight_hh", 1, &c->he, err, errlen) < 0 ||
        hidden_of(f, "att.v", 0, &c->ha, err, errlen) < 0 ||
        hidden_of(f, "dec.weight_hh", 1, &c->hd, err, errlen) < 0 ||
        hidden_of(f, "disc.fwd.weight_hh", 1, &c->hdisc, err, errlen) < 0)
        return -1;
    return 0;
}

/* Every tensor of the layout present with exactly its shape; this is where
 * sizes that disagree with each other are caught.  More tensors may follow
 * (a checkpoint's optimizer state, docs/model.md §7.5). */
static int check_layout(const st_file *f, const rg_layout *l, char *err, size_t errlen)
{
    return rg_tf_check(f, l->t, l->n_tensors, 0, err, errlen);
}

static int load_values(const st_file *f, rg_model *m, char *err, size_t errlen)
{
    return rg_tf_load(f, m->lay.t, m->lay.n_tensors, m->buf, 0, err, errlen);
}

/* The provenance keys, when present (model.h).  Provenance is advisory: a
 * value too long to keep is left out rather than failing the load. */
static int load_info(const st_file *f, rg_model *m, char *err, size_t errlen)
{
    for (int i = 0; i < RG_INFO_KEYS; i++) {
        const char *v = st_meta_get(f, rg_info_keys[i]);
        if (v && strlen(v) < RG_INFO_LEN && rg_model_set_info(m, rg_info_keys[i], v, err, errlen) < 0)
            return -1;
    }
    return 0;
}

rg_model *rg_model_from_memory(const unsigned char *buf, size_t len, char *err, size_t errlen)
{
    return rg_model_from_memory_ex(buf, len, NULL, err, errlen);
}

rg_model *rg_model_from_memory_ex(const unsigned char *buf, size_t len, rg_status *status,
                                  char *err, size_t errlen)
{
    st_file f;
    model_meta mm;
    rg_dims d;
    rg_layout lay;
    rg_model *m = NULL;
    const char *names[RG_MAX_CLASSES];
    int rc;
    memset(&mm, 0, sizeof mm);
    if (!buf) {
        rc = rg_fail(err, errlen, "no model data");
        goto out;
    }
    if ((rc = st_parse(buf, len, &f, err, errlen)) < 0)
        goto out;
    if ((rc = read_meta(&f, &mm, err, errlen)) < 0 ||
        (rc = read_sizes(&f, &mm.cfg, err, errlen)) < 0 ||
        (rc = rg_dims_make(&mm.skel, &mm.cfg, &d, err, errlen)) < 0)
        goto err;
    rg_layout_make(&d, &lay);
    if ((rc = check_layout(&f, &lay, err, errlen)) < 0)
        goto err;
    for (int k = 0; k < mm.cfg.n_classes; k++)
        names[k] = mm.classes[k];
    rg_status st;
    if (!(m = rg_model_alloc(&mm.skel, names, &mm.cfg, &st, err, errlen))) {
        rc = st;
        goto err;
    }
    m->preroll = mm.preroll;
    if ((rc = load_values(&f, m, err, errlen)) < 0 || (rc = load_info(&f, m, err, errlen)) < 0) {
        rg_model_free(m);
        m = NULL;
    }
err:
    st_free(&f);
out:
    if (status)
        *status = m ? RG_OK : (rg_status)rc;
    return m;
}

/* ---- files ----------------------------------------------------------------- */

unsigned char *rg_model_file_read(const char *path, size_t *len, char *err, size_t errlen)
{
    return rg_tf_read(path, RG_MAX_FILE, len, NULL, err, errlen);
}

rg_model *rg_model_load(const char *path, char *err, size_t errlen)
{
    return rg_model_load_ex(path, NULL, err, errlen);
}

rg_model *rg_model_load_ex(const char *path, rg_status *status, char *err, size_t errlen)
{
    char msg[512] = "";
    size_t len = 0;
    rg_status st = RG_OK;
    rg_model *m = NULL;
    if (!path) {
        st = rg_fail(err, errlen, "no model path");
        goto out;
    }
    unsigned char *buf = rg_tf_read(path, RG_MAX_FILE, &len, &st, msg, sizeof msg);
    if (buf)
        m = rg_model_from_memory_ex(buf, len, &st, msg, sizeof msg);
    free(buf);
    if (!m)
        rg_errorf(err, errlen, st, "%s: %s", path, msg);
out:
    if (status)
        *status = st;
    return m;
}

/* The shortest of %.15g and %.17g that reads back as the same double. */
static void fmt_double(char *buf, size_t n, double v)
{
    snprintf(buf, n, "%.15g", v);
    if (strtod(buf, NULL) != v)
        snprintf(buf, n, "%.17g", v);
}

static int write_model(const rg_model *m, const char *skel, const char *classes,
                       st_out_tensor *t, const rg_save_extra *x, const char *path, char *err,
                       size_t errlen)
{
    char fps[40], noise[16], preroll[16];
    const int mode = RG_OUTPUT_MODE(m->cfg.output);
    fmt_double(fps, sizeof fps, m->cfg.fps);
    snprintf(noise, sizeof noise, "%d", m->cfg.noise);
    snprintf(preroll, sizeof preroll, "%d", m->preroll);
    st_meta meta[11 + RG_INFO_KEYS + RG_SAVE_MAX_EXTRA] = {
        {"format", RG_FORMAT},
        {"skeleton", skel},
        {"classes", classes},
        {"attention", m->cfg.attention == RG_ATT_CAUSAL ? "causal" : "offline"},
        {"fps", fps},
        {"start", m->cfg.start == RG_START_SEEDED ? "seeded" : "zero"},
        {"output", mode == RG_OUTPUT_RESIDUAL   ? "residual"
                   : mode == RG_OUTPUT_ANCHORED ? "anchored"
                                                : "absolute"},
    };
    /* "output" is written only for the extensions, so that files of the
     * original contract's layout stay exactly that (docs/model.md §3.5) */
    int n_meta = mode != RG_OUTPUT_ABSOLUTE ? 7 : 6, n_t = m->lay.n_tensors;
    if (m->cfg.noise) /* likewise only for the extensions */
        meta[n_meta++] = (st_meta){"noise", noise};
    if (m->cfg.output & RG_OUTPUT_ACTOR_SKIP)
        meta[n_meta++] = (st_meta){"skip", m->cfg.output & RG_OUTPUT_SKIP_MEDIAN ? "actor-median3"
                                                                                : "actor"};
    if (m->cfg.output & RG_OUTPUT_DISC_VELOCITY)
        meta[n_meta++] = (st_meta){"disc_input", "pose+velocity"};
    if (m->preroll)
        meta[n_meta++] = (st_meta){"preroll", preroll};
    for (int i = 0; i < RG_INFO_KEYS; i++)
        if (m->info[i][0])
            meta[n_meta++] = (st_meta){rg_info_keys[i], m->info[i]};
    for (int i = 0; x && i < x->n_meta && i < RG_SAVE_MAX_EXTRA; i++)
        meta[n_meta++] = x->meta[i];
    for (int i = 0; x && i < x->n_tensors && i < RG_SAVE_MAX_EXTRA; i++)
        t[n_t++] = x->tensors[i];
    return st_write(path, meta, n_meta, t, n_t, err, errlen);
}

rg_status rg_model_save(const rg_model *m, const char *path, char *err, size_t errlen)
{
    return rg_model_save_ex(m, NULL, path, err, errlen);
}

int rg_model_save_ex(const rg_model *m, const rg_save_extra *extra, const char *path, char *err,
                     size_t errlen)
{
    if (!m || !path)
        return rg_fail(err, errlen, "no model or no path to save to");
    /* rg_skeleton_to_json also fails on an invalid skeleton: say which. */
    int rc = rg_skeleton_check(&m->skel, err, errlen);
    if (rc < 0)
        return rc;
    char *skel = rg_skeleton_to_json(&m->skel);
    char *classes = rg_names_to_json(m->classes, m->cfg.n_classes);
    float *v = NULL;
    st_out_tensor t[RG_MAX_TENSORS + RG_SAVE_MAX_EXTRA];
    if (!skel || !classes) {
        rc = rg_errorf(err, errlen, RG_ENOMEM, "out of memory for the metadata");
        goto err;
    }
    if ((rc = rg_tf_to_f32(m->lay.t, m->lay.n_tensors, m->lay.total, m->buf, &v, t, err,
                           errlen)) < 0)
        goto err;
    rc = write_model(m, skel, classes, t, extra, path, err, errlen);
err:
    free(skel);
    free(classes);
    free(v);
    return rc;
}
