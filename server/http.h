/* http.h -- the libmicrohttpd glue: the daemon, body accumulation with a
 * hard cap, routing, CORS, API keys, request ids, the access log.
 * Prefix http_.  Handlers (routes_v1.c, routes_v2.c) see an http_req with
 * the whole body and answer with http_reply / http_error. */
#ifndef RD_HTTP_H
#define RD_HTTP_H

#include <stdatomic.h>
#include <stddef.h>

#include "config.h"
#include "pose_json.h"
#include "registry.h"

typedef struct server {
    const cfg *cfg;
    registry *reg;
    atomic_int draining;   /* SIGTERM seen: not ready, Connection: close */
    atomic_int inferences; /* rg_react calls running now */
    atomic_int active;     /* requests between first callback and completion */
    struct MHD_Daemon *mhd;
    char **cors;           /* allowed origins */
    int n_cors;
    struct streams *streams; /* WebSocket sessions (stream.c) */
    struct batcher *batcher; /* dynamic batching (batch.c); NULL: off */
    struct guard *guard;     /* deadlines, connection limit, bytes budget (guard.c) */
} server;

typedef struct http_req {
    server *srv;
    struct MHD_Connection *conn;
    const char *method, *path;
    char param[256];  /* the {name} segment of the route */
    const char *body; /* the whole request body (not NUL-terminated) */
    size_t body_len;
    /* the answer, filled by http_reply */
    int status;
    char *resp;
    size_t resp_len;
    const char *ctype;
} http_req;

/* Start listening; the actual port in *port.  -1 with a message on failure. */
int http_start(server *s, int *port, char *err, size_t errlen);
/* Stop accepting connections (the listening socket is closed). */
void http_quiesce(server *s);
/* Stop the daemon (closes every connection) and free what http_start made. */
void http_stop(server *s);

/* Answer with body (malloc'd; taken over, NULL means out of memory: 500). */
void http_reply(http_req *rq, int status, const char *ctype, char *body, size_t len);
/* Answer {"error":{...}}. */
void http_error(http_req *rq, int status, const char *type, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));
void http_pj_error(http_req *rq, const pj_error *e);
/* User text fit for a message: short, printable, quotes escaped. */
void http_quote(char *out, size_t cap, const char *s);

/* Take one of the --max-inflight inference slots; 0 when none is free. */
int http_inference_begin(server *s);
void http_inference_end(server *s);

#endif
