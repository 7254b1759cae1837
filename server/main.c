/* main.c -- reactd: startup, signals, reload, drain, shutdown.
 *
 * Signals: SIGHUP, SIGINT and SIGTERM have a handler that writes the
 * signal's number to a self-pipe (write(2) is async-signal-safe); the main
 * thread reads the pipe and does all the work, so a reload or a drain never
 * runs in a signal handler.  The handler works on whichever thread the
 * kernel picks: OpenBLAS starts its pool thread in a library constructor,
 * before main(), with no signal blocked, so blocking the signals in main
 * could never keep them off that thread (the threads reactd starts itself
 * inherit a blocked mask, so only the main thread and such foreign threads
 * ever run the handler).
 *
 * Shutdown order: stop accepting (drain), end the WebSocket sessions and
 * close the session table to new ones, stop libmicrohttpd (which finishes
 * every connection, calling back into http.c and stream.c), and only then
 * free the session table, the models and the batcher. */
#include <errno.h>
#include <fcntl.h>
#include <malloc.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "batch.h"
#include "config.h"
#include "http.h"
#include "log.h"
#include "metrics.h"
#include "registry.h"
#include "stream.h"

static int sig_pipe[2] = {-1, -1};

static void on_signal(int sig)
{
    int saved = errno;
    unsigned char b = (unsigned char)sig;
    /* a full pipe (a storm of signals) loses only repeats */
    if (write(sig_pipe[1], &b, 1) < 0) {
    }
    errno = saved;
}

/* The self-pipe and the handlers; 0, or -1 with errno set. */
static int signals_install(void)
{
    struct sigaction sa;
    if (pipe(sig_pipe) < 0)
        return -1;
    for (int i = 0; i < 2; i++) {
        int fl = fcntl(sig_pipe[i], F_GETFL);
        if (fl < 0 || fcntl(sig_pipe[i], F_SETFL, fl | O_NONBLOCK) < 0 ||
            fcntl(sig_pipe[i], F_SETFD, FD_CLOEXEC) < 0)
            return -1;
    }
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sa.sa_flags = SA_RESTART;
    sigfillset(&sa.sa_mask);
    if (sigaction(SIGHUP, &sa, NULL) < 0 || sigaction(SIGINT, &sa, NULL) < 0 ||
        sigaction(SIGTERM, &sa, NULL) < 0)
        return -1;
    /* MHD writes with MSG_NOSIGNAL, but nothing should die of a closed peer */
    sa.sa_handler = SIG_IGN;
    return sigaction(SIGPIPE, &sa, NULL);
}

/* The next signal from the pipe; 0 when the wait failed (errno set). */
static int signal_wait(void)
{
    for (;;) {
        struct pollfd p = {.fd = sig_pipe[0], .events = POLLIN};
        unsigned char b;
        ssize_t n = read(sig_pipe[0], &b, 1);
        if (n == 1)
            return b;
        if (n == 0) {
            errno = EPIPE;
            return 0;
        }
        if (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR)
            return 0;
        if (poll(&p, 1, -1) < 0 && errno != EINTR)
            return 0;
    }
}

static double now_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + (double)t.tv_nsec / 1e9;
}

/* SIGTERM/SIGINT: readiness goes false, the listening socket closes, the
 * requests in flight finish (up to --drain-timeout), then the daemon stops. */
static void drain(server *s)
{
    double t0 = now_s(), quiet_since = -1;
    atomic_store(&s->draining, 1);
    http_quiesce(s);
    log_msg("info", "draining: %d requests in flight, %d streaming sessions, up to %d s",
            atomic_load(&s->active), stream_count(s), s->cfg->drain_timeout);
    /* sessions get error 503 and close 1001 at once: a stream has no end
     * the drain could wait for */
    stream_drain(s);
    for (;;) {
        double t = now_s();
        /* "No request in flight" must hold for a moment: a request whose
         * connection waits behind a busy worker thread is not counted until
         * that thread reaches it, which is microseconds after it frees up. */
        if (atomic_load(&s->active) == 0) {
            if (quiet_since < 0)
                quiet_since = t;
            if (t - quiet_since >= 0.2)
                break;
        } else {
            quiet_since = -1;
        }
        if (t - t0 >= s->cfg->drain_timeout) {
            log_msg("warn", "drain timeout: %d requests still in flight are cut off",
                    atomic_load(&s->active));
            break;
        }
        nanosleep(&(struct timespec){0, 5 * 1000 * 1000}, NULL);
    }
}

int main(int argc, char **argv)
{
    cfg c;
    server s;
    char err[1024];
    int port = 0, rc = 1;
    sigset_t mask;
    met_start(); /* process_start_time_seconds */
    memset(&s, 0, sizeof s);
    /* A fixed mmap threshold: every allocation of 128 KiB or more (a
     * session's stream state, a request body, a large answer) is its own
     * mapping, returned to the system when freed.  glibc's default raises
     * the threshold each time such a block is freed, after which they come
     * from the heaps: a second round of 200 sessions then held 420 MB
     * (calloc of reused heap memory touches every page), kept after they
     * ended (tests/bench/session_rss.py). */
    int mmap_fixed = mallopt(M_MMAP_THRESHOLD, 128 * 1024) == 1;
    int pr = cfg_parse(&c, argc, argv);
    if (pr != 0)
        return pr > 0 ? 0 : 2;
    log_set_format(c.log_format);
    /* An unusable REACTD_KERNELS stops the daemon before it listens. */
    if (rg_kernels_init(err, sizeof err) < 0) {
        log_msg("error", "%s", err);
        return 2;
    }
    s.cfg = &c;
    log_msg("info", "reactd %s, kernels %s, precision %s, intra-threads %d", rg_version(),
            rg_kernels(), rg_precision_name((rg_precision)c.precision), c.intra_threads);
    if (c.warn[0])
        log_msg("warn", "%s", c.warn);
    if (!mmap_fixed) /* another allocator (a sanitizer's) has its own policy */
        log_msg("info", "mallopt(M_MMAP_THRESHOLD) is not supported by this allocator");

    sigemptyset(&mask);
    sigaddset(&mask, SIGHUP);
    sigaddset(&mask, SIGTERM);
    sigaddset(&mask, SIGINT);
    /* Handlers first (a signal during the model load is kept for the main
     * loop), then the mask that the threads started from here inherit:
     * libmicrohttpd's, the batcher's, the sessions'.  The main thread
     * unblocks them again once those threads run. */
    if (signals_install() < 0 || pthread_sigmask(SIG_BLOCK, &mask, NULL) != 0) {
        log_msg("error", "signal setup: %s", strerror(errno));
        goto out;
    }
    /* The workspace pool needs no more than the inferences that can run at
     * once: each work thread runs one at a time, --max-inflight caps them;
     * with batching only the batcher threads run them. */
    int pool = c.work_threads < c.max_inflight ? c.work_threads : c.max_inflight, bat_failed;
    if (c.batch_max > 1)
        pool = c.batch_threads;
    /* batching: every pooled workspace holds a whole batch */
    if (!(s.reg = reg_open(c.models, c.default_model, c.max_frames, c.batch_max, pool,
                           (rg_precision)c.precision, c.intra_threads, err, sizeof err))) {
        log_msg("error", "%s", err);
        goto out;
    }
    s.batcher = bat_new(c.batch_max, c.batch_delay_us, c.batch_threads, c.work_threads,
                        &bat_failed);
    if (bat_failed) {
        log_msg("error", "cannot start the batcher (out of memory or threads)");
        goto out;
    }
    if (s.batcher)
        log_msg("info", "dynamic batching: up to %d requests, %d us delay, %d batcher threads, "
                "%d work threads", c.batch_max, c.batch_delay_us, c.batch_threads, c.work_threads);
    met_set_models(reg_count(s.reg));
    if (stream_init(&s, err, sizeof err) < 0 || http_start(&s, &port, err, sizeof err) < 0) {
        log_msg("error", "%s", err);
        goto out;
    }
    {
        reg_model *d = reg_acquire(s.reg, NULL);
        const char *h = c.host;
        int v6 = strchr(h, ':') != NULL;
        /* tests parse the port from this line: keep its shape */
        fprintf(stderr, "reactd listening on http://%s%s%s:%d (%d models, default %s)\n",
                v6 ? "[" : "", h, v6 ? "]" : "", port, reg_count(s.reg), d ? d->name : "?");
        fflush(stderr);
        reg_release(d);
    }
    if (pthread_sigmask(SIG_UNBLOCK, &mask, NULL) != 0) {
        log_msg("error", "signal setup: %s", strerror(errno));
        goto out;
    }
    for (;;) {
        int sig = signal_wait();
        if (sig == 0) {
            log_msg("error", "signal pipe: %s", strerror(errno));
            break;
        }
        if (sig == SIGHUP) {
            log_msg("info", "SIGHUP: reloading %s", c.models);
            int failed = reg_reload(s.reg);
            met_reload(failed == 0);
            met_set_models(reg_count(s.reg));
            continue;
        }
        log_msg("info", "%s: shutting down", sig == SIGINT ? "SIGINT" : "SIGTERM");
        drain(&s);
        rc = 0;
        break;
    }
out:
    /* every session thread ends, and no new one can start ... */
    stream_close(&s);
    /* ... before libmicrohttpd stops: it finishes every connection still
     * open, and those call back into http.c and stream.c ... */
    http_stop(&s);
    /* ... so the session table goes only now */
    stream_free(&s);
    reg_close(s.reg);
    bat_free(s.batcher);
    if (rc == 0)
        log_msg("info", "stopped");
    return rc;
}
