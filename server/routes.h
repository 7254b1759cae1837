/* routes.h -- the endpoint handlers (routes_v1.c: native API, routes_v2.c:
 * KServe v2), over server.h.  Each answers through rd_reply / rd_error. */
#ifndef RD_ROUTES_H
#define RD_ROUTES_H

#include "server.h"

void v1_react(http_req *rq);
void v1_models(http_req *rq);
void v1_model(http_req *rq);
void v1_healthz(http_req *rq);
void v1_metrics(http_req *rq);

/* routes_web.c: the web viewer (compiled-in files) and synthetic examples */
void web_root(http_req *rq);     /* GET /: clients/web/index.html */
void web_file(http_req *rq);     /* GET /web/{file} */
void web_openapi(http_req *rq);  /* GET /openapi.yaml: proto/openapi.yaml */
void web_examples(http_req *rq); /* GET /v1/examples */
void web_example(http_req *rq);  /* GET /v1/examples/{skeleton}/{class} */

void v2_server(http_req *rq);
void v2_live(http_req *rq);
void v2_ready(http_req *rq);
void v2_model(http_req *rq);
void v2_model_ready(http_req *rq);
void v2_infer(http_req *rq);

/* Run rg_react_sampled (noise drawn from seed; 0 is z = 0, and a model
 * without noise ignores it) on version v with an inference slot and a
 * pooled workspace; -1 with e filled (503 when no slot is free). */
int rd_infer(server *s, reg_model *v, int frames, const rg_real *actor,
             const rg_real *reactor_start, int want, unsigned long long seed, rg_reaction *out,
             pj_error *e);
/* The codec's limits for a request body: --max-body, --max-frames,
 * --max-coord, and as many JSON values as a request within them can hold. */
pj_limits rd_limits(const server *s);
/* 0 when every value of a reaction is finite; else -1 with a named 500 in
 * e (a model file whose weights overflow): a client never gets NaN/null. */
int rd_check_reaction(const reg_model *v, const rg_reaction *r, int frames, int want,
                      pj_error *e);
/* The 404 of an unknown model name. */
void rd_unknown_model(http_req *rq, const char *name);

#endif
