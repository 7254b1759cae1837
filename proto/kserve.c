/* kserve.c -- the KServe v2 infer codec of kserve.h. */
#include "kserve.h"

#include <limits.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char *const out_names[KS_N_OUTPUTS] = {"reaction", "class_probabilities",
                                                    "realism", "attention"};

#define KS_MAX_DIMS 8 /* deeper shapes are refused before anything walks them */

const char *ks_output_name(int k)
{
    return k >= 0 && k < KS_N_OUTPUTS ? out_names[k] : NULL;
}

void ks_request_free(ks_request *rq)
{
    if (!rq)
        return;
    cJSON_Delete(rq->root);
    free(rq->actor);
    free(rq->reactor_start);
    memset(rq, 0, sizeof *rq);
}

/* The protocol's binary tensor extension is not implemented: a request
 * that asks for it (the "binary_data_size" of an input, "binary_data" of
 * an output, "binary_data_output" of the request) is refused by name
 * rather than answered as if it had not asked.  f: the object's field. */
static int no_binary(const cJSON *obj, const char *f, const char *key, pj_error *e)
{
    const cJSON *par, *v;
    char pf[64];
    if (pj_member(obj, "parameters", f, &par, e) < 0)
        return -1;
    if (!par)
        return 0;
    snprintf(pf, sizeof pf, "%s%sparameters", f, f[0] ? "." : "");
    if (!cJSON_IsObject(par))
        return pj_bad(e, "%s: expected an object, got %s", pf, pj_type_name(par));
    if (pj_member(par, key, pf, &v, e) < 0)
        return -1;
    if (v && !cJSON_IsFalse(v))
        return pj_bad(e,
                      "%s.%s: the binary tensor extension is not supported; send the tensors "
                      "as JSON \"data\"",
                      pf, key);
    return 0;
}

static int parse_outputs(ks_request *rq, const cJSON *node, pj_error *e)
{
    const cJSON *it;
    int i = 0;
    if (!node) { /* absent: every output */
        for (int k = 0; k < KS_N_OUTPUTS; k++)
            rq->outputs[k] = k;
        rq->n_outputs = KS_N_OUTPUTS;
        return 0;
    }
    if (!cJSON_IsArray(node))
        return pj_bad(e, "outputs: expected a list of {\"name\": ...}, got %s", pj_type_name(node));
    cJSON_ArrayForEach(it, node) {
        const cJSON *name;
        char f[48], q[400];
        int k;
        snprintf(f, sizeof f, "outputs[%d]", i);
        if (!cJSON_IsObject(it))
            return pj_bad(e, "%s: expected an object, got %s", f, pj_type_name(it));
        if (pj_member(it, "name", f, &name, e) < 0 || no_binary(it, f, "binary_data", e) < 0)
            return -1;
        if (!cJSON_IsString(name))
            return pj_bad(e, "%s.name: expected a string, got %s", f, pj_type_name(name));
        for (k = 0; k < KS_N_OUTPUTS; k++)
            if (strcmp(name->valuestring, out_names[k]) == 0)
                break;
        if (k == KS_N_OUTPUTS) {
            pj_quote(q, sizeof q, name->valuestring, 40);
            return pj_bad(e,
                          "%s.name: unknown output \"%s\" (expected reaction, "
                          "class_probabilities, realism or attention)",
                          f, q);
        }
        int dup = 0;
        for (int j = 0; j < rq->n_outputs; j++)
            dup |= rq->outputs[j] == k;
        if (!dup) /* asking twice is harmless: answered once */
            rq->outputs[rq->n_outputs++] = k;
        i++;
    }
    if (rq->n_outputs == 0) /* an empty list means every output, as when absent */
        return parse_outputs(rq, NULL, e);
    return 0;
}

int ks_parse_infer(const char *body, size_t len, const pj_limits *lim, ks_request *out,
                   pj_error *e)
{
    const cJSON *id, *inputs, *outputs, *it;
    int i = 0;
    memset(out, 0, sizeof *out);
    out->actor_index = out->reactor_start_index = -1;
    if (pj_parse_json(body, len, lim, &out->root, e) < 0)
        return -1;
    if (pj_member(out->root, "id", "", &id, e) < 0 ||
        pj_member(out->root, "inputs", "", &inputs, e) < 0 ||
        pj_member(out->root, "outputs", "", &outputs, e) < 0 ||
        no_binary(out->root, "", "binary_data_output", e) < 0)
        goto fail;
    if (id) {
        if (!cJSON_IsString(id)) {
            pj_bad(e, "id: expected a string, got %s", pj_type_name(id));
            goto fail;
        }
        out->id = id->valuestring;
    }
    if (!inputs) {
        pj_bad(e, "inputs: missing, expected a list of tensors");
        goto fail;
    }
    if (!cJSON_IsArray(inputs)) {
        pj_bad(e, "inputs: expected a list of tensors, got %s", pj_type_name(inputs));
        goto fail;
    }
    cJSON_ArrayForEach(it, inputs) {
        const cJSON *name, *dt;
        char f[48], q[400];
        snprintf(f, sizeof f, "inputs[%d]", i);
        if (!cJSON_IsObject(it)) {
            pj_bad(e, "%s: expected an object, got %s", f, pj_type_name(it));
            goto fail;
        }
        if (pj_member(it, "name", f, &name, e) < 0 || pj_member(it, "datatype", f, &dt, e) < 0 ||
            no_binary(it, f, "binary_data_size", e) < 0)
            goto fail;
        if (!cJSON_IsString(name)) {
            pj_bad(e, "%s.name: expected a string, got %s", f, pj_type_name(name));
            goto fail;
        }
        if (!cJSON_IsString(dt)) {
            pj_bad(e, "%s.datatype: expected \"FP32\", got %s", f, pj_type_name(dt));
            goto fail;
        }
        if (strcmp(dt->valuestring, "FP32") != 0) {
            pj_quote(q, sizeof q, dt->valuestring, 40);
            pj_bad(e, "%s.datatype: expected \"FP32\", got \"%s\"", f, q);
            goto fail;
        }
        const cJSON **slot;
        int *slot_i;
        if (strcmp(name->valuestring, "actor") == 0) {
            slot = &out->actor_json;
            slot_i = &out->actor_index;
        } else if (strcmp(name->valuestring, "reactor_start") == 0) {
            slot = &out->reactor_start_json;
            slot_i = &out->reactor_start_index;
        } else {
            pj_quote(q, sizeof q, name->valuestring, 40);
            pj_bad(e, "%s.name: unknown input \"%s\" (expected actor or reactor_start)", f, q);
            goto fail;
        }
        if (*slot) {
            pj_bad(e, "%s.name: duplicate input \"%s\"", f, name->valuestring);
            goto fail;
        }
        *slot = it;
        *slot_i = i;
        i++;
    }
    if (!out->actor_json) {
        pj_bad(e, "inputs: missing the \"actor\" tensor");
        goto fail;
    }
    if (parse_outputs(out, outputs, e) < 0)
        goto fail;
    return 0;
fail:
    ks_request_free(out);
    out->actor_index = out->reactor_start_index = -1;
    return -1;
}

/* The shape of a tensor: a list of at most KS_MAX_DIMS integers >= 0. */
static int parse_shape(const cJSON *t, const char *f, long long *dims, int *nd, pj_error *e)
{
    const cJSON *shape, *it;
    int n = 0;
    if (pj_member(t, "shape", f, &shape, e) < 0)
        return -1;
    if (!shape)
        return pj_bad(e, "%s.shape: missing, expected a list of integers", f);
    if (!cJSON_IsArray(shape))
        return pj_bad(e, "%s.shape: expected a list of integers, got %s", f, pj_type_name(shape));
    cJSON_ArrayForEach(it, shape) {
        double d = it->valuedouble;
        if (n == KS_MAX_DIMS)
            return pj_bad(e, "%s.shape: more than %d dimensions", f, KS_MAX_DIMS);
        if (!cJSON_IsNumber(it))
            return pj_bad(e, "%s.shape[%d]: expected an integer >= 0, got %s", f, n,
                          pj_type_name(it));
        if (!isfinite(d) || d != floor(d))
            return pj_bad(e, "%s.shape[%d]: expected an integer >= 0, got %.9g", f, n, d);
        if (d < 0)
            return pj_bad(e, "%s.shape[%d]: %.15g is negative, expected an integer >= 0", f, n, d);
        if (d > (1 << 30))
            return pj_fail(e, RG_ERANGE, "%s.shape[%d]: %.15g is over the limit of %d", f, n, d,
                           1 << 30);
        dims[n++] = (long long)d;
    }
    *nd = n;
    return 0;
}

static void shape_text(char *out, size_t cap, const long long *dims, int nd)
{
    size_t o = 0;
    o += (size_t)snprintf(out, cap, "[");
    for (int i = 0; i < nd && o < cap; i++)
        o += (size_t)snprintf(out + o, cap - o, "%s%lld", i ? ", " : "", dims[i]);
    if (o < cap)
        snprintf(out + o, cap - o, "]");
}

/* One number into out[*pos]; field names it. */
static int number(const cJSON *n, const char *field, const pj_limits *lim, rg_real *out,
                  size_t *pos, pj_error *e)
{
    double max_coord = lim && lim->max_coord > 0 ? lim->max_coord : 0;
    int why = pj_real(n, max_coord, &out[*pos]);
    if (why != PJ_REAL_OK)
        return pj_real_error(e, why, n, max_coord, field);
    (*pos)++;
    return 0;
}

/* Nested data: at depth k a list of exactly dims[k] items; numbers at the
 * bottom.  Depth is bounded by KS_MAX_DIMS, so the recursion is too. */
static int nested(const cJSON *node, const long long *dims, int nd, int k, char *field,
                  size_t flen, const pj_limits *lim, rg_real *out, size_t *pos, pj_error *e)
{
    const cJSON *it;
    long long n = 0;
    if (k == nd)
        return number(node, field, lim, out, pos, e);
    if (!cJSON_IsArray(node))
        return pj_bad(e, "%s: expected a list of %lld items, got %s", field, dims[k],
                      pj_type_name(node));
    cJSON_ArrayForEach(it, node)
        n++;
    if (n != dims[k])
        return pj_bad(e, "%s: expected %lld items, got %lld", field, dims[k], n);
    n = 0;
    cJSON_ArrayForEach(it, node) {
        size_t len = strlen(field);
        snprintf(field + len, flen - len, "[%lld]", n);
        if (nested(it, dims, nd, k + 1, field, flen, lim, out, pos, e) < 0)
            return -1;
        field[len] = '\0';
        n++;
    }
    return 0;
}

/* A tensor of the expected shape (want[i] < 0: any size >= 1 there) into a
 * malloc'd buffer. */
static int tensor(const cJSON *t, int index, const long long *want, int nd_want,
                  const char *want_text, int frames_dim, const pj_limits *lim, rg_real **out,
                  long long *dims, pj_error *e)
{
    char f[48], got[160], field[160];
    const cJSON *data, *it;
    int nd = 0;
    size_t count = 1, pos = 0;
    rg_real *buf = NULL;
    *out = NULL;
    snprintf(f, sizeof f, "inputs[%d]", index);
    if (parse_shape(t, f, dims, &nd, e) < 0)
        return -1;
    int ok = nd == nd_want;
    for (int i = 0; ok && i < nd; i++)
        ok = want[i] < 0 ? dims[i] >= 1 : dims[i] == want[i];
    if (!ok) {
        shape_text(got, sizeof got, dims, nd);
        if (nd == nd_want && frames_dim >= 0 && dims[frames_dim] == 0) {
            int rest = 1;
            for (int i = 0; i < nd; i++)
                rest &= i == frames_dim || (want[i] < 0 ? dims[i] >= 1 : dims[i] == want[i]);
            if (rest)
                return pj_bad(e, "%s.shape: empty sequence, expected at least 1 frame", f);
        }
        if (nd == nd_want && frames_dim == 1 && dims[0] == 0)
            return pj_bad(e, "%s.shape: an empty batch, expected at least 1 actor", f);
        return pj_bad(e, "%s.shape: expected %s, got %s", f, want_text, got);
    }
    if (frames_dim >= 0 && lim && lim->max_frames > 0 && dims[frames_dim] > lim->max_frames) {
        return pj_fail(e, RG_ERANGE, "%s.shape: %lld frames, more than the limit of %d", f,
                       dims[frames_dim], lim->max_frames);
    }
    if (frames_dim == 1 && dims[0] > KS_MAX_BATCH)
        return pj_fail(e, RG_ERANGE, "%s.shape: a batch of %lld actors, more than the limit of %d",
                       f, dims[0], KS_MAX_BATCH);
    for (int i = 0; i < nd; i++)
        count *= (size_t)dims[i]; /* bounded: T <= max_frames or 2^30, J <= 32 */
    if (pj_member(t, "data", f, &data, e) < 0)
        return -1;
    if (!data)
        return pj_bad(e, "%s.data: missing, expected a list of %zu numbers", f, count);
    if (!cJSON_IsArray(data))
        return pj_bad(e, "%s.data: expected a list of numbers, got %s", f, pj_type_name(data));
    int flat = !cJSON_IsArray(data->child);
    if (flat) {
        size_t n = 0;
        cJSON_ArrayForEach(it, data)
            n++;
        if (n != count)
            return pj_bad(e, "%s.data: expected %zu numbers, got %zu", f, count, n);
    }
    if (!(buf = malloc(count * sizeof *buf))) {
        pj_fail(e, RG_ENOMEM, "%s.data: out of memory", f);
        return -1;
    }
    snprintf(field, sizeof field, "%s.data", f);
    if (flat) {
        size_t i = 0;
        cJSON_ArrayForEach(it, data) {
            snprintf(field, sizeof field, "%s.data[%zu]", f, i++);
            if (number(it, field, lim, buf, &pos, e) < 0)
                goto err;
        }
    } else if (nested(data, dims, nd, 0, field, sizeof field, lim, buf, &pos, e) < 0) {
        goto err;
    }
    *out = buf;
    return 0;
err:
    free(buf);
    return -1;
}

int ks_request_decode(ks_request *rq, int joints, int seeded, const pj_limits *lim,
                      pj_error *e)
{
    long long dims[KS_MAX_DIMS];
    char want_text[64];
    free(rq->actor);
    free(rq->reactor_start);
    rq->actor = rq->reactor_start = NULL;
    rq->frames = rq->joints = 0;
    if (joints < 1 || joints > RG_MAX_JOINTS) {
        pj_fail(e, RG_EINTERNAL, "model: bad joint count %d", joints);
        return -1;
    }
    rq->batch = rq->start_batched = 0;
    if (!rq->actor_json)
        return pj_bad(e, "inputs: missing the \"actor\" tensor");
    /* [T, J, 3], or [N, T, J, 3]: the shape's length says which */
    int nd = 0;
    char f[48];
    snprintf(f, sizeof f, "inputs[%d]", rq->actor_index);
    if (parse_shape(rq->actor_json, f, dims, &nd, e) < 0)
        return -1;
    int batched = nd == 4;
    long long want_a[4] = {-1, -1, joints, 3}, want_r[3] = {-1, joints, 3};
    if (batched)
        snprintf(want_text, sizeof want_text, "[N, T, %d, 3]", joints);
    else
        snprintf(want_text, sizeof want_text, "[T, %d, 3] or [N, T, %d, 3]", joints, joints);
    if (tensor(rq->actor_json, rq->actor_index, batched ? want_a : want_a + 1, batched ? 4 : 3,
               want_text, batched ? 1 : 0, lim, &rq->actor, dims, e) < 0)
        return -1;
    rq->batch = batched ? (int)dims[0] : 0;
    rq->frames = (int)dims[batched ? 1 : 0];
    if (rq->reactor_start_json) {
        if (seeded == 0) {
            pj_bad(e, "inputs[%d]: \"reactor_start\" is not accepted by this model",
                   rq->reactor_start_index);
            goto fail;
        }
        snprintf(f, sizeof f, "inputs[%d]", rq->reactor_start_index);
        if (parse_shape(rq->reactor_start_json, f, dims, &nd, e) < 0)
            goto fail;
        /* one start for every actor, or one each */
        rq->start_batched = batched && nd == 3;
        if (rq->start_batched) {
            want_r[0] = rq->batch;
            snprintf(want_text, sizeof want_text, "[%d, 3] or [%d, %d, 3]", joints, rq->batch,
                     joints);
        } else if (batched) {
            snprintf(want_text, sizeof want_text, "[%d, 3] or [%d, %d, 3]", joints, rq->batch,
                     joints);
        } else {
            snprintf(want_text, sizeof want_text, "[%d, 3]", joints);
        }
        if (tensor(rq->reactor_start_json, rq->reactor_start_index,
                   rq->start_batched ? want_r : want_r + 1, rq->start_batched ? 3 : 2, want_text,
                   -1, lim, &rq->reactor_start, dims, e) < 0)
            goto fail;
    } else if (seeded == 1) {
        pj_bad(e, "inputs: \"reactor_start\" [%d, 3] is required by this model", joints);
        goto fail;
    }
    rq->joints = joints;
    return 0;
fail:
    free(rq->actor);
    free(rq->reactor_start);
    rq->actor = rq->reactor_start = NULL;
    rq->frames = rq->batch = rq->start_batched = 0;
    return -1;
}

const rg_real *ks_actor(const ks_request *rq, int i)
{
    return rq->actor + (size_t)i * (size_t)rq->frames * (size_t)rq->joints * 3;
}

const rg_real *ks_reactor_start(const ks_request *rq, int i)
{
    if (!rq->reactor_start)
        return NULL;
    return rq->start_batched ? rq->reactor_start + (size_t)i * (size_t)rq->joints * 3
                             : rq->reactor_start;
}

int ks_want(const ks_request *rq)
{
    int w = 0;
    for (int i = 0; i < rq->n_outputs; i++) {
        if (rq->outputs[i] == KS_OUT_PROBABILITIES || rq->outputs[i] == KS_OUT_REALISM)
            w |= RG_WANT_CLASSES;
        if (rq->outputs[i] == KS_OUT_ATTENTION)
            w |= RG_WANT_ATTENTION;
    }
    return w;
}

/* One output tensor: shape [n?, dims...] (n when batched), data the n
 * arrays of count values at v(r[i]) one after the other. */
static int tensor_out(pj_buf *b, const char *name, int batched, int n, const long long *dims,
                      int nd, const rg_reaction *r, const rg_real *(*v)(const rg_reaction *),
                      size_t count)
{
    pj_buf_puts(b, "{\"name\":");
    pj_buf_string(b, name);
    pj_buf_puts(b, ",\"datatype\":\"FP32\",\"shape\":[");
    if (batched) {
        pj_buf_int(b, n);
        if (nd)
            pj_buf_char(b, ',');
    }
    for (int i = 0; i < nd; i++) {
        if (i)
            pj_buf_char(b, ',');
        pj_buf_int(b, dims[i]);
    }
    pj_buf_puts(b, "],\"data\":[");
    for (int i = 0; i < n; i++) {
        const rg_real *x = v(&r[i]);
        if (!x)
            return -1;
        for (size_t k = 0; k < count; k++) {
            if (i || k)
                pj_buf_char(b, ',');
            pj_buf_real(b, x[k]);
        }
    }
    pj_buf_puts(b, "]}");
    return 0;
}

static const rg_real *v_reaction(const rg_reaction *r) { return r->reaction; }
static const rg_real *v_probs(const rg_reaction *r) { return r->probabilities; }
static const rg_real *v_realism(const rg_reaction *r)
{
    return r->probabilities ? &r->realism : NULL;
}
static const rg_real *v_attention(const rg_reaction *r) { return r->attention; }

char *ks_encode_infer_response(const char *model_name, const char *version,
                               const ks_request *rq, const rg_reaction *r, int n, size_t *len)
{
    pj_buf b;
    if (!r || n < 1 || (rq->batch ? n != rq->batch : n != 1))
        return NULL;
    for (int i = 0; i < n; i++)
        if (!r[i].reaction || r[i].frames < 1 || r[i].joints < 1 ||
            r[i].frames != r[0].frames || r[i].joints != r[0].joints ||
            r[i].n_labels != r[0].n_labels)
            return NULL;
    long long T = r->frames, J = r->joints;
    int bt = rq->batch > 0;
    pj_buf_init(&b);
    pj_buf_puts(&b, "{\"model_name\":");
    pj_buf_string(&b, model_name);
    pj_buf_puts(&b, ",\"model_version\":");
    pj_buf_string(&b, version ? version : "1");
    if (rq->id) {
        pj_buf_puts(&b, ",\"id\":");
        pj_buf_string(&b, rq->id);
    }
    pj_buf_puts(&b, ",\"outputs\":[");
    for (int i = 0; i < rq->n_outputs; i++) {
        if (i)
            pj_buf_char(&b, ',');
        int rc;
        switch (rq->outputs[i]) {
        case KS_OUT_REACTION: {
            long long d[3] = {T, J, 3};
            rc = tensor_out(&b, "reaction", bt, n, d, 3, r, v_reaction, (size_t)(T * J * 3));
            break;
        }
        case KS_OUT_PROBABILITIES: {
            long long d[1] = {r->n_labels};
            rc = r->n_labels < 1 ? -1
                                 : tensor_out(&b, "class_probabilities", bt, n, d, 1, r, v_probs,
                                              (size_t)r->n_labels);
            break;
        }
        case KS_OUT_REALISM: {
            long long d[1] = {1};
            rc = tensor_out(&b, "realism", bt, n, d, 1, r, v_realism, 1);
            break;
        }
        case KS_OUT_ATTENTION: {
            long long d[2] = {T, T};
            rc = tensor_out(&b, "attention", bt, n, d, 2, r, v_attention, (size_t)(T * T));
            break;
        }
        default:
            rc = -1;
        }
        if (rc < 0)
            goto fail;
    }
    pj_buf_puts(&b, "]}");
    return pj_buf_finish(&b, len);
fail:
    pj_buf_free(&b);
    return NULL;
}
