/* http.c -- libmicrohttpd glue: one access-handler state machine per request
 * (request line -> headers -> early checks -> body -> handler -> response),
 * the route table, CORS, API keys, request ids, the access log, and the
 * error JSON in place of libmicrohttpd's own error pages. */
#define _GNU_SOURCE /* RTLD_NEXT */
#include "http.h"

#include <arpa/inet.h>
#include <dlfcn.h>
#include <errno.h>
#include <netdb.h>
#include <netinet/in.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <microhttpd.h>

#include "guard.h"
#include "log.h"
#include "metrics.h"
#include "routes.h"
#include "spread.h"
#include "stream.h"
#include "work.h"

/* A query string with more parameters than this is refused (400):
 * libmicrohttpd 0.9.75 stores each in its 128 KiB connection pool and, when
 * that runs out while it parses them, never answers the request. */
#define MAX_QUERY_PARAMS 64
/* Responses at least this large count against --max-inflight-bytes. */
#define RESP_CHARGE_MIN (64 * 1024)
/* At stop, how long the answers the work pool finished may take to go out. */
#define HELD_WAIT_MS 2000

enum { M_GET = 1, M_POST = 2 };

typedef void (*handler_fn)(http_req *);

typedef struct route {
    const char *pattern; /* "*" matches one non-empty path segment */
    int endpoint;        /* EP_* */
    int method;
    handler_fn fn;
    int public;          /* exempt from the API key: health probes */
    int heavy;           /* runs a model: on the work pool, not the HTTP thread (work.h) */
} route;

static const route routes[] = {
    /* the web viewer (routes_web.c): static files, public like the probes,
     * so a browser can load the page; its API calls still need the key */
    {"/", EP_ROOT, M_GET, web_root, 1, 0},
    {"/web/*", EP_WEB, M_GET, web_file, 1, 0},
    {"/openapi.yaml", EP_OPENAPI, M_GET, web_openapi, 1, 0}, /* the schema: public, as the page */
    {"/v1/examples", EP_V1_EXAMPLES, M_GET, web_examples, 0, 0},
    {"/v1/examples/*/*", EP_V1_EXAMPLE, M_GET, web_example, 0, 0},
    {"/v1/react", EP_V1_REACT, M_POST, v1_react, 0, 1},
    {"/v1/models", EP_V1_MODELS, M_GET, v1_models, 0, 0},
    {"/v1/models/*", EP_V1_MODEL, M_GET, v1_model, 0, 0},
    {"/healthz", EP_HEALTHZ, M_GET, v1_healthz, 1, 0},
    {"/metrics", EP_METRICS, M_GET, v1_metrics, 0, 0},
    {"/v2", EP_V2, M_GET, v2_server, 0, 0},
    {"/v2/health/live", EP_V2_LIVE, M_GET, v2_live, 1, 0},
    {"/v2/health/ready", EP_V2_READY, M_GET, v2_ready, 1, 0},
    {"/v2/models/*", EP_V2_MODEL, M_GET, v2_model, 0, 0},
    {"/v2/models/*/ready", EP_V2_MODEL_READY, M_GET, v2_model_ready, 0, 0},
    {"/v2/models/*/infer", EP_V2_INFER, M_POST, v2_infer, 0, 1},
    /* the same three for one version: {version} must be the loaded one */
    {"/v2/models/*/versions/*", EP_V2_MODEL, M_GET, v2_model, 0, 0},
    {"/v2/models/*/versions/*/ready", EP_V2_MODEL_READY, M_GET, v2_model_ready, 0, 0},
    {"/v2/models/*/versions/*/infer", EP_V2_INFER, M_POST, v2_infer, 0, 1},
    {"/v1/stream", EP_V1_STREAM, M_GET, stream_http, 0, 0}, /* WebSocket (stream.c) */
};
#define N_ROUTES (sizeof routes / sizeof routes[0])

/* Per-request state, MHD's *con_cls: made when the request line is in
 * (on_uri), filled when the headers are (the access handler's first call). */
typedef struct conn_ctx {
    http_req rq;
    work_item work;     /* a heavy route's handler, queued on the work pool */
    int held;           /* counted in server.held until on_completed */
    const route *route;
    guard_conn *gc;
    int started;        /* the access handler has seen the headers */
    struct timespec t0;
    char method[16];
    char *path;         /* as routed: percent-decoded by libmicrohttpd */
    char *raw_path;     /* as sent, for the log */
    int bad_kind;       /* the request line is refused: the error kind (0: not), message */
    char bad_msg[128];
    char request_id[72];
    char *body;
    size_t len, cap;    /* cap bytes are held, and counted in --max-inflight-bytes */
    size_t want;        /* Content-Length, when honest */
    size_t resp_charged;
    int too_large;      /* the body went past --max-body: discarded, 413 at the end */
    int too_busy;       /* the body would go past --max-inflight-bytes: 503 at the end */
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

/* ---- libmicrohttpd's own error answers -------------------------------------------
 *
 * libmicrohttpd 0.9.75 answers requests it cannot parse (a bad
 * Content-Length or chunk, a header line without a colon, a URI or headers
 * over its 128 KiB pool, an HTTP version it does not speak) itself, with a
 * built-in HTML page, before any callback of ours runs, and has no option to
 * replace those pages.  It queues them through its public
 * MHD_queue_response, called through its PLT, so the definition below
 * (exported by the executable, found first by the dynamic linker) sees them:
 * every call that does not come from this file (tl_ours) and carries an
 * error status is answered with the error JSON instead, its message picked
 * from what libmicrohttpd logged just before (mhd_log, same thread).
 * tests/integration/test_http_errors.py checks every such answer, so a
 * libmicrohttpd that bound the call internally would fail there. */

typedef enum MHD_Result (*queue_fn)(struct MHD_Connection *, unsigned int, struct MHD_Response *);
static queue_fn real_queue;
static _Thread_local int tl_ours;
static _Thread_local char tl_mhd_msg[512];

static enum MHD_Result queue(struct MHD_Connection *conn, unsigned status, struct MHD_Response *r)
{
    tl_ours = 1;
    enum MHD_Result rc = MHD_queue_response(conn, status, r);
    tl_ours = 0;
    return rc;
}

/* What an error answer of libmicrohttpd's own is about, from its status and
 * the line it logged; the kind (errors.h) is the status's. */
static const char *mhd_error_text(unsigned status, const char *log)
{
    switch (status) {
    case 400:
        if (strstr(log, "chunked encoding"))
            return "body: malformed chunked encoding";
        if (strstr(log, "Content-Length"))
            return "content-length: not a valid length";
        if (strstr(log, "Host"))
            return "host: missing (HTTP/1.1 requires a Host header)";
        return "request: malformed HTTP (a request or header line that does not parse)";
    case 413:
        return strstr(log, "chunk size") ? "body: a chunk is too large"
                                         : "content-length: too large";
    case 414:
        return "uri: too long";
    case 431:
        return "headers: too large or too many";
    case 505:
        return "http version: not supported (HTTP/1.0 and HTTP/1.1 are)";
    case 500:
        return "server: out of memory for the request";
    default:
        return "request: refused";
    }
}

/* Default visibility: the build hides every symbol (-fvisibility=hidden),
 * and a hidden definition is not in the executable's dynamic symbol table,
 * so libmicrohttpd's PLT would bind to its own. */
__attribute__((visibility("default"))) enum MHD_Result
MHD_queue_response(struct MHD_Connection *connection, unsigned int status_code,
                   struct MHD_Response *response)
{
    if (!real_queue)
        return MHD_NO; /* http_start resolves it before any connection */
    if (tl_ours || status_code < 400)
        return real_queue(connection, status_code, response);
    const char *msg = mhd_error_text(status_code, tl_mhd_msg);
    size_t len;
    /* A bad Content-Length is found while libmicrohttpd 0.9.75 takes the
     * headers in, and an answer queued then has its status line and
     * headers sent twice.  That one is written here, and the connection
     * closed (MHD_NO); nothing else has been sent on it yet. */
    int direct = strstr(tl_mhd_msg, "Content-Length") != NULL;
    tl_mhd_msg[0] = '\0';
    /* the status is libmicrohttpd's, which "code" keeps even where the
     * table has no row of its own for it; the type is its kind's */
    char *body = pj_encode_error((int)status_code, rd_err_type(rd_err_of_status((int)status_code)),
                                 msg, &len);
    if (direct && body) {
        const union MHD_ConnectionInfo *ci =
            MHD_get_connection_info(connection, MHD_CONNECTION_INFO_CONNECTION_FD);
        char head[256];
        int n = snprintf(head, sizeof head,
                         "HTTP/1.1 %u %s\r\nContent-Type: application/json\r\n"
                         "Connection: close\r\nContent-Length: %zu\r\n\r\n",
                         status_code, status_code == 413 ? "Content Too Large" : "Bad Request",
                         len);
        if (ci && n > 0 && send(ci->connect_fd, head, (size_t)n, MSG_DONTWAIT | MSG_NOSIGNAL) == n &&
            send(ci->connect_fd, body, len, MSG_DONTWAIT | MSG_NOSIGNAL) == (ssize_t)len) {
            free(body);
            guard_note_status(guard_of(connection), (int)status_code);
            shutdown(ci->connect_fd, SHUT_WR);
            return MHD_NO; /* libmicrohttpd closes the connection */
        }
    }
    struct MHD_Response *j =
        body ? MHD_create_response_from_buffer(len, body, MHD_RESPMEM_MUST_FREE) : NULL;
    if (!j) {
        free(body);
        return real_queue(connection, status_code, response);
    }
    if (MHD_add_response_header(j, MHD_HTTP_HEADER_CONTENT_TYPE, "application/json") != MHD_YES ||
        MHD_add_response_header(j, MHD_HTTP_HEADER_CONNECTION, "close") != MHD_YES) {
        MHD_destroy_response(j);
        return real_queue(connection, status_code, response);
    }
    enum MHD_Result rc = real_queue(connection, status_code, j);
    MHD_destroy_response(j); /* queued: libmicrohttpd holds its own reference */
    return rc;
}

/* ---- small helpers ---------------------------------------------------------- */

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

/* The first "*" goes to param, a second to param2 (at most two a pattern). */
static int match(const char *pat, const char *path, char *param, size_t cap, char *param2,
                 size_t cap2)
{
    int star = 0;
    while (*pat && *path) {
        if (*pat == '*') {
            const char *end = strchr(path, '/');
            size_t n = end ? (size_t)(end - path) : strlen(path);
            char *to = star ? param2 : param;
            if (n == 0 || n >= (star ? cap2 : cap) || star > 1)
                return 0;
            memcpy(to, path, n);
            to[n] = '\0';
            star++;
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

static const route *find_route(const char *path, char *param, size_t cap, char *param2,
                               size_t cap2)
{
    for (size_t i = 0; i < N_ROUTES; i++) {
        param2[0] = '\0'; /* a pattern that failed after its second star left one */
        if (match(routes[i].pattern, path, param, cap, param2, cap2))
            return &routes[i];
    }
    param2[0] = '\0';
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
    /* the body is done with: give its bytes back before the answer's count */
    free(c->body);
    c->body = NULL;
    guard_bytes_give(s->guard, c->cap);
    c->len = c->cap = 0;
    if (rq->resp_len >= RESP_CHARGE_MIN) {
        if (guard_bytes_take(s->guard, rq->resp_len)) {
            c->resp_charged = rq->resp_len;
        } else {
            rd_error(rq, RD_E_OVERLOADED,
                     "server: %zu MiB of requests and answers in memory, the limit "
                     "(--max-inflight-bytes); retry later",
                     s->cfg->max_inflight_bytes >> 20);
        }
    }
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
    if (c->gc && guard_is_reserve(c->gc)) /* the reserve is for the probes: free it now */
        ok &= MHD_add_response_header(resp, MHD_HTTP_HEADER_CONNECTION, "close") == MHD_YES;
    c->status = rq->status;
    c->bytes = rq->resp_len;
    enum MHD_Result r = ok ? queue(conn, (unsigned)rq->status, resp) : MHD_NO;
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
    guard_phase(s->guard, c->gc, GP_UPGRADED); /* the socket is the session's */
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
    enum MHD_Result r = ok ? queue(conn, MHD_HTTP_SWITCHING_PROTOCOLS, resp) : MHD_NO;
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
        rd_quote(q, sizeof q, c->path);
        rd_error(rq, RD_E_NOT_FOUND, "path: no endpoint \"%s\"", q);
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
            rd_quote(q, sizeof q, origin);
            rd_error(rq, RD_E_FORBIDDEN, "origin: \"%s\" is not allowed", q);
            return 1;
        }
        *preflight = 1;
        rq->status = 204;
        rq->ctype = NULL;
        return 1;
    }
    if (!((r->method == M_GET && is_get) || (r->method == M_POST && is_post))) {
        rd_quote(q, sizeof q, c->method);
        *allow = allow_of(r);
        rd_error(rq, RD_E_METHOD, "method: %s not allowed on %s (allowed: %s)", q, r->pattern,
                 allow_of(r)); /* the same list as the Allow header */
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
                rd_error(rq, RD_E_UNAUTHORIZED, "api_key: wrong API key");
                return 1;
            }
        } else if (!auth || strncasecmp(auth, "Bearer", 6) != 0 ||
                   (auth[6] != ' ' && auth[6] != '\t')) {
            /* the scheme is case-insensitive (RFC 7235 2.1) */
            rd_error(rq, RD_E_UNAUTHORIZED,
                     "authorization: missing, expected \"Authorization: Bearer KEY\"");
            return 1;
        } else if (!key_ok(s->cfg->api_key, auth + 6 + strspn(auth + 6, " \t"))) {
            rd_error(rq, RD_E_UNAUTHORIZED, "authorization: wrong API key");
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
                rd_error(rq, RD_E_TOO_LARGE, "body: %s bytes, more than the limit of %zu",
                         errno == ERANGE ? "too many" : cl, s->cfg->max_body);
                return 1;
            }
            if (end != cl && n > 0 && n <= s->cfg->max_body)
                c->want = (size_t)n; /* the body's buffer grows to this at most */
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

static void refuse(conn_ctx *c, int kind, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));
static void refuse(conn_ctx *c, int kind, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(c->bad_msg, sizeof c->bad_msg, fmt, ap);
    va_end(ap);
    c->bad_kind = kind;
}

/* The request line is in (MHD_OPTION_URI_LOG_CALLBACK): uri is the raw
 * request target, before libmicrohttpd splits off and decodes the query.
 * What decoding would hide is refused here: %00 (it would cut the path, and
 * the log's, at the NUL: /web/viewer.js%00.png served viewer.js) and %2F
 * (an encoded slash routed as a separator: /v1%2fmodels was /v1/models). */
static void *on_uri(void *cls, const char *uri, struct MHD_Connection *conn)
{
    server *s = cls;
    guard_request_line(s->guard, guard_of(conn));
    conn_ctx *c = calloc(1, sizeof *c);
    if (!c)
        return NULL; /* the access handler makes one, without these checks */
    clock_gettime(CLOCK_MONOTONIC, &c->t0);
    if (!uri)
        uri = "";
    size_t plen = strcspn(uri, "?");
    c->raw_path = strndup(uri, plen < 2048 ? plen : 2048);
    int params = 0;
    for (const char *p = uri; *p; p++) {
        if (p[0] == '%' && p[1] == '0' && p[2] == '0') {
            refuse(c, RD_E_INVALID, "uri: %%00 (a NUL byte) is not allowed");
            break;
        }
        if ((size_t)(p - uri) < plen && p[0] == '%' && p[1] == '2' && (p[2] == 'f' || p[2] == 'F')) {
            refuse(c, RD_E_INVALID, "path: an encoded slash (%%2F) is not allowed");
            break;
        }
        if (*p == '&')
            params++;
    }
    if (params >= MAX_QUERY_PARAMS && uri[plen] == '?') {
        refuse(c, RD_E_INVALID, "query: more than %d parameters", MAX_QUERY_PARAMS);
        /* libmicrohttpd parses the query right after this call, from this
         * buffer (its own, writable): an empty one it cannot choke on */
        ((char *)uri)[plen + 1] = '\0';
    }
    return c;
}

/* Bytes of the header section libmicrohttpd kept: the request line and
 * each "Key: value" line with its CRLF.  A header value with a NUL byte
 * in it is cut there (the rest of the line is still counted in the
 * section's size), so the two differ.  Key and value of one line are in
 * one buffer, which libmicrohttpd's own header size assumes too; a value
 * that is not (an obsolete folded line, copied) makes the count unknown:
 * 0, and the check is skipped. */
typedef struct hdr_count {
    uintptr_t lo, hi;
    size_t bytes;
    int unknown;
} hdr_count;

static enum MHD_Result count_header(void *cls, enum MHD_ValueKind kind, const char *key,
                                    size_t key_size, const char *value, size_t value_size)
{
    hdr_count *h = cls;
    uintptr_t k = (uintptr_t)key, v = (uintptr_t)value;
    (void)kind;
    (void)key_size;
    if (!value || v < k || v < h->lo || v + value_size > h->hi) {
        h->unknown = 1;
        return MHD_NO;
    }
    h->bytes += (size_t)(v - k) + value_size + 2;
    return MHD_YES;
}

static int header_has_nul(struct MHD_Connection *conn, const char *method, const char *version)
{
    const union MHD_ConnectionInfo *ci =
        MHD_get_connection_info(conn, MHD_CONNECTION_INFO_REQUEST_HEADER_SIZE);
    if (!ci || !method || !version)
        return 0;
    uintptr_t m = (uintptr_t)method, v = (uintptr_t)version;
    if (v < m || v - m > ci->header_size)
        return 0;
    hdr_count h = {.lo = m, .hi = m + ci->header_size};
    h.bytes = (size_t)(v - m) + strlen(version) + 2 + 2; /* request line, final CRLF */
    MHD_get_connection_values_n(conn, MHD_HEADER_KIND, count_header, &h);
    return !h.unknown && ci->header_size > h.bytes;
}

/* HTTP-level checks before the route's: what on_uri refused, a
 * Transfer-Encoding other than chunked (libmicrohttpd would read such a
 * body until the connection closes), HTTP/1.1 without Host, a NUL byte in
 * a header, and on a reserve connection anything but a health probe.
 * 1 with the answer in c->rq. */
static int protocol_checks(server *s, conn_ctx *c, struct MHD_Connection *conn,
                           const char *method, const char *version)
{
    http_req *rq = &c->rq;
    char q[400];
    if (c->bad_kind) {
        rd_error(rq, c->bad_kind, "%s", c->bad_msg);
        return 1;
    }
    const char *te =
        MHD_lookup_connection_value(conn, MHD_HEADER_KIND, MHD_HTTP_HEADER_TRANSFER_ENCODING);
    if (te && strcasecmp(te, "chunked") != 0) {
        rd_quote(q, sizeof q, te);
        rd_error(rq, RD_E_NOT_IMPLEMENTED,
                 "transfer-encoding: \"%s\" is not supported (only chunked)", q);
        return 1;
    }
    if (version && strcmp(version, MHD_HTTP_VERSION_1_1) == 0 &&
        !MHD_lookup_connection_value(conn, MHD_HEADER_KIND, MHD_HTTP_HEADER_HOST)) {
        rd_error(rq, RD_E_INVALID, "host: missing (HTTP/1.1 requires a Host header)");
        return 1;
    }
    if (header_has_nul(conn, method, version)) {
        rd_error(rq, RD_E_INVALID, "headers: a header value has a NUL byte");
        return 1;
    }
    int ep = c->route ? c->route->endpoint : EP_OTHER;
    if (guard_is_reserve(c->gc) && ep != EP_HEALTHZ && ep != EP_V2_LIVE && ep != EP_V2_READY) {
        rd_error(rq, RD_E_OVERLOADED,
                 "server: %d connections open, the limit (--max-connections); retry later",
                 s->cfg->max_connections);
        return 1;
    }
    return 0;
}

/* The first call: the headers are in.  Returns what the access handler
 * returns. */
static enum MHD_Result on_headers(server *s, conn_ctx *c, struct MHD_Connection *conn,
                                  const char *url, const char *method, const char *version)
{
    const char *allow = NULL;
    int preflight = 0;
    c->started = 1;
    c->gc = guard_of(conn);
    atomic_fetch_add(&s->active, 1);
    met_inflight_add(1);
    snprintf(c->method, sizeof c->method, "%s", method);
    if (!(c->path = strdup(url)))
        return MHD_NO;
    if (!c->raw_path && !(c->raw_path = strdup(url)))
        return MHD_NO;
    const char *rid = MHD_lookup_connection_value(conn, MHD_HEADER_KIND, "X-Request-Id");
    if (sane_id(rid))
        snprintf(c->request_id, sizeof c->request_id, "%s", rid);
    else
        new_id(c->request_id, sizeof c->request_id);
    c->rq.srv = s;
    c->rq.conn = conn;
    c->rq.binary_tensors = MHD_lookup_connection_value(conn, MHD_HEADER_KIND,
                                                       "Inference-Header-Content-Length") != NULL;
    c->rq.method = c->method;
    c->rq.path = c->path;
    c->route = find_route(c->path, c->rq.param, sizeof c->rq.param, c->rq.param2,
                          sizeof c->rq.param2);
    int body = MHD_lookup_connection_value(conn, MHD_HEADER_KIND,
                                           MHD_HTTP_HEADER_TRANSFER_ENCODING) != NULL ||
               has_body_length(conn);
    guard_phase(s->guard, c->gc, body ? GP_BODY : GP_BUSY);
    int answer = protocol_checks(s, c, conn, method, version) ||
                 early_checks(s, c, conn, &allow, &preflight);
    if (!answer && c->route->endpoint == EP_V1_STREAM && body) {
        /* RFC 6455 handshakes have no body; one that announces a body
         * would hold a session slot until the body came */
        rd_error(&c->rq, RD_E_INVALID,
                 "stream: an upgrade request has no body (Content-Length or "
                 "Transfer-Encoding given)");
        answer = 1;
    }
    if (answer) {
        /* A body on its way would be read in vain: answer now, and MHD
         * closes the connection.  Otherwise answer on the next call, when
         * MHD knows the request is complete and can keep the connection
         * alive (0.9.75 closes after an answer queued on the first call). */
        if (body)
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
}

/* A piece of the body: kept up to --max-body, and as long as the bytes
 * held by every request fit --max-inflight-bytes; past either the rest is
 * read and dropped, and the answer (413, 503) goes out when it ends
 * (libmicrohttpd 0.9.75 cannot answer in the middle of an upload). */
static enum MHD_Result on_body(server *s, conn_ctx *c, const char *data, size_t n)
{
    size_t max = s->cfg->max_body;
    if (c->answered || c->too_large || c->too_busy)
        return MHD_YES;
    if (n > max - c->len) {
        c->too_large = 1;
        goto drop;
    }
    if (c->len + n > c->cap) {
        /* grow by doubling (bytes held follow bytes received, whatever the
         * Content-Length says), to the honest Content-Length at most */
        size_t cap = c->cap * 2 > c->len + n ? c->cap * 2 : c->len + n;
        if (cap < 16384)
            cap = 16384;
        if (c->want && cap > c->want && c->len + n <= c->want)
            cap = c->want;
        if (cap > max)
            cap = max;
        if (!guard_bytes_take(s->guard, cap - c->cap)) {
            c->too_busy = 1;
            goto drop;
        }
        char *nb = realloc(c->body, cap);
        if (!nb) {
            guard_bytes_give(s->guard, cap - c->cap);
            return MHD_NO;
        }
        c->body = nb;
        c->cap = cap;
    }
    memcpy(c->body + c->len, data, n);
    c->len += n;
    return MHD_YES;
drop:
    free(c->body);
    c->body = NULL;
    guard_bytes_give(s->guard, c->cap);
    c->len = c->cap = 0;
    return MHD_YES;
}

/* A heavy route's handler on a pool thread (work.h); the connection is
 * suspended until it is done, and its HTTP thread then sends the answer. */
static void run_heavy(work_item *it, int cancelled)
{
    conn_ctx *c = (conn_ctx *)((char *)it - offsetof(conn_ctx, work));
    if (cancelled)
        rd_error(&c->rq, RD_E_OVERLOADED, "server: shutting down");
    else
        c->route->fn(&c->rq);
    if (!c->rq.status)
        rd_error(&c->rq, RD_E_INTERNAL, "server: no answer");
    c->deferred = 1; /* sent by the HTTP thread after the resume (its lock orders them) */
    atomic_fetch_sub(&c->rq.srv->pooled, 1);
    MHD_resume_connection(c->rq.conn);
}

static enum MHD_Result on_request(void *cls, struct MHD_Connection *conn, const char *url,
                                  const char *method, const char *version,
                                  const char *upload_data, size_t *upload_data_size,
                                  void **con_cls)
{
    server *s = cls;
    conn_ctx *c = *con_cls;
    if (!c) { /* on_uri could not make it */
        if (!(c = calloc(1, sizeof *c)))
            return MHD_NO;
        clock_gettime(CLOCK_MONOTONIC, &c->t0);
        *con_cls = c;
    }
    if (!c->started)
        return on_headers(s, c, conn, url, method, version);
    if (*upload_data_size > 0) {
        size_t n = *upload_data_size;
        *upload_data_size = 0;
        return on_body(s, c, upload_data, n);
    }
    if (c->answered)
        return MHD_YES;
    guard_phase(s->guard, c->gc, GP_BUSY);
    if (c->deferred && c->upgrade)
        return send_upgrade(s, c, conn);
    if (c->deferred)
        return send_reply(s, c, conn, c->allow, c->preflight);
    /* the whole request is in */
    if (c->too_large) {
        rd_error(&c->rq, RD_E_TOO_LARGE, "body: more than the limit of %zu bytes",
                 s->cfg->max_body);
        return send_reply(s, c, conn, NULL, 0);
    }
    if (c->too_busy) {
        rd_error(&c->rq, RD_E_OVERLOADED,
                 "server: %zu MiB of requests and answers in memory, the limit "
                 "(--max-inflight-bytes); retry later",
                 s->cfg->max_inflight_bytes >> 20);
        return send_reply(s, c, conn, NULL, 0);
    }
    c->rq.body = c->body ? c->body : "";
    c->rq.body_len = c->len;
    if (c->route->heavy && s->work) {
        /* --max-inflight bounds what waits and runs on the pool: past it a
         * request is refused at once rather than queued */
        if (atomic_fetch_add(&s->pooled, 1) >= s->cfg->max_inflight) {
            atomic_fetch_sub(&s->pooled, 1);
            rd_error(&c->rq, RD_E_OVERLOADED,
                     "server: %d inferences running or waiting, the limit (--max-inflight); "
                     "retry later",
                     s->cfg->max_inflight);
            return send_reply(s, c, conn, NULL, 0);
        }
        c->held = 1;
        atomic_fetch_add(&s->held, 1);
        /* suspended before it is queued, so the pool's resume always
         * follows the suspend */
        MHD_suspend_connection(conn);
        c->work.run = run_heavy;
        if (work_submit(s->work, &c->work) == 0)
            return MHD_YES; /* the pool resumes it; then the branch above */
        atomic_fetch_sub(&s->pooled, 1);
        MHD_resume_connection(conn);
        rd_error(&c->rq, RD_E_OVERLOADED, "server: shutting down");
        return send_reply(s, c, conn, NULL, 0);
    }
    c->route->fn(&c->rq);
    if (!c->rq.status)
        rd_error(&c->rq, RD_E_INTERNAL, "server: no answer");
    return send_reply(s, c, conn, NULL, 0);
}

static void on_completed(void *cls, struct MHD_Connection *conn, void **con_cls,
                         enum MHD_RequestTerminationCode toe)
{
    server *s = cls;
    conn_ctx *c = *con_cls;
    (void)toe;
    if (!c)
        return;
    guard_phase(s->guard, c->gc ? c->gc : guard_of(conn), GP_IDLE);
    double secs = seconds_since(&c->t0);
    int ep = c->route ? c->route->endpoint : EP_OTHER;
    int status = c->status;
    if (!c->started) { /* refused by libmicrohttpd before its headers were in */
        const union MHD_ConnectionInfo *ci =
            MHD_get_connection_info(conn, MHD_CONNECTION_INFO_HTTP_STATUS);
        status = ci && ci->http_status ? (int)ci->http_status
                                       : guard_noted_status(guard_of(conn));
    }
    if (c->started || status)
        log_access(c->started ? c->method : "-", c->raw_path ? c->raw_path : "?", status,
                   c->bytes, (unsigned long long)(secs * 1e6),
                   c->started ? c->request_id : "-");
    if (c->started || status)
        met_request(ep, c->rq.met_model, status, secs);
    if (c->started) {
        met_inflight_add(-1);
        if (c->upgrade) /* a 101 that never reached the session */
            stream_release_slot(s);
    }
    guard_bytes_give(s->guard, c->cap + c->resp_charged);
    if (c->held)
        atomic_fetch_sub(&s->held, 1);
    free(c->rq.resp);
    free(c->body);
    free(c->path);
    free(c->raw_path);
    int started = c->started;
    free(c);
    *con_cls = NULL;
    if (started)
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
    /* what an error answer of libmicrohttpd's own is about (MHD_queue_response) */
    memcpy(tl_mhd_msg, msg, n + 1);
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

/* The listening socket, made here rather than by libmicrohttpd so that a
 * port in use is named as such.  SO_REUSEADDR only lets a restart bind
 * past connections in TIME_WAIT (on Linux it never lets two sockets listen
 * on one port); SO_REUSEPORT, which does, only with --reuse-port. */
static int listen_on(const cfg *c, const struct addrinfo *ai, char *err, size_t errlen)
{
    int one = 1;
    int fd = socket(ai->ai_family, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
    if (fd < 0) {
        snprintf(err, errlen, "cannot listen on %s:%d: %s", c->host, c->port, strerror(errno));
        return -1;
    }
    if (setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one) < 0 ||
        (c->reuse_port && setsockopt(fd, SOL_SOCKET, SO_REUSEPORT, &one, sizeof one) < 0) ||
        (ai->ai_family == AF_INET6 &&
         setsockopt(fd, IPPROTO_IPV6, IPV6_V6ONLY, &one, sizeof one) < 0)) {
        snprintf(err, errlen, "cannot listen on %s:%d: setsockopt: %s", c->host, c->port,
                 strerror(errno));
        close(fd);
        return -1;
    }
    if (bind(fd, ai->ai_addr, ai->ai_addrlen) < 0) {
        if (errno == EADDRINUSE)
            snprintf(err, errlen,
                     "port %d is in use (on %s; another reactd? --reuse-port shares a port "
                     "on purpose)",
                     c->port, c->host);
        else
            snprintf(err, errlen, "cannot listen on %s:%d: %s", c->host, c->port,
                     strerror(errno));
        close(fd);
        return -1;
    }
    if (listen(fd, SOMAXCONN) < 0) {
        snprintf(err, errlen, "cannot listen on %s:%d: %s", c->host, c->port, strerror(errno));
        close(fd);
        return -1;
    }
    return fd;
}

/* The port the socket is bound to (--port 0 picks one). */
static int bound_port(int fd, int port)
{
    struct sockaddr_storage sa;
    socklen_t salen = sizeof sa;
    if (getsockname(fd, (struct sockaddr *)&sa, &salen) == 0)
        port = ntohs(sa.ss_family == AF_INET6 ? ((struct sockaddr_in6 *)&sa)->sin6_port
                                              : ((struct sockaddr_in *)&sa)->sin_port);
    return port;
}

/* One worker: a single-thread libmicrohttpd daemon with no listening
 * socket of its own; the acceptor (spread.c) hands it its connections,
 * and ITC wakes its thread when it does. */
static struct MHD_Daemon *start_worker(server *s, int i)
{
    const cfg *c = s->cfg;
    unsigned flags = MHD_USE_EPOLL_INTERNAL_THREAD | MHD_USE_ITC | MHD_USE_ERROR_LOG |
                     MHD_USE_NO_LISTEN_SOCKET | MHD_ALLOW_UPGRADE /* GET /v1/stream */ |
                     MHD_ALLOW_SUSPEND_RESUME; /* the heavy routes, on the work pool */
    return MHD_start_daemon(
        flags, 0, NULL, NULL, on_request, s, MHD_OPTION_EXTERNAL_LOGGER, mhd_log, NULL,
        /* the acceptor keeps the limit for all the workers together, so one
         * worker never refuses a connection it is handed */
        MHD_OPTION_CONNECTION_LIMIT, (unsigned)(c->max_connections + GUARD_RESERVE),
        MHD_OPTION_CONNECTION_TIMEOUT, (unsigned)c->timeout,
        /* headers and MHD's read/write buffers; bodies are ours (--max-body) */
        MHD_OPTION_CONNECTION_MEMORY_LIMIT, (size_t)(128 * 1024), MHD_OPTION_NOTIFY_COMPLETED,
        on_completed, s, MHD_OPTION_NOTIFY_CONNECTION, spread_notify,
        spread_slot(s->spread, i), MHD_OPTION_URI_LOG_CALLBACK, on_uri, s, MHD_OPTION_END);
}

/* --threads workers, then the acceptor on fd (which it owns from then
 * on; closed here when the workers cannot start). */
static int start_workers(server *s, int fd, char *err, size_t errlen)
{
    const cfg *c = s->cfg;
    /* the guard keeps --max-connections; the rest is the probes' reserve */
    s->spread = spread_new(c->threads, c->max_connections + GUARD_RESERVE, guard_notify,
                           s->guard, err, errlen);
    if (!s->spread) {
        close(fd);
        return -1;
    }
    for (int i = 0; i < c->threads; i++) {
        struct MHD_Daemon *d = start_worker(s, i);
        if (!d) {
            snprintf(err, errlen, "cannot start HTTP worker %d of %d (%s)", i + 1, c->threads,
                     errno ? strerror(errno) : "libmicrohttpd failed to start");
            close(fd);
            return -1; /* http_stop stops the ones that started */
        }
        spread_set_daemon(s->spread, i, d);
    }
    return spread_start(s->spread, fd, err, errlen);
}

int http_start(server *s, int *port, char *err, size_t errlen)
{
    struct addrinfo hints, *ai = NULL;
    char portstr[16];
    const cfg *c = s->cfg;
    int fd = -1;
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
    /* libmicrohttpd's MHD_queue_response, which ours passes everything to */
    if (!(real_queue = (queue_fn)dlsym(RTLD_NEXT, "MHD_queue_response"))) {
        snprintf(err, errlen, "libmicrohttpd: no MHD_queue_response (%s)", dlerror());
        goto fail;
    }
    if (parse_cors(s, c->cors_origin, err, errlen) < 0)
        goto fail;
    if (!(s->guard = guard_new(c, err, errlen)))
        goto fail;
    if (!(s->work = work_new(c->work_threads))) {
        snprintf(err, errlen, "cannot start %d work threads (out of memory or threads)",
                 c->work_threads);
        goto fail;
    }
    if ((fd = listen_on(c, ai, err, errlen)) < 0)
        goto fail;
    *port = bound_port(fd, c->port);
    if (start_workers(s, fd, err, errlen) < 0)
        goto fail;
    freeaddrinfo(ai);
    return 0;
fail:
    freeaddrinfo(ai);
    return -1;
}

void http_quiesce(server *s)
{
    spread_quiesce(s->spread); /* the acceptor ends, the listening socket closes */
}

void http_stop(server *s)
{
    spread_quiesce(s->spread);
    /* before the workers stop: every suspended connection is resumed
     * (answered, or told the server is shutting down), since libmicrohttpd
     * must not be stopped with one still suspended */
    work_stop(s->work);
    /* The pool has resumed every connection it had; libmicrohttpd sends
     * their answers on its next turns, but once stopping it closes what is
     * still open without sending.  So wait, a bounded time (a client that
     * does not read its answer must not hold the exit), until each is
     * completed. */
    for (int ms = 0; ms < HELD_WAIT_MS && atomic_load(&s->held) > 0; ms += 5)
        nanosleep(&(struct timespec){0, 5 * 1000 * 1000}, NULL);
    for (int i = 0; s->spread && i < spread_workers(s->spread); i++)
        if (spread_daemon(s->spread, i))
            MHD_stop_daemon(spread_daemon(s->spread, i));
    spread_free(s->spread);
    s->spread = NULL;
    work_free(s->work); /* no HTTP thread is left to queue on it */
    s->work = NULL;
    guard_free(s->guard); /* every connection it watched is closed now */
    s->guard = NULL;
    for (int i = 0; i < s->n_cors; i++)
        free(s->cors[i]);
    free(s->cors);
    s->cors = NULL;
    s->n_cors = 0;
}
