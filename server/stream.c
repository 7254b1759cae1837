/* stream.c -- WebSocket sessions of GET /v1/stream (proto/streaming.md):
 * the session table, the handshake checks, one thread per session reading
 * frames with the proto/ws.h codec and answering the messages of
 * proto/stream_msg.h over an rg_stream, limits, drain. */
#include "stream.h"

#include <errno.h>
#include <fcntl.h>
#include <stdarg.h>
#include <math.h>
#include <poll.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include "log.h"
#include "metrics.h"
#include "stream_msg.h"

#define WRITE_TIMEOUT_MS 10000 /* a client that reads nothing for this long is dropped */
#define CLOSE_WAIT_MS 1000     /* after our Close, how long the client's may take */

typedef struct session session;

typedef struct streams {
    pthread_mutex_t mu;
    session *head;       /* every session whose thread has not been joined */
    atomic_int reserved; /* slots: accepted handshakes and running sessions */
    atomic_int running;
    atomic_ullong ids;
    int stopfd;          /* an eventfd, readable from the drain on */
    atomic_int stopping;
    int closed;          /* under mu: stream_close ran, no session may start */
    int reaping;         /* under mu: a session thread is joining ended ones */
} streams;

struct session {
    server *srv;
    streams *mgr;
    session *next;
    pthread_t th;
    int done; /* the thread has finished (under mgr->mu): join and free */
    int fd;
    struct MHD_UpgradeResponseHandle *urh;
    char id[24], request_id[72];
    struct timespec t0, last_in;
    /* input: in[0..in_len) bytes read and not yet parsed */
    uint8_t *in;
    size_t in_len, in_cap;
    ws_assembler as;
    ws_buf out;
    /* the session proper, once started */
    reg_model *v;
    rg_stream *st;
    int joints, want_attention, f32, max_frames;
    double scale;  /* metres per unit of the client's poses ("units" of start) */
    rg_real *pose, *reaction, *attn;
    float *fbuf;
    /* frames answered since the last flush, for the latency histogram */
    int pending_frames;
    struct timespec batch_t0;
    /* the end */
    int close_code;        /* the Close we sent (0: none yet) */
    int outcome;           /* MET_SO_* */
    int peer_closed;       /* the client's Close came */
    int eof;               /* the socket is dead */
};

static double elapsed(const struct timespec *a, const struct timespec *b)
{
    return (double)(b->tv_sec - a->tv_sec) + (double)(b->tv_nsec - a->tv_nsec) / 1e9;
}

static void now(struct timespec *t)
{
    clock_gettime(CLOCK_MONOTONIC, t);
}

/* ---- the table ---------------------------------------------------------------- */

int stream_init(server *s, char *err, size_t errlen)
{
    streams *m = calloc(1, sizeof *m);
    if (!m) {
        snprintf(err, errlen, "out of memory");
        return -1;
    }
    if (pthread_mutex_init(&m->mu, NULL) != 0) {
        free(m);
        snprintf(err, errlen, "pthread_mutex_init failed");
        return -1;
    }
    if ((m->stopfd = eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK)) < 0) {
        snprintf(err, errlen, "eventfd: %s", strerror(errno));
        pthread_mutex_destroy(&m->mu);
        free(m);
        return -1;
    }
    struct timespec t;
    clock_gettime(CLOCK_REALTIME, &t);
    atomic_init(&m->ids, (unsigned long long)t.tv_nsec * 2654435761ULL ^
                             (unsigned long long)t.tv_sec << 24 ^ (unsigned)getpid());
    s->streams = m;
    return 0;
}

int stream_count(server *s)
{
    return s->streams ? atomic_load(&s->streams->running) : 0;
}

void stream_release_slot(server *s)
{
    atomic_fetch_sub(&s->streams->reserved, 1);
}

static void session_free(session *ss)
{
    ws_assembler_free(&ss->as);
    ws_buf_free(&ss->out);
    rg_stream_free(ss->st);
    reg_release(ss->v);
    free(ss->pose);
    free(ss->reaction);
    free(ss->attn);
    free(ss->fbuf);
    free(ss->in);
    free(ss);
}

/* Join and free the sessions whose threads have ended; with all, every one
 * (waiting for those still running). */
static void reap(streams *m, int all)
{
    for (;;) {
        session *found = NULL, **pp;
        pthread_mutex_lock(&m->mu);
        for (pp = &m->head; *pp; pp = &(*pp)->next)
            if ((*pp)->done || all) {
                found = *pp;
                *pp = found->next;
                break;
            }
        pthread_mutex_unlock(&m->mu);
        if (!found)
            return;
        pthread_join(found->th, NULL);
        session_free(found);
    }
}

/* At a session thread's end: join the sessions that ended before it, so
 * their threads' stacks go now rather than at the next session's start
 * (200 ended sessions kept 16 MB of stacks).  One thread reaps at a time,
 * so no two ever join each other; the last to end waits for the next. */
static void reap_ended(streams *m, session *self)
{
    pthread_mutex_lock(&m->mu);
    if (m->reaping) {
        pthread_mutex_unlock(&m->mu);
        return;
    }
    m->reaping = 1;
    for (;;) {
        session *found = NULL, **pp;
        for (pp = &m->head; *pp; pp = &(*pp)->next)
            if ((*pp)->done && *pp != self) {
                found = *pp;
                *pp = found->next;
                break;
            }
        if (!found)
            break;
        pthread_mutex_unlock(&m->mu);
        pthread_join(found->th, NULL);
        session_free(found);
        pthread_mutex_lock(&m->mu);
    }
    m->reaping = 0;
    pthread_mutex_unlock(&m->mu);
}

void stream_drain(server *s)
{
    streams *m = s->streams;
    if (!m)
        return;
    atomic_store(&m->stopping, 1);
    uint64_t one = 1;
    if (write(m->stopfd, &one, sizeof one) < 0) { /* cannot fail: the counter is far from full */
    }
}

void stream_close(server *s)
{
    streams *m = s->streams;
    if (!m)
        return;
    stream_drain(s);
    for (;;) {
        reap(m, 1);
        /* a session that started while we joined is joined on the next
         * turn; once the list is empty under the lock, none can start */
        pthread_mutex_lock(&m->mu);
        int empty = m->head == NULL;
        if (empty)
            m->closed = 1;
        pthread_mutex_unlock(&m->mu);
        if (empty)
            return;
    }
}

void stream_free(server *s)
{
    streams *m = s->streams;
    if (!m)
        return;
    stream_close(s);
    close(m->stopfd);
    pthread_mutex_destroy(&m->mu);
    free(m);
    s->streams = NULL;
}

/* ---- the handshake -------------------------------------------------------------- */

static int origin_ok(const server *s, const char *origin)
{
    if (s->n_cors == 0 || !origin) /* no list, or not a browser */
        return 1;
    for (int i = 0; i < s->n_cors; i++)
        if (strcmp(s->cors[i], origin) == 0)
            return 1;
    return 0;
}

int stream_check_upgrade(server *s, struct MHD_Connection *conn, http_req *rq,
                         const char *http_version, char accept[WS_ACCEPT_SIZE],
                         const char **hname, const char **hvalue)
{
    streams *m = s->streams;
    ws_error e;
    char q[400];
    const char *origin = MHD_lookup_connection_value(conn, MHD_HEADER_KIND, "Origin");
    *hname = *hvalue = NULL;
    if (!origin_ok(s, origin)) {
        rd_quote(q, sizeof q, origin);
        rd_error(rq, RD_E_FORBIDDEN, "origin: \"%s\" is not allowed", q);
        return 1;
    }
    ws_handshake h = {
        .method = rq->method,
        .http_version = http_version,
        .upgrade = MHD_lookup_connection_value(conn, MHD_HEADER_KIND, "Upgrade"),
        .connection = MHD_lookup_connection_value(conn, MHD_HEADER_KIND, "Connection"),
        .version = MHD_lookup_connection_value(conn, MHD_HEADER_KIND, "Sec-WebSocket-Version"),
        .key = MHD_lookup_connection_value(conn, MHD_HEADER_KIND, "Sec-WebSocket-Key"),
    };
    if (ws_check_handshake(&h, &e) < 0) {
        /* the codec's statuses are RFC 6455's (400, 405, 426); the kind and
         * so the type are the table's */
        int kind = rd_err_of_status(e.status ? e.status : 400);
        if (kind == RD_E_UPGRADE) {
            *hname = "Sec-WebSocket-Version";
            *hvalue = "13";
        } else if (kind == RD_E_METHOD) {
            *hname = "Allow";
            *hvalue = "GET";
        }
        rd_error(rq, kind, "%s", e.message);
        return 1;
    }
    if (!m || atomic_load(&m->stopping) || atomic_load(&s->draining)) {
        rd_error(rq, RD_E_OVERLOADED, "server: shutting down");
        return 1;
    }
    if (atomic_fetch_add(&m->reserved, 1) >= s->cfg->max_sessions) {
        atomic_fetch_sub(&m->reserved, 1);
        rd_error(rq, RD_E_OVERLOADED, "server: %d streaming sessions open, the limit; retry later",
                 s->cfg->max_sessions);
        return 1;
    }
    ws_accept_key(h.key, accept);
    return 0;
}

void stream_http(http_req *rq)
{
    rd_error(rq, RD_E_INVALID, "stream: expected a WebSocket upgrade");
}

/* ---- output ----------------------------------------------------------------------- */

/* Write out everything queued; -1 when the client is gone or stuck. */
static int flush(session *ss)
{
    size_t off = 0;
    int rc = 0;
    while (off < ss->out.len && !ss->eof) {
        ssize_t n = send(ss->fd, ss->out.data + off, ss->out.len - off, MSG_NOSIGNAL);
        if (n > 0) {
            off += (size_t)n;
            continue;
        }
        if (n < 0 && errno == EINTR)
            continue;
        if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
            struct pollfd p = {.fd = ss->fd, .events = POLLOUT};
            /* shutting down: a client that reads nothing holds it up less */
            int r = poll(&p, 1, atomic_load(&ss->mgr->stopping) ? CLOSE_WAIT_MS : WRITE_TIMEOUT_MS);
            if (r > 0 || (r < 0 && errno == EINTR))
                continue;
        }
        ss->eof = 1;
        rc = -1;
    }
    ss->out.len = 0;
    if (ss->pending_frames) {
        struct timespec t;
        now(&t);
        double d = elapsed(&ss->batch_t0, &t);
        for (int i = 0; i < ss->pending_frames; i++)
            met_stream_frame(d);
        ss->pending_frames = 0;
    }
    return rc;
}

static void queue(session *ss, int opcode, const void *p, size_t n)
{
    if (ws_buf_frame(&ss->out, opcode, 1, p, n, NULL) < 0)
        ss->close_code = ss->close_code ? ss->close_code : -WS_CLOSE_INTERNAL;
}

/* {"type":"error",...} of an error kind (errors.h); a fatal one (the
 * server's fault: 500, or a limit of the session) is followed by a Close. */
static void queue_error(session *ss, int kind, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));
static void queue_error(session *ss, int kind, const char *fmt, ...)
{
    char msg[256];
    size_t len;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    char *txt = sm_encode_error(rd_err_status(kind), rd_err_type(kind), msg, &len);
    if (!txt) {
        ss->close_code = ss->close_code ? ss->close_code : -WS_CLOSE_INTERNAL;
        return;
    }
    queue(ss, WS_OP_TEXT, txt, len);
    free(txt);
}

static void queue_pj_error(session *ss, const pj_error *e)
{
    queue_error(ss, e->code, "%s", e->message);
}

/* A server message (NULL: its encoding ran out of memory). */
static void queue_msg(session *ss, char *txt, size_t len)
{
    if (!txt) {
        ss->close_code = ss->close_code ? ss->close_code : -WS_CLOSE_INTERNAL;
        return;
    }
    queue(ss, WS_OP_TEXT, txt, len);
    free(txt);
}

/* Ask for the session to end with a Close of this code (sent by the loop). */
static void end_with(session *ss, int code, int outcome)
{
    if (!ss->close_code) {
        ss->close_code = -code; /* negative: still to be sent */
        ss->outcome = outcome;
    }
}

static const char *close_reason(int code)
{
    switch (code) {
    case WS_CLOSE_GOING_AWAY: return "server shutting down";
    case WS_CLOSE_UNSUPPORTED: return "binary message outside f32 mode";
    case WS_CLOSE_INTERNAL: return "internal error";
    default: return NULL;
    }
}

/* ---- messages ---------------------------------------------------------------------
 * The wire format is proto/stream_msg.h's; what is left here is what a
 * message means for the session: whether it has started, its model, its
 * limits, and which errors end it. */

/* A failure of the library for this session: the status's error, and the
 * end of the session when it is the server's fault (500). */
static void library_error(session *ss, int status, const char *err)
{
    queue_error(ss, status, "%s", err);
    if (rd_err_status(status) >= 500)
        end_with(ss, WS_CLOSE_INTERNAL, MET_SO_ERROR);
}

static void on_start(session *ss, const sm_msg *m)
{
    server *s = ss->srv;
    pj_error e;
    sm_start st;
    char err[512], q[400];
    rg_real rs[3 * RG_MAX_JOINTS];
    if (ss->st) {
        queue_error(ss, RD_E_INVALID, "start: the session has already started (model %s)",
                    ss->v->name);
        return;
    }
    if (sm_parse_start(m, &st, &e) < 0) {
        queue_pj_error(ss, &e);
        return;
    }
    reg_model *v = reg_acquire(s->reg, st.model);
    if (!v) {
        rd_quote(q, sizeof q, st.model);
        queue_error(ss, RD_E_NOT_FOUND, "model: unknown model \"%s\"", q);
        return;
    }
    const rg_config *c = rg_model_config(v->m);
    int J = rg_model_skeleton(v->m)->n_joints, seeded = c->start == RG_START_SEEDED;
    int want_att = (st.want & RG_WANT_ATTENTION) != 0;
    /* poses in the start's "units": bounded in metres, scaled to them */
    pj_limits plim = {.max_coord = s->cfg->max_coord > 0 ? s->cfg->max_coord / st.scale : 0};
    if (seeded && !st.reactor_start) {
        queue_error(ss, RD_E_INVALID, "reactor_start: required by this model");
        goto fail;
    }
    if (!seeded && st.reactor_start) {
        queue_error(ss, RD_E_INVALID, "reactor_start: not accepted by this model");
        goto fail;
    }
    if (st.reactor_start &&
        pj_parse_pose_lim(st.reactor_start, J, "reactor_start", &plim, rs, &e) < 0) {
        queue_pj_error(ss, &e);
        goto fail;
    }
    for (int i = 0; st.reactor_start && i < J * 3; i++)
        rs[i] = (rg_real)(rs[i] * st.scale);
    if (st.reactor_start &&
        pj_check_scale(rs, rg_model_skeleton(v->m), "reactor_start", 1, &e) < 0) {
        queue_pj_error(ss, &e);
        goto fail;
    }
    rg_status status;
    rg_stream *stream = rg_stream_new_ex(v->m, ss->max_frames, st.reactor_start ? rs : NULL,
                                         st.seed, &status, err, sizeof err);
    if (!stream) {
        library_error(ss, status, err);
        goto fail;
    }
    size_t n = (size_t)J * 3;
    if (!(ss->pose = malloc(n * sizeof *ss->pose)) ||
        !(ss->reaction = malloc(n * sizeof *ss->reaction)) ||
        !(ss->fbuf = malloc(n * sizeof *ss->fbuf)) ||
        (want_att && !(ss->attn = malloc((size_t)ss->max_frames * sizeof *ss->attn)))) {
        rg_stream_free(stream);
        free(ss->pose);
        free(ss->reaction);
        free(ss->fbuf);
        ss->pose = ss->reaction = NULL;
        ss->fbuf = NULL;
        library_error(ss, RG_ENOMEM, "server: out of memory");
        goto fail;
    }
    ss->v = v;
    ss->st = stream;
    ss->joints = J;
    ss->want_attention = want_att;
    ss->f32 = st.f32;
    ss->scale = st.scale;
    size_t len;
    char *ready = sm_encode_ready(ss->id, v->name, J, c->fps, ss->max_frames, st.f32, c->noise,
                                  st.seed, pj_units_name(st.scale), &len);
    queue_msg(ss, ready, len);
    log_msg("info", "stream %s: started (request %s, model %s version %lu, %s)", ss->id,
            ss->request_id, v->name, v->generation, st.f32 ? "f32" : "json");
    return;
fail:
    reg_release(v);
}

/* --max-coord (metres) in the session's units, for the frame parsers. */
static double frame_bound(const session *ss)
{
    double m = ss->srv->cfg->max_coord;
    return m > 0 ? m / ss->scale : 0;
}

/* Run one frame through the model; 0 with ss->reaction filled, -1 when an
 * error was queued. */
static int step(session *ss)
{
    char err[256];
    if (rg_stream_frames(ss->st) >= ss->max_frames) {
        queue_error(ss, RD_E_TOO_LARGE, "stream: the session's limit of %d frames is reached",
                    ss->max_frames);
        end_with(ss, WS_CLOSE_POLICY, MET_SO_FRAME_LIMIT);
        return -1;
    }
    /* the first pose fixes the session's frame: one in millimetres would
     * squeeze the whole session into a point (the session waits for a
     * usable first pose, as for a degenerate one) */
    pj_error e;
    size_t np = (size_t)ss->joints * 3;
    for (size_t i = 0; ss->scale != 1.0 && i < np; i++)
        ss->pose[i] = (rg_real)(ss->pose[i] * ss->scale);
    if (rg_stream_frames(ss->st) == 0 &&
        pj_check_scale(ss->pose, rg_model_skeleton(ss->v->m), "pose", 1, &e) < 0) {
        queue_pj_error(ss, &e);
        return -1;
    }
    rg_status rc = rg_stream_step(ss->st, ss->pose, ss->reaction, ss->attn, err, sizeof err);
    if (rc < 0) {
        library_error(ss, rc, err);
        return -1;
    }
    /* never a NaN to the client: a model that makes one (weights that
     * overflow) ends the session with a named error */
    size_t n = (size_t)ss->joints * 3;
    for (size_t i = 0; i < n + (ss->want_attention ? (size_t)rg_stream_frames(ss->st) : 0); i++) {
        rg_real x = i < n ? ss->reaction[i] : ss->attn[i - n];
        if (!isfinite(x)) {
            queue_error(ss, RD_E_INTERNAL,
                        "model %.64s: produced a non-finite number (%s, value %zu); its weights "
                        "are likely corrupt",
                        ss->v->name, i < n ? "reaction" : "attention", i < n ? i : i - n);
            end_with(ss, WS_CLOSE_INTERNAL, MET_SO_ERROR);
            return -1;
        }
    }
    /* the answer in the client's units */
    for (size_t i = 0; ss->scale != 1.0 && i < n; i++)
        ss->reaction[i] = (rg_real)(ss->reaction[i] / ss->scale);
    met_stream_frames(1);
    ss->pending_frames++;
    return 0;
}

static void on_frame(session *ss, const sm_msg *m)
{
    pj_error e;
    if (!ss->st) {
        queue_error(ss, RD_E_INVALID,
                    "frame: the session has not started; send {\"type\":\"start\"} first");
        return;
    }
    if (sm_parse_frame(m, ss->joints, frame_bound(ss), ss->pose, &e) < 0) {
        queue_pj_error(ss, &e);
        return;
    }
    int t = rg_stream_frames(ss->st);
    if (step(ss) < 0)
        return;
    size_t len;
    char *txt =
        sm_encode_reaction(t, ss->reaction, ss->joints, ss->want_attention ? ss->attn : NULL, &len);
    queue_msg(ss, txt, len);
}

static void on_end(session *ss)
{
    char err[256];
    rg_real probs[RG_MAX_CLASSES + 1], realism = 0;
    if (!ss->st) {
        queue_error(ss, RD_E_INVALID, "end: the session has not started");
        return;
    }
    int n = rg_stream_frames(ss->st);
    if (n == 0) {
        queue_error(ss, RD_E_INVALID, "end: no frames in this session, so no summary");
        end_with(ss, WS_CLOSE_NORMAL, MET_SO_COMPLETED);
        return;
    }
    rg_status rc = rg_stream_summary(ss->st, probs, &realism, err, sizeof err);
    if (rc < 0) { /* there are frames: not the client's doing */
        queue_error(ss, RD_E_INTERNAL, "%s", err);
        end_with(ss, WS_CLOSE_INTERNAL, MET_SO_ERROR);
        return;
    }
    int N = rg_model_config(ss->v->m)->n_classes;
    int finite = isfinite(realism);
    for (int k = 0; k <= N; k++)
        finite &= isfinite(probs[k]) != 0;
    if (!finite) {
        queue_error(ss, RD_E_INTERNAL,
                    "model %.64s: produced a non-finite number (summary); its weights are "
                    "likely corrupt",
                    ss->v->name);
        end_with(ss, WS_CLOSE_INTERNAL, MET_SO_ERROR);
        return;
    }
    size_t len;
    char *txt = sm_encode_summary(n, ss->v->labels, N + 1, probs, realism, &len);
    queue_msg(ss, txt, len);
    end_with(ss, WS_CLOSE_NORMAL, MET_SO_COMPLETED);
}

static void on_text(session *ss, const uint8_t *data, size_t len)
{
    sm_msg m;
    pj_error e;
    if (sm_parse((const char *)data, len, STREAM_MAX_MESSAGE, &m, &e) < 0) {
        queue_pj_error(ss, &e);
        return;
    }
    if (m.type == SM_FRAME)
        on_frame(ss, &m);
    else if (m.type == SM_START)
        on_start(ss, &m);
    else
        on_end(ss);
    sm_msg_free(&m);
}

static void on_binary(session *ss, const uint8_t *data, size_t len)
{
    pj_error e;
    if (!ss->st || !ss->f32) {
        end_with(ss, WS_CLOSE_UNSUPPORTED, MET_SO_PROTOCOL);
        return;
    }
    if (sm_parse_f32(data, len, ss->joints, frame_bound(ss), ss->pose, &e) < 0) {
        queue_pj_error(ss, &e);
        return;
    }
    if (step(ss) < 0)
        return;
    uint8_t *o = (uint8_t *)ss->fbuf;
    sm_encode_f32(ss->reaction, ss->joints, o);
    queue(ss, WS_OP_BINARY, o, (size_t)ss->joints * 3 * 4);
}

static void on_message(session *ss, const ws_message *m)
{
    switch (m->opcode) {
    case WS_OP_TEXT:
        on_text(ss, m->data, m->len);
        break;
    case WS_OP_BINARY:
        on_binary(ss, m->data, m->len);
        break;
    case WS_OP_PING:
        queue(ss, WS_OP_PONG, m->data, m->len);
        break;
    case WS_OP_PONG:
        break;
    case WS_OP_CLOSE:
        ss->peer_closed = 1;
        if (!ss->close_code) {
            /* echo the client's code (none if it sent none) */
            uint8_t p[WS_MAX_CONTROL];
            int n = m->close_code == WS_CLOSE_NO_STATUS ? 0
                                                        : ws_close_payload(p, m->close_code, NULL);
            if (n >= 0 && ws_buf_frame(&ss->out, WS_OP_CLOSE, 1, p, (size_t)n, NULL) == 0)
                ss->close_code = m->close_code;
            else
                ss->close_code = WS_CLOSE_NORMAL;
            if (ss->outcome == MET_SO_NONE)
                ss->outcome = MET_SO_CLIENT_CLOSED;
        }
        break;
    }
}

/* ---- the session loop ---------------------------------------------------------------- */

/* Send our Close now if one is asked for. */
static void send_close(session *ss, const char *reason)
{
    if (ss->close_code >= 0)
        return;
    int code = -ss->close_code;
    if (ws_buf_close(&ss->out, code, reason ? reason : close_reason(code), NULL) < 0)
        ws_buf_close(&ss->out, code, NULL, NULL);
    ss->close_code = code;
}

/* Parse and handle every whole frame in the input buffer; the number of
 * frames taken. */
static int consume(session *ss)
{
    int frames = 0;
    size_t off = 0;
    ws_frame f;
    ws_message m;
    ws_error e;
    while (!ss->close_code && off < ss->in_len) {
        size_t used = 0;
        int r = ws_parse_frame(ss->in + off, ss->in_len - off, WS_SERVER, STREAM_MAX_MESSAGE, &f,
                               &used, &e);
        if (r == 0)
            break;
        if (r > 0)
            r = ws_assembler_feed(&ss->as, &f, &m, &e);
        if (r < 0) {
            end_with(ss, e.close_code ? e.close_code : WS_CLOSE_PROTOCOL,
                     e.close_code == WS_CLOSE_INTERNAL ? MET_SO_ERROR : MET_SO_PROTOCOL);
            send_close(ss, e.message);
            break;
        }
        if (r > 0)
            on_message(ss, &m);
        off += used;
        frames++;
        send_close(ss, NULL);
    }
    if (off > 0) {
        memmove(ss->in, ss->in + off, ss->in_len - off);
        ss->in_len -= off;
    }
    return frames;
}

/* Read what the socket has: 1 bytes came, 0 nothing yet, -1 EOF or error. */
static int fill(session *ss)
{
    if (ss->in_len == ss->in_cap) /* cannot happen: a frame fits, and it was consumed */
        return -1;
    ssize_t n = recv(ss->fd, ss->in + ss->in_len, ss->in_cap - ss->in_len, 0);
    if (n > 0) {
        ss->in_len += (size_t)n;
        return 1;
    }
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR))
        return 0;
    return -1;
}

static void run(session *ss)
{
    streams *mgr = ss->mgr;
    const cfg *c = ss->srv->cfg;
    int idle_ms = 1000 * (c->stream_idle_timeout > 0 ? c->stream_idle_timeout : c->timeout);
    consume(ss); /* what MHD read past the request, if anything */
    if (flush(ss) < 0)
        return;
    while (!ss->close_code && !ss->eof) {
        struct timespec t;
        now(&t);
        int left = idle_ms - (int)(elapsed(&ss->last_in, &t) * 1000);
        if (left <= 0) {
            end_with(ss, WS_CLOSE_POLICY, MET_SO_IDLE);
            send_close(ss, "idle timeout");
            break;
        }
        struct pollfd p[2] = {{.fd = ss->fd, .events = POLLIN}, {.fd = mgr->stopfd, .events = POLLIN}};
        int r = poll(p, 2, left);
        if (r < 0 && errno != EINTR) {
            ss->eof = 1;
            break;
        }
        if (p[1].revents & POLLIN) {
            queue_error(ss, RD_E_OVERLOADED, "server: shutting down");
            end_with(ss, WS_CLOSE_GOING_AWAY, MET_SO_SHUTDOWN);
            send_close(ss, NULL);
            break;
        }
        if (r <= 0 || !(p[0].revents & (POLLIN | POLLHUP | POLLERR)))
            continue;
        int got = fill(ss);
        if (got < 0) {
            ss->eof = 1;
            break;
        }
        if (got == 0)
            continue;
        now(&ss->batch_t0);
        /* only whole frames count against the idle timeout: a byte now and
         * then does not keep a session alive */
        if (consume(ss) > 0)
            ss->last_in = ss->batch_t0;
        send_close(ss, NULL);
        if (flush(ss) < 0)
            break;
    }
    if (ss->close_code < 0)
        send_close(ss, NULL);
    if (flush(ss) < 0 || ss->eof)
        return;
    /* Our Close is out (or the client's echoed): wait a moment for the
     * client's, so the TCP close does not reset data it has not read. */
    if (!ss->peer_closed) {
        struct timespec t0, t;
        now(&t0);
        shutdown(ss->fd, SHUT_WR);
        for (;;) {
            now(&t);
            int left = CLOSE_WAIT_MS - (int)(elapsed(&t0, &t) * 1000);
            if (left <= 0)
                break;
            struct pollfd p = {.fd = ss->fd, .events = POLLIN};
            if (poll(&p, 1, left) <= 0)
                break;
            char junk[4096];
            ssize_t n = recv(ss->fd, junk, sizeof junk, 0);
            if (n == 0 || (n < 0 && errno != EAGAIN && errno != EINTR))
                break;
        }
    }
}

static void *session_main(void *arg)
{
    session *ss = arg;
    run(ss);
    struct timespec t;
    now(&t);
    if (ss->outcome == MET_SO_NONE)
        ss->outcome = ss->peer_closed ? MET_SO_CLIENT_CLOSED : MET_SO_DISCONNECTED;
    log_msg("info", "stream %s: ended (%s, %d frames, %.3f s, close %d)", ss->id,
            met_stream_outcome_name(ss->outcome), ss->st ? rg_stream_frames(ss->st) : 0,
            elapsed(&ss->t0, &t), ss->close_code > 0 ? ss->close_code : 1006);
    shutdown(ss->fd, SHUT_RDWR);
    MHD_upgrade_action(ss->urh, MHD_UPGRADE_ACTION_CLOSE);
    /* free the big parts now; the struct waits for the join */
    rg_stream_free(ss->st);
    ss->st = NULL;
    reg_release(ss->v);
    ss->v = NULL;
    ws_assembler_free(&ss->as);
    ws_buf_free(&ss->out);
    free(ss->in);
    ss->in = NULL;
    met_stream_end(ss->outcome);
    streams *m = ss->mgr;
    atomic_fetch_sub(&m->running, 1);
    atomic_fetch_sub(&m->reserved, 1);
    pthread_mutex_lock(&m->mu);
    ss->done = 1;
    pthread_mutex_unlock(&m->mu);
    reap_ended(m, ss);
    return NULL;
}

void stream_start(server *s, const char *request_id, const char *extra_in, size_t extra_len,
                  MHD_socket sock, struct MHD_UpgradeResponseHandle *urh)
{
    streams *m = s->streams;
    session *ss = calloc(1, sizeof *ss);
    reap(m, 0);
    if (!ss)
        goto fail;
    ss->srv = s;
    ss->mgr = m;
    ss->fd = sock;
    ss->urh = urh;
    ss->max_frames = s->cfg->max_frames;
    ss->in_cap = STREAM_MAX_MESSAGE + WS_MAX_HEADER;
    if (extra_len > ss->in_cap)
        ss->in_cap = extra_len;
    if (!(ss->in = malloc(ss->in_cap)))
        goto fail;
    if (extra_len) {
        memcpy(ss->in, extra_in, extra_len);
        ss->in_len = extra_len;
    }
    ws_assembler_init(&ss->as, STREAM_MAX_MESSAGE);
    snprintf(ss->request_id, sizeof ss->request_id, "%s", request_id);
    {
        unsigned long long z = atomic_fetch_add(&m->ids, 0x9e3779b97f4a7c15ULL);
        z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
        z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
        z ^= z >> 31;
        snprintf(ss->id, sizeof ss->id, "%016llx", z);
    }
    now(&ss->t0);
    ss->last_in = ss->batch_t0 = ss->t0;
    /* the socket is ours now: non-blocking, every wait is a poll() */
    int fl = fcntl(sock, F_GETFL);
    if (fl >= 0)
        fcntl(sock, F_SETFL, fl | O_NONBLOCK);
    pthread_mutex_lock(&m->mu);
    if (m->closed) { /* the daemon is stopping: no thread may start now */
        pthread_mutex_unlock(&m->mu);
        goto fail;
    }
    atomic_fetch_add(&m->running, 1);
    met_stream_session(1);
    if (pthread_create(&ss->th, NULL, session_main, ss) != 0) {
        pthread_mutex_unlock(&m->mu);
        atomic_fetch_sub(&m->running, 1);
        met_stream_session(-1);
        log_msg("error", "stream: cannot start a session thread");
        goto fail;
    }
    ss->next = m->head;
    m->head = ss;
    pthread_mutex_unlock(&m->mu);
    return;
fail:
    if (ss) {
        ws_assembler_free(&ss->as);
        free(ss->in);
        free(ss);
    }
    atomic_fetch_sub(&m->reserved, 1);
    MHD_upgrade_action(urh, MHD_UPGRADE_ACTION_CLOSE);
}
