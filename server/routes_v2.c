/* routes_v2.c -- the KServe v2 (Open Inference Protocol) subset of
 * docs/api.md; the tensor codec is proto/kserve.c. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "kserve.h"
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

void v2_model(http_req *rq)
{
    reg_model *v = reg_acquire(rq->srv->reg, rq->param);
    pj_buf b;
    size_t len;
    char ver[32];
    if (!v) {
        rd_unknown_model(rq, rq->param);
        return;
    }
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
    reg_model *v = reg_acquire(rq->srv->reg, rq->param);
    pj_buf b;
    size_t len;
    if (!v) {
        rd_unknown_model(rq, rq->param);
        return;
    }
    int ready = !atomic_load(&rq->srv->draining);
    pj_buf_init(&b);
    pj_buf_puts(&b, "{\"name\":");
    pj_buf_string(&b, v->name);
    pj_buf_puts(&b, ready ? ",\"ready\":true}" : ",\"ready\":false}");
    reg_release(v);
    char *body = pj_buf_finish(&b, &len);
    rd_reply(rq, ready ? 200 : 503, JSON, body, len);
}

void v2_infer(http_req *rq)
{
    server *s = rq->srv;
    pj_limits lim = rd_limits(s);
    ks_request kr;
    pj_error e;
    rg_reaction r = {0};
    size_t len;
    char ver[32];
    /* the model comes from the path: look it up first, so an unknown model
     * is a 404 whatever the body says */
    reg_model *v = reg_acquire(s->reg, rq->param);
    if (!v) {
        rd_unknown_model(rq, rq->param);
        return;
    }
    if (ks_parse_infer(rq->body, rq->body_len, &lim, &kr, &e) < 0) {
        rd_error_pj(rq, &e);
        goto out;
    }
    const rg_config *c = rg_model_config(v->m);
    const rg_skeleton *sk = rg_model_skeleton(v->m);
    if (ks_request_decode(&kr, sk->n_joints, c->start == RG_START_SEEDED, &lim, &e) < 0 ||
        pj_check_scale(kr.actor, sk, "inputs: actor", 0, &e) < 0 ||
        pj_check_scale(kr.reactor_start, sk, "inputs: reactor_start", 0, &e) < 0 ||
        rd_infer(s, v, kr.frames, kr.actor, kr.reactor_start, ks_want(&kr), 0, &r, &e) < 0 ||
        rd_check_reaction(v, &r, kr.frames, ks_want(&kr), &e) < 0) {
        rd_error_pj(rq, &e);
        goto out;
    }
    snprintf(ver, sizeof ver, "%lu", v->generation);
    char *body = ks_encode_infer_response(v->name, ver, &kr, &r, &len);
    rd_reply(rq, 200, JSON, body, len);
out:
    rg_reaction_free(&r);
    ks_request_free(&kr);
    reg_release(v);
}
