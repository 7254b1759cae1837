/* registry.h -- the models the daemon serves, by name, and their reload.
 * Prefix reg_.
 *
 * A model file is loaded into a version (reg_model): an immutable rg_model
 * plus a small pool of workspaces.  Versions are reference-counted: the
 * registry holds one reference to each current version, every request one
 * to the version it started with, so a SIGHUP reload can replace a version
 * while requests on the old one finish on it. */
#ifndef RD_REGISTRY_H
#define RD_REGISTRY_H

#include <stdatomic.h>
#include <pthread.h>
#include <sys/types.h>

#include "react.h"

typedef struct reg_model {
    atomic_int refs;
    char name[256];
    char path[4352];
    /* identity of the file it came from: a reload reloads only what changed */
    dev_t dev;
    ino_t ino;
    off_t size;
    long long mtime_ns;
    unsigned long generation; /* counts loads, for logs and metadata */
    rg_model *m;
    const char *labels[RG_MAX_CLASSES + 1];
    int max_frames;
    int max_batch; /* sequences per workspace: --batch-max */
    int intra_threads; /* of each workspace: --intra-threads */
    /* free workspaces for rg_react; at most pool_cap are kept */
    pthread_mutex_t pool_mu;
    rg_workspace **pool;
    int pool_n, pool_cap;
} reg_model;

typedef struct registry registry;

/* Load every DIR/ *.safetensors, each set to precision (--precision), its
 * workspaces to intra_threads (--intra-threads).  default_name "" picks "hh8" when present,
 * else the first name in order.  pool_cap: workspaces kept per version (the
 * most inferences that can run at once).  NULL with a message on failure,
 * "no models in DIR" when there are none.  max_batch: sequences each pooled
 * workspace holds (1 unless the daemon batches requests). */
registry *reg_open(const char *dir, const char *default_name, int max_frames, int max_batch,
                   int pool_cap, rg_precision precision, int intra_threads, char *err,
                   size_t errlen);
void reg_close(registry *r);

/* Rescan the directory: changed or new files are loaded completely before
 * they replace anything; a file that fails to load keeps its old version
 * (logged); removed files are dropped.  Returns the number of failures. */
int reg_reload(registry *r);

/* The current version of `name` (NULL: the default model) with a reference
 * taken, or NULL when unknown.  reg_release gives the reference back. */
reg_model *reg_acquire(registry *r, const char *name);
void reg_release(reg_model *v);

/* Every current version, referenced, in name order; *def: the default's
 * index.  Returns the count, or -1 on allocation failure; free with
 * reg_release_all. */
int reg_snapshot(registry *r, reg_model ***out, int *def);
void reg_release_all(reg_model **v, int n);
int reg_count(registry *r);

/* A workspace of v for up to v->max_batch sequences of v->max_frames frames: from the pool, or a new
 * one while the pool is still filling up; NULL with the library's reason in *status and err
 * (out of memory, in practice: the first one was made when v was loaded). */
rg_workspace *reg_ws_get(reg_model *v, rg_status *status, char *err, size_t errlen);
void reg_ws_put(reg_model *v, rg_workspace *ws);

#endif
