/* main.c -- reactd: startup, signals, reload, drain, shutdown.
 *
 * Signals are blocked in every thread (the mask is set before libmicrohttpd
 * starts its threads, which inherit it) and read from a signalfd by the main
 * thread, which does all the work: a reload or a drain never runs in a
 * signal handler. */
#include <errno.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/signalfd.h>
#include <time.h>
#include <unistd.h>

#include "batch.h"
#include "config.h"
#include "http.h"
#include "log.h"
#include "metrics.h"
#include "registry.h"
#include "stream.h"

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
    int port = 0, rc = 1, sfd = -1;
    sigset_t mask;
    memset(&s, 0, sizeof s);
    int pr = cfg_parse(&c, argc, argv);
    if (pr != 0)
        return pr > 0 ? 0 : 2;
    log_set_format(c.log_format);
    s.cfg = &c;

    sigemptyset(&mask);
    sigaddset(&mask, SIGHUP);
    sigaddset(&mask, SIGTERM);
    sigaddset(&mask, SIGINT);
    /* MHD writes with MSG_NOSIGNAL, but nothing should die of a closed peer */
    if (signal(SIGPIPE, SIG_IGN) == SIG_ERR || pthread_sigmask(SIG_BLOCK, &mask, NULL) != 0 ||
        (sfd = signalfd(-1, &mask, SFD_CLOEXEC)) < 0) {
        log_msg("error", "signal setup: %s", strerror(errno));
        goto out;
    }
    /* The workspace pool needs no more than the inferences that can run at
     * once: each HTTP thread runs one at a time, --max-inflight caps them;
     * with batching only the batcher threads run them. */
    int pool = c.threads < c.max_inflight ? c.threads : c.max_inflight, bat_failed;
    if (c.batch_max > 1)
        pool = c.batch_threads;
    /* batching: every pooled workspace holds a whole batch */
    if (!(s.reg = reg_open(c.models, c.default_model, c.max_frames, c.batch_max, pool, err,
                           sizeof err))) {
        log_msg("error", "%s", err);
        goto out;
    }
    s.batcher = bat_new(c.batch_max, c.batch_delay_us, c.batch_threads, c.threads,
                        &bat_failed);
    if (bat_failed) {
        log_msg("error", "cannot start the batcher (out of memory or threads)");
        goto out;
    }
    if (s.batcher)
        log_msg("info", "dynamic batching: up to %d requests, %d us delay, %d batcher threads%s",
                c.batch_max, c.batch_delay_us, c.batch_threads,
                c.threads < c.batch_max ? " (fewer --threads than --batch-max: batches "
                                          "stay smaller)"
                                        : "");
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
    for (;;) {
        struct signalfd_siginfo si;
        ssize_t n = read(sfd, &si, sizeof si);
        if (n < 0 && errno == EINTR)
            continue;
        if (n != (ssize_t)sizeof si) {
            log_msg("error", "signalfd: %s", n < 0 ? strerror(errno) : "short read");
            break;
        }
        if (si.ssi_signo == SIGHUP) {
            log_msg("info", "SIGHUP: reloading %s", c.models);
            int failed = reg_reload(s.reg);
            met_reload(failed == 0);
            met_set_models(reg_count(s.reg));
            continue;
        }
        log_msg("info", "%s: shutting down", si.ssi_signo == SIGINT ? "SIGINT" : "SIGTERM");
        drain(&s);
        rc = 0;
        break;
    }
out:
    stream_shutdown(&s); /* every session thread ends before the daemon stops */
    http_stop(&s);
    reg_close(s.reg);
    bat_free(s.batcher);
    if (sfd >= 0)
        close(sfd);
    if (rc == 0)
        log_msg("info", "stopped");
    return rc;
}
