/* registry.c -- model versions, reference counts, reload, workspace pools. */
#include "registry.h"

#include <dirent.h>
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "log.h"

struct registry {
    pthread_mutex_t mu; /* guards models, n, def (the swap, not the models) */
    reg_model **models; /* sorted by name */
    int n, def;
    char dir[4096];
    char want_default[256];
    int max_frames, max_batch, pool_cap;
    rg_precision precision;
    int intra_threads; /* of every workspace (--intra-threads) */
    unsigned long generation;
};

static const char EXT[] = ".safetensors";

static void version_free(reg_model *v)
{
    if (!v)
        return;
    for (int i = 0; i < v->pool_n; i++)
        rg_workspace_free(v->pool[i]);
    free(v->pool);
    pthread_mutex_destroy(&v->pool_mu);
    rg_model_free(v->m);
    free(v);
}

void reg_release(reg_model *v)
{
    /* acq_rel: the thread that drops the last reference sees every write
     * the others made to the pool before their release */
    if (v && atomic_fetch_sub_explicit(&v->refs, 1, memory_order_acq_rel) == 1)
        version_free(v);
}

void reg_release_all(reg_model **v, int n)
{
    for (int i = 0; i < n; i++)
        reg_release(v[i]);
    free(v);
}

/* A workspace of v's sizes at v's --intra-threads; NULL with the reason. */
static rg_workspace *ws_new(const reg_model *v, rg_status *status, char *err, size_t errlen)
{
    rg_status st = RG_OK;
    rg_workspace *ws = rg_workspace_new_ex(v->m, v->max_batch, v->max_frames, &st, err, errlen);
    if (ws && (st = rg_workspace_set_intra_threads(ws, v->intra_threads, err, errlen)) < 0) {
        rg_workspace_free(ws);
        ws = NULL;
    }
    if (status)
        *status = st;
    return ws;
}

rg_workspace *reg_ws_get(reg_model *v, rg_status *status, char *err, size_t errlen)
{
    rg_workspace *ws = NULL;
    pthread_mutex_lock(&v->pool_mu);
    if (v->pool_n > 0)
        ws = v->pool[--v->pool_n];
    pthread_mutex_unlock(&v->pool_mu);
    if (!ws) /* only while the pool fills up to the concurrency level */
        ws = ws_new(v, status, err, errlen);
    else if (status)
        *status = RG_OK;
    return ws;
}

void reg_ws_put(reg_model *v, rg_workspace *ws)
{
    if (!ws)
        return;
    pthread_mutex_lock(&v->pool_mu);
    if (v->pool_n < v->pool_cap) {
        v->pool[v->pool_n++] = ws;
        ws = NULL;
    }
    pthread_mutex_unlock(&v->pool_mu);
    rg_workspace_free(ws);
}

static long long mtime_ns(const struct stat *st)
{
    return (long long)st->st_mtim.tv_sec * 1000000000LL + st->st_mtim.tv_nsec;
}

/* Load one file into a new version with one reference (the caller's). */
static reg_model *version_load(registry *r, const char *name, const char *path,
                               const struct stat *st, char *err, size_t errlen)
{
    reg_model *v = calloc(1, sizeof *v);
    if (!v) {
        snprintf(err, errlen, "out of memory");
        return NULL;
    }
    atomic_init(&v->refs, 1);
    if (pthread_mutex_init(&v->pool_mu, NULL) != 0) {
        free(v);
        snprintf(err, errlen, "pthread_mutex_init failed");
        return NULL;
    }
    snprintf(v->name, sizeof v->name, "%s", name);
    snprintf(v->path, sizeof v->path, "%s", path);
    v->dev = st->st_dev;
    v->ino = st->st_ino;
    v->size = st->st_size;
    v->mtime_ns = mtime_ns(st);
    v->max_frames = r->max_frames;
    v->max_batch = r->max_batch;
    v->intra_threads = r->intra_threads;
    v->pool_cap = r->pool_cap;
    if (!(v->m = rg_model_load(path, err, errlen)) ||
        rg_model_set_precision(v->m, r->precision, err, errlen) < 0)
        goto err;
    const rg_config *c = rg_model_config(v->m);
    for (int k = 0; k <= c->n_classes && k <= RG_MAX_CLASSES; k++)
        v->labels[k] = rg_model_class(v->m, k);
    if (!(v->pool = calloc((size_t)v->pool_cap, sizeof *v->pool)))
        goto oom;
    /* One workspace now: a model too big for max_frames fails here, at
     * load time, rather than on its first request. */
    char why[256];
    if (!(v->pool[0] = ws_new(v, NULL, why, sizeof why))) {
        snprintf(err, errlen, "workspaces of %d x %d frames: %s", v->max_batch, v->max_frames, why);
        goto err;
    }
    v->pool_n = 1;
    return v;
oom:
    snprintf(err, errlen, "out of memory for workspaces of %d x %d frames", v->max_batch,
             v->max_frames);
err:
    version_free(v);
    return NULL;
}

static int by_name(const void *a, const void *b)
{
    return strcmp(*(char *const *)a, *(char *const *)b);
}

/* The *.safetensors names (without the extension) in dir, sorted; -1 when
 * the directory cannot be read. */
static int scan(const char *dir, char ***out, int *n, char *err, size_t errlen)
{
    DIR *d = opendir(dir);
    char **names = NULL;
    int cnt = 0, cap = 0;
    struct dirent *e;
    *out = NULL;
    *n = 0;
    if (!d) {
        snprintf(err, errlen, "no models in %s (%s)", dir, strerror(errno));
        return -1;
    }
    while ((e = readdir(d))) {
        size_t len = strlen(e->d_name);
        if (len <= sizeof EXT - 1 || strcmp(e->d_name + len - (sizeof EXT - 1), EXT) != 0 ||
            e->d_name[0] == '.' || len - (sizeof EXT - 1) >= 256)
            continue;
        if (cnt == cap) {
            int nc = cap ? 2 * cap : 16;
            char **nn = realloc(names, (size_t)nc * sizeof *nn);
            if (!nn)
                goto oom;
            names = nn;
            cap = nc;
        }
        if (!(names[cnt] = strndup(e->d_name, len - (sizeof EXT - 1))))
            goto oom;
        cnt++;
    }
    closedir(d);
    if (cnt > 1) /* qsort(NULL, 0, ...) is undefined */
        qsort(names, (size_t)cnt, sizeof *names, by_name);
    *out = names;
    *n = cnt;
    return 0;
oom:
    closedir(d);
    for (int i = 0; i < cnt; i++)
        free(names[i]);
    free(names);
    snprintf(err, errlen, "out of memory");
    return -1;
}

static int pick_default(reg_model **v, int n, const char *want)
{
    for (int i = 0; *want && i < n; i++)
        if (strcmp(v[i]->name, want) == 0)
            return i;
    for (int i = 0; i < n; i++)
        if (strcmp(v[i]->name, "hh8") == 0)
            return i;
    return 0;
}

/* Build the next set of versions from the directory, reusing unchanged ones
 * and old versions of files that fail to load.  Touches no shared state but
 * the old versions' reference counts, so it runs without the lock (reloads
 * themselves are serialized by the main thread). */
static int rebuild(registry *r, reg_model **old, int n_old, reg_model ***out, int *n_out,
                   int *failures, char *err, size_t errlen)
{
    char **names = NULL;
    int n_names = 0, n = 0;
    reg_model **next = NULL;
    *failures = 0;
    if (scan(r->dir, &names, &n_names, err, errlen) < 0)
        return -1;
    if (n_names && !(next = calloc((size_t)n_names, sizeof *next))) {
        snprintf(err, errlen, "out of memory");
        goto fail;
    }
    for (int i = 0; i < n_names; i++) {
        char path[4352], lerr[512];
        struct stat st;
        reg_model *prev = NULL;
        snprintf(path, sizeof path, "%s/%s%s", r->dir, names[i], EXT);
        for (int k = 0; k < n_old; k++)
            if (strcmp(old[k]->name, names[i]) == 0)
                prev = old[k];
        if (stat(path, &st) < 0 || !S_ISREG(st.st_mode)) {
            if (prev) { /* vanished between readdir and stat: gone */
                log_msg("info", "model %s: removed", names[i]);
            }
            continue;
        }
        if (prev && prev->dev == st.st_dev && prev->ino == st.st_ino &&
            prev->size == st.st_size && prev->mtime_ns == mtime_ns(&st)) {
            atomic_fetch_add(&prev->refs, 1);
            next[n++] = prev;
            continue;
        }
        reg_model *v = version_load(r, names[i], path, &st, lerr, sizeof lerr);
        if (!v) {
            (*failures)++;
            if (prev) {
                log_msg("error", "model %s: reload failed, keeping version %lu: %s", names[i],
                        prev->generation, lerr);
                atomic_fetch_add(&prev->refs, 1);
                next[n++] = prev;
            } else {
                log_msg("error", "model %s: load failed: %s", names[i], lerr);
            }
            continue;
        }
        v->generation = ++r->generation;
        const rg_config *c = rg_model_config(v->m);
        log_msg("info", "model %s: %s version %lu (%s, %d joints, %s, %s start)", names[i],
                prev ? "reloaded" : "loaded", v->generation, rg_model_skeleton(v->m)->name,
                rg_model_skeleton(v->m)->n_joints,
                c->attention == RG_ATT_CAUSAL ? "causal" : "offline",
                c->start == RG_START_SEEDED ? "seeded" : "zero");
        next[n++] = v;
    }
    for (int k = 0; k < n_old; k++) {
        int kept = 0;
        for (int i = 0; i < n; i++)
            kept |= strcmp(next[i]->name, old[k]->name) == 0;
        if (!kept)
            log_msg("info", "model %s: removed", old[k]->name);
    }
    for (int i = 0; i < n_names; i++)
        free(names[i]);
    free(names);
    *out = next;
    *n_out = n;
    return 0;
fail:
    for (int i = 0; i < n_names; i++)
        free(names[i]);
    free(names);
    free(next);
    return -1;
}

registry *reg_open(const char *dir, const char *default_name, int max_frames, int max_batch,
                   int pool_cap, rg_precision precision, int intra_threads, char *err,
                   size_t errlen)
{
    registry *r = calloc(1, sizeof *r);
    int failures;
    if (!r) {
        snprintf(err, errlen, "out of memory");
        return NULL;
    }
    if (pthread_mutex_init(&r->mu, NULL) != 0) {
        free(r);
        snprintf(err, errlen, "pthread_mutex_init failed");
        return NULL;
    }
    snprintf(r->dir, sizeof r->dir, "%s", dir);
    snprintf(r->want_default, sizeof r->want_default, "%s", default_name);
    r->max_frames = max_frames;
    r->max_batch = max_batch < 1 ? 1 : max_batch;
    r->pool_cap = pool_cap < 1 ? 1 : pool_cap;
    r->precision = precision;
    r->intra_threads = intra_threads;
    if (rebuild(r, NULL, 0, &r->models, &r->n, &failures, err, errlen) < 0)
        goto err;
    if (r->n == 0) {
        snprintf(err, errlen, "no models in %s", dir);
        goto err;
    }
    r->def = pick_default(r->models, r->n, r->want_default);
    if (*default_name && strcmp(r->models[r->def]->name, default_name) != 0) {
        snprintf(err, errlen, "--default-model %s: no %s/%s%s", default_name, dir, default_name,
                 EXT);
        goto err;
    }
    return r;
err:
    reg_close(r);
    return NULL;
}

void reg_close(registry *r)
{
    if (!r)
        return;
    for (int i = 0; i < r->n; i++)
        reg_release(r->models[i]);
    free(r->models);
    pthread_mutex_destroy(&r->mu);
    free(r);
}

int reg_reload(registry *r)
{
    reg_model **old, **next = NULL;
    int n_old, n = 0, failures = 0;
    char err[512];
    /* Take references to the current set so the rebuild can reuse them
     * without holding the lock during the (slow) loads. */
    n_old = reg_snapshot(r, &old, &(int){0});
    if (n_old < 0) {
        log_msg("error", "reload: out of memory");
        return 1;
    }
    if (rebuild(r, old, n_old, &next, &n, &failures, err, sizeof err) < 0) {
        log_msg("error", "reload: %s; keeping the %d models loaded", err, n_old);
        reg_release_all(old, n_old);
        return 1;
    }
    if (n == 0) {
        /* An emptied directory would leave nothing to serve: keep the old
         * set rather than turning every request into a 404. */
        log_msg("error", "reload: no models in %s; keeping the %d models loaded", r->dir, n_old);
        free(next);
        reg_release_all(old, n_old);
        return 1;
    }
    pthread_mutex_lock(&r->mu);
    reg_model **prev = r->models;
    int n_prev = r->n;
    r->models = next;
    r->n = n;
    r->def = pick_default(next, n, r->want_default);
    pthread_mutex_unlock(&r->mu);
    if (*r->want_default && strcmp(next[r->def]->name, r->want_default) != 0)
        log_msg("warn", "reload: default model %s is gone; the default is now %s",
                r->want_default, next[r->def]->name);
    /* the registry's references to the old set; versions still in use by
     * requests live on until those finish */
    for (int i = 0; i < n_prev; i++)
        reg_release(prev[i]);
    free(prev);
    reg_release_all(old, n_old);
    log_msg("info", "reload: %d models, default %s, %d failed", n, next[r->def]->name, failures);
    return failures;
}

reg_model *reg_acquire(registry *r, const char *name)
{
    reg_model *v = NULL;
    pthread_mutex_lock(&r->mu);
    if (!name)
        v = r->models[r->def];
    else
        for (int i = 0; i < r->n && !v; i++)
            if (strcmp(r->models[i]->name, name) == 0)
                v = r->models[i];
    if (v)
        atomic_fetch_add(&v->refs, 1);
    pthread_mutex_unlock(&r->mu);
    return v;
}

int reg_snapshot(registry *r, reg_model ***out, int *def)
{
    pthread_mutex_lock(&r->mu);
    int n = r->n;
    reg_model **v = malloc((size_t)(n ? n : 1) * sizeof *v);
    if (v) {
        for (int i = 0; i < n; i++) {
            v[i] = r->models[i];
            atomic_fetch_add(&v[i]->refs, 1);
        }
        *def = r->def;
    }
    pthread_mutex_unlock(&r->mu);
    *out = v;
    return v ? n : -1;
}

int reg_count(registry *r)
{
    pthread_mutex_lock(&r->mu);
    int n = r->n;
    pthread_mutex_unlock(&r->mu);
    return n;
}
