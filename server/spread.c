/* spread.c -- the acceptor thread and the per-worker connection counts
 * (spread.h). */
#define _GNU_SOURCE /* accept4 */
#include "spread.h"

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

/* Out of descriptors, the acceptor looks again this often (or at a close). */
#define FD_RETRY_MS 100

struct spread_worker {
    spread *sp;
    int index;
    struct MHD_Daemon *d;
    atomic_int load; /* handed over by the acceptor, not closed yet */
};

struct spread {
    int n, limit;
    spread_worker *w;
    MHD_NotifyConnectionCallback chain;
    void *chain_cls;
    int listen_fd;   /* -1 once closed */
    int wakefd;      /* eventfd: stop, or a close while the acceptor waits */
    atomic_int stop;
    atomic_int waiting; /* the acceptor waits for a close to accept again */
    atomic_int total;   /* the sum of the workers' loads */
    atomic_ullong dropped;
    int started;        /* the thread runs and is to be joined */
    pthread_t th;
    int rr;             /* the next worker a tie goes to (acceptor only) */
    double last_warn;   /* acceptor only */
};

static double now_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + (double)t.tv_nsec / 1e9;
}

static void wake(spread *sp)
{
    uint64_t one = 1;
    /* fails only when the counter would overflow: it is read each wake-up */
    if (write(sp->wakefd, &one, sizeof one) < 0) {
    }
}

spread *spread_new(int n, int limit, MHD_NotifyConnectionCallback chain, void *chain_cls,
                   char *err, size_t errlen)
{
    spread *sp = calloc(1, sizeof *sp);
    if (!sp || !(sp->w = calloc((size_t)n, sizeof *sp->w))) {
        free(sp);
        snprintf(err, errlen, "out of memory");
        return NULL;
    }
    if ((sp->wakefd = eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK)) < 0) {
        snprintf(err, errlen, "eventfd: %s", strerror(errno));
        free(sp->w);
        free(sp);
        return NULL;
    }
    sp->n = n;
    sp->limit = limit;
    sp->chain = chain;
    sp->chain_cls = chain_cls;
    sp->listen_fd = -1;
    for (int i = 0; i < n; i++) {
        sp->w[i].sp = sp;
        sp->w[i].index = i;
        atomic_init(&sp->w[i].load, 0);
    }
    met_set_workers(n);
    return sp;
}

spread_worker *spread_slot(spread *sp, int i)
{
    return &sp->w[i];
}

void spread_set_daemon(spread *sp, int i, struct MHD_Daemon *d)
{
    sp->w[i].d = d;
}

struct MHD_Daemon *spread_daemon(spread *sp, int i)
{
    return sp->w[i].d;
}

int spread_workers(const spread *sp)
{
    return sp->n;
}

int spread_load(spread *sp, int i)
{
    return atomic_load(&sp->w[i].load);
}

unsigned long long spread_dropped(spread *sp)
{
    return atomic_load(&sp->dropped);
}

/* ---- the workers' side ------------------------------------------------------------- */

void spread_notify(void *cls, struct MHD_Connection *conn, void **socket_context,
                   enum MHD_ConnectionNotificationCode code)
{
    spread_worker *w = cls;
    spread *sp = w->sp;
    sp->chain(sp->chain_cls, conn, socket_context, code);
    if (code == MHD_CONNECTION_NOTIFY_STARTED) {
        met_worker_connections(w->index, 1);
        return;
    }
    met_worker_connections(w->index, -1);
    atomic_fetch_sub(&w->load, 1);
    atomic_fetch_sub(&sp->total, 1);
    /* the acceptor re-reads the total after it sets waiting: one of the
     * two sees the other's store, so no close is missed */
    if (atomic_load(&sp->waiting))
        wake(sp);
}

/* ---- the acceptor ---------------------------------------------------------------- */

/* The worker with the fewest connections; a tie goes to the first one
 * from sp->rr on, which then moves past it (round robin). */
static spread_worker *pick(spread *sp)
{
    int best = sp->rr, best_load = atomic_load(&sp->w[best].load);
    for (int k = 1; k < sp->n; k++) {
        int i = (sp->rr + k) % sp->n;
        int l = atomic_load(&sp->w[i].load);
        if (l < best_load) {
            best = i;
            best_load = l;
        }
    }
    sp->rr = (best + 1) % sp->n;
    return &sp->w[best];
}

static void warn_dropped(spread *sp, const char *what)
{
    double t = now_s();
    atomic_fetch_add(&sp->dropped, 1);
    met_conn_closed(MET_CC_DROPPED);
    if (t - sp->last_warn >= 1.0) { /* at most one line a second */
        sp->last_warn = t;
        log_msg("warn", "a new connection was dropped: %s (%llu so far)", what,
                atomic_load(&sp->dropped));
    }
}

/* One accepted socket to a worker.  libmicrohttpd closes it when it
 * cannot take it. */
static void hand_over(spread *sp, int fd, const struct sockaddr *addr, socklen_t len)
{
    spread_worker *w = pick(sp);
    /* counted before the worker sees it, so the next pick knows */
    atomic_fetch_add(&w->load, 1);
    atomic_fetch_add(&sp->total, 1);
    if (MHD_add_connection(w->d, fd, addr, len) != MHD_YES) {
        int e = errno;
        atomic_fetch_sub(&w->load, 1);
        atomic_fetch_sub(&sp->total, 1);
        warn_dropped(sp, strerror(e));
    }
}

enum { ACC_AGAIN, ACC_FULL, ACC_NO_FDS };

/* Accept until the backlog is empty (ACC_AGAIN), the connection limit is
 * reached (ACC_FULL) or descriptors run out (ACC_NO_FDS). */
static int accept_all(spread *sp)
{
    for (;;) {
        struct sockaddr_storage sa;
        socklen_t len = sizeof sa;
        if (atomic_load(&sp->total) >= sp->limit)
            return ACC_FULL;
        int fd = accept4(sp->listen_fd, (struct sockaddr *)&sa, &len,
                         SOCK_NONBLOCK | SOCK_CLOEXEC);
        if (fd >= 0) {
            hand_over(sp, fd, (struct sockaddr *)&sa, len);
            continue;
        }
        switch (errno) {
        case EAGAIN:
#if EWOULDBLOCK != EAGAIN
        case EWOULDBLOCK:
#endif
            return ACC_AGAIN;
        case EMFILE:
        case ENFILE:
        case ENOBUFS:
        case ENOMEM:
            /* the connection stays in the backlog until a close frees one */
            return ACC_NO_FDS;
        case EINTR:
        case ECONNABORTED:
        case EPROTO:
        case EPERM: /* a firewall rule */
            continue; /* that client gave up, or was refused: the next one */
        default:
            log_msg("error", "accept: %s", strerror(errno));
            return ACC_NO_FDS; /* look again later rather than spin */
        }
    }
}

/* Until a close, or the stop: waiting is set first, then the condition
 * checked again (spread_notify wakes us only while waiting is set). */
static void wait_for_room(spread *sp, int no_fds)
{
    atomic_store(&sp->waiting, 1);
    if (no_fds || atomic_load(&sp->total) >= sp->limit) {
        struct pollfd p = {.fd = sp->wakefd, .events = POLLIN};
        if (poll(&p, 1, no_fds ? FD_RETRY_MS : -1) < 0 && errno != EINTR)
            nanosleep(&(struct timespec){0, FD_RETRY_MS * 1000000L}, NULL);
    }
    atomic_store(&sp->waiting, 0);
}

static void *acceptor(void *arg)
{
    spread *sp = arg;
    int state = ACC_AGAIN;
    while (!atomic_load(&sp->stop)) {
        if (state != ACC_AGAIN) {
            wait_for_room(sp, state == ACC_NO_FDS);
        } else {
            struct pollfd p[2] = {{.fd = sp->wakefd, .events = POLLIN},
                                  {.fd = sp->listen_fd, .events = POLLIN}};
            if (poll(p, 2, -1) < 0) {
                if (errno != EINTR)
                    log_msg("error", "acceptor: poll: %s", strerror(errno));
                continue;
            }
        }
        uint64_t v;
        if (read(sp->wakefd, &v, sizeof v) < 0 && errno != EAGAIN) {
            log_msg("error", "acceptor: eventfd: %s", strerror(errno));
        }
        if (atomic_load(&sp->stop))
            break;
        state = accept_all(sp);
    }
    return NULL;
}

int spread_start(spread *sp, int listen_fd, char *err, size_t errlen)
{
    sp->listen_fd = listen_fd;
    if (pthread_create(&sp->th, NULL, acceptor, sp) != 0) {
        snprintf(err, errlen, "cannot start the acceptor thread");
        close(sp->listen_fd);
        sp->listen_fd = -1;
        return -1;
    }
    sp->started = 1;
    return 0;
}

void spread_quiesce(spread *sp)
{
    if (!sp)
        return;
    if (sp->started) {
        atomic_store(&sp->stop, 1);
        wake(sp);
        pthread_join(sp->th, NULL);
        sp->started = 0;
        /* Connections the kernel completed are in the backlog: their clients
         * have sent, or are sending, a request.  Closing the socket would
         * reset them (the client cannot tell whether the request ran), so
         * they are taken and served first, with "Connection: close"; only
         * one that arrives in the microseconds before the close is reset. */
        if (sp->listen_fd >= 0)
            (void)accept_all(sp);
    }
    if (sp->listen_fd >= 0)
        close(sp->listen_fd);
    sp->listen_fd = -1;
}

void spread_free(spread *sp)
{
    if (!sp)
        return;
    spread_quiesce(sp);
    close(sp->wakefd);
    free(sp->w);
    free(sp);
}
