/* precision_fixture.h -- what test_bf16.c and test_int8.c share to run a
 * model at a reduced precision against f32: an hh8 actor of T frames (a
 * slow sine on every value, standing 1 m up, a little noise), one
 * sequence through rg_react, the same through the stream, the largest
 * difference of two results, and the check that a model set back to f32
 * answers bit for bit as before.  Include after test.h. */
#ifndef PRECISION_FIXTURE_H
#define PRECISION_FIXTURE_H

#include "react.h"
#include "rng.h"

#include <math.h>
#include <string.h>

static const char *classes[] = {"waving", "shaking", "rocket", "parachute"};
enum { T = 29 };

static void actor_fill(rg_real *actor)
{
    rg_rng r = {99};
    for (int t = 0; t < T; t++)
        for (int j = 0; j < 24; j++)
            actor[t * 24 + j] = (rg_real)((j % 3 == 1 ? 1.0 : 0.0) + 0.2 * sin(0.3 * t + j) +
                                          rg_rng_range(&r, -0.05, 0.05));
}

static int react(rg_model *m, const rg_real *actor, rg_real *reaction)
{
    char err[256];
    rg_workspace *ws = rg_workspace_new(m, 1, T);
    rg_reaction out;
    int rc = ws ? rg_react(m, ws, T, actor, NULL, -1, 0, &out, err, sizeof err) : -1;
    CHECK(rc == 0, "%s", ws ? err : "no workspace");
    if (rc == 0) {
        memcpy(reaction, out.reaction, sizeof(rg_real) * T * 24);
        rg_reaction_free(&out);
    }
    rg_workspace_free(ws);
    return rc;
}

static int stream(rg_model *m, const rg_real *actor, rg_real *reaction)
{
    char err[256];
    rg_stream *st = rg_stream_new(m, T, NULL, err, sizeof err);
    CHECK(st != NULL, "%s", err);
    if (!st)
        return -1;
    int rc = 0;
    for (int t = 0; t < T && rc == 0; t++)
        rc = rg_stream_step(st, actor + t * 24, reaction + t * 24, NULL, err, sizeof err);
    CHECK(rc == 0, "%s", err);
    rg_stream_free(st);
    return rc;
}

static double max_abs_diff(const rg_real *a, const rg_real *b, int n)
{
    double w = 0;
    for (int i = 0; i < n; i++)
        w = fmax(w, fabs((double)a[i] - (double)b[i]));
    return w;
}


/* m set back to f32 after `from` answers actor exactly as f0 (rg_react)
 * and s0 (the stream) did before it was ever set. */
static void check_f32_again(rg_model *m, const rg_real *actor, const rg_real *f0,
                            const rg_real *s0, const char *from)
{
    char err[256];
    static rg_real f1[T * 24];
    CHECK(rg_model_set_precision(m, RG_PRECISION_F32, err, sizeof err) == RG_OK, "%s", err);
    CHECK(rg_model_precision(m) == RG_PRECISION_F32, "back to f32");
    if (react(m, actor, f1) == 0)
        CHECK(memcmp(f0, f1, sizeof f1) == 0, "f32 after %s is not bit for bit f32", from);
    if (stream(m, actor, f1) == 0)
        CHECK(memcmp(s0, f1, sizeof f1) == 0, "the f32 stream after %s changed", from);
}

#endif
