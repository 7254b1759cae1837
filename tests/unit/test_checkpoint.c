/* test_checkpoint.c -- rg_ckpt_load reads its file once (issue #12): it
 * used to load the model from the file, then open and read it again for
 * the optimizer state, and when that second read failed it reported
 * whatever the caller's err buffer held.  fopen is wrapped here to count
 * the opens of the checkpoint and to make any open after the first fail. */
#define _GNU_SOURCE /* RTLD_NEXT */
#include "checkpoint.h"
#include "model.h"
#include "test.h"

#include <dlfcn.h>
#include <errno.h>
#include <stdlib.h>
#include <unistd.h>

static const char *watched; /* the path whose opens are counted */
static int opens, fail_after_first;

FILE *fopen(const char *path, const char *mode)
{
    static FILE *(*real)(const char *, const char *);
    if (!real)
        *(void **)&real = dlsym(RTLD_NEXT, "fopen");
    if (watched && strcmp(path, watched) == 0 && ++opens > 1 && fail_after_first) {
        errno = EIO;
        return NULL;
    }
    return real(path, mode);
}

static const char *classes[] = {"waving", "shaking", "rocket", "parachute"};

static rg_model *tiny(void)
{
    rg_config c = {.n_classes = 4, .he = 4, .ha = 4, .hd = 4, .hdisc = 4, .fps = 30};
    char err[256];
    rg_model *m = rg_model_init(rg_skeleton_builtin("hh8"), classes, &c, 3, err, sizeof err);
    CHECK(m, "rg_model_init: %s", err);
    return m;
}

static void test_loads_with_one_read(void)
{
    char path[] = "/tmp/test_checkpoint_XXXXXX", err[512];
    int fd = mkstemp(path);
    CHECK(fd >= 0, "mkstemp");
    close(fd);
    rg_model *m = tiny();
    rg_real *rms = calloc(m->lay.total, sizeof *rms);
    for (size_t i = 0; i < m->lay.total; i++)
        rms[i] = (rg_real)(i % 7) * 0.25f;
    rg_ckpt ck = {.epoch = 12, .shuffle = 99, .rms = rms, .n_rms = m->lay.total}, got;
    CHECK(rg_ckpt_save(m, &ck, path, err, sizeof err) == 0, "%s", err);
    watched = path;
    opens = 0;
    fail_after_first = 1; /* a second read of the file fails */
    strcpy(err, "stale text from an earlier call");
    rg_model *l = rg_ckpt_load(path, &got, err, sizeof err);
    CHECK(l != NULL, "load failed: %s", err);
    CHECK(opens == 1, "the checkpoint was opened %d times", opens);
    CHECK(got.epoch == 12 && got.shuffle == 99 && got.n_rms == m->lay.total, "state %d %llu %zu",
          got.epoch, got.shuffle, got.n_rms);
    for (size_t i = 0; l && i < got.n_rms; i++)
        CHECK(got.rms[i] == rms[i], "rms[%zu]", i);
    watched = NULL;
    rg_ckpt_free(&got);
    rg_model_free(l);
    /* a model that is not a checkpoint: the message says so, whatever err held */
    CHECK(rg_model_save(m, path, err, sizeof err) == 0, "%s", err);
    strcpy(err, "stale text from an earlier call");
    l = rg_ckpt_load(path, &got, err, sizeof err);
    CHECK(l == NULL && strstr(err, path) && strstr(err, "not a checkpoint"), "%s", err);
    /* a file that cannot be opened at all */
    unlink(path);
    strcpy(err, "stale text from an earlier call");
    l = rg_ckpt_load(path, &got, err, sizeof err);
    CHECK(l == NULL && strstr(err, path) && strstr(err, "No such file"), "%s", err);
    free(rms);
    rg_model_free(m);
}

int main(void)
{
    RUN(test_loads_with_one_read);
    TEST_END();
}
