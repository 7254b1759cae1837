/* test_stack.c -- stack use of the calls a streaming session thread or a
 * training step makes (issue #12): rg_stream_summary used to put 64 KiB
 * (four RG_MAX_HIDDEN states) on the stack, lstm_step_backward 16 KiB per
 * call.  Each call runs on a thread whose stack is painted first; what it
 * overwrote, less what an empty call overwrites, is its use. */
#include "lstm.h"
#include "model.h"
#include "test.h"

#include <pthread.h>
#include <stdlib.h>

#define STACK_BYTES (1024 * 1024)
#define PAINT 0xa5
#define LIMIT (8 * 1024) /* what either may use at most (each used 16-68 KiB before) */

typedef struct job {
    void (*fn)(void *);
    void *arg;
} job;

static void *trampoline(void *p)
{
    job *j = p;
    j->fn(j->arg);
    return NULL;
}

static void nothing(void *arg) { (void)arg; }

/* Bytes of stack fn(arg) touched on a fresh thread. */
static size_t touched(void (*fn)(void *), void *arg)
{
    void *mem = NULL;
    pthread_attr_t a;
    pthread_t t;
    job j = {fn, arg};
    size_t used = 0;
    if (posix_memalign(&mem, 4096, STACK_BYTES) != 0)
        return (size_t)-1;
    memset(mem, PAINT, STACK_BYTES);
    if (pthread_attr_init(&a) == 0 && pthread_attr_setstack(&a, mem, STACK_BYTES) == 0 &&
        pthread_create(&t, &a, trampoline, &j) == 0 && pthread_join(t, NULL) == 0) {
        const unsigned char *s = mem;
        size_t i = 0;
        while (i < STACK_BYTES && s[i] == PAINT)
            i++;
        used = STACK_BYTES - i; /* the stack grows down from mem + STACK_BYTES */
    } else {
        used = (size_t)-1;
    }
    pthread_attr_destroy(&a);
    free(mem);
    return used;
}

/* Under valgrind the stack below the stack pointer is undefined once a
 * call returns, so the painted bytes cannot be read back: no measure. */
static int under_valgrind(void)
{
    const char *p = getenv("LD_PRELOAD");
    return p && strstr(p, "vgpreload");
}

static size_t use_of(void (*fn)(void *), void *arg)
{
    if (under_valgrind()) {
        fn(arg); /* still run it, for memcheck */
        return 0;
    }
    size_t base = touched(nothing, NULL), u = touched(fn, arg);
    return u == (size_t)-1 || base == (size_t)-1 ? (size_t)-1 : u > base ? u - base : 0;
}

static const char *classes[] = {"waving", "shaking", "rocket", "parachute"};

static rg_model *model(void)
{
    rg_config c = {.n_classes = 4, .he = 16, .ha = 16, .hd = 32, .hdisc = 16, .fps = 30,
                   .attention = RG_ATT_CAUSAL};
    char err[256];
    rg_model *m = rg_model_init(rg_skeleton_builtin("hh8"), classes, &c, 5, err, sizeof err);
    CHECK(m, "rg_model_init: %s", err);
    return m;
}

typedef struct summary_job {
    rg_stream *st;
    int rc;
} summary_job;

static void run_summary(void *p)
{
    summary_job *j = p;
    rg_real probs[RG_MAX_CLASSES + 1], realism;
    char err[256];
    j->rc = rg_stream_summary(j->st, probs, &realism, err, sizeof err);
}

static void test_stream_summary(void)
{
    rg_model *m = model();
    char err[256];
    rg_real pose[24], out[24];
    rg_stream *st = m ? rg_stream_new(m, 8, NULL, err, sizeof err) : NULL;
    CHECK(st, "rg_stream_new: %s", err);
    for (int t = 0; st && t < 4; t++) {
        for (int i = 0; i < 24; i++)
            pose[i] = (rg_real)(0.1 * (i % 3) + 0.05 * (i / 3) + 0.01 * t + (i % 3 == 1));
        CHECK(rg_stream_step(st, pose, out, NULL, err, sizeof err) == 0, "%s", err);
    }
    summary_job j = {st, -1};
    size_t u = st ? use_of(run_summary, &j) : 0;
    CHECK(j.rc == 0, "rg_stream_summary failed");
    CHECK(u < LIMIT, "rg_stream_summary used %zu bytes of stack", u);
    printf("     rg_stream_summary: %zu bytes of stack\n", u);
    rg_stream_free(st);
    rg_model_free(m);
}

typedef struct backward_job {
    const rg_lstm_w *w;
    int H, B;
    rg_real *gates, *c_prev, *c, *h_prev, *dh, *dc, *dz, *dh_prev;
} backward_job;

static void run_backward(void *p)
{
    backward_job *j = p;
    lstm_step_backward(j->w, NULL, j->H, j->B, j->gates, j->c_prev, j->c, j->h_prev, j->H, j->dh,
                       j->H, j->dc, j->dz, j->dh_prev);
}

static void test_lstm_step_backward(void)
{
    rg_model *m = model();
    if (!m)
        return;
    const rg_lstm_w *w = &m->w.dec;
    int H = m->lay.d.hd, B = 3, G = 4 * H;
    rg_real *buf = calloc((size_t)B * (3 * G + 6 * H), sizeof *buf);
    backward_job j = {.w = w, .H = H, .B = B};
    j.gates = buf;
    j.dz = j.gates + (size_t)B * G;
    j.c_prev = j.dz + (size_t)B * G;
    j.c = j.c_prev + (size_t)B * H;
    j.h_prev = j.c + (size_t)B * H;
    j.dh = j.h_prev + (size_t)B * H;
    j.dc = j.dh + (size_t)B * H;
    j.dh_prev = j.dc + (size_t)B * H;
    for (int i = 0; i < B * G; i++)
        j.gates[i] = (rg_real)(0.2 + 0.6 * ((i * 37) % 101) / 101.0);
    for (int i = 0; i < B * H; i++) {
        j.c_prev[i] = (rg_real)(0.3 * ((i % 5) - 2));
        j.c[i] = (rg_real)(0.2 * ((i % 7) - 3));
        j.h_prev[i] = (rg_real)(0.1 * ((i % 3) - 1));
        j.dh[i] = (rg_real)(0.05 * ((i % 11) - 5));
    }
    /* no h_prev: the recurrent product is OpenBLAS's, whose dgemm alone
     * takes 32 KiB of stack in the double build; this is about ours */
    j.h_prev = NULL;
    /* the same numbers on the caller's stack and on a painted one */
    rg_real *ref = malloc((size_t)B * (G + 2 * H) * sizeof *ref);
    rg_real *dc0 = malloc((size_t)B * H * sizeof *dc0);
    memcpy(dc0, j.dc, (size_t)B * H * sizeof *dc0);
    run_backward(&j);
    memcpy(ref, j.dz, (size_t)B * G * sizeof *ref);
    memcpy(ref + (size_t)B * G, j.dc, (size_t)B * H * sizeof *ref);
    memcpy(ref + (size_t)B * (G + H), j.dh_prev, (size_t)B * H * sizeof *ref);
    memcpy(j.dc, dc0, (size_t)B * H * sizeof *dc0);
    memset(j.dh_prev, 0, (size_t)B * H * sizeof *j.dh_prev);
    size_t u = use_of(run_backward, &j);
    CHECK(u < LIMIT, "lstm_step_backward used %zu bytes of stack", u);
    printf("     lstm_step_backward: %zu bytes of stack\n", u);
    CHECK(memcmp(ref, j.dz, (size_t)B * G * sizeof *ref) == 0, "dz differs between runs");
    free(dc0);
    free(ref);
    free(buf);
    rg_model_free(m);
}

int main(void)
{
    RUN(test_stream_summary);
    RUN(test_lstm_step_backward);
    TEST_END();
}
