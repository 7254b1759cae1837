/* stream_msg.c -- the streaming wire format of stream_msg.h. */
#include "stream_msg.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---- parsing ------------------------------------------------------------------ */

/* The one child of obj called key; *dup set when it occurs twice. */
static const cJSON *field(const cJSON *obj, const char *key, int *dup)
{
    const cJSON *found = NULL, *c;
    cJSON_ArrayForEach(c, obj) {
        if (c->string && strcmp(c->string, key) == 0) {
            if (found)
                *dup = 1;
            found = c;
        }
    }
    return found;
}

void sm_msg_free(sm_msg *m)
{
    if (!m)
        return;
    cJSON_Delete(m->root);
    memset(m, 0, sizeof *m);
}

int sm_parse(const char *data, size_t len, size_t max_len, sm_msg *m, pj_error *e)
{
    pj_limits lim = {.max_body = max_len, .max_values = SM_MAX_VALUES};
    char q[400];
    memset(m, 0, sizeof *m);
    if (pj_parse_json(data, len, &lim, &m->root, e) < 0) {
        /* the parser names a body; here it is a message */
        if (e && strncmp(e->message, "body: ", 6) == 0) {
            char msg[sizeof e->message];
            snprintf(msg, sizeof msg, "%s", e->message + 6);
            pj_fail(e, e->code, "message: %s", msg);
        }
        return -1;
    }
    int dup = 0;
    const cJSON *jt = field(m->root, "type", &dup);
    if (dup)
        pj_bad(e, "type: duplicate key");
    else if (!jt)
        pj_bad(e, "type: missing, expected \"start\", \"frame\" or \"end\"");
    else if (!cJSON_IsString(jt))
        pj_bad(e, "type: expected a string: \"start\", \"frame\" or \"end\"");
    else if (strcmp(jt->valuestring, "frame") == 0)
        m->type = SM_FRAME;
    else if (strcmp(jt->valuestring, "start") == 0)
        m->type = SM_START;
    else if (strcmp(jt->valuestring, "end") == 0)
        m->type = SM_END;
    else {
        pj_quote(q, sizeof q, jt->valuestring, 64);
        pj_bad(e, "type: unknown message type \"%s\" (expected start, frame or end)", q);
    }
    if (!m->type) {
        sm_msg_free(m);
        return -1;
    }
    return 0;
}

int sm_parse_start(const sm_msg *m, sm_start *s, pj_error *e)
{
    int dup = 0;
    char q[400];
    const cJSON *root = m->root;
    const cJSON *jm = field(root, "model", &dup), *jr = field(root, "return", &dup),
                *js = field(root, "reactor_start", &dup), *je = field(root, "encoding", &dup),
                *jseed = field(root, "seed", &dup), *ju = field(root, "units", &dup);
    memset(s, 0, sizeof *s);
    if (dup)
        return pj_bad(e, "start: a key is given twice");
    if (jm && !cJSON_IsString(jm))
        return pj_bad(e, "model: expected a string");
    if (pj_parse_return(jr, "return", &s->want, e) < 0)
        return -1;
    if (je) {
        if (cJSON_IsString(je) && strcmp(je->valuestring, "json") == 0)
            s->f32 = 0;
        else if (cJSON_IsString(je) && strcmp(je->valuestring, "f32") == 0)
            s->f32 = 1;
        else if (cJSON_IsString(je)) {
            pj_quote(q, sizeof q, je->valuestring, 64);
            return pj_bad(e, "encoding: expected \"json\" or \"f32\", got \"%s\"", q);
        } else
            return pj_bad(e, "encoding: expected \"json\" or \"f32\"");
    }
    if (s->f32 && (s->want & RG_WANT_ATTENTION))
        return pj_bad(e, "return: \"attention\" is not sent in f32 encoding; use "
                         "\"encoding\":\"json\"");
    if (pj_parse_seed(jseed, "seed", &s->seed, e) < 0 || pj_parse_units(ju, &s->scale, e) < 0)
        return -1;
    s->model = jm ? jm->valuestring : NULL;
    s->reactor_start = js;
    return 0;
}

int sm_parse_frame(const sm_msg *m, int joints, double max_coord, rg_real *pose, pj_error *e)
{
    int dup = 0;
    const cJSON *jp = field(m->root, "pose", &dup);
    if (dup)
        return pj_bad(e, "pose: duplicate key");
    if (!jp)
        return pj_bad(e, "pose: missing, expected a list of %d joints", joints);
    pj_limits lim = {.max_coord = max_coord};
    return pj_parse_pose_lim(jp, joints, "pose", &lim, pose, e);
}

int sm_parse_f32(const uint8_t *data, size_t len, int joints, double max_coord, rg_real *pose,
                 pj_error *e)
{
    size_t n = (size_t)joints * 3;
    if (len != n * 4)
        return pj_bad(e, "binary frame: %zu bytes, expected %zu (%d joints x 3 float32)", len,
                      n * 4, joints);
    for (size_t i = 0; i < n; i++) {
        uint32_t u = (uint32_t)data[4 * i] | (uint32_t)data[4 * i + 1] << 8 |
                     (uint32_t)data[4 * i + 2] << 16 | (uint32_t)data[4 * i + 3] << 24;
        float f;
        memcpy(&f, &u, sizeof f);
        if (!isfinite(f))
            return pj_bad(e,
                          "binary frame: value %zu (joint %zu, coordinate %zu) is not a finite "
                          "number",
                          i, i / 3, i % 3);
        if (max_coord > 0 && fabsf(f) > (float)max_coord)
            return pj_bad(e,
                          "binary frame: value %zu (joint %zu, coordinate %zu): %.9g is out of "
                          "range, |x| <= %g",
                          i, i / 3, i % 3, (double)f, max_coord);
        pose[i] = (rg_real)f;
    }
    return 0;
}

void sm_encode_f32(const rg_real *pose, int joints, uint8_t *out)
{
    size_t n = (size_t)joints * 3;
    for (size_t i = 0; i < n; i++) {
        float f = (float)pose[i];
        uint32_t u;
        memcpy(&u, &f, sizeof u);
        out[4 * i] = (uint8_t)u;
        out[4 * i + 1] = (uint8_t)(u >> 8);
        out[4 * i + 2] = (uint8_t)(u >> 16);
        out[4 * i + 3] = (uint8_t)(u >> 24);
    }
}

/* ---- encoding ----------------------------------------------------------------- */

char *sm_encode_ready(const char *session, const char *model, int joints, double fps,
                      int max_frames, int f32, int noise, unsigned long long seed,
                      const char *units, size_t *len)
{
    char num[32];
    pj_buf b;
    pj_buf_init(&b);
    pj_buf_puts(&b, "{\"type\":\"ready\",\"session\":");
    pj_buf_string(&b, session);
    pj_buf_puts(&b, ",\"model\":");
    pj_buf_string(&b, model);
    pj_buf_puts(&b, ",\"joints\":");
    pj_buf_int(&b, joints);
    pj_buf_puts(&b, ",\"fps\":");
    pj_buf_double(&b, fps);
    pj_buf_puts(&b, ",\"max_frames\":");
    pj_buf_int(&b, max_frames);
    pj_buf_puts(&b, ",\"encoding\":");
    pj_buf_string(&b, f32 ? "f32" : "json");
    pj_buf_puts(&b, ",\"noise\":");
    pj_buf_int(&b, noise);
    snprintf(num, sizeof num, "%llu", seed); /* at most 2^53 - 1: exact in JSON */
    pj_buf_puts(&b, ",\"seed\":");
    pj_buf_puts(&b, num);
    pj_buf_puts(&b, ",\"units\":");
    pj_buf_string(&b, units ? units : "m");
    pj_buf_char(&b, '}');
    return pj_buf_finish(&b, len);
}

char *sm_encode_reaction(int t, const rg_real *pose, int joints, const rg_real *attention,
                         size_t *len)
{
    pj_buf b;
    pj_buf_init(&b);
    pj_buf_puts(&b, "{\"type\":\"reaction\",\"t\":");
    pj_buf_int(&b, t);
    pj_buf_puts(&b, ",\"pose\":");
    pj_buf_pose(&b, pose, joints);
    if (attention) {
        pj_buf_puts(&b, ",\"attention\":");
        pj_buf_reals(&b, attention, t + 1);
    }
    pj_buf_char(&b, '}');
    return pj_buf_finish(&b, len);
}

char *sm_encode_summary(int frames, const char *const *labels, int n_labels,
                        const rg_real *probabilities, rg_real realism, size_t *len)
{
    int N = n_labels - 1, best = 0; /* the last label is "synthesized" */
    for (int k = 1; k < N; k++)
        if (probabilities[k] > probabilities[best])
            best = k;
    pj_buf b;
    pj_buf_init(&b);
    pj_buf_puts(&b, "{\"type\":\"summary\",\"frames\":");
    pj_buf_int(&b, frames);
    pj_buf_puts(&b, ",\"classes\":{\"labels\":[");
    for (int k = 0; k < n_labels; k++) {
        if (k)
            pj_buf_char(&b, ',');
        pj_buf_string(&b, labels[k]);
    }
    pj_buf_puts(&b, "],\"probabilities\":");
    pj_buf_reals(&b, probabilities, n_labels);
    pj_buf_puts(&b, ",\"predicted\":");
    pj_buf_string(&b, N > 0 ? labels[best] : NULL);
    pj_buf_puts(&b, "},\"realism\":");
    pj_buf_real(&b, realism);
    pj_buf_char(&b, '}');
    return pj_buf_finish(&b, len);
}

char *sm_encode_error(int status, const char *type, const char *message, size_t *len)
{
    size_t elen;
    char *err = pj_encode_error(status, type, message, &elen); /* {"error":{...}} */
    pj_buf b;
    pj_buf_init(&b);
    pj_buf_puts(&b, "{\"type\":\"error\",");
    if (err)
        pj_buf_raw(&b, err + 1, elen - 1);
    else
        b.failed = 1;
    free(err);
    return pj_buf_finish(&b, len);
}
