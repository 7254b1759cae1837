/* http.c -- libmicrohttpd glue: one access-handler state machine per request
 * (headers -> early checks -> body -> handler -> response), the route table,
 * CORS, API keys, request ids and the access log. */
#include "http.h"

#include <arpa/inet.h>
#include <errno.h>
#include <netdb.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include <microhttpd.h>

#include "log.h"
#include "metrics.h"
#include "routes.h"
#include "stream.h"

enum { M_GET = 1, M_POST = 2 };

typedef void (*handler_fn)(http_req *);

typedef struct route {
    const char *pattern; /* "*" matches one non-empty path segment */
    int endpoint;        /* EP_* */
    int method;
    handler_fn fn;
    int public;          /* exempt from the API key: health probes */
} route;

static const route routes[] = {
    /* the web viewer (routes_web.c): static files, public like the probes,
     * so a browser can load the page; its API calls still need the key */
    {"/", EP_ROOT, M_GET, web_root, 1},
    {"/web/*", EP_OTHER, M_GET, web_file, 1},
    {"/v1/examples", EP_OTHER, M_GET, web_examples, 0},
    {"/v1/examples/*/*", EP_OTHER, M_GET, web_example, 0},
    {"/v1/react", EP_V1_REACT, M_POST, v1_react, 0},
    {"/v1/models", EP_V1_MODELS, M_GET, v1_models, 0},
    {"/v1/models/*", EP_V1_MODEL, M_GET, v1_model, 0},
    {"/healthz", EP_HEALTHZ, M_GET, v1_healthz, 1},
    {"/metrics", EP_METRICS, M_GET, v1_metrics, 0},
    {"/v2", EP_V2, M_GET, v2_server, 0},
    {"/v2/health/live", EP_V2_LIVE, M_GET, v2_live, 1},
    {"/v2/health/ready", EP_V2_READY, M_GET, v2_ready, 1},
    {"/v2/models/*", EP_V2_MODEL, M_GET, v2_model, 0},
    {"/v2/models/*/ready", EP_V2_MODEL_READY, M_GET, v2_model_ready, 0},
    {"/v2/models/*/infer", EP_V2_INFER, M_POST, v2_infer, 0},
    {"/v1/stream", EP_V1_STREAM, M_GET, stream_http, 0}, /* WebSocket (stream.c) */
};
#define N_ROUTES (sizeof routes / sizeof routes[0])

/* Per-request state, MHD's *con_cls. */
typedef struct conn_ctx {
    http_req rq;
    const route *route;
    struct timespec t0;
    char method[16];
    char *path;
    char request_id[72];
    char *body;
    size_t len, cap;
    int too_large;      /* the body went past --max-body: discarded, 413 at the end */
    int answered;       /* a response is queued */
    int deferred;       /* an answer is ready in rq, to be sent on the next call */
    const char *allow;
    int preflight;
    int status;
    unsigned long long bytes;
    /* GET /v1/stream */
    int upgrade;          /* handshake accepted: a session slot is held until stream_start */
    char accept[WS_ACCEPT_SIZE];
    const char *xh_name, *xh_value; /* one more header for the answer (426, 405) */
} conn_ctx;

/* ---- small helpers ---------------------------------------------------------- */

void http_quote(char *out, size_t cap, const char *s) { pj_quote(out, cap, s, 64); }

void http_reply(http_req *rq, int status, const char *ctype, char *body, size_t len)
{
    free(rq->resp);
    if (!body) { /* an allocation failed somewhere on the way */
        status = 500;
        ctype = "application/json";
        body = pj_encode_error(500, "internal_error", "server: out of memory", &len);
    }
    rq->status = status;
    rq->ctype = ctype;
    rq->resp = body;
    rq->resp_len = body ? len : 0;
}

void http_error(http_req *rq, int status, const char *type, const char *fmt, ...)
{
    char msg[256];
    size_t len;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    char *body = pj_encode_error(status, type, msg, &len);
    http_reply(rq, status, "application/json", body, len);
}

void http_pj_error(http_req *rq, const pj_error *e)
{
    size_t len;
    char *body = pj_encode_pj_error(e, &len);
    http_reply(rq, e->status, "application/json", body, len);
}

int http_inference_begin(server *s)
{
    /* No queue: a request that finds every slot taken is turned away at
     * once (503), so latency stays bounded under overload. */
    if (atomic_fetch_add(&s->inferences, 1) >= s->cfg->max_inflight) {
        atomic_fetch_sub(&s->inferences, 1);
        return 0;
    }
    return 1;
}

void http_inference_end(server *s)
{
    atomic_fetch_sub(&s->inferences, 1);
}

static double seconds_since(const struct timespec *t0)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)(t.tv_sec - t0->tv_sec) + (double)(t.tv_nsec - t0->tv_nsec) / 1e9;
}

/* A client's X-Request-Id is kept when it is 1-64 characters of
 * [A-Za-z0-9._:-] (safe in a log line and a header); else a new one. */
static int sane_id(const char *s)
{
    size_t n = 0;
    if (!s)
        return 0;
    for (; s[n]; n++) {
        char c = s[n];
        if (!((c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
              c == '.' || c == '_' || c == ':' || c == '-') ||
            n >= 64)
            return 0;
    }
    return n > 0;
}

static atomic_ullong id_counter;

static void new_id(char *out, size_t cap)
{
    /* splitmix64 of a counter seeded from the clock and pid: unique within
     * the process, unpredictable enough to tell runs apart in logs */
    unsigned long long z = atomic_fetch_add(&id_counter, 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    z ^= z >> 31;
    snprintf(out, cap, "%016llx", z);
}

/* Constant-time in the length of the configured key: no early exit on the
 * first differing byte, so response timing does not leak the key. */
static int key_ok(const char *want, const char *given)
{
    size_t nw = strlen(want), ng = strlen(given);
    unsigned diff = (unsigned)(nw ^ ng);
    for (size_t i = 0; i < nw; i++)
        diff |= (unsigned char)want[i] ^ (unsigned char)(i < ng ? given[i] : 0);
    return diff == 0;
}

static int match(const char *pat, const char *path, char *param, size_t cap)
{
    while (*pat && *path) {
        if (*pat == '*') {
            const char *end = strchr(path, '/');
            size_t n = end ? (size_t)(end - path) : strlen(path);
            if (n == 0 || n >= cap)
                return 0;
            memcpy(param, path, n);
            param[n] = '\0';
            path += n;
            pat++;
            continue;
        }
        if (*pat != *path)
            return 0;
        pat++;
        path++;
    }
    return *pat == '\0' && *path == '\0';
}

static const route *find_route(const char *path, char *param, size_t cap)
{
    for (size_t i = 0; i < N_ROUTES; i++)
        if (match(routes[i].pattern, path, param, cap))
            return &routes[i];
    return NULL;
}

static const char *allow_of(const route *r)
{
    return r->method == M_POST ? "POST, OPTIONS" : "GET, HEAD, OPTIONS";
}

static int origin_allowed(const server *s, const char *origin)
{
    for (int i = 0; origin && i < s->n_cors; i++)
        if (strcmp(s->cors[i], origin) == 0)
            return 1;
    return 0;
}

/* ---- responses ---------------------------------------------------------------- */

static enum MHD_Result send_reply(server *s, conn_ctx *c, struct MHD_Connection *conn,
                                  const char *allow, int preflight)
{
    http_req *rq = &c->rq;
    struct MHD_Response *resp;
    if (rq->resp)
        resp = MHD_create_response_from_buffer(rq->resp_len, rq->resp, MHD_RESPMEM_MUST_FREE);
    else
        resp = MHD_create_response_from_buffer(0, NULL, MHD_RESPMEM_PERSISTENT);
    if (!resp)
        return MHD_NO; /* MHD closes the connection; rq->resp is freed with the ctx */
    rq->resp = NULL;   /* MHD owns it now */
    int ok = 1;
    if (rq->ctype)
        ok &= MHD_add_response_header(resp, MHD_HTTP_HEADER_CONTENT_TYPE, rq->ctype) == MHD_YES;
    ok &= MHD_add_response_header(resp, "X-Request-Id", c->request_id) == MHD_YES;
    if (allow)
        ok &= MHD_add_response_header(resp, MHD_HTTP_HEADER_ALLOW, allow) == MHD_YES;
    if (rq->status == 401)
        ok &= MHD_add_response_header(resp, MHD_HTTP_HEADER_WWW_AUTHENTICATE, "Bearer") == MHD_YES;
    if (c->xh_name)
        ok &= MHD_add_response_header(resp, c->xh_name, c->xh_value) == MHD_YES;
    const char *origin = MHD_lookup_connection_value(conn, MHD_HEADER_KIND, "Origin");
    if (origin_allowed(s, origin)) {
        ok &= MHD_add_response_header(resp, "Access-Control-Allow-Origin", origin) == MHD_YES;
        ok &= MHD_add_response_header(resp, "Vary", "Origin") == MHD_YES;
        if (preflight) {
            ok &= MHD_add_response_header(resp, "Access-Control-Allow-Methods", allow) == MHD_YES;
            ok &= MHD_add_response_header(resp, "Access-Control-Allow-Headers",
                                          "Authorization, Content-Type, X-Request-Id") == MHD_YES;
            ok &= MHD_add_response_header(resp, "Access-Control-Max-Age", "600") == MHD_YES;
        } else {
            ok &= MHD_add_response_header(resp, "Access-Control-Expose-Headers",
                                          "X-Request-Id") == MHD_YES;
        }
    }
    /* Draining: tell keep-alive clients to go, so connections wind down. */
    if (atomic_load(&s->draining))
        ok &= MHD_add_response_header(resp, MHD_HTTP_HEADER_CONNECTION, "close") == MHD_YES;
    c->status = rq->status;
    c->bytes = rq->resp_len;
    enum MHD_Result r = ok ? MHD_queue_response(conn, (unsigned)rq->status, resp) : MHD_NO;
    MHD_destroy_response(resp);
    if (r == MHD_YES)
        c->answered = 1;
    return r;
}

/* After the 101 went out: the socket is the session's (stream.c). */
static void on_upgrade(void *cls, struct MHD_Connection *conn, void *con_cls,
                       const char *extra_in, size_t extra_in_size, MHD_socket sock,
                       struct MHD_UpgradeResponseHandle *urh)
{
    server *s = cls;
    conn_ctx *c = con_cls;
    (void)conn;
    c->upgrade = 0; /* the slot is the session's now */
    stream_start(s, c->request_id, extra_in, extra_in_size, sock, urh);
}

static enum MHD_Result send_upgrade(server *s, conn_ctx *c, struct MHD_Connection *conn)
{
    struct MHD_Response *resp = MHD_create_response_for_upgrade(on_upgrade, s);
    if (!resp)
        return MHD_NO; /* on_completed gives the slot back */
    int ok = MHD_add_response_header(resp, "Upgrade", "websocket") == MHD_YES;
    ok &= MHD_add_response_header(resp, "Sec-WebSocket-Accept", c->accept) == MHD_YES;
    ok &= MHD_add_response_header(resp, "X-Request-Id", c->request_id) == MHD_YES;
    c->status = 101;
    enum MHD_Result r = ok ? MHD_queue_response(conn, MHD_HTTP_SWITCHING_PROTOCOLS, resp) : MHD_NO;
    MHD_destroy_response(resp);
    if (r == MHD_YES)
        c->answered = 1;
    return r;
}

/* ---- the access handler ------------------------------------------------------ */

/* Everything decided from the request line and headers alone: CORS
 * preflight, unknown path, wrong method, API key, Content-Length over the
 * cap.  Returns 1 when it produced an answer in c->rq. */
static int early_checks(server *s, conn_ctx *c, struct MHD_Connection *conn, const char **allow,
                        int *preflight)
{
    http_req *rq = &c->rq;
    const route *r = c->route;
    char q[400];
    int is_get = strcmp(c->method, "GET") == 0 || strcmp(c->method, "HEAD") == 0;
    int is_post = strcmp(c->method, "POST") == 0;
    if (!r) {
        http_quote(q, sizeof q, c->path);
        http_error(rq, 404, "not_found", "path: no endpoint \"%s\"", q);
        return 1;
    }
    if (strcmp(c->method, "OPTIONS") == 0) {
        const char *origin = MHD_lookup_connection_value(conn, MHD_HEADER_KIND, "Origin");
        *allow = allow_of(r);
        if (!origin) { /* a plain OPTIONS: just the methods, in Allow */
            rq->status = 204;
            rq->ctype = NULL;
            return 1;
        }
        if (!origin_allowed(s, origin)) {
            http_quote(q, sizeof q, origin);
            http_error(rq, 403, "forbidden", "origin: \"%s\" is not allowed", q);
            return 1;
        }
        *preflight = 1;
        rq->status = 204;
        rq->ctype = NULL;
        return 1;
    }
    if (!((r->method == M_GET && is_get) || (r->method == M_POST && is_post))) {
        http_quote(q, sizeof q, c->method);
        *allow = allow_of(r);
        http_error(rq, 405, "method_not_allowed", "method: %s not allowed on %s (allowed: %s)",
                   q, r->pattern, r->method == M_POST ? "POST" : "GET, HEAD");
        return 1;
    }
    if (s->cfg->api_key[0] && !r->public) {
        const char *auth =
            MHD_lookup_connection_value(conn, MHD_HEADER_KIND, MHD_HTTP_HEADER_AUTHORIZATION);
        /* browsers cannot set headers on a WebSocket: ?api_key= there */
        const char *qkey = r->endpoint == EP_V1_STREAM
                               ? MHD_lookup_connection_value(conn, MHD_GET_ARGUMENT_KIND, "api_key")
                               : NULL;
        if (!auth && qkey) {
            if (!key_ok(s->cfg->api_key, qkey)) {
                http_error(rq, 401, "unauthorized", "api_key: wrong API key");
                return 1;
            }
        } else if (!auth || strncmp(auth, "Bearer ", 7) != 0) {
            http_error(rq, 401, "unauthorized",
                       "authorization: missing, expected \"Authorization: Bearer KEY\"");
            return 1;
        } else if (!key_ok(s->cfg->api_key, auth + 7)) {
            http_error(rq, 401, "unauthorized", "authorization: wrong API key");
            return 1;
        }
    }
    if (is_post) {
        const char *cl =
            MHD_lookup_connection_value(conn, MHD_HEADER_KIND, MHD_HTTP_HEADER_CONTENT_LENGTH);
        if (cl) {
            char *end;
            errno = 0;
            unsigned long long n = strtoull(cl, &end, 10);
            /* 413 before reading a byte of a body announced too large */
            if ((errno == ERANGE || (end != cl && n > s->cfg->max_body))) {
                http_error(rq, 413, "too_large", "body: %s bytes, more than the limit of %zu",
                           errno == ERANGE ? "too many" : cl, s->cfg->max_body);
                return 1;
            }
            if (end != cl && n > 0 && n <= s->cfg->max_body)
                c->cap = (size_t)n; /* exact allocation for an honest length */
        }
    }
    return 0;
}

static int has_body_length(struct MHD_Connection *conn)
{
    const char *cl =
        MHD_lookup_connection_value(conn, MHD_HEADER_KIND, MHD_HTTP_HEADER_CONTENT_LENGTH);
    return cl && strspn(cl, "0") != strlen(cl);
}

static enum MHD_Result on_request(void *cls, struct MHD_Connection *conn, const char *url,
                                  const char *method, const char *version,
                                  const char *upload_data, size_t *upload_data_size,
                                  void **con_cls)
{
    server *s = cls;
    conn_ctx *c = *con_cls;
    const char *allow = NULL;
    int preflight = 0;
    (void)version;
    if (!c) { /* first call: headers are in */
        if (!(c = calloc(1, sizeof *c)))
            return MHD_NO;
        clock_gettime(CLOCK_MONOTONIC, &c->t0);
        *con_cls = c;
        atomic_fetch_add(&s->active, 1);
        met_inflight_add(1);
        snprintf(c->method, sizeof c->method, "%s", method);
        if (!(c->path = strdup(url)))
            return MHD_NO;
        const char *rid = MHD_lookup_connection_value(conn, MHD_HEADER_KIND, "X-Request-Id");
        if (sane_id(rid))
            snprintf(c->request_id, sizeof c->request_id, "%s", rid);
        else
            new_id(c->request_id, sizeof c->request_id);
        c->rq.srv = s;
        c->rq.conn = conn;
        c->rq.method = c->method;
        c->rq.path = c->path;
        c->route = find_route(c->path, c->rq.param, sizeof c->rq.param);
        if (early_checks(s, c, conn, &allow, &preflight)) {
            /* A body on its way would be read in vain: answer now, and MHD
             * closes the connection.  Otherwise answer on the next call,
             * when MHD knows the request is complete and can keep the
             * connection alive (0.9.75 closes after an answer queued on the
             * first call). */
            if (MHD_lookup_connection_value(conn, MHD_HEADER_KIND,
                                            MHD_HTTP_HEADER_TRANSFER_ENCODING) ||
                has_body_length(conn))
                return send_reply(s, c, conn, allow, preflight);
            c->deferred = 1;
            c->allow = allow;
            c->preflight = preflight;
        } else if (c->route->endpoint == EP_V1_STREAM) {
            /* the handshake; its answer (101 or a refusal) goes out on the
             * next call, like the deferred answers above */
            if (stream_check_upgrade(s, conn, &c->rq, version, c->accept, &c->xh_name,
                                     &c->xh_value) == 0)
                c->upgrade = 1;
            c->deferred = 1;
        }
        return MHD_YES;
    } else if (*upload_data_size > 0) { /* a piece of the body */
        size_t n = *upload_data_size;
        *upload_data_size = 0;
        if (c->answered || c->too_large)
            return MHD_YES;
        if (n > s->cfg->max_body - c->len) {
            /* Over the cap: drop what we have and discard the rest; the
             * 413 goes out when the body ends (MHD 0.9.75 cannot queue a
             * response in the middle of an upload). */
            c->too_large = 1;
            free(c->body);
            c->body = NULL;
            c->len = c->cap = 0;
            return MHD_YES;
        }
        if (c->len + n > c->cap || !c->body) {
            size_t cap = c->cap > c->len + n ? c->cap : c->len + n;
            if (cap < 16384)
                cap = 16384;
            if (cap < 2 * c->len)
                cap = 2 * c->len;
            if (cap > s->cfg->max_body)
                cap = s->cfg->max_body;
            char *nb = realloc(c->body, cap);
            if (!nb)
                return MHD_NO;
            c->body = nb;
            c->cap = cap;
        }
        memcpy(c->body + c->len, upload_data, n);
        c->len += n;
        return MHD_YES;
    }
    if (c->answered)
        return MHD_YES;
    if (c->deferred && c->upgrade)
        return send_upgrade(s, c, conn);
    if (c->deferred)
        return send_reply(s, c, conn, c->allow, c->preflight);
    /* the whole request is in */
    if (c->too_large) {
        http_error(&c->rq, 413, "too_large", "body: more than the limit of %zu bytes",
                   s->cfg->max_body);
        return send_reply(s, c, conn, NULL, 0);
    }
    c->rq.body = c->body ? c->body : "";
    c->rq.body_len = c->len;
    c->route->fn(&c->rq);
    if (!c->rq.status)
        http_error(&c->rq, 500, "internal_error", "server: no answer");
    return send_reply(s, c, conn, NULL, 0);
}

static void on_completed(void *cls, struct MHD_Connection *conn, void **con_cls,
                         enum MHD_RequestTerminationCode toe)
{
    server *s = cls;
    conn_ctx *c = *con_cls;
    (void)conn;
    (void)toe;
    if (!c)
        return;
    double secs = seconds_since(&c->t0);
    int ep = c->route ? c->route->endpoint : EP_OTHER;
    log_access(c->method, c->path ? c->path : "?", c->status, c->bytes,
               (unsigned long long)(secs * 1e6), c->request_id);
    met_request(ep, c->status, secs);
    met_inflight_add(-1);
    if (c->upgrade) /* a 101 that never reached the session */
        stream_release_slot(s);
    free(c->rq.resp);
    free(c->body);
    free(c->path);
    free(c);
    *con_cls = NULL;
    atomic_fetch_sub(&s->active, 1);
}

static void mhd_log(void *cls, const char *fmt, va_list ap)
{
    char msg[512];
    (void)cls;
    vsnprintf(msg, sizeof msg, fmt, ap);
    size_t n = strlen(msg);
    while (n > 0 && (msg[n - 1] == '\n' || msg[n - 1] == '\r'))
        msg[--n] = '\0';
    log_msg("warn", "libmicrohttpd: %s", msg);
}

/* ---- the daemon ----------------------------------------------------------------- */

static int parse_cors(server *s, const char *list, char *err, size_t errlen)
{
    const char *p = list;
    while (*p) {
        const char *end = strchr(p, ',');
        size_t n = end ? (size_t)(end - p) : strlen(p);
        while (n > 0 && (*p == ' ' || *p == '\t'))
            p++, n--;
        while (n > 0 && (p[n - 1] == ' ' || p[n - 1] == '\t'))
            n--;
        if (n > 0) {
            char **nc = realloc(s->cors, (size_t)(s->n_cors + 1) * sizeof *nc);
            if (!nc)
                goto oom;
            s->cors = nc;
            if (!(s->cors[s->n_cors] = strndup(p, n)))
                goto oom;
            s->n_cors++;
        }
        if (!end)
            break;
        p = end + 1;
    }
    return 0;
oom:
    snprintf(err, errlen, "out of memory");
    return -1;
}

int http_start(server *s, int *port, char *err, size_t errlen)
{
    struct addrinfo hints, *ai = NULL;
    char portstr[16];
    const cfg *c = s->cfg;
    memset(&hints, 0, sizeof hints);
    hints.ai_flags = AI_NUMERICHOST | AI_NUMERICSERV | AI_PASSIVE;
    hints.ai_socktype = SOCK_STREAM;
    snprintf(portstr, sizeof portstr, "%d", c->port);
    int gai = getaddrinfo(c->host, portstr, &hints, &ai);
    if (gai != 0) {
        snprintf(err, errlen, "--host %s: %s (a numeric IPv4 or IPv6 address)", c->host,
                 gai_strerror(gai));
        return -1;
    }
    {
        struct timespec t;
        clock_gettime(CLOCK_REALTIME, &t);
        atomic_store(&id_counter, (unsigned long long)t.tv_nsec * 1000003ULL ^
                                      (unsigned long long)t.tv_sec << 20 ^ (unsigned)getpid());
    }
    if (parse_cors(s, c->cors_origin, err, errlen) < 0)
        goto fail;
    unsigned flags = MHD_USE_EPOLL_INTERNAL_THREAD | MHD_USE_ITC | MHD_USE_ERROR_LOG |
                     MHD_ALLOW_UPGRADE; /* GET /v1/stream */
    if (ai->ai_family == AF_INET6)
        flags |= MHD_USE_IPv6;
    s->mhd = MHD_start_daemon(
        flags, (uint16_t)c->port, NULL, NULL, on_request, s, MHD_OPTION_EXTERNAL_LOGGER,
        mhd_log, NULL, MHD_OPTION_SOCK_ADDR, ai->ai_addr,
        MHD_OPTION_THREAD_POOL_SIZE, (unsigned)c->threads, MHD_OPTION_CONNECTION_LIMIT,
        (unsigned)c->max_connections, MHD_OPTION_CONNECTION_TIMEOUT, (unsigned)c->timeout,
        /* headers and MHD's read/write buffers; bodies are ours (--max-body) */
        MHD_OPTION_CONNECTION_MEMORY_LIMIT, (size_t)(128 * 1024), MHD_OPTION_NOTIFY_COMPLETED,
        on_completed, s, MHD_OPTION_LISTENING_ADDRESS_REUSE, 1u, MHD_OPTION_END);
    if (!s->mhd) {
        snprintf(err, errlen, "cannot listen on %s:%d (%s)", c->host, c->port,
                 errno ? strerror(errno) : "libmicrohttpd failed to start");
        goto fail;
    }
    const union MHD_DaemonInfo *info = MHD_get_daemon_info(s->mhd, MHD_DAEMON_INFO_BIND_PORT);
    *port = info ? info->port : c->port;
    freeaddrinfo(ai);
    return 0;
fail:
    freeaddrinfo(ai);
    return -1;
}

void http_quiesce(server *s)
{
    if (!s->mhd)
        return;
    MHD_socket fd = MHD_quiesce_daemon(s->mhd);
    if (fd != MHD_INVALID_SOCKET)
        close(fd); /* after quiesce the listening socket is ours to close */
}

void http_stop(server *s)
{
    if (s->mhd)
        MHD_stop_daemon(s->mhd);
    s->mhd = NULL;
    for (int i = 0; i < s->n_cors; i++)
        free(s->cors[i]);
    free(s->cors);
    s->cors = NULL;
    s->n_cors = 0;
}
