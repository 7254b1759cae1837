/* batch.c -- dynamic batching of whole-sequence inferences (batch.h). */
#include "batch.h"

#include <errno.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "metrics.h"

typedef struct member {
    const rg_real *actor, *reactor_start;
    int want;
    rg_reaction *out;
    char *err;
    size_t errlen;
    int rc;
} member;

typedef struct batch {
    struct batch *next;   /* in the open list while it takes members */
    reg_model *v;         /* the key: version, frames, attention mode */
    int frames, causal;
    int n, closed, done, refs;
    pthread_cond_t cv;    /* closed (leader) and done (everyone) */
    member *m[];
} batch;

struct batcher {
    pthread_mutex_t mu;
    batch *open;
    int max;
    long delay_ns;
};

batcher *bat_new(int max_batch, int delay_us, int *failed)
{
    *failed = 0;
    if (max_batch < 2)
        return NULL;
    batcher *b = calloc(1, sizeof *b);
    if (!b || pthread_mutex_init(&b->mu, NULL) != 0) {
        free(b);
        *failed = 1;
        return NULL;
    }
    b->max = max_batch;
    b->delay_ns = (long)delay_us * 1000;
    return b;
}

void bat_free(batcher *b)
{
    if (!b)
        return;
    pthread_mutex_destroy(&b->mu);
    free(b);
}

static void unlink_open(batcher *b, batch *bt)
{
    for (batch **p = &b->open; *p; p = &(*p)->next)
        if (*p == bt) {
            *p = bt->next;
            break;
        }
    bt->next = NULL;
}

/* Drop one reference; the last one frees.  Called with b->mu held. */
static void unref(batch *bt)
{
    if (--bt->refs == 0) {
        pthread_cond_destroy(&bt->cv);
        free(bt);
    }
}

/* Run a closed batch (no lock held): one rg_react_batch for all; if it
 * fails, every member alone, so that each gets its own answer or error. */
static double run(batch *bt)
{
    reg_model *v = bt->v;
    int n = bt->n, want = 0;
    const rg_real *actors[n], *starts[n];
    rg_reaction outs[n];
    char err[256];
    struct timespec t0, t1;
    for (int i = 0; i < n; i++) {
        actors[i] = bt->m[i]->actor;
        starts[i] = bt->m[i]->reactor_start;
        want |= bt->m[i]->want;
    }
    clock_gettime(CLOCK_MONOTONIC, &t0);
    rg_workspace *ws = reg_ws_get(v);
    if (!ws) {
        for (int i = 0; i < n; i++) {
            snprintf(bt->m[i]->err, bt->m[i]->errlen, "server: out of memory for a workspace");
            bt->m[i]->rc = -1;
        }
        return 0;
    }
    int seeded = rg_model_config(v->m)->start == RG_START_SEEDED;
    if (n > 1 && rg_react_batch(v->m, ws, n, bt->frames, actors, seeded ? starts : NULL,
                                bt->causal, want, outs, err, sizeof err) == 0) {
        for (int i = 0; i < n; i++) {
            member *mb = bt->m[i];
            /* only what this request asked for, as if it ran alone */
            if (!(mb->want & RG_WANT_CLASSES)) {
                free(outs[i].probabilities);
                outs[i].probabilities = NULL;
                outs[i].realism = 0;
            }
            if (!(mb->want & RG_WANT_ATTENTION)) {
                free(outs[i].attention);
                outs[i].attention = NULL;
            }
            *mb->out = outs[i];
            mb->rc = 0;
        }
    } else {
        for (int i = 0; i < n; i++) {
            member *mb = bt->m[i];
            mb->rc = rg_react(v->m, ws, bt->frames, mb->actor, mb->reactor_start, bt->causal,
                              mb->want, mb->out, mb->err, mb->errlen);
        }
    }
    reg_ws_put(v, ws);
    clock_gettime(CLOCK_MONOTONIC, &t1);
    met_batch(n);
    return (double)(t1.tv_sec - t0.tv_sec) + (double)(t1.tv_nsec - t0.tv_nsec) / 1e9;
}

int bat_react(batcher *b, reg_model *v, int frames, const rg_real *actor,
              const rg_real *reactor_start, int want, rg_reaction *out, char *err,
              size_t errlen, double *seconds)
{
    member me = {actor, reactor_start, want, out, err, errlen, -1};
    int causal = rg_model_config(v->m)->attention == RG_ATT_CAUSAL;
    batch *bt;
    *seconds = 0;
    memset(out, 0, sizeof *out);
    pthread_mutex_lock(&b->mu);
    for (bt = b->open; bt; bt = bt->next)
        if (bt->v == v && bt->frames == frames && bt->causal == causal && !bt->closed)
            break;
    if (bt) { /* a follower: join, wait for the leader's run */
        bt->m[bt->n++] = &me;
        bt->refs++;
        if (bt->n == b->max) {
            bt->closed = 1;
            unlink_open(b, bt);
            pthread_cond_broadcast(&bt->cv);
        }
        while (!bt->done)
            pthread_cond_wait(&bt->cv, &b->mu);
        unref(bt);
        pthread_mutex_unlock(&b->mu);
        return me.rc;
    }
    /* the leader: open a batch, wait until it is full or the delay is up */
    pthread_condattr_t ca;
    bt = calloc(1, sizeof *bt + (size_t)b->max * sizeof bt->m[0]);
    if (!bt || pthread_condattr_init(&ca) != 0) {
        pthread_mutex_unlock(&b->mu);
        free(bt);
        snprintf(err, errlen, "server: out of memory for a batch");
        return -1;
    }
    pthread_condattr_setclock(&ca, CLOCK_MONOTONIC);
    int crc = pthread_cond_init(&bt->cv, &ca);
    pthread_condattr_destroy(&ca);
    if (crc != 0) {
        pthread_mutex_unlock(&b->mu);
        free(bt);
        snprintf(err, errlen, "server: pthread_cond_init failed");
        return -1;
    }
    bt->v = v;
    bt->frames = frames;
    bt->causal = causal;
    bt->m[bt->n++] = &me;
    bt->refs = 1;
    bt->next = b->open;
    b->open = bt;
    struct timespec dl;
    clock_gettime(CLOCK_MONOTONIC, &dl);
    dl.tv_nsec += b->delay_ns;
    dl.tv_sec += dl.tv_nsec / 1000000000L;
    dl.tv_nsec %= 1000000000L;
    while (!bt->closed)
        if (pthread_cond_timedwait(&bt->cv, &b->mu, &dl) == ETIMEDOUT)
            break;
    if (!bt->closed) {
        bt->closed = 1;
        unlink_open(b, bt);
    }
    pthread_mutex_unlock(&b->mu);
    /* closed: no one else touches the member list now */
    *seconds = run(bt);
    pthread_mutex_lock(&b->mu);
    bt->done = 1;
    pthread_cond_broadcast(&bt->cv);
    unref(bt);
    pthread_mutex_unlock(&b->mu);
    return me.rc;
}
