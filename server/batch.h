/* batch.h -- dynamic batching (--batch-max > 1): whole-sequence inferences
 * of one model version, length and attention mode that arrive within
 * --batch-delay-us of the first run as one rg_react_batch.  Prefix bat_.
 *
 * No thread of its own: the first request of a batch (its leader) waits for
 * more on its HTTP thread, then runs the batch there and wakes the others,
 * each with its own result.  A member holds its --max-inflight slot while
 * it waits, so the queue is bounded by --max-inflight and a drain waits for
 * queued requests like any other request in flight. */
#ifndef RD_BATCH_H
#define RD_BATCH_H

#include <stddef.h>

#include "registry.h"

typedef struct batcher batcher;

/* NULL when max_batch < 2 (batching off) or out of memory (*failed set). */
batcher *bat_new(int max_batch, int delay_us, int *failed);
void bat_free(batcher *b);

/* rg_react for one request, run in a batch with others of the same key:
 * the same result and the same error message it would get alone.  The
 * caller holds its inference slot and a reference to v.  *seconds: the
 * batch's compute time (for the inference histogram; 0 for followers). */
int bat_react(batcher *b, reg_model *v, int frames, const rg_real *actor,
              const rg_real *reactor_start, int want, rg_reaction *out, char *err,
              size_t errlen, double *seconds);

#endif
