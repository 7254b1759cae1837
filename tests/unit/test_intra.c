/* test_intra.c -- `--intra-threads 2` (rg_workspace_set_intra_threads,
 * model/core/par.c): one sequence's work split over two threads must give
 * results bit for bit those of one thread, since the split is by output
 * rows and every sum keeps its order.
 *
 * - rg_react and rg_react_batch at 1 and 2 threads, memcmp of the reaction,
 *   the attention and the class probabilities: f32, bf16 and int8, zero-start
 *   offline and seeded causal models, a noise model, B = 1, 3 (GEMV rows)
 *   and 6 (the packed small-M kernel, f32 and bf16, split by columns at
 *   multiples of 4 that are no multiple of its 16-column panels), at the
 *   paper's sizes and at small odd ones (a cut of 0 rows, row tails), under
 *   every kernel variant this CPU runs.
 * - The setter: 1 and 2 accepted, others a named RG_EINVAL, 2 -> 1 -> 2.
 * - An idle workspace's helper blocks: the process's CPU time stays flat
 *   over a sleep after a run. */
#include "kern.h"
#include "model.h"
#include "rng.h"
#include "test.h"

#include <time.h>

/* Under valgrind (tests/run's memcheck pass) the threads run one at a time
 * and a spinning helper holds the only CPU for whole time slices: the paper
 * sizes there run once, with the last variant, at B = 1 and 3. */
#if defined(__has_include)
#if __has_include(<valgrind/valgrind.h>)
#include <valgrind/valgrind.h>
#define UNDER_VALGRIND() RUNNING_ON_VALGRIND
#endif
#endif
#ifndef UNDER_VALGRIND
#define UNDER_VALGRIND() 0
#endif

static const char *classes[] = {"waving", "shaking", "rocket", "parachute"};
enum { T = 23, J = 8, NB = 6 };

static rg_model *model(int he, int ha, int hd, int attention, int start, int noise,
                       unsigned seed)
{
    rg_config c = {.n_classes = 4, .he = he, .ha = ha, .hd = hd, .hdisc = 8,
                   .attention = attention, .start = start, .fps = 30,
                   .output = (int)(seed & 1), .noise = noise};
    char err[256];
    rg_model *m = rg_model_init(rg_skeleton_builtin("hh8"), classes, &c, seed, err, sizeof err);
    CHECK(m != NULL, "%s", err);
    if (!m)
        return NULL;
    /* weights large enough that the gates are not all near 0.5: the
     * init's are small, and a split that mixed up rows must show */
    rg_rng r = {seed * 13 + 5};
    for (int i = 0; i < 4 * hd * hd; i++)
        m->w.dec.w_hh[i] = (rg_real)rg_rng_range(&r, -0.2, 0.2);
    for (int i = 0; i < ha * hd; i++)
        m->w.att_wd[i] = (rg_real)rg_rng_range(&r, -0.2, 0.2);
    for (int i = 0; i < m->lay.d.D * (hd + 1); i++)
        m->w.out_w[i] = (rg_real)rg_rng_range(&r, -0.3, 0.3); /* out.bias follows out.weight */
    return m;
}

static void poses(unsigned seed, rg_real *actor, rg_real *start)
{
    rg_rng r = {seed};
    for (int t = 0; t < T; t++)
        for (int j = 0; j < J * 3; j++)
            actor[t * J * 3 + j] = (rg_real)((j % 3 == 1 ? 1.2 : 0.0) + 0.2 * sin(0.3 * t + j) +
                                             rg_rng_range(&r, -0.05, 0.05));
    for (int j = 0; j < J * 3; j++)
        start[j] = (rg_real)((j % 3 == 1 ? 1.2 : 0.5) + rg_rng_range(&r, -0.05, 0.05));
}

static int same(const rg_real *a, const rg_real *b, size_t n)
{
    return (!a && !b) || (a && b && memcmp(a, b, n * sizeof *a) == 0);
}

/* n sequences at `threads` intra threads into out[0..n). */
static int run(rg_model *m, int threads, int n, rg_reaction *out)
{
    static rg_real actor[NB][T * J * 3], start[NB][J * 3];
    const rg_real *ap[NB], *sp[NB];
    unsigned long long seeds[NB];
    for (int i = 0; i < n; i++) {
        poses(7 + (unsigned)i, actor[i], start[i]);
        ap[i] = actor[i];
        sp[i] = start[i];
        seeds[i] = 11 + (unsigned long long)i;
    }
    int seeded = rg_model_config(m)->start == RG_START_SEEDED;
    char err[256] = "";
    rg_workspace *ws = rg_workspace_new(m, n, T);
    CHECK(ws != NULL, "no workspace");
    if (!ws)
        return -1;
    int rc = rg_workspace_set_intra_threads(ws, threads, err, sizeof err);
    CHECK(rc == 0, "%s", err);
    CHECK(rg_workspace_intra_threads(ws) == threads, "reads back %d",
          rg_workspace_intra_threads(ws));
    int want = RG_WANT_CLASSES | RG_WANT_ATTENTION;
    /* twice: a second run on a warm (or asleep) helper must agree too */
    for (int pass = 0; pass < 2 && rc == 0; pass++) {
        if (pass)
            for (int i = 0; i < n; i++)
                rg_reaction_free(&out[i]);
        if (n == 1)
            rc = rg_react_sampled(m, ws, T, ap[0], seeded ? sp[0] : NULL, -1, want, seeds[0],
                                  out, err, sizeof err);
        else
            rc = rg_react_batch_sampled(m, ws, n, T, ap, seeded ? sp : NULL, -1, want, seeds,
                                        out, err, sizeof err);
        CHECK(rc == 0, "%s", err);
    }
    rg_workspace_free(ws);
    return rc;
}

/* One model, one batch size: 2 threads against 1, bit for bit. */
static void check_model(rg_model *m, int n, const char *what)
{
    rg_reaction one[NB], two[NB];
    if (run(m, 1, n, one) != 0)
        return;
    if (run(m, 2, n, two) == 0) {
        for (int i = 0; i < n; i++) {
            CHECK(same(one[i].reaction, two[i].reaction, (size_t)T * J * 3),
                  "%s, B = %d, sequence %d: reaction differs", what, n, i);
            CHECK(same(one[i].attention, two[i].attention, (size_t)T * T),
                  "%s, B = %d, sequence %d: attention differs", what, n, i);
            CHECK(same(one[i].probabilities, two[i].probabilities, (size_t)one[i].n_labels) &&
                      memcmp(&one[i].realism, &two[i].realism, sizeof one[i].realism) == 0,
                  "%s, B = %d, sequence %d: classes differ", what, n, i);
            rg_reaction_free(&two[i]);
        }
    }
    for (int i = 0; i < n; i++)
        rg_reaction_free(&one[i]);
}

typedef struct shape {
    int he, ha, hd, attention, start, noise;
    const char *name;
} shape;

static const shape shapes[] = {
    {60, 300, 300, RG_ATT_OFFLINE, RG_START_ZERO, 0, "paper sizes, offline, zero start"},
    {60, 300, 300, RG_ATT_CAUSAL, RG_START_SEEDED, 0, "paper sizes, causal, seeded"},
    {5, 6, 7, RG_ATT_OFFLINE, RG_START_ZERO, 0, "he 5 ha 6 hd 7, offline"},
    {9, 21, 37, RG_ATT_CAUSAL, RG_START_SEEDED, 3, "he 9 ha 21 hd 37, causal, seeded, noise"},
};

static void check_all(rg_precision p, int last_variant)
{
    static const int batches[] = {1, 3, NB};
    const int vg = UNDER_VALGRIND();
    char err[256];
    for (size_t s = 0; s < sizeof shapes / sizeof *shapes; s++) {
        const shape *sh = &shapes[s];
        if (vg && sh->hd >= 300 && !last_variant)
            continue;
        rg_model *m = model(sh->he, sh->ha, sh->hd, sh->attention, sh->start, sh->noise,
                            (unsigned)(31 + s));
        if (!m)
            continue;
        rg_status st = rg_model_set_precision(m, p, err, sizeof err);
        CHECK(st == RG_OK, "%s", err);
        for (size_t b = 0; st == RG_OK && b < sizeof batches / sizeof *batches; b++)
            if (!(vg && sh->hd >= 300 && batches[b] == NB))
                check_model(m, batches[b], sh->name);
        rg_model_free(m);
    }
}

/* Every variant this CPU runs: the split must hold for each GEMV. */
static void each_variant(rg_precision p)
{
    char err[256];
    const rg_kern_ops *was = rg_kern;
    int last = -1;
    for (int id = 0; id < RG_KERN_COUNT; id++)
        if (rg_kern_get((rg_kern_id)id))
            last = id;
    for (int id = 0; id < RG_KERN_COUNT; id++) {
        const rg_kern_ops *v = rg_kern_get((rg_kern_id)id);
        if (!v)
            continue;
        CHECK(rg_kern_use(v->name, err, sizeof err) == RG_OK, "%s", err);
        printf("  %s, %s\n", rg_precision_name(p), v->name);
        fflush(stdout);
        check_all(p, id == last);
    }
    rg_kern = was;
}

static void test_f32_bit_identical(void) { each_variant(RG_PRECISION_F32); }

static void test_bf16_bit_identical(void)
{
#ifdef RG_DOUBLE
    test_cur_skipped++; /* the double build has no bf16 */
#else
    each_variant(RG_PRECISION_BF16);
#endif
}

static void test_int8_bit_identical(void)
{
#ifdef RG_DOUBLE
    test_cur_skipped++; /* the double build has no int8 */
#else
    each_variant(RG_PRECISION_INT8);
#endif
}

static void test_setter(void)
{
    char err[256] = "";
    rg_model *m = model(5, 6, 7, RG_ATT_OFFLINE, RG_START_ZERO, 0, 3);
    rg_workspace *ws = m ? rg_workspace_new(m, 1, T) : NULL;
    CHECK(ws != NULL, "no workspace");
    if (ws) {
        CHECK(rg_workspace_intra_threads(ws) == 1, "default %d", rg_workspace_intra_threads(ws));
        static const int bad[] = {0, 3, -1, 64};
        for (size_t i = 0; i < sizeof bad / sizeof *bad; i++) {
            err[0] = 0;
            CHECK(rg_workspace_set_intra_threads(ws, bad[i], err, sizeof err) == RG_EINVAL,
                  "%d accepted", bad[i]);
            CHECK(strstr(err, "intra-op threads") && strstr(err, "expected 1 or 2"),
                  "message \"%s\"", err);
        }
        CHECK(rg_workspace_intra_threads(ws) == 1, "a bad value changed it");
        for (int n = 2; n >= 1; n--) {
            CHECK(rg_workspace_set_intra_threads(ws, n, err, sizeof err) == RG_OK, "%s", err);
            CHECK(rg_workspace_intra_threads(ws) == n, "%d read back", n);
        }
        CHECK(rg_workspace_set_intra_threads(ws, 2, err, sizeof err) == RG_OK, "%s", err);
        CHECK(rg_workspace_set_intra_threads(ws, 2, err, sizeof err) == RG_OK, "twice: %s", err);
    }
    CHECK(rg_workspace_set_intra_threads(NULL, 2, err, sizeof err) == RG_EINVAL, "NULL");
    rg_workspace_free(ws); /* with its helper running: joined here */
    rg_model_free(m);
}

static double cpu_s(void)
{
    struct timespec ts;
    if (clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts) != 0)
        return -1;
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* After a run the helper spins for RG_PAR_SPIN_NS (0.2 ms), then blocks: a
 * 300 ms sleep must cost the process nearly no CPU. */
static void test_idle_helper_blocks(void)
{
    rg_model *m = model(60, 300, 300, RG_ATT_OFFLINE, RG_START_ZERO, 0, 5);
    rg_reaction out[1];
    char err[256];
    rg_workspace *ws = m ? rg_workspace_new(m, 1, T) : NULL;
    if (!ws || rg_workspace_set_intra_threads(ws, 2, err, sizeof err) != RG_OK) {
        CHECK(0, "no workspace at 2 threads");
        goto out;
    }
    static rg_real actor[T * J * 3], start[J * 3];
    poses(3, actor, start);
    CHECK(rg_react(m, ws, T, actor, NULL, -1, 0, out, err, sizeof err) == RG_OK, "%s", err);
    rg_reaction_free(out);
    struct timespec nap = {0, 20000000}; /* past the spin */
    nanosleep(&nap, NULL);
    double c0 = cpu_s();
    nap.tv_nsec = 300000000;
    nanosleep(&nap, NULL);
    double used = cpu_s() - c0;
    printf("  CPU over a 300 ms idle sleep: %.2f ms\n", 1e3 * used);
    CHECK(c0 >= 0 && used < 0.03, "idle helper used %.1f ms of CPU in 300 ms", 1e3 * used);
out:
    rg_workspace_free(ws);
    rg_model_free(m);
}

int main(void)
{
    char err[256];
    if (rg_kernels_init(err, sizeof err) != RG_OK) {
        fprintf(stderr, "%s\n", err);
        return 1;
    }
    RUN(test_setter);
    RUN(test_f32_bit_identical);
    RUN(test_bf16_bit_identical);
    RUN(test_int8_bit_identical);
    RUN(test_idle_helper_blocks);
    TEST_END();
}
