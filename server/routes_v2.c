/* routes_v2.c -- the KServe v2 (Open Inference Protocol) subset of
 * docs/api.md; the tensor codec is proto/kserve.c. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <microhttpd.h>

#include "kserve.h"
#include "metrics.h"
#include "routes.h"

static const char JSON[] = "application/json";

static void reply_text(http_req *rq, int status, const char *txt)
{
    rd_reply(rq, status, JSON, strdup(txt), strlen(txt));
}

void v2_server(http_req *rq)
{
    reply_text(rq, 200, "{\"name\":\"reactd\",\"version\":\"" RG_VERSION "\",\"extensions\":[]}");
}

void v2_live(http_req *rq)
{
    reply_text(rq, 200, "{\"live\":true}");
}

void v2_ready(http_req *rq)
{
    if (atomic_load(&rq->srv->draining))
        reply_text(rq, 503, "{\"ready\":false}");
    else
        reply_text(rq, 200, "{\"ready\":true}");
}

static void tensor_meta(pj_buf *b, const char *name, const long long *dims, int nd)
{
    pj_buf_puts(b, "{\"name\":");
    pj_buf_string(b, name);
    pj_buf_puts(b, ",\"datatype\":\"FP32\",\"shape\":[");
    for (int i = 0; i < nd; i++) {
        if (i)
            pj_buf_char(b, ',');
        pj_buf_int(b, dims[i]);
    }
    pj_buf_puts(b, "]}");
}

/* The model of the path, referenced, or NULL with the 404 answered: an
 * unknown name, or a {version} (/versions/{v}) other than the one loaded
 * (a reload replaces a version; the old one is not served). */
static reg_model *path_model(http_req *rq)
{
    reg_model *v = reg_acquire(rq->srv->reg, rq->param);
    char ver[32], q[400];
    if (!v) {
        rd_unknown_model(rq, rq->param);
        return NULL;
    }
    snprintf(ver, sizeof ver, "%lu", v->generation);
    if (rq->param2[0] && strcmp(rq->param2, ver) != 0) {
        rd_quote(q, sizeof q, rq->param2);
        rd_error(rq, RD_E_NOT_FOUND, "model %s: no version \"%s\" (the loaded version is %s)",
                 v->name, q, ver);
        reg_release(v);
        return NULL;
    }
    rq->met_model = met_model_id(v->name);
    return v;
}

/* Model metadata as the protocol writes it: name, versions, platform,
 * inputs and outputs with name, datatype and shape (-1: any size).  The
 * actor's shape is the unbatched one; [N, T, J, 3] is taken too (the
 * protocol's metadata has one shape per tensor). */
void v2_model(http_req *rq)
{
    reg_model *v = path_model(rq);
    pj_buf b;
    size_t len;
    char ver[32];
    if (!v)
        return;
    const rg_config *c = rg_model_config(v->m);
    long long J = rg_model_skeleton(v->m)->n_joints;
    snprintf(ver, sizeof ver, "%lu", v->generation);
    pj_buf_init(&b);
    pj_buf_puts(&b, "{\"name\":");
    pj_buf_string(&b, v->name);
    pj_buf_puts(&b, ",\"versions\":[");
    pj_buf_string(&b, ver);
    pj_buf_puts(&b, "],\"platform\":\"reactd\",\"inputs\":[");
    long long actor[3] = {-1, J, 3}, start[2] = {J, 3};
    tensor_meta(&b, "actor", actor, 3);
    if (c->start == RG_START_SEEDED) {
        pj_buf_char(&b, ',');
        tensor_meta(&b, "reactor_start", start, 2);
    }
    long long probs[1] = {c->n_classes + 1}, one[1] = {1}, att[2] = {-1, -1};
    pj_buf_puts(&b, "],\"outputs\":[");
    tensor_meta(&b, "reaction", actor, 3);
    pj_buf_char(&b, ',');
    tensor_meta(&b, "class_probabilities", probs, 1);
    pj_buf_char(&b, ',');
    tensor_meta(&b, "realism", one, 1);
    pj_buf_char(&b, ',');
    tensor_meta(&b, "attention", att, 2);
    pj_buf_puts(&b, "]}");
    reg_release(v);
    char *body = pj_buf_finish(&b, &len);
    rd_reply(rq, 200, JSON, body, len);
}

void v2_model_ready(http_req *rq)
{
    reg_model *v = path_model(rq);
    pj_buf b;
    size_t len;
    if (!v)
        return;
    int ready = !atomic_load(&rq->srv->draining);
    pj_buf_init(&b);
    pj_buf_puts(&b, "{\"name\":");
    pj_buf_string(&b, v->name);
    pj_buf_puts(&b, ready ? ",\"ready\":true}" : ",\"ready\":false}");
    reg_release(v);
    char *body = pj_buf_finish(&b, &len);
    rd_reply(rq, ready ? 200 : 503, JSON, body, len);
}

/* Actor i of a request: the scale check, one inference, its check. */
static int infer_one(server *s, reg_model *v, const ks_request *kr, int i, rg_reaction *r,
                     pj_error *e)
{
    const rg_skeleton *sk = rg_model_skeleton(v->m);
    char field[48];
    snprintf(field, sizeof field, kr->batch ? "inputs: actor %d" : "inputs: actor", i);
    if (pj_check_scale(ks_actor(kr, i), sk, field, 0, e) < 0 ||
        pj_check_scale(ks_reactor_start(kr, i), sk, "inputs: reactor_start", 0, e) < 0 ||
        rd_infer(s, v, kr->frames, ks_actor(kr, i), ks_reactor_start(kr, i), ks_want(kr), 0, r,
                 e) < 0 ||
        rd_check_reaction(v, r, kr->frames, ks_want(kr), e) < 0)
        return -1;
    return 0;
}

void v2_infer(http_req *rq)
{
    server *s = rq->srv;
    pj_limits lim = rd_limits(s);
    ks_request kr;
    pj_error e;
    rg_reaction r[KS_MAX_BATCH];
    size_t len;
    char ver[32];
    memset(r, 0, sizeof r);
    memset(&kr, 0, sizeof kr);
    /* the model comes from the path: look it up first, so an unknown model
     * is a 404 whatever the body says */
    reg_model *v = path_model(rq);
    if (!v)
        return;
    /* the binary tensor extension's framing: a JSON header, then raw tensors */
    if (rq->binary_tensors) {
        rd_error(rq, RD_E_INVALID,
                 "Inference-Header-Content-Length: the binary tensor extension is not "
                 "supported; send the tensors as JSON \"data\"");
        goto out;
    }
    if (ks_parse_infer(rq->body, rq->body_len, &lim, &kr, &e) < 0) {
        rd_error_pj(rq, &e);
        goto out;
    }
    const rg_config *c = rg_model_config(v->m);
    if (ks_request_decode(&kr, rg_model_skeleton(v->m)->n_joints, c->start == RG_START_SEEDED,
                          &lim, &e) < 0) {
        rd_error_pj(rq, &e);
        goto out;
    }
    /* [N, T, J, 3]: N reactions, one inference each (one slot at a time);
     * their T x T attention no more than one --max-frames request's */
    int n = kr.batch ? kr.batch : 1;
    size_t mf = (size_t)s->cfg->max_frames;
    if (n > 1 && (ks_want(&kr) & RG_WANT_ATTENTION) &&
        (size_t)n * (size_t)kr.frames * (size_t)kr.frames > mf * mf) {
        rd_error(rq, RG_ERANGE,
                 "inputs: a batch of %d actors of %d frames makes %d x %d x %d attention "
                 "weights, more than the %zu x %zu of one request; ask for fewer actors or no "
                 "\"attention\" output",
                 n, kr.frames, n, kr.frames, kr.frames, mf, mf);
        goto out;
    }
    for (int i = 0; i < n; i++)
        if (infer_one(s, v, &kr, i, &r[i], &e) < 0) {
            rd_error_pj(rq, &e);
            goto out;
        }
    snprintf(ver, sizeof ver, "%lu", v->generation);
    char *body = ks_encode_infer_response(v->name, ver, &kr, r, n, &len);
    rd_reply(rq, 200, JSON, body, len);
out:
    for (int i = 0; i < KS_MAX_BATCH; i++)
        rg_reaction_free(&r[i]);
    ks_request_free(&kr);
    reg_release(v);
}
