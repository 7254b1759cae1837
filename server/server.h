/* server.h -- what the parts of reactd share: the daemon's state (struct
 * server), one request as a handler sees it (http_req), and how a handler
 * answers it.  Prefix rd_.
 *
 * The HTTP glue (http.c), the endpoint handlers (routes_*.c) and the
 * WebSocket sessions (stream.c) all include this header and none of them
 * includes another's: http.c calls into the handlers and the sessions,
 * never the other way, so there is no include cycle between them. */
#ifndef RD_SERVER_H
#define RD_SERVER_H

#include <stdatomic.h>
#include <stddef.h>

#include "config.h"
#include "errors.h"
#include "pose_json.h"
#include "registry.h"

typedef struct server {
    const cfg *cfg;
    registry *reg;
    atomic_int draining;   /* SIGTERM seen: not ready, Connection: close */
    atomic_int inferences; /* rg_react calls running now */
    atomic_int active;     /* requests between first callback and completion */
    atomic_int pooled;     /* model requests queued on or running in the work pool */
    atomic_int held;       /* model requests handed to the pool and not yet completed
                            * (answer sent, or the connection gone): http_stop waits
                            * for them before libmicrohttpd stops */
    struct spread *spread; /* the HTTP workers and their acceptor (spread.c) */
    char **cors;           /* allowed origins */
    int n_cors;
    struct streams *streams; /* WebSocket sessions (stream.c) */
    struct batcher *batcher; /* dynamic batching (batch.c); NULL: off */
    struct guard *guard;     /* deadlines, connection limit, bytes budget (guard.c) */
    struct work_pool *work;  /* the heavy routes' handlers, off the HTTP threads (work.c) */
} server;

typedef struct http_req {
    server *srv;
    struct MHD_Connection *conn;
    const char *method, *path;
    char param[256];  /* the {name} segment of the route */
    char param2[64];  /* a second one ({version} of /v2/models/{m}/versions/{v}); "" if none */
    int met_model;    /* the "model" label of its metrics (met_model_id); 0: none */
    const char *body; /* the whole request body (not NUL-terminated) */
    /* read from the headers on the HTTP thread, so that a handler on the
     * work pool need not look at its suspended connection */
    int binary_tensors; /* Inference-Header-Content-Length given (KServe's binary extension) */
    size_t body_len;
    /* the answer, filled by rd_reply */
    int status;
    char *resp;
    size_t resp_len;
    const char *ctype;
} http_req;

/* Answer with body (malloc'd; taken over, NULL means out of memory: 500). */
void rd_reply(http_req *rq, int status, const char *ctype, char *body, size_t len);
/* Answer {"error":{"code","type","message"}} of an error kind (errors.h):
 * its status and type come from the table.  Under /v2 the body is the Open
 * Inference Protocol's {"error": "message"} (same status). */
void rd_error(http_req *rq, int kind, const char *fmt, ...) __attribute__((format(printf, 3, 4)));
/* The same for a codec's or the daemon's pj_error. */
void rd_error_pj(http_req *rq, const pj_error *e);
/* User text fit for a message: short, printable, quotes escaped. */
void rd_quote(char *out, size_t cap, const char *s);

/* Take one of the --max-inflight inference slots; 0 when none is free. */
int rd_inference_begin(server *s);
void rd_inference_end(server *s);

#endif
