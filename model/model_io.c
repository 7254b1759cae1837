/* model_io.c -- model files (docs/model.md §7): rg_model_load,
 * rg_model_from_memory and rg_model_save over safetensors.c.
 *
 * Loading checks the whole file against the layout before it allocates the
 * parameter buffer, so that the allocation is bounded by the file's size
 * whatever sizes the file claims. */
#include "model.h"
#include "model_io.h"
#include "safetensors.h"

#include <cjson/cJSON.h>

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#define RG_FORMAT "reactgan-1"
/* Far above any model of the contract's sizes; keeps a bad path (a device,
 * a huge file) from exhausting memory. */
#define RG_MAX_FILE ((size_t)2 << 30)

/* What the metadata says, before the model exists. */
typedef struct model_meta {
    rg_skeleton skel;
    rg_config cfg;
    char classes[RG_MAX_CLASSES][RG_NAME_LEN];
} model_meta;

/* ---- metadata ------------------------------------------------------------ */

static const char *meta_need(const st_file *f, const char *key, char *err, size_t errlen)
{
    const char *v = st_meta_get(f, key);
    if (!v)
        rg_fail(err, errlen, "metadata: missing %s", key);
    return v;
}

static int parse_classes(const char *json, model_meta *mm, char *err, size_t errlen)
{
    cJSON *a = cJSON_Parse(json);
    int rc = -1, n = cJSON_IsArray(a) ? cJSON_GetArraySize(a) : -1, k = 0;
    if (n < 0) {
        rg_fail(err, errlen, "metadata classes: not a JSON list of names");
        goto err;
    }
    if (n < 1 || n > RG_MAX_CLASSES - 1) {
        rg_fail(err, errlen, "metadata classes: %d classes, expected 1..%d", n,
                RG_MAX_CLASSES - 1);
        goto err;
    }
    for (const cJSON *v = a->child; v; v = v->next, k++) {
        size_t len = cJSON_IsString(v) ? strlen(v->valuestring) : 0;
        if (len == 0 || len >= RG_NAME_LEN) {
            rg_fail(err, errlen, "metadata classes[%d]: expected a name of 1..%d characters", k,
                    RG_NAME_LEN - 1);
            goto err;
        }
        memcpy(mm->classes[k], v->valuestring, len + 1);
    }
    mm->cfg.n_classes = n;
    rc = 0;
err:
    cJSON_Delete(a);
    return rc;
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
    const char *v = meta_need(f, "fps", err, errlen);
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

/* "noise": the size of the noise input (docs/model.md §3.7); absent = 0. */
static int parse_noise(const st_file *f, int *noise, char *err, size_t errlen)
{
    const char *v = st_meta_get(f, "noise");
    char *end, buf[80];
    *noise = 0;
    if (!v)
        return 0;
    errno = 0;
    long n = strtol(v, &end, 10);
    if (end == v || *end || errno || n < 1 || n > RG_MAX_NOISE)
        return rg_fail(err, errlen, "metadata noise: \"%s\", expected a size 1..%d",
                       st_printable(v, buf, sizeof buf), RG_MAX_NOISE);
    *noise = (int)n;
    return 0;
}

static int read_meta(const st_file *f, model_meta *mm, char *err, size_t errlen)
{
    char buf[80];
    const char *v = meta_need(f, "format", err, errlen);
    if (!v)
        return -1;
    if (strcmp(v, RG_FORMAT) != 0)
        return rg_fail(err, errlen, "metadata format: \"%s\", expected \"%s\"",
                       st_printable(v, buf, sizeof buf), RG_FORMAT);
    const char *skel = meta_need(f, "skeleton", err, errlen);
    if (!skel || rg_skeleton_from_json(skel, &mm->skel, err, errlen) < 0)
        return -1;
    const char *classes = meta_need(f, "classes", err, errlen);
    if (!classes || parse_classes(classes, mm, err, errlen) < 0)
        return -1;
    if (parse_choice(f, "attention", "offline", "causal", -1, &mm->cfg.attention, err, errlen) <
            0 ||
        parse_choice(f, "start", "zero", "seeded", RG_START_ZERO, &mm->cfg.start, err, errlen) <
            0 ||
        parse_output(f, &mm->cfg.output, err, errlen) < 0)
        return -1;
    if (parse_noise(f, &mm->cfg.noise, err, errlen) < 0)
        return -1;
    return parse_fps(f, &mm->cfg.fps, err, errlen);
}

/* ---- sizes and shapes ---------------------------------------------------- */

static const char *shape_str(const st_tensor *t, char *buf, size_t n)
{
    size_t at = (size_t)snprintf(buf, n, "[");
    for (int i = 0; i < t->ndim && at < n; i++)
        at += (size_t)snprintf(buf + at, n - at, "%s%llu", i ? ", " : "",
                               (unsigned long long)t->shape[i]);
    if (at < n)
        snprintf(buf + at, n - at, "]");
    return buf;
}

static const st_tensor *need_tensor(const st_file *f, const char *name, char *err,
                                    size_t errlen)
{
    const st_tensor *t = st_find(f, name);
    if (!t)
        rg_fail(err, errlen, "missing tensor %s", name);
    return t;
}

/* A hidden size read off a tensor: [4H, H] when square_gates, else [H]. */
static int hidden_of(const st_file *f, const char *name, int square_gates, int *h, char *err,
                     size_t errlen)
{
    const st_tensor *t = need_tensor(f, name, err, errlen);
    if (!t)
        return -1;
    uint64_t H = t->ndim >= 1 ? t->shape[t->ndim - 1] : 0;
    int ok = square_gates ? t->ndim == 2 && t->shape[0] == 4 * H : t->ndim == 1;
    if (!ok || H < 1 || H > RG_MAX_HIDDEN) {
        char s[96];
        return rg_fail(err, errlen, "tensor %s: shape %s, expected %s with H in 1..%d", name,
                       shape_str(t, s, sizeof s), square_gates ? "[4H, H]" : "[H]",
                       RG_MAX_HIDDEN);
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
 * sizes that disagree with each other are caught. */
static int check_layout(const st_file *f, const rg_layout *l, char *err, size_t errlen)
{
    for (int i = 0; i < l->n_tensors; i++) {
        const rg_tensor_spec *s = &l->t[i];
        const st_tensor *t = need_tensor(f, s->name, err, errlen);
        if (!t)
            return -1;
        st_tensor want = {.ndim = s->cols ? 2 : 1,
                          .shape = {(uint64_t)s->rows, (uint64_t)s->cols}};
        int same = t->ndim == want.ndim;
        for (int k = 0; k < want.ndim && same; k++)
            same = t->shape[k] == want.shape[k];
        if (!same) {
            char a[96], b[96];
            return rg_fail(err, errlen, "tensor %s: shape %s, expected %s", s->name,
                           shape_str(t, a, sizeof a), shape_str(&want, b, sizeof b));
        }
    }
    return 0;
}

/* Value by value: rg_real may be double, and the file's bytes are neither
 * aligned nor necessarily in the host's byte order. */
static int load_values(const st_file *f, rg_model *m, char *err, size_t errlen)
{
    for (int i = 0; i < m->lay.n_tensors; i++) {
        const rg_tensor_spec *s = &m->lay.t[i];
        const st_tensor *t = st_find(f, s->name);
        rg_real *p = m->buf + s->offset;
        for (uint64_t k = 0; k < t->numel; k++) {
            float v = st_f32_at(t, k);
            if (!isfinite(v))
                return rg_fail(err, errlen, "tensor %s: value %llu is not finite", s->name,
                               (unsigned long long)k);
            p[k] = (rg_real)v;
        }
    }
    return 0;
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
    st_file f;
    model_meta mm;
    rg_dims d;
    rg_layout lay;
    rg_model *m = NULL;
    const char *names[RG_MAX_CLASSES];
    memset(&mm, 0, sizeof mm);
    if (!buf) {
        rg_fail(err, errlen, "no model data");
        return NULL;
    }
    if (st_parse(buf, len, &f, err, errlen) < 0)
        return NULL;
    if (read_meta(&f, &mm, err, errlen) < 0 || read_sizes(&f, &mm.cfg, err, errlen) < 0 ||
        rg_dims_make(&mm.skel, &mm.cfg, &d, err, errlen) < 0)
        goto err;
    rg_layout_make(&d, &lay);
    if (check_layout(&f, &lay, err, errlen) < 0)
        goto err;
    for (int k = 0; k < mm.cfg.n_classes; k++)
        names[k] = mm.classes[k];
    if (!(m = rg_model_alloc(&mm.skel, names, &mm.cfg, err, errlen)))
        goto err;
    if (load_values(&f, m, err, errlen) < 0 || load_info(&f, m, err, errlen) < 0) {
        rg_model_free(m);
        m = NULL;
    }
err:
    st_free(&f);
    return m;
}

/* ---- files ----------------------------------------------------------------- */

unsigned char *rg_model_file_read(const char *path, size_t *len, char *err, size_t errlen)
{
    unsigned char *buf = NULL;
    struct stat sb;
    FILE *f = fopen(path, "rb");
    if (!f) {
        rg_fail(err, errlen, "%s", strerror(errno));
        return NULL;
    }
    if (fstat(fileno(f), &sb) != 0) {
        rg_fail(err, errlen, "%s", strerror(errno));
        goto err;
    }
    if (!S_ISREG(sb.st_mode) || sb.st_size < 0 || (unsigned long long)sb.st_size > RG_MAX_FILE) {
        rg_fail(err, errlen, "not a regular file of at most %zu bytes", RG_MAX_FILE);
        goto err;
    }
    *len = (size_t)sb.st_size;
    if (!(buf = malloc(*len ? *len : 1))) {
        rg_fail(err, errlen, "out of memory for %zu bytes", *len);
        goto err;
    }
    if (fread(buf, 1, *len, f) != *len || ferror(f)) {
        rg_fail(err, errlen, "read failed (%zu bytes expected)", *len);
        free(buf);
        buf = NULL;
    }
err:
    fclose(f); /* read-only: nothing to lose on a failed close */
    return buf;
}

rg_model *rg_model_load(const char *path, char *err, size_t errlen)
{
    char msg[512] = "";
    size_t len = 0;
    if (!path) {
        rg_fail(err, errlen, "no model path");
        return NULL;
    }
    unsigned char *buf = rg_model_file_read(path, &len, msg, sizeof msg);
    rg_model *m = buf ? rg_model_from_memory(buf, len, msg, sizeof msg) : NULL;
    free(buf);
    if (!m)
        rg_fail(err, errlen, "%s: %s", path, msg);
    return m;
}

/* The shortest of %.15g and %.17g that reads back as the same double. */
static void fmt_double(char *buf, size_t n, double v)
{
    snprintf(buf, n, "%.15g", v);
    if (strtod(buf, NULL) != v)
        snprintf(buf, n, "%.17g", v);
}

static char *classes_json(const rg_model *m)
{
    cJSON *a = cJSON_CreateArray();
    char *txt = NULL;
    for (int k = 0; a && k < m->cfg.n_classes; k++) {
        cJSON *s = cJSON_CreateString(m->classes[k]);
        if (!s || !cJSON_AddItemToArray(a, s)) {
            cJSON_Delete(s);
            goto err;
        }
    }
    txt = a ? cJSON_PrintUnformatted(a) : NULL;
err:
    cJSON_Delete(a);
    return txt; /* freed with cJSON_free */
}

/* The weights as F32, refusing what the loader would refuse. */
static float *to_f32(const rg_model *m, char *err, size_t errlen)
{
    float *v = malloc((m->lay.total ? m->lay.total : 1) * sizeof *v);
    if (!v) {
        rg_fail(err, errlen, "out of memory for %zu parameters", m->lay.total);
        return NULL;
    }
    for (int i = 0; i < m->lay.n_tensors; i++) {
        const rg_tensor_spec *s = &m->lay.t[i];
        size_t n = (size_t)s->rows * (size_t)(s->cols ? s->cols : 1);
        for (size_t k = 0; k < n; k++) {
            v[s->offset + k] = (float)m->buf[s->offset + k];
            if (!isfinite(v[s->offset + k])) {
                rg_fail(err, errlen, "tensor %s: value %zu is not finite as F32", s->name, k);
                free(v);
                return NULL;
            }
        }
    }
    return v;
}

static int write_model(const rg_model *m, const char *skel, const char *classes,
                       const float *v, const rg_save_extra *x, const char *path, char *err,
                       size_t errlen)
{
    char fps[40], noise[16];
    fmt_double(fps, sizeof fps, m->cfg.fps);
    snprintf(noise, sizeof noise, "%d", m->cfg.noise);
    st_meta meta[8 + RG_INFO_KEYS + RG_SAVE_MAX_EXTRA] = {
        {"format", RG_FORMAT},
        {"skeleton", skel},
        {"classes", classes},
        {"attention", m->cfg.attention == RG_ATT_CAUSAL ? "causal" : "offline"},
        {"fps", fps},
        {"start", m->cfg.start == RG_START_SEEDED ? "seeded" : "zero"},
        {"output", m->cfg.output == RG_OUTPUT_RESIDUAL   ? "residual"
                   : m->cfg.output == RG_OUTPUT_ANCHORED ? "anchored"
                                                         : "absolute"},
    };
    /* "output" is written only for the extensions, so that files of the
     * original contract's layout stay exactly that (docs/model.md §3.5) */
    int n_meta = m->cfg.output != RG_OUTPUT_ABSOLUTE ? 7 : 6, n_t = m->lay.n_tensors;
    if (m->cfg.noise) /* likewise only for the extension */
        meta[n_meta++] = (st_meta){"noise", noise};
    st_out_tensor t[RG_MAX_TENSORS + RG_SAVE_MAX_EXTRA];
    for (int i = 0; i < RG_INFO_KEYS; i++)
        if (m->info[i][0])
            meta[n_meta++] = (st_meta){rg_info_keys[i], m->info[i]};
    for (int i = 0; x && i < x->n_meta && i < RG_SAVE_MAX_EXTRA; i++)
        meta[n_meta++] = x->meta[i];
    for (int i = 0; x && i < x->n_tensors && i < RG_SAVE_MAX_EXTRA; i++)
        t[n_t++] = x->tensors[i];
    for (int i = 0; i < m->lay.n_tensors; i++) {
        const rg_tensor_spec *s = &m->lay.t[i];
        t[i] = (st_out_tensor){.name = s->name,
                               .ndim = s->cols ? 2 : 1,
                               .shape = {(uint64_t)s->rows, (uint64_t)s->cols},
                               .data = v + s->offset};
    }
    return st_write(path, meta, n_meta, t, n_t, err, errlen);
}

int rg_model_save(const rg_model *m, const char *path, char *err, size_t errlen)
{
    return rg_model_save_ex(m, NULL, path, err, errlen);
}

int rg_model_save_ex(const rg_model *m, const rg_save_extra *extra, const char *path, char *err,
                     size_t errlen)
{
    if (!m || !path)
        return rg_fail(err, errlen, "no model or no path to save to");
    /* rg_skeleton_to_json also fails on an invalid skeleton: say which. */
    if (rg_skeleton_check(&m->skel, err, errlen) < 0)
        return -1;
    char *skel = rg_skeleton_to_json(&m->skel), *classes = classes_json(m);
    float *v = NULL;
    int rc = -1;
    if (!skel || !classes) {
        rg_fail(err, errlen, "out of memory for the metadata");
        goto err;
    }
    if (!(v = to_f32(m, err, errlen)))
        goto err;
    rc = write_model(m, skel, classes, v, extra, path, err, errlen);
err:
    free(skel);
    cJSON_free(classes);
    free(v);
    return rc;
}
