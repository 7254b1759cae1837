/* routes_v1.c -- the native endpoints of docs/api.md: POST /v1/react, the
 * model list, health, metrics, and the page at /. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "batch.h"
#include "metrics.h"
#include "routes.h"

static const char JSON[] = "application/json";

pj_limits rd_limits(const server *s)
{
    pj_limits lim = {.max_body = s->cfg->max_body,
                     .max_frames = s->cfg->max_frames,
                     .max_coord = s->cfg->max_coord,
                     /* a frame is J lists of 3 numbers: 4 J values */
                     .max_values = ((size_t)s->cfg->max_frames + 1) * RG_MAX_JOINTS * 4 + 4096};
    return lim;
}

static int first_nonfinite(const rg_real *v, size_t n, size_t *at)
{
    for (size_t i = 0; i < n; i++)
        if (!isfinite(v[i])) {
            *at = i;
            return 1;
        }
    return 0;
}

int rd_check_reaction(const reg_model *v, const rg_reaction *r, int frames, int want,
                      pj_error *e)
{
    size_t at = 0;
    const char *what = NULL;
    if (first_nonfinite(r->reaction, (size_t)frames * (size_t)r->joints * 3, &at))
        what = "reaction";
    else if ((want & RG_WANT_CLASSES) && r->probabilities &&
             first_nonfinite(r->probabilities, (size_t)r->n_labels, &at))
        what = "classes";
    else if ((want & RG_WANT_CLASSES) && r->probabilities && !isfinite(r->realism))
        what = "realism";
    else if ((want & RG_WANT_ATTENTION) && r->attention &&
             first_nonfinite(r->attention, (size_t)frames * (size_t)frames, &at))
        what = "attention";
    if (!what)
        return 0;
    pj_fail(e, RD_E_INTERNAL,
            "model %s: produced a non-finite number (%s, value %zu); its weights are likely "
            "corrupt",
            v->name, what, at);
    return -1;
}

void rd_unknown_model(http_req *rq, const char *name)
{
    char q[400];
    rd_quote(q, sizeof q, name);
    rd_error(rq, RD_E_NOT_FOUND, "model: unknown model \"%s\"", q);
}

int rd_infer(server *s, reg_model *v, int frames, const rg_real *actor,
             const rg_real *reactor_start, int want, unsigned long long seed, rg_reaction *out,
             pj_error *e)
{
    char err[256];
    struct timespec t0, t1;
    if (!rd_inference_begin(s))
        return pj_fail(e, RD_E_OVERLOADED,
                       "server: %d inferences running, the limit (--max-inflight); retry later",
                       s->cfg->max_inflight);
    int rc;
    if (s->batcher) {
        double sec;
        rc = bat_react(s->batcher, v, frames, actor, reactor_start, want, seed, out, err,
                       sizeof err, &sec);
        rd_inference_end(s);
        if (sec > 0)
            met_inference(met_model_id(v->name), sec);
    } else {
        rg_status st;
        rg_workspace *ws = reg_ws_get(v, &st, err, sizeof err);
        if (!ws) {
            rd_inference_end(s);
            return pj_fail(e, st, "server: %s", err);
        }
        clock_gettime(CLOCK_MONOTONIC, &t0);
        rc = rg_react_sampled(v->m, ws, frames, actor, reactor_start, -1, want, seed, out, err,
                              sizeof err);
        clock_gettime(CLOCK_MONOTONIC, &t1);
        reg_ws_put(v, ws);
        rd_inference_end(s);
        met_inference(met_model_id(v->name),
                      (double)(t1.tv_sec - t0.tv_sec) + (double)(t1.tv_nsec - t0.tv_nsec) / 1e9);
    }
    /* the codec checked shapes and numbers; what is left is the model's own
     * verdict on the poses (a degenerate first frame, RG_EINVAL) or memory
     * (RG_ENOMEM): the status says which, and the table what to answer */
    if (rc < 0)
        return pj_fail(e, rc, "%s", err);
    return 0;
}

/* A request with "samples": n reactions drawn with seeds seed, seed + 1, ...,
 * one inference each (each takes its own slot, so n samples cost what n
 * requests cost and never hold more than one slot).  0, or -1 with e. */
static int react_samples(server *s, reg_model *v, const pj_request *pr, rg_reaction *r,
                         unsigned long long *seeds, pj_error *e)
{
    for (int i = 0; i < pr->samples; i++) {
        /* seeds stay within 2^53 + PJ_MAX_SAMPLES: no wrap */
        seeds[i] = pr->seed + (unsigned long long)i;
        if (rd_infer(s, v, pr->frames, pr->actor, pr->reactor_start, pr->want, seeds[i], &r[i],
                     e) < 0 ||
            rd_check_reaction(v, &r[i], pr->frames, pr->want, e) < 0)
            return -1;
        pj_unscale_reaction(&r[i], pr->scale);
    }
    return 0;
}

void v1_react(http_req *rq)
{
    server *s = rq->srv;
    pj_limits lim = rd_limits(s);
    pj_request pr;
    pj_error e;
    reg_model *v = NULL;
    rg_reaction r[PJ_MAX_SAMPLES];
    unsigned long long seeds[PJ_MAX_SAMPLES];
    size_t len;
    char *body;
    memset(r, 0, sizeof r);
    if (pj_parse_react_request(rq->body, rq->body_len, &lim, &pr, &e) < 0) {
        rd_error_pj(rq, &e);
        return;
    }
    if (!(v = reg_acquire(s->reg, pr.model))) {
        rd_unknown_model(rq, pr.model);
        goto out;
    }
    rq->met_model = met_model_id(v->name); /* a loaded model's name, never the client's */
    const rg_config *c = rg_model_config(v->m);
    if (pr.samples > 1 && c->noise == 0) {
        /* a model without noise gives one reaction per actor: n copies of
         * it would look like n samples and be none */
        rd_error(rq, RG_EINVAL,
                 "samples: model %s has no noise input, so it has one reaction per actor; "
                 "ask for 1 sample or use a model trained with --noise",
                 v->name);
        goto out;
    }
    const rg_skeleton *sk = rg_model_skeleton(v->m);
    if (pj_request_decode(&pr, sk->n_joints, c->start == RG_START_SEEDED, &lim, &e) < 0 ||
        pj_check_scale(pr.actor, sk, "actor", 1, &e) < 0 ||
        pj_check_scale(pr.reactor_start, sk, "reactor_start", 1, &e) < 0) {
        rd_error_pj(rq, &e);
        goto out;
    }
    /* attention is T x T a sample: the samples of one answer hold no more of
     * it than one request of --max-frames frames may */
    size_t mf = (size_t)s->cfg->max_frames;
    if (pr.samples > 1 && (pr.want & RG_WANT_ATTENTION) &&
        (size_t)pr.samples * (size_t)pr.frames * (size_t)pr.frames > mf * mf) {
        rd_error(rq, RG_ERANGE,
                 "samples: %d samples of %d x %d attention weights are more than the %zu x %zu "
                 "of one request; ask for fewer samples or no attention",
                 pr.samples, pr.frames, pr.frames, mf, mf);
        goto out;
    }
    const char *name = pr.model ? pr.model : v->name;
    if (pr.samples) {
        if (react_samples(s, v, &pr, r, seeds, &e) < 0) {
            rd_error_pj(rq, &e);
            goto out;
        }
        body = pj_encode_react_samples(name, r, pr.samples, seeds, v->labels, pr.want, &len);
    } else {
        if (rd_infer(s, v, pr.frames, pr.actor, pr.reactor_start, pr.want, pr.seed, &r[0], &e) <
                0 ||
            rd_check_reaction(v, &r[0], pr.frames, pr.want, &e) < 0) {
            rd_error_pj(rq, &e);
            goto out;
        }
        pj_unscale_reaction(&r[0], pr.scale);
        /* the same encoder as `reactgan infer`, so the bytes are the same */
        body = pj_encode_react_response(name, &r[0], v->labels, pr.want, &len);
    }
    rd_reply(rq, 200, JSON, body, len);
out:
    for (int i = 0; i < PJ_MAX_SAMPLES; i++)
        rg_reaction_free(&r[i]);
    reg_release(v);
    pj_request_free(&pr);
}

/* One model's description, shared by GET /v1/models and /v1/models/{name}. */
static void model_json(pj_buf *b, const reg_model *v, int is_default)
{
    const rg_config *c = rg_model_config(v->m);
    const rg_skeleton *sk = rg_model_skeleton(v->m);
    char *skel = rg_skeleton_to_json(sk);
    pj_buf_puts(b, "{\"name\":");
    pj_buf_string(b, v->name);
    pj_buf_puts(b, ",\"default\":");
    pj_buf_puts(b, is_default ? "true" : "false");
    pj_buf_puts(b, ",\"version\":");
    pj_buf_int(b, (long long)v->generation);
    pj_buf_puts(b, ",\"joints\":");
    pj_buf_int(b, sk->n_joints);
    pj_buf_puts(b, ",\"skeleton\":");
    if (skel)
        pj_buf_puts(b, skel);
    else
        b->failed = 1;
    free(skel);
    pj_buf_puts(b, ",\"classes\":[");
    for (int k = 0; k < c->n_classes; k++) {
        if (k)
            pj_buf_char(b, ',');
        pj_buf_string(b, v->labels[k]);
    }
    pj_buf_puts(b, "],\"labels\":[");
    for (int k = 0; k <= c->n_classes; k++) {
        if (k)
            pj_buf_char(b, ',');
        pj_buf_string(b, v->labels[k]);
    }
    pj_buf_puts(b, "],\"attention\":");
    pj_buf_string(b, c->attention == RG_ATT_CAUSAL ? "causal" : "offline");
    pj_buf_puts(b, ",\"start\":");
    pj_buf_string(b, c->start == RG_START_SEEDED ? "seeded" : "zero");
    pj_buf_puts(b, ",\"fps\":");
    pj_buf_double(b, c->fps);
    /* the size of the noise input: 0, one reaction per actor; Z > 0,
     * "samples" and "seed" draw different ones */
    pj_buf_puts(b, ",\"noise\":");
    pj_buf_int(b, c->noise);
    /* frames of the first actor pose a zero-start model settles on first */
    pj_buf_puts(b, ",\"preroll\":");
    pj_buf_int(b, rg_model_preroll(v->m));
    pj_buf_puts(b, ",\"sizes\":{\"he\":");
    pj_buf_int(b, c->he);
    pj_buf_puts(b, ",\"ha\":");
    pj_buf_int(b, c->ha);
    pj_buf_puts(b, ",\"hd\":");
    pj_buf_int(b, c->hd);
    pj_buf_puts(b, ",\"hdisc\":");
    pj_buf_int(b, c->hdisc);
    pj_buf_puts(b, "},\"parameters\":");
    pj_buf_int(b, (long long)rg_model_param_count(v->m));
    pj_buf_puts(b, ",\"max_frames\":");
    pj_buf_int(b, v->max_frames);
    pj_buf_puts(b, ",\"precision\":");
    pj_buf_string(b, rg_precision_name(rg_model_precision(v->m)));
    pj_buf_char(b, '}');
}

void v1_models(http_req *rq)
{
    reg_model **v;
    int def, n = reg_snapshot(rq->srv->reg, &v, &def);
    pj_buf b;
    size_t len;
    if (n < 0) {
        rd_error(rq, RG_ENOMEM, "server: out of memory");
        return;
    }
    pj_buf_init(&b);
    pj_buf_puts(&b, "{\"default\":");
    pj_buf_string(&b, n ? v[def]->name : NULL);
    pj_buf_puts(&b, ",\"models\":[");
    for (int i = 0; i < n; i++) {
        if (i)
            pj_buf_char(&b, ',');
        model_json(&b, v[i], i == def);
    }
    pj_buf_puts(&b, "]}");
    reg_release_all(v, n);
    char *body = pj_buf_finish(&b, &len);
    rd_reply(rq, 200, JSON, body, len);
}

void v1_model(http_req *rq)
{
    reg_model **v;
    int def, n = reg_snapshot(rq->srv->reg, &v, &def);
    pj_buf b;
    size_t len;
    if (n < 0) {
        rd_error(rq, RG_ENOMEM, "server: out of memory");
        return;
    }
    for (int i = 0; i < n; i++)
        if (strcmp(v[i]->name, rq->param) == 0) {
            rq->met_model = met_model_id(v[i]->name);
            pj_buf_init(&b);
            model_json(&b, v[i], i == def);
            reg_release_all(v, n);
            char *body = pj_buf_finish(&b, &len);
            rd_reply(rq, 200, JSON, body, len);
            return;
        }
    reg_release_all(v, n);
    rd_unknown_model(rq, rq->param);
}

void v1_healthz(http_req *rq)
{
    int draining = atomic_load(&rq->srv->draining);
    const char *txt = draining ? "{\"status\":\"draining\"}" : "{\"status\":\"ok\"}";
    rd_reply(rq, draining ? 503 : 200, JSON, strdup(txt), strlen(txt));
}

void v1_metrics(http_req *rq)
{
    size_t len;
    met_set_models(reg_count(rq->srv->reg));
    char *body = met_render(&len);
    rd_reply(rq, 200, "text/plain; version=0.0.4; charset=utf-8", body, len);
}
