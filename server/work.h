/* work.h -- the work pool: the handlers that run a model (POST /v1/react,
 * the KServe infer) run on these threads, not on the HTTP threads.  Prefix
 * work_.
 *
 * A libmicrohttpd worker serves all of its connections on one thread.  When
 * that thread itself ran an inference of a few seconds, every other
 * connection it held waited, a health probe included: two long requests on
 * the two default workers made GET /healthz take as long as they did, past
 * a Kubernetes probe's timeout.  Now the HTTP thread suspends the
 * connection (MHD_suspend_connection), queues it here and goes on serving
 * the others; a pool thread runs the handler and resumes the connection,
 * and the HTTP thread sends the answer.  The queue is bounded by the
 * connection limit: each item is one suspended connection's. */
#ifndef RD_WORK_H
#define RD_WORK_H

typedef struct work_item work_item;
struct work_item {
    work_item *next; /* the pool's */
    /* Run on a pool thread; cancelled: the pool is stopping and the item
     * was never started (answer it without running, then resume). */
    void (*run)(work_item *it, int cancelled);
};

typedef struct work_pool work_pool;

/* n >= 1 threads; NULL when out of memory or a thread fails to start. */
work_pool *work_new(int n);
/* Queue it (oldest first); -1 once work_stop has begun, 0 otherwise. */
int work_submit(work_pool *p, work_item *it);
/* The items still queued are run cancelled, the running ones finish, the
 * threads are joined; from then on work_submit refuses.  NULL: nothing. */
void work_stop(work_pool *p);
/* Stops it if need be, and frees it (once nothing can submit any more). */
void work_free(work_pool *p);

#endif
