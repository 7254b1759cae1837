/* pool.h -- a batch split over worker threads: the one fork/join of the
 * library, used by training (train.c) and the classifier (classifier.c).
 * Prefix rg_pool_.
 *
 * A batch of B items is cut into contiguous slices, one per worker, and the
 * callers add their workers' results up in worker order afterwards, so a
 * run is reproducible for a given thread count. */
#ifndef RG_POOL_H
#define RG_POOL_H

#include <stddef.h>

/* Worker i's slice of B items over n workers: ceil(B / n) items from
 * *first (*count <= 0 for the workers past the end of a short batch). */
void rg_pool_slice(int B, int n, int i, int *first, int *count);
/* Workers with a non-empty slice: ceil(B / ceil(B / n)). */
int rg_pool_busy(int B, int n);

/* fn on n items (item i at (char *)items + i * size): item 0 on the calling
 * thread, every other on a thread of its own, returning when all are done.
 * A thread that cannot be made runs its item inline, so the work is always
 * done and only its parallelism is lost. */
void rg_pool_run(void *items, size_t size, int n, void *(*fn)(void *));

#endif
