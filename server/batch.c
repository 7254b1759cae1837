/* batch.c -- dynamic batching of whole-sequence inferences (batch.h). */
#include "batch.h"

#include <errno.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "errors.h"
#include "metrics.h"

/* One request, on its work thread's stack while it waits. */
typedef struct job {
    struct job *next;     /* in the queue, oldest first */
    reg_model *v;         /* the key: version, frames, attention mode */
    int frames, causal;
    const rg_real *actor, *reactor_start;
    int want;
    unsigned long long seed;
    rg_reaction *out;
    char *err;
    size_t errlen;
    int rc, done;
    double seconds;
    struct timespec arrived; /* CLOCK_MONOTONIC */
    pthread_cond_t cv;    /* done */
} job;

struct batcher {
    pthread_mutex_t mu;
    pthread_cond_t arrive; /* a job was queued, or stop: for the collector */
    pthread_cond_t role;   /* collecting is free again, or stop */
    job *head, **tail;
    int queued;
    int inside;            /* jobs queued or running, not yet returned */
    int http_threads;      /* when all of them are inside, no job can come */
    int collecting;        /* a batcher thread is filling a batch */
    int stop;
    int max;
    long delay_ns;
    int nthreads;
    pthread_t *th;
};

static int same_key(const job *a, const job *b)
{
    return a->v == b->v && a->frames == b->frames && a->causal == b->causal;
}

/* Run n jobs of one key (no lock held): one rg_react_batch_sampled for all; if it
 * fails, every job alone, so that each gets its own answer or error. */
static double run(job **jb, int n)
{
    reg_model *v = jb[0]->v;
    int want = 0;
    const rg_real *actors[n], *starts[n];
    unsigned long long seeds[n];
    rg_reaction outs[n];
    char err[256];
    struct timespec t0, t1;
    for (int i = 0; i < n; i++) {
        actors[i] = jb[i]->actor;
        starts[i] = jb[i]->reactor_start;
        seeds[i] = jb[i]->seed;
        want |= jb[i]->want;
    }
    clock_gettime(CLOCK_MONOTONIC, &t0);
    rg_status st;
    rg_workspace *ws = reg_ws_get(v, &st, err, sizeof err);
    if (!ws) {
        for (int i = 0; i < n; i++) {
            snprintf(jb[i]->err, jb[i]->errlen, "server: %s", err);
            jb[i]->rc = st;
        }
        return 0;
    }
    int seeded = rg_model_config(v->m)->start == RG_START_SEEDED;
    if (n > 1 && rg_react_batch_sampled(v->m, ws, n, jb[0]->frames, actors,
                                        seeded ? starts : NULL, jb[0]->causal, want, seeds, outs,
                                        err, sizeof err) == 0) {
        for (int i = 0; i < n; i++) {
            job *j = jb[i];
            /* only what this request asked for, as if it ran alone */
            if (!(j->want & RG_WANT_CLASSES)) {
                free(outs[i].probabilities);
                outs[i].probabilities = NULL;
                outs[i].realism = 0;
            }
            if (!(j->want & RG_WANT_ATTENTION)) {
                free(outs[i].attention);
                outs[i].attention = NULL;
            }
            *j->out = outs[i];
            j->rc = 0;
        }
    } else {
        for (int i = 0; i < n; i++) {
            job *j = jb[i];
            j->rc = rg_react_sampled(v->m, ws, j->frames, j->actor, j->reactor_start, j->causal,
                                     j->want, j->seed, j->out, j->err, j->errlen);
        }
    }
    reg_ws_put(v, ws);
    clock_gettime(CLOCK_MONOTONIC, &t1);
    met_batch(n);
    return (double)(t1.tv_sec - t0.tv_sec) + (double)(t1.tv_nsec - t0.tv_nsec) / 1e9;
}

/* Queued jobs with o's key, o included, up to max.  b->mu held. */
static int count_key(const batcher *b, const job *o)
{
    int n = 0;
    for (const job *j = o; j && n < b->max; j = j->next)
        n += same_key(j, o);
    return n;
}

static void *batcher_main(void *arg)
{
    batcher *b = arg;
    job **jb = malloc((size_t)b->max * sizeof *jb);
    pthread_mutex_lock(&b->mu);
    for (;;) {
        while (b->collecting)
            pthread_cond_wait(&b->role, &b->mu);
        b->collecting = 1;
        while (!b->head && !b->stop)
            pthread_cond_wait(&b->arrive, &b->mu);
        if (!b->head) { /* stopping, and nothing left to answer */
            b->collecting = 0;
            pthread_cond_broadcast(&b->role);
            break;
        }
        /* the oldest job's key; more of it until full or its delay is up */
        job *o = b->head;
        struct timespec dl = o->arrived;
        dl.tv_nsec += b->delay_ns;
        dl.tv_sec += dl.tv_nsec / 1000000000L;
        dl.tv_nsec %= 1000000000L;
        while (!b->stop && count_key(b, o) < b->max && b->inside < b->http_threads)
            if (pthread_cond_timedwait(&b->arrive, &b->mu, &dl) == ETIMEDOUT)
                break;
        int n = 0;
        if (jb) {
            for (job **p = &b->head; *p && n < b->max;) {
                if (same_key(*p, o)) {
                    jb[n++] = *p;
                    *p = (*p)->next;
                } else {
                    p = &(*p)->next;
                }
            }
        } else { /* out of memory at start: the oldest alone */
            b->head = o->next;
            n = 1;
        }
        b->tail = &b->head;
        while (*b->tail)
            b->tail = &(*b->tail)->next;
        b->queued -= n;
        /* let the next batch fill while this one runs */
        b->collecting = 0;
        pthread_cond_signal(&b->role);
        pthread_mutex_unlock(&b->mu);
        job **run_jobs = jb ? jb : &o;
        double sec = run(run_jobs, n);
        pthread_mutex_lock(&b->mu);
        for (int i = 0; i < n; i++) {
            run_jobs[i]->seconds = i == 0 ? sec : 0;
            run_jobs[i]->done = 1;
            pthread_cond_signal(&run_jobs[i]->cv);
        }
    }
    pthread_mutex_unlock(&b->mu);
    free(jb);
    return NULL;
}

batcher *bat_new(int max_batch, int delay_us, int threads, int http_threads, int *failed)
{
    *failed = 0;
    if (max_batch < 2)
        return NULL;
    if (threads < 1)
        threads = 1;
    batcher *b = calloc(1, sizeof *b);
    pthread_condattr_t ca;
    int ok = 0;
    if (b && (b->th = calloc((size_t)threads, sizeof *b->th)) &&
        pthread_condattr_init(&ca) == 0) {
        pthread_condattr_setclock(&ca, CLOCK_MONOTONIC);
        if (pthread_mutex_init(&b->mu, NULL) == 0) {
            if (pthread_cond_init(&b->arrive, &ca) == 0) {
                if (pthread_cond_init(&b->role, NULL) == 0)
                    ok = 1;
                else
                    pthread_cond_destroy(&b->arrive);
            }
            if (!ok)
                pthread_mutex_destroy(&b->mu);
        }
        pthread_condattr_destroy(&ca);
    }
    if (!ok) {
        if (b)
            free(b->th);
        free(b);
        *failed = 1;
        return NULL;
    }
    b->head = NULL;
    b->tail = &b->head;
    b->max = max_batch;
    b->http_threads = http_threads;
    b->delay_ns = (long)delay_us * 1000;
    for (; b->nthreads < threads; b->nthreads++)
        if (pthread_create(&b->th[b->nthreads], NULL, batcher_main, b) != 0)
            break;
    if (b->nthreads < threads) {
        bat_free(b);
        *failed = 1;
        return NULL;
    }
    return b;
}

void bat_free(batcher *b)
{
    if (!b)
        return;
    pthread_mutex_lock(&b->mu);
    b->stop = 1;
    pthread_cond_broadcast(&b->arrive);
    pthread_cond_broadcast(&b->role);
    pthread_mutex_unlock(&b->mu);
    for (int i = 0; i < b->nthreads; i++)
        pthread_join(b->th[i], NULL);
    pthread_cond_destroy(&b->role);
    pthread_cond_destroy(&b->arrive);
    pthread_mutex_destroy(&b->mu);
    free(b->th);
    free(b);
}

int bat_react(batcher *b, reg_model *v, int frames, const rg_real *actor,
              const rg_real *reactor_start, int want, unsigned long long seed, rg_reaction *out,
              char *err, size_t errlen, double *seconds)
{
    job me = {.v = v, .frames = frames, .actor = actor, .reactor_start = reactor_start,
              .want = want, .seed = seed, .out = out, .err = err, .errlen = errlen, .rc = RD_E_INTERNAL};
    me.causal = rg_model_config(v->m)->attention == RG_ATT_CAUSAL;
    *seconds = 0;
    memset(out, 0, sizeof *out);
    if (pthread_cond_init(&me.cv, NULL) != 0) {
        snprintf(err, errlen, "server: pthread_cond_init failed");
        return RD_E_INTERNAL;
    }
    clock_gettime(CLOCK_MONOTONIC, &me.arrived);
    pthread_mutex_lock(&b->mu);
    if (b->stop) { /* not expected: the work threads stop first */
        pthread_mutex_unlock(&b->mu);
        pthread_cond_destroy(&me.cv);
        snprintf(err, errlen, "server: the batcher has stopped");
        return RD_E_INTERNAL;
    }
    *b->tail = &me;
    b->tail = &me.next;
    b->queued++;
    b->inside++;
    pthread_cond_signal(&b->arrive); /* only the collector waits on it */
    while (!me.done)
        pthread_cond_wait(&me.cv, &b->mu);
    b->inside--;
    pthread_mutex_unlock(&b->mu);
    pthread_cond_destroy(&me.cv);
    *seconds = me.seconds;
    return me.rc;
}
