/* par.h -- a team of two threads for one sequence's steps (issue #15 step 4,
 * `--intra-threads 2`): the calling thread and one persistent helper.
 *
 * rg_par_run(p, n, fn, arg) runs fn(arg, c) for every chunk c < n, the
 * caller taking chunks from the low end and the helper from the high end
 * until they meet, and returns when all are done: a fork and a join, one
 * per parallel part of a decoder step, each costing a few cache-line
 * transfers between the cores, not a system call.  Which thread runs a
 * chunk does not change what it computes, so a split by output rows gives
 * the results of one thread.  The helper spins on an atomic counter for a
 * while after each task (RG_PAR_SPIN_NS), then blocks on a futex: an idle
 * daemon's helpers burn no CPU.  rg_par_warm wakes a sleeping helper ahead
 * of a run, so that the first step does not pay its wake-up.
 *
 * Only one thread may call rg_par_run / rg_par_warm on a team at a time (the
 * workspace's owner).  What fn reads and writes is published by the run's
 * release store and acquired back by the join, so chunks may share memory
 * as long as they write disjoint parts of it. */
#ifndef RG_PAR_H
#define RG_PAR_H

#include "react.h"

#include <stddef.h>

typedef struct rg_par rg_par;
typedef void (*rg_par_fn)(void *arg, int chunk);

/* How long an idle helper spins before it blocks: a decoder step is tens of
 * microseconds, so the steps of one sequence never reach it; the encoders
 * before the first step may (rg_par_warm covers those). */
#define RG_PAR_SPIN_NS 200000L

/* A team with its helper started: RG_ENOMEM or RG_EINTERNAL (the thread
 * could not be made), with a message, and *out NULL on failure. */
rg_status rg_par_new(rg_par **out, char *err, size_t errlen);
/* Stops and joins the helper; NULL is allowed. */
void rg_par_free(rg_par *p);
/* n in 1..65535 (more are run as 65535); n < 1 runs nothing. */
void rg_par_run(rg_par *p, int n, rg_par_fn fn, void *arg);
void rg_par_warm(rg_par *p);

#endif
