/* test_status.c -- the error model of react.h: each kind of failure a
 * caller can meet comes back as its rg_status (beside a message that names
 * what was wrong), through the return value of the functions that return a
 * status and through the _ex constructors' out-parameter; the 0 / -1
 * convention still holds (RG_EINVAL is -1, every failure is < 0). */
#include "react.h"
#include "test.h"

#include <stdio.h>
#include <string.h>
#include <unistd.h>

static rg_model *small_model(int start)
{
    static const char *classes[] = {"wave", "hug"};
    rg_config c = {.n_classes = 2, .he = 4, .ha = 4, .hd = 4, .hdisc = 4, .start = start,
                   .fps = 30};
    char err[256];
    rg_model *m = rg_model_init(rg_skeleton_builtin("hh8"), classes, &c, 1, err, sizeof err);
    if (!m) {
        fprintf(stderr, "rg_model_init: %s\n", err);
        exit(1);
    }
    return m;
}

/* A pose with the facing joints apart, so the canonical frame exists. */
static void pose(rg_real *p, int J)
{
    for (int j = 0; j < J; j++) {
        p[3 * j] = (rg_real)(0.1 * j);
        p[3 * j + 1] = (rg_real)1;
        p[3 * j + 2] = (rg_real)(0.05 * j);
    }
}

static void test_names(void)
{
    CHECK(RG_OK == 0 && RG_EINVAL == -1, "the 0 / -1 convention");
    const rg_status all[] = {RG_OK, RG_EINVAL, RG_ENOMEM, RG_EIO, RG_ENOTFOUND, RG_ERANGE,
                             RG_EINTERNAL};
    for (size_t i = 0; i < sizeof all / sizeof all[0]; i++) {
        CHECK(all[i] <= 0, "%d is not <= 0", all[i]);
        CHECK(strcmp(rg_status_str(all[i]), "unknown status") != 0, "%d has no name", all[i]);
        for (size_t k = 0; k < i; k++)
            CHECK(all[k] != all[i] && strcmp(rg_status_str(all[k]), rg_status_str(all[i])),
                  "%d and %d", all[k], all[i]);
    }
    CHECK(strcmp(rg_status_str(RG_ENOMEM), "out of memory") == 0, "%s",
          rg_status_str(RG_ENOMEM));
    CHECK(strcmp(rg_status_str((rg_status)-99), "unknown status") == 0, "-99");
}

static void test_model_files(void)
{
    char err[512], path[64];
    rg_status st = RG_OK;
    rg_model *m = rg_model_load_ex("/nonexistent/model.safetensors", &st, err, sizeof err);
    CHECK(!m && st == RG_ENOTFOUND && strstr(err, "/nonexistent/model.safetensors") &&
              strstr(err, "No such file"),
          "%d %s", st, err);
    st = RG_OK;
    m = rg_model_load_ex("/", &st, err, sizeof err);
    CHECK(!m && st == RG_EINVAL && strstr(err, "not a regular file"), "%d %s", st, err);
    const unsigned char junk[16] = {4, 0, 0, 0, 0, 0, 0, 0, '{', '}', ' ', ' '};
    st = RG_OK;
    m = rg_model_from_memory_ex(junk, sizeof junk, &st, err, sizeof err);
    CHECK(!m && st == RG_EINVAL, "%d %s", st, err);
    st = RG_OK;
    CHECK(!rg_model_from_memory_ex(NULL, 0, &st, err, sizeof err) && st == RG_EINVAL, "%d", st);

    rg_model *ok = small_model(RG_START_ZERO);
    snprintf(path, sizeof path, "/tmp/test_status_%d.safetensors", (int)getpid());
    CHECK(rg_model_save(ok, path, err, sizeof err) == RG_OK, "%s", err);
    st = RG_EINTERNAL;
    m = rg_model_load_ex(path, &st, err, sizeof err);
    CHECK(m && st == RG_OK, "%d %s", st, err);
    rg_model_free(m);
    remove(path);
    rg_status rc = rg_model_save(ok, "/nonexistent/dir/m.safetensors", err, sizeof err);
    CHECK(rc == RG_ENOTFOUND, "save into a missing directory: %d %s", rc, err);
    char big[1100];
    memset(big, 'x', sizeof big - 1);
    big[sizeof big - 1] = '\0';
    rc = rg_model_set_info(ok, "train.data", big, err, sizeof err);
    CHECK(rc == RG_ERANGE && strstr(err, "bytes, at most"), "%d %s", rc, err);
    CHECK(rg_model_set_info(ok, "nope", "x", err, sizeof err) == RG_EINVAL, "%s", err);
    rg_model_free(ok);

    rg_config bad = {.n_classes = 2, .he = 4, .ha = 4, .hd = 4, .hdisc = 4, .fps = 0};
    static const char *classes[] = {"wave", "hug"};
    st = RG_OK;
    m = rg_model_init_ex(rg_skeleton_builtin("hh8"), classes, &bad, 1, &st, err, sizeof err);
    CHECK(!m && st == RG_EINVAL && strstr(err, "fps"), "%d %s", st, err);
    static const char *dup[] = {"wave", "wave"};
    bad.fps = 30;
    m = rg_model_init_ex(rg_skeleton_builtin("hh8"), dup, &bad, 1, &st, err, sizeof err);
    CHECK(!m && st == RG_EINVAL && strstr(err, "classes[1]: \"wave\" appears twice"), "%d %s",
          st, err);
}

static void test_workspace_and_react(void)
{
    char err[256];
    rg_model *m = small_model(RG_START_ZERO);
    rg_status st = RG_OK;
    CHECK(!rg_workspace_new_ex(m, 0, 10, &st, err, sizeof err) && st == RG_EINVAL &&
              strstr(err, "0 sequences"),
          "%d %s", st, err);
    CHECK(!rg_workspace_new_ex(NULL, 1, 10, &st, err, sizeof err) && st == RG_EINVAL, "%d", st);
    st = RG_OK;
    CHECK(!rg_workspace_new_ex(m, 1 << 30, 1 << 30, &st, err, sizeof err) && st == RG_ERANGE,
          "%d %s", st, err);
    CHECK(!rg_workspace_new(m, 0, 1), "the plain form fails the same");
    rg_workspace *ws = rg_workspace_new_ex(m, 2, 8, &st, err, sizeof err);
    CHECK(ws && st == RG_OK, "%d %s", st, err);

    enum { J = 8, T = 10 };
    rg_real actor[T * J * 3];
    for (int t = 0; t < T; t++)
        pose(actor + t * J * 3, J);
    rg_reaction r;
    rg_status rc = rg_react(m, ws, T, actor, NULL, -1, 0, &r, err, sizeof err);
    CHECK(rc == RG_ERANGE && strstr(err, "more than the workspace's 8"), "%d %s", rc, err);
    rc = rg_react(m, ws, 4, actor, NULL, -1, RG_WANT_CLASSES, &r, err, sizeof err);
    CHECK(rc == RG_OK, "%d %s", rc, err);
    rg_reaction_free(&r);
    const rg_real *actors[3] = {actor, actor, actor};
    rg_reaction rs[3]; /* out has n entries, whatever the outcome */
    rc = rg_react_batch(m, ws, 3, 4, actors, NULL, -1, 0, rs, err, sizeof err);
    CHECK(rc == RG_ERANGE && strstr(err, "batch: 3 sequences"), "%d %s", rc, err);
    rg_real flat[J * 3] = {0};
    rc = rg_react(m, ws, 1, flat, NULL, -1, 0, &r, err, sizeof err);
    CHECK(rc == RG_EINVAL && strstr(err, "degenerate"), "%d %s", rc, err);
    rc = rg_react(m, ws, 1, actor, actor, -1, 0, &r, err, sizeof err);
    CHECK(rc == RG_EINVAL && strstr(err, "reactor_start: not accepted"), "%d %s", rc, err);
    CHECK(rc < 0, "a failure is < 0 as before");
    rg_workspace_free(ws);
    rg_model_free(m);
}

static void test_stream(void)
{
    char err[256];
    enum { J = 8 };
    rg_real p[J * 3], out[J * 3], probs[8], realism;
    pose(p, J);
    rg_model *m = small_model(RG_START_SEEDED);
    rg_status st = RG_OK;
    CHECK(!rg_stream_new_ex(m, 3, NULL, 0, &st, err, sizeof err) && st == RG_EINVAL &&
              strstr(err, "reactor_start: required"),
          "%d %s", st, err);
    CHECK(!rg_stream_new_ex(m, 0, p, 0, &st, err, sizeof err) && st == RG_EINVAL, "%d", st);
    rg_stream *s = rg_stream_new_ex(m, 2, p, 7, &st, err, sizeof err);
    CHECK(s && st == RG_OK, "%d %s", st, err);
    CHECK(rg_stream_summary(s, probs, &realism, err, sizeof err) == RG_EINVAL, "no frames");
    rg_real flat[J * 3] = {0};
    CHECK(rg_stream_step(s, flat, out, NULL, err, sizeof err) == RG_EINVAL &&
              rg_stream_frames(s) == 0,
          "a degenerate first pose: %s", err);
    CHECK(rg_stream_step(s, p, out, NULL, err, sizeof err) == RG_OK, "%s", err);
    CHECK(rg_stream_step(s, p, out, NULL, err, sizeof err) == RG_OK, "%s", err);
    rg_status rc = rg_stream_step(s, p, out, NULL, err, sizeof err);
    CHECK(rc == RG_ERANGE && strstr(err, "limit of 2 frames"), "%d %s", rc, err);
    CHECK(rg_stream_summary(s, probs, &realism, err, sizeof err) == RG_OK, "%s", err);
    rg_stream_free(s);
    rg_model_free(m);
}

int main(void)
{
    RUN(test_names);
    RUN(test_model_files);
    RUN(test_workspace_and_react);
    RUN(test_stream);
    TEST_END();
}
