/* server.c -- a handler's answer (server.h). */
#include "server.h"

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

void rd_quote(char *out, size_t cap, const char *s) { pj_quote(out, cap, s ? s : "", 64); }

void rd_reply(http_req *rq, int status, const char *ctype, char *body, size_t len)
{
    free(rq->resp);
    if (!body) { /* an allocation failed somewhere on the way */
        status = rd_err_status(RG_ENOMEM);
        ctype = "application/json";
        body = rd_err_json(RG_ENOMEM, "server: out of memory", &len);
    }
    rq->status = status;
    rq->ctype = ctype;
    rq->resp = body;
    rq->resp_len = body ? len : 0;
}

/* Under /v2 errors are the Open Inference Protocol's {"error": "message"}. */
static int v2_path(const char *p)
{
    return p && strncmp(p, "/v2", 3) == 0 && (p[3] == '\0' || p[3] == '/');
}

static char *error_body(const http_req *rq, int kind, const char *msg, size_t *len)
{
    if (!v2_path(rq->path))
        return rd_err_json(kind, msg, len);
    pj_buf b;
    pj_buf_init(&b);
    pj_buf_puts(&b, "{\"error\":");
    pj_buf_string(&b, msg);
    pj_buf_char(&b, '}');
    return pj_buf_finish(&b, len);
}

void rd_error(http_req *rq, int kind, const char *fmt, ...)
{
    char msg[256];
    size_t len;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    char *body = error_body(rq, kind, msg, &len);
    rd_reply(rq, rd_err_status(kind), "application/json", body, len);
}

void rd_error_pj(http_req *rq, const pj_error *e)
{
    size_t len;
    char *body = error_body(rq, e->code, e->message, &len);
    rd_reply(rq, rd_err_status(e->code), "application/json", body, len);
}

int rd_inference_begin(server *s)
{
    /* No queue: a request that finds every slot taken is turned away at
     * once (503), so latency stays bounded under overload. */
    if (atomic_fetch_add(&s->inferences, 1) >= s->cfg->max_inflight) {
        atomic_fetch_sub(&s->inferences, 1);
        return 0;
    }
    return 1;
}

void rd_inference_end(server *s)
{
    atomic_fetch_sub(&s->inferences, 1);
}
