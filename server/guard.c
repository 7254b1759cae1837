/* guard.c -- deadlines, the connection limit with its reserve, and the
 * in-flight bytes budget (guard.h). */
#include "guard.h"

#include <errno.h>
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
#include "errors.h"

#define TICK_MS 100
#define GRACE_S 1.0 /* a connection this young is never pushed out */

struct guard_conn {
    guard_conn *prev, *next;
    int fd;
    int phase;    /* GP_* */
    double since; /* when the phase (or the wait for headers) began */
    int reserve;
    int closing;  /* shut down by the guard; libmicrohttpd has yet to see it */
    int noted_status;
};

struct guard {
    const cfg *cfg;
    pthread_mutex_t mu;
    guard_conn *head;
    int open, closing;
    atomic_size_t bytes;
    size_t budget;
    int stopfd;
    pthread_t th;
};

static double now_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + (double)t.tv_nsec / 1e9;
}

/* ---- closing a connection ------------------------------------------------------ */

enum { WHY_HEADERS, WHY_BODY, WHY_LIMIT };

/* Under g->mu. */
static void close_conn(guard *g, guard_conn *gc, int why)
{
    char msg[200];
    size_t len;
    int kind = RD_E_TIMEOUT;
    if (why == WHY_HEADERS)
        snprintf(msg, sizeof msg, "request: the headers took longer than --header-timeout (%d s)",
                 g->cfg->header_timeout);
    else if (why == WHY_BODY)
        snprintf(msg, sizeof msg, "request: the body took longer than --body-timeout (%d s)",
                 g->cfg->body_timeout);
    else {
        kind = RD_E_OVERLOADED;
        snprintf(msg, sizeof msg,
                 "server: %d connections open, the limit (--max-connections); this one waited "
                 "longest on its client",
                 g->cfg->max_connections);
    }
    /* A connection between requests has asked nothing: it just closes. */
    if (gc->phase == GP_HEADERS || gc->phase == GP_BODY) {
        char *body = rd_err_json(kind, msg, &len);
        int status = rd_err_status(kind);
        if (body) {
            char head[256];
            int n = snprintf(head, sizeof head,
                             "HTTP/1.1 %d %s\r\nContent-Type: application/json\r\n"
                             "Connection: close\r\nContent-Length: %zu\r\n\r\n",
                             status, status == 408 ? "Request Timeout" : "Service Unavailable",
                             len);
            /* best effort: the socket's buffer is empty in these phases */
            if (n > 0 && send(gc->fd, head, (size_t)n, MSG_DONTWAIT | MSG_NOSIGNAL) == n &&
                send(gc->fd, body, len, MSG_DONTWAIT | MSG_NOSIGNAL) < 0) {
            }
            free(body);
        }
    }
    shutdown(gc->fd, SHUT_RDWR); /* libmicrohttpd reads EOF and closes it */
    gc->closing = 1;
    g->closing++;
    met_conn_closed(why == WHY_HEADERS ? MET_CC_HEADER_TIMEOUT
                    : why == WHY_BODY  ? MET_CC_BODY_TIMEOUT
                                       : MET_CC_LIMIT);
}

/* The connection that has waited longest on its client, at least GRACE_S;
 * NULL when none has.  Under g->mu. */
static guard_conn *longest_waiting(guard *g, double now)
{
    guard_conn *best = NULL;
    for (guard_conn *gc = g->head; gc; gc = gc->next) {
        if (gc->closing || !(gc->phase == GP_HEADERS || gc->phase == GP_BODY ||
                             gc->phase == GP_IDLE))
            continue;
        if (now - gc->since >= GRACE_S && (!best || gc->since < best->since))
            best = gc;
    }
    return best;
}

/* Push out connections while more than --max-connections are open (all,
 * or at most one).  Under g->mu. */
static int make_room(guard *g, double now, int at_most_one)
{
    int n = 0;
    while (g->open - g->closing > g->cfg->max_connections) {
        guard_conn *gc = longest_waiting(g, now);
        if (!gc)
            break;
        close_conn(g, gc, WHY_LIMIT);
        n++;
        if (at_most_one)
            break;
    }
    return n;
}

static void *watch(void *arg)
{
    guard *g = arg;
    const cfg *c = g->cfg;
    for (;;) {
        struct pollfd p = {.fd = g->stopfd, .events = POLLIN};
        int r = poll(&p, 1, TICK_MS);
        if (r > 0)
            return NULL;
        double now = now_s();
        pthread_mutex_lock(&g->mu);
        for (guard_conn *gc = g->head; gc; gc = gc->next) {
            if (gc->closing)
                continue;
            if (gc->phase == GP_HEADERS && now - gc->since > c->header_timeout)
                close_conn(g, gc, WHY_HEADERS);
            else if (gc->phase == GP_BODY && now - gc->since > c->body_timeout)
                close_conn(g, gc, WHY_BODY);
        }
        make_room(g, now, 0);
        pthread_mutex_unlock(&g->mu);
    }
}

/* ---- the daemon's side ----------------------------------------------------------- */

guard *guard_new(const cfg *c, char *err, size_t errlen)
{
    guard *g = calloc(1, sizeof *g);
    if (!g) {
        snprintf(err, errlen, "out of memory");
        return NULL;
    }
    g->cfg = c;
    g->budget = c->max_inflight_bytes;
    atomic_init(&g->bytes, 0);
    if (pthread_mutex_init(&g->mu, NULL) != 0) {
        snprintf(err, errlen, "pthread_mutex_init failed");
        free(g);
        return NULL;
    }
    if ((g->stopfd = eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK)) < 0) {
        snprintf(err, errlen, "eventfd: %s", strerror(errno));
        pthread_mutex_destroy(&g->mu);
        free(g);
        return NULL;
    }
    if (pthread_create(&g->th, NULL, watch, g) != 0) {
        snprintf(err, errlen, "cannot start the connection guard thread");
        close(g->stopfd);
        pthread_mutex_destroy(&g->mu);
        free(g);
        return NULL;
    }
    return g;
}

void guard_free(guard *g)
{
    if (!g)
        return;
    uint64_t one = 1;
    if (write(g->stopfd, &one, sizeof one) < 0) { /* cannot fail: the counter is 0 */
    }
    pthread_join(g->th, NULL);
    close(g->stopfd);
    /* libmicrohttpd has closed every connection it announced */
    while (g->head) {
        guard_conn *gc = g->head;
        g->head = gc->next;
        free(gc);
    }
    pthread_mutex_destroy(&g->mu);
    free(g);
}

void guard_notify(void *cls, struct MHD_Connection *conn, void **socket_context,
                  enum MHD_ConnectionNotificationCode code)
{
    guard *g = cls;
    if (code == MHD_CONNECTION_NOTIFY_STARTED) {
        const union MHD_ConnectionInfo *ci =
            MHD_get_connection_info(conn, MHD_CONNECTION_INFO_CONNECTION_FD);
        guard_conn *gc = ci ? calloc(1, sizeof *gc) : NULL;
        *socket_context = gc;
        if (!gc)
            return; /* untracked: no deadline, which is all it costs */
        gc->fd = ci->connect_fd;
        gc->phase = GP_HEADERS; /* a new connection is to send its request now */
        double now = now_s();
        gc->since = now;
        pthread_mutex_lock(&g->mu);
        gc->next = g->head;
        if (g->head)
            g->head->prev = gc;
        g->head = gc;
        g->open++;
        if (g->open - g->closing > g->cfg->max_connections && make_room(g, now, 1) == 0)
            gc->reserve = 1;
        pthread_mutex_unlock(&g->mu);
        met_connections(1);
        return;
    }
    guard_conn *gc = *socket_context;
    if (!gc)
        return;
    pthread_mutex_lock(&g->mu);
    if (gc->prev)
        gc->prev->next = gc->next;
    else
        g->head = gc->next;
    if (gc->next)
        gc->next->prev = gc->prev;
    g->open--;
    if (gc->closing)
        g->closing--;
    pthread_mutex_unlock(&g->mu);
    free(gc);
    *socket_context = NULL;
    met_connections(-1);
}

guard_conn *guard_of(struct MHD_Connection *conn)
{
    const union MHD_ConnectionInfo *ci =
        MHD_get_connection_info(conn, MHD_CONNECTION_INFO_SOCKET_CONTEXT);
    return ci ? ci->socket_context : NULL;
}

void guard_request_line(guard *g, guard_conn *gc)
{
    if (!gc)
        return;
    pthread_mutex_lock(&g->mu);
    if (gc->phase == GP_IDLE) { /* keep-alive: this request's headers start now */
        gc->phase = GP_HEADERS;
        gc->since = now_s();
    }
    pthread_mutex_unlock(&g->mu);
}

void guard_phase(guard *g, guard_conn *gc, int phase)
{
    if (!gc)
        return;
    pthread_mutex_lock(&g->mu);
    if (gc->phase != GP_UPGRADED) {
        gc->phase = phase;
        gc->since = now_s();
    }
    pthread_mutex_unlock(&g->mu);
}

int guard_is_reserve(const guard_conn *gc)
{
    return gc && gc->reserve;
}

void guard_note_status(guard_conn *gc, int status)
{
    if (gc)
        gc->noted_status = status;
}

int guard_noted_status(const guard_conn *gc)
{
    return gc ? gc->noted_status : 0;
}

int guard_open(guard *g)
{
    pthread_mutex_lock(&g->mu);
    int n = g->open;
    pthread_mutex_unlock(&g->mu);
    return n;
}

int guard_bytes_take(guard *g, size_t n)
{
    size_t cur = atomic_load(&g->bytes);
    do {
        if (n > g->budget || cur > g->budget - n)
            return 0;
    } while (!atomic_compare_exchange_weak(&g->bytes, &cur, cur + n));
    met_inflight_bytes((long long)n);
    return 1;
}

void guard_bytes_give(guard *g, size_t n)
{
    if (n) {
        atomic_fetch_sub(&g->bytes, n);
        met_inflight_bytes(-(long long)n);
    }
}

size_t guard_bytes(guard *g)
{
    return atomic_load(&g->bytes);
}
