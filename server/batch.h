/* batch.h -- dynamic batching (--batch-max > 1): whole-sequence inferences
 * of one model version, length and attention mode that are queued within
 * --batch-delay-us of the oldest run as one rg_react_batch.  Prefix bat_.
 *
 * --batch-threads batcher threads own the inference: a work thread
 * (work.h, running the request's handler) only queues its job and waits
 * for the answer.  One batcher at a time collects:
 * it takes the oldest job's key, waits until --batch-max jobs of that key
 * are queued, the delay since the oldest job's arrival is up or every work
 * thread waits in the batcher (no more can come), takes them
 * and hands collecting on, so the next batch fills while this one runs.  A
 * job's work thread holds its --max-inflight slot while it waits, so the
 * queue is bounded by --max-inflight and a drain waits for queued jobs like
 * any other request in flight. */
#ifndef RD_BATCH_H
#define RD_BATCH_H

#include <stddef.h>

#include "registry.h"

typedef struct batcher batcher;

/* NULL when max_batch < 2 (batching off) or when out of memory or a thread
 * fails to start (*failed set).  threads: batcher threads, >= 1;
 * http_threads: the work threads that can queue jobs (--threads). */
batcher *bat_new(int max_batch, int delay_us, int threads, int http_threads, int *failed);
/* Answers every job still queued, joins the batcher threads, frees. */
void bat_free(batcher *b);

/* rg_react_sampled for one request (seed: its noise; jobs of one batch may
 * have different seeds), run in a batch with others of the same key:
 * the same result, status and error message it would get alone (an error
 * kind of errors.h: the library's rg_status, or RD_E_INTERNAL when the
 * batcher itself failed).  The caller holds its inference slot and a
 * reference to v.  *seconds: the batch's compute time (for the inference
 * histogram; 0 for all but the batch's first job). */
int bat_react(batcher *b, reg_model *v, int frames, const rg_real *actor,
              const rg_real *reactor_start, int want, unsigned long long seed, rg_reaction *out,
              char *err, size_t errlen, double *seconds);

#endif
