/* pose_json.c -- the JSON codec of pose_json.h. */
#include "pose_json.h"

#include <limits.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* "field[i]" into buf; truncates a long field name. */
static const char *sub(char *buf, size_t cap, const char *field, int i)
{
    snprintf(buf, cap, "%s[%d]", field, i);
    return buf;
}

/* ---- parsing ----------------------------------------------------------------- */

int pj_parse_pose_lim(const cJSON *node, int joints, const char *field, const pj_limits *lim,
                      rg_real *out, pj_error *e)
{
    const cJSON *joint, *num;
    int j, k;
    size_t n;
    double max_coord = (lim != NULL && lim->max_coord > 0) ? lim->max_coord : 0;

    if (field == NULL)
        field = "pose";
    if (joints < 1 || joints > RG_MAX_JOINTS) {
        pj_fail(e, RG_EINTERNAL, "%s: bad joint count %d", field, joints);
        return -1;
    }
    if (!cJSON_IsArray(node))
        return pj_bad(e, "%s: expected a list of %d joints, got %s", field, joints,
                      pj_type_name(node));
    n = pj_list_len(node);
    if (n != (size_t)joints)
        return pj_bad(e, "%s: expected %d joints, got %zu", field, joints, n);
    j = 0;
    cJSON_ArrayForEach(joint, node) {
        if (!cJSON_IsArray(joint))
            return pj_bad(e, "%s[%d]: expected a list of 3 numbers, got %s", field, j,
                          pj_type_name(joint));
        n = pj_list_len(joint);
        if (n != 3)
            return pj_bad(e, "%s[%d]: expected 3 numbers, got %zu", field, j, n);
        k = 0;
        cJSON_ArrayForEach(num, joint) {
            rg_real v;
            int why = pj_real(num, max_coord, &v);
            if (why != PJ_REAL_OK) {
                char name[128]; /* named only on the way out: a pose is 3 J numbers */
                snprintf(name, sizeof name, "%s[%d][%d]", field, j, k);
                return pj_real_error(e, why, num, max_coord, name);
            }
            if (out != NULL)
                out[j * 3 + k] = v;
            k++;
        }
        j++;
    }
    return 0;
}

int pj_parse_pose(const cJSON *node, int joints, const char *field, rg_real *out, pj_error *e)
{
    return pj_parse_pose_lim(node, joints, field, NULL, out, e);
}

int pj_parse_sequence(const cJSON *node, int joints, const char *field, const pj_limits *lim,
                      rg_real **out, int *frames, pj_error *e)
{
    const cJSON *pose;
    char name[96];
    rg_real *buf;
    size_t per, n;
    int t;

    *out = NULL;
    *frames = 0;
    if (field == NULL)
        field = "actor";
    if (joints < 1 || joints > RG_MAX_JOINTS) {
        pj_fail(e, RG_EINTERNAL, "%s: bad joint count %d", field, joints);
        return -1;
    }
    if (node == NULL)
        return pj_bad(e, "%s: missing, expected a non-empty list of frames", field);
    if (!cJSON_IsArray(node))
        return pj_bad(e, "%s: expected a non-empty list of frames, got %s", field,
                      pj_type_name(node));
    n = pj_list_len(node);
    if (n == 0)
        return pj_bad(e, "%s: expected a non-empty list of frames", field);
    if (lim != NULL && lim->max_frames > 0 && n > (size_t)lim->max_frames) {
        pj_fail(e, RG_ERANGE, "%s: %zu frames, more than the limit of %d", field, n,
                lim->max_frames);
        return -1;
    }
    if (n > INT_MAX) {
        pj_fail(e, RG_ERANGE, "%s: %zu frames, more than the limit of %d", field, n, INT_MAX);
        return -1;
    }
    per = (size_t)joints * 3;
    if (n > SIZE_MAX / sizeof(rg_real) / per)
        return pj_fail(e, RG_ENOMEM, "%s: out of memory", field);
    buf = malloc(n * per * sizeof(rg_real));
    if (buf == NULL)
        return pj_fail(e, RG_ENOMEM, "%s: out of memory", field);
    t = 0;
    cJSON_ArrayForEach(pose, node) {
        if (pj_parse_pose_lim(pose, joints, sub(name, sizeof name, field, t), lim,
                              buf + (size_t)t * per, e) < 0) {
            free(buf);
            return -1;
        }
        t++;
    }
    *out = buf;
    *frames = (int)n;
    return 0;
}

int pj_parse_return(const cJSON *node, const char *field, int *want, pj_error *e)
{
    const cJSON *it;
    int i = 0, w = 0;

    *want = 0;
    if (field == NULL)
        field = "return";
    if (node == NULL)
        return 0;
    if (!cJSON_IsArray(node))
        return pj_bad(e, "%s: expected a list of outputs (classes, attention), got %s", field,
                      pj_type_name(node));
    cJSON_ArrayForEach(it, node) {
        if (!cJSON_IsString(it) || it->valuestring == NULL)
            return pj_bad(e, "%s[%d]: expected a string, got %s", field, i, pj_type_name(it));
        if (strcmp(it->valuestring, "classes") == 0) {
            w |= RG_WANT_CLASSES;
        } else if (strcmp(it->valuestring, "attention") == 0) {
            w |= RG_WANT_ATTENTION;
        } else {
            char q[200];
            pj_quote(q, sizeof q, it->valuestring, 40);
            return pj_bad(e, "%s[%d]: unknown output \"%s\", expected classes or attention", field,
                          i, q);
        }
        i++;
    }
    *want = w;
    return 0;
}

int pj_parse_seed(const cJSON *node, const char *field, unsigned long long *seed, pj_error *e)
{
    if (node == NULL)
        return 0;
    double d = cJSON_IsNumber(node) ? node->valuedouble : -1;
    if (!cJSON_IsNumber(node))
        return pj_bad(e, "%s: expected an integer from 0 to %llu, got %s", field, PJ_MAX_SEED,
                      pj_type_name(node));
    /* an integer in a double's exact range: the seed a client sent is the
     * seed it gets back, whatever its JSON library does with numbers */
    if (!(d >= 0 && d <= (double)PJ_MAX_SEED && d == floor(d)))
        return pj_bad(e, "%s: expected an integer from 0 to %llu, got %.17g", field, PJ_MAX_SEED,
                      d);
    *seed = (unsigned long long)d;
    return 0;
}

static int parse_samples(const cJSON *node, int *samples, pj_error *e)
{
    if (node == NULL)
        return 0;
    double d = cJSON_IsNumber(node) ? node->valuedouble : 0;
    if (!cJSON_IsNumber(node))
        return pj_bad(e, "samples: expected an integer from 1 to %d, got %s", PJ_MAX_SAMPLES,
                      pj_type_name(node));
    if (d != floor(d) || d < 1)
        return pj_bad(e, "samples: expected an integer from 1 to %d, got %.17g", PJ_MAX_SAMPLES, d);
    if (d > PJ_MAX_SAMPLES)
        return pj_bad(e, "samples: %g is more than the limit of %d reactions a request", d,
                      PJ_MAX_SAMPLES);
    *samples = (int)d;
    return 0;
}

static const struct {
    const char *name;
    double scale;
} UNITS[] = {{"m", 1.0}, {"cm", 0.01}, {"mm", 0.001}};

const char *pj_units_name(double scale)
{
    for (size_t i = 0; i < sizeof UNITS / sizeof UNITS[0]; i++)
        if (UNITS[i].scale == scale)
            return UNITS[i].name;
    return "?";
}

int pj_parse_units(const cJSON *node, double *scale, pj_error *e)
{
    char q[200];
    *scale = 1.0;
    if (node == NULL)
        return 0;
    if (!cJSON_IsString(node) || node->valuestring == NULL)
        return pj_bad(e, "units: expected \"m\", \"cm\" or \"mm\", got %s", pj_type_name(node));
    for (size_t i = 0; i < sizeof UNITS / sizeof UNITS[0]; i++)
        if (strcmp(node->valuestring, UNITS[i].name) == 0) {
            *scale = UNITS[i].scale;
            return 0;
        }
    pj_quote(q, sizeof q, node->valuestring, 32);
    return pj_bad(e, "units: expected \"m\", \"cm\" or \"mm\", got \"%s\"", q);
}

void pj_unscale_reaction(rg_reaction *r, double scale)
{
    if (r == NULL || r->reaction == NULL || scale <= 0 || scale == 1.0)
        return;
    size_t n = (size_t)r->frames * (size_t)r->joints * 3;
    for (size_t i = 0; i < n; i++)
        r->reaction[i] = (rg_real)(r->reaction[i] / scale);
}

static int cmp_real(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

int pj_check_scale(const rg_real *poses, const rg_skeleton *sk, const char *field, int units_ok,
                   pj_error *e)
{
    double len[RG_MAX_BONES];
    int n = 0;
    if (poses == NULL || sk == NULL)
        return 0;
    for (int b = 0; b < sk->n_bones && b < RG_MAX_BONES; b++) {
        const rg_real *p = poses + 3 * sk->bones[b][0], *c = poses + 3 * sk->bones[b][1];
        double dx = (double)p[0] - c[0], dy = (double)p[1] - c[1], dz = (double)p[2] - c[2];
        len[n++] = sqrt(dx * dx + dy * dy + dz * dz);
    }
    if (n == 0)
        return 0;
    qsort(len, (size_t)n, sizeof len[0], cmp_real);
    double med = len[n / 2];
    if (!(med > PJ_MAX_BONE))
        return 0;
    /* a person's bones: 0.05 to 0.6 m, their median about 0.25 m: about
     * 250 in millimetres, 25 in centimetres; 80 lies between the two */
    int mm = med > 80;
    char hint[64] = "";
    if (units_ok)
        snprintf(hint, sizeof hint, "send \"units\": \"%s\" or ", mm ? "mm" : "cm");
    return pj_bad(e,
                  "%s: bone lengths look like %s (median %.4g in frame 0, a person's are 0.05 "
                  "to 0.6 m); poses are metres: %sdivide by %s",
                  field, mm ? "millimetres" : "centimetres", med, hint, mm ? "1000" : "100");
}

int pj_parse_react_request(const char *body, size_t len, const pj_limits *lim, pj_request *out,
                           pj_error *e)
{
    cJSON *root, *it;
    const cJSON *model = NULL, *ret = NULL, *actor = NULL, *rstart = NULL, *samples = NULL,
                *seed = NULL, *units = NULL;

    memset(out, 0, sizeof *out);
    if (pj_parse_json(body, len, lim, &root, e) < 0)
        return -1;
    cJSON_ArrayForEach(it, root) {
        const cJSON **slot = NULL;
        const char *k = it->string;
        if (k == NULL)
            continue;
        if (strcmp(k, "model") == 0)
            slot = &model;
        else if (strcmp(k, "return") == 0)
            slot = &ret;
        else if (strcmp(k, "actor") == 0)
            slot = &actor;
        else if (strcmp(k, "reactor_start") == 0)
            slot = &rstart;
        else if (strcmp(k, "samples") == 0)
            slot = &samples;
        else if (strcmp(k, "seed") == 0)
            slot = &seed;
        else if (strcmp(k, "units") == 0)
            slot = &units;
        if (slot == NULL)
            continue; /* unknown keys are ignored */
        if (*slot != NULL) {
            pj_bad(e, "%s: duplicate key", k);
            cJSON_Delete(root);
            return -1;
        }
        *slot = it;
    }
    if (model != NULL && (!cJSON_IsString(model) || model->valuestring == NULL)) {
        pj_bad(e, "model: expected a string");
        cJSON_Delete(root);
        return -1;
    }
    if (pj_parse_return(ret, "return", &out->want, e) < 0 ||
        parse_samples(samples, &out->samples, e) < 0 ||
        pj_parse_seed(seed, "seed", &out->seed, e) < 0 ||
        pj_parse_units(units, &out->scale, e) < 0) {
        cJSON_Delete(root);
        memset(out, 0, sizeof *out);
        return -1;
    }
    out->root = root;
    out->model = model ? model->valuestring : NULL;
    out->actor_json = actor;
    out->reactor_start_json = rstart;
    return 0;
}

int pj_request_decode(pj_request *rq, int joints, int seeded, const pj_limits *lim,
                      pj_error *e)
{
    free(rq->actor);
    free(rq->reactor_start);
    rq->actor = rq->reactor_start = NULL;
    rq->frames = rq->joints = 0;
    if (joints < 1 || joints > RG_MAX_JOINTS) {
        pj_fail(e, RG_EINTERNAL, "model: bad joint count %d", joints);
        return -1;
    }
    /* "units": the numbers are read as sent and bounded in metres, then scaled */
    double scale = rq->scale > 0 ? rq->scale : 1.0;
    pj_limits ulim = {0};
    if (lim != NULL) {
        ulim = *lim;
        if (ulim.max_coord > 0)
            ulim.max_coord /= scale;
        lim = &ulim;
    }
    if (pj_parse_sequence(rq->actor_json, joints, "actor", lim, &rq->actor, &rq->frames, e) < 0)
        return -1;
    if (rq->reactor_start_json != NULL) {
        if (seeded == 0) {
            pj_bad(e, "reactor_start: not accepted by this model");
            goto fail;
        }
        rq->reactor_start = malloc((size_t)joints * 3 * sizeof(rg_real));
        if (rq->reactor_start == NULL) {
            pj_fail(e, RG_ENOMEM, "reactor_start: out of memory");
            goto fail;
        }
        if (pj_parse_pose_lim(rq->reactor_start_json, joints, "reactor_start", lim,
                              rq->reactor_start, e) < 0)
            goto fail;
    } else if (seeded == 1) {
        pj_bad(e, "reactor_start: required by this model, a list of %d joints", joints);
        goto fail;
    }
    if (scale != 1.0) {
        size_t n = (size_t)rq->frames * (size_t)joints * 3;
        for (size_t i = 0; i < n; i++)
            rq->actor[i] = (rg_real)(rq->actor[i] * scale);
        for (size_t i = 0; rq->reactor_start && i < (size_t)joints * 3; i++)
            rq->reactor_start[i] = (rg_real)(rq->reactor_start[i] * scale);
    }
    rq->joints = joints;
    return 0;
fail:
    free(rq->actor);
    free(rq->reactor_start);
    rq->actor = rq->reactor_start = NULL;
    rq->frames = 0;
    return -1;
}

void pj_request_free(pj_request *rq)
{
    if (rq == NULL)
        return;
    cJSON_Delete(rq->root);
    free(rq->actor);
    free(rq->reactor_start);
    memset(rq, 0, sizeof *rq);
}

/* ---- responses ---------------------------------------------------------------- */

/* What one reaction adds after "reaction": classes and realism, attention,
 * as want asks and r has them. */
static void put_outputs(pj_buf *b, const rg_reaction *r, const char *const *labels, int want)
{
    int T = r->frames, k, t;
    if ((want & RG_WANT_CLASSES) && r->probabilities != NULL && r->n_labels > 0) {
        int n = r->n_labels, best = -1;
        pj_buf_puts(b, ",\"classes\":{\"labels\":[");
        for (k = 0; k < n; k++) {
            if (k)
                pj_buf_char(b, ',');
            pj_buf_string(b, labels ? labels[k] : NULL);
        }
        pj_buf_puts(b, "],\"probabilities\":");
        pj_buf_reals(b, r->probabilities, n);
        /* the most probable real class: the last label is "synthesized" */
        for (k = 0; k < n - 1; k++)
            if (isfinite(r->probabilities[k]) &&
                (best < 0 || r->probabilities[k] > r->probabilities[best]))
                best = k;
        pj_buf_puts(b, ",\"predicted\":");
        pj_buf_string(b, best >= 0 && labels ? labels[best] : NULL);
        pj_buf_puts(b, "},\"realism\":");
        pj_buf_real(b, r->realism);
    }
    if ((want & RG_WANT_ATTENTION) && r->attention != NULL) {
        pj_buf_puts(b, ",\"attention\":[");
        for (t = 0; t < T; t++) {
            if (t)
                pj_buf_char(b, ',');
            pj_buf_reals(b, r->attention + (size_t)t * T, T);
        }
        pj_buf_char(b, ']');
    }
}

static int bad_reaction(const rg_reaction *r)
{
    return r == NULL || r->frames < 0 || r->joints < 0 ||
           (r->reaction == NULL && r->frames > 0 && r->joints > 0);
}

static void put_head(pj_buf *b, const char *model_name, const rg_reaction *r)
{
    pj_buf_puts(b, "{\"model\":");
    pj_buf_string(b, model_name);
    pj_buf_puts(b, ",\"frames\":");
    pj_buf_int(b, r->frames);
    pj_buf_puts(b, ",\"joints\":");
    pj_buf_int(b, r->joints);
}

char *pj_encode_react_response(const char *model_name, const rg_reaction *r,
                               const char *const *labels, int want, size_t *len)
{
    pj_buf b;

    if (len != NULL)
        *len = 0;
    if (bad_reaction(r))
        return NULL;
    pj_buf_init(&b);
    put_head(&b, model_name, r);
    pj_buf_puts(&b, ",\"reaction\":");
    pj_buf_poses(&b, r->reaction, r->frames, r->joints);
    put_outputs(&b, r, labels, want);
    pj_buf_char(&b, '}');
    return pj_buf_finish(&b, len);
}

char *pj_encode_react_samples(const char *model_name, const rg_reaction *r, int n,
                              const unsigned long long *seeds, const char *const *labels,
                              int want, size_t *len)
{
    pj_buf b;
    char num[32];

    if (len != NULL)
        *len = 0;
    if (n < 1 || seeds == NULL)
        return NULL;
    for (int i = 0; i < n; i++)
        if (bad_reaction(&r[i]) || r[i].frames != r[0].frames || r[i].joints != r[0].joints)
            return NULL;
    pj_buf_init(&b);
    put_head(&b, model_name, &r[0]);
    pj_buf_puts(&b, ",\"samples\":");
    pj_buf_int(&b, n);
    /* seeds are at most 2^53 - 1 (pj_parse_seed): exact as JSON numbers */
    snprintf(num, sizeof num, "%llu", seeds[0]);
    pj_buf_puts(&b, ",\"seed\":");
    pj_buf_puts(&b, num);
    pj_buf_puts(&b, ",\"reactions\":[");
    for (int i = 0; i < n; i++) {
        if (i)
            pj_buf_char(&b, ',');
        snprintf(num, sizeof num, "%llu", seeds[i]);
        pj_buf_puts(&b, "{\"seed\":");
        pj_buf_puts(&b, num);
        pj_buf_puts(&b, ",\"reaction\":");
        pj_buf_poses(&b, r[i].reaction, r[i].frames, r[i].joints);
        put_outputs(&b, &r[i], labels, want);
        pj_buf_char(&b, '}');
    }
    pj_buf_puts(&b, "]}");
    return pj_buf_finish(&b, len);
}

char *pj_encode_error(int status, const char *type, const char *message, size_t *len)
{
    pj_buf b;
    pj_buf_init(&b);
    pj_buf_puts(&b, "{\"error\":{\"code\":");
    pj_buf_int(&b, status);
    pj_buf_puts(&b, ",\"type\":");
    pj_buf_string(&b, type ? type : "error");
    pj_buf_puts(&b, ",\"message\":");
    pj_buf_string(&b, message ? message : "");
    pj_buf_puts(&b, "}}");
    return pj_buf_finish(&b, len);
}
