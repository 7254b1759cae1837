/* bench.c -- `make bench`: the figures of issue #9 for libreact, one JSON
 * line each on stdout.
 *
 *   build/bench/bench [--figures LIST] [--model FILE] [--data DIR] [--precision f32|bf16|int8]
 *                     [--save-model FILE] [--threads N] [--seconds S] [--intra-threads 1|2]
 *                     [--batch-sizes B,B,...]
 *
 * LIST is a comma list of: peak, flops, offline, stream, batch, threads,
 * train, gemv, pack, wgrad (default: all but gemv, pack and wgrad).  Without
 * --model the hh8 model is made at the paper's HHOI sizes (He 60, Ha = Hd 300,
 * Hdisc 64, seed 1); weights do not change the time of any figure, sizes do.
 * --save-model writes that model (the peer and the daemon benchmark read the
 * same file).
 * --intra-threads 2 gives the workspaces of offline and threads a helper
 * thread each (rg_workspace_set_intra_threads); offline's cpu_median_ms is
 * then the calling thread's, proc_cpu_mean_ms the process's per sequence
 * over the whole timed loop (both threads, the helper's spinning included;
 * a mean, since another thread's CPU time is only counted at its ticks).
 *
 * Every line carries the CPU model, the thread count used, the machine's
 * core count and the 1-minute load average read just before the figure:
 * the machine is shared, so medians (and per-thread CPU time next to wall
 * time) are what to compare. */
#include "blas.h"
#include "data.h"
#include "discriminator.h"
#include "generator.h"
#include "mathx.h"
#include "model.h"
#include "react.h"
#include "rng.h"
#include "train.h"
#include "windows.h"

#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#define T_FRAMES 40

static char cpu_model[128] = "unknown";
static int n_cores = 1;
static double max_seconds = 1.5; /* wall budget of one figure's timing loop */
static int intra_threads = 1;    /* --intra-threads: of every rg_workspace made here */

/* A workspace of one sequence at --intra-threads; exits on failure. */
static rg_workspace *bench_workspace(const rg_model *m)
{
    char err[256];
    rg_workspace *ws = rg_workspace_new(m, 1, T_FRAMES);
    if (!ws || rg_workspace_set_intra_threads(ws, intra_threads, err, sizeof err) < 0) {
        fprintf(stderr, "bench: %s\n", ws ? err : "no workspace");
        exit(1);
    }
    return ws;
}

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

static double cpu_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

static double proc_cpu_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

static double load1(void)
{
    double l = -1;
    FILE *f = fopen("/proc/loadavg", "r");
    if (f) {
        if (fscanf(f, "%lf", &l) != 1)
            l = -1;
        fclose(f);
    }
    return l;
}

static void read_cpu(void)
{
    FILE *f = fopen("/proc/cpuinfo", "r");
    char line[512];
    while (f && fgets(line, sizeof line, f)) {
        if (strncmp(line, "model name", 10) == 0) {
            char *p = strchr(line, ':');
            if (p) {
                p++;
                while (*p == ' ')
                    p++;
                p[strcspn(p, "\n")] = 0;
                snprintf(cpu_model, sizeof cpu_model, "%s", p);
            }
            break;
        }
    }
    if (f)
        fclose(f);
    long n = sysconf(_SC_NPROCESSORS_ONLN);
    n_cores = n > 0 ? (int)n : 1;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

/* The q-quantile (nearest rank) of n values; sorts v. */
static double quantile(double *v, int n, double q)
{
    qsort(v, n, sizeof *v, cmp_double);
    int i = (int)(q * n + 0.999999) - 1;
    return v[i < 0 ? 0 : i >= n ? n - 1 : i];
}

/* The common head of a line: {"impl":"c","figure":...,"cpu":...,... */
static void head(const char *figure, int threads, double load)
{
    printf("{\"impl\": \"c\", \"figure\": \"%s\", \"cpu\": \"%s\", \"cores\": %d, \"threads\": %d, "
           "\"load1\": %.2f, \"kernels\": \"%s\"",
           figure, cpu_model, n_cores, threads, load, rg_kernels());
}

/* ---- analytic FLOPs (multiply-adds count 2) -------------------------- */

typedef struct flops {
    double enc, keys, query, scores, context, dec, out, gen; /* G forward, one sequence */
    double tanh_att;                                       /* T^2 Ha tanh (offline) */
    double disc;                                           /* D forward, one sequence */
    double train_window;                                   /* one window of one D+G step */
} flops;

static flops count_flops(const rg_dims *d, int T, int causal)
{
    flops f;
    double He = d->he, Ha = d->ha, Hd = d->hd, Hs = d->hdisc, E = d->E, D = d->D;
    double pairs = causal ? T * (T + 1) / 2.0 : (double)T * T; /* (t, s) with s in range */
    f.enc = 0;
    for (int k = 0; k < d->K; k++)
        f.enc += 2.0 * T * 4 * He * (d->part_in[k] + He);
    f.keys = 2.0 * T * Ha * E;
    f.query = 2.0 * T * Ha * Hd;
    f.scores = pairs * Ha * 3; /* k + q, v · tanh(.) */
    f.tanh_att = pairs * Ha;
    f.context = 2.0 * pairs * E;
    f.dec = 2.0 * T * 4 * Hd * (D + E + Hd);
    f.out = 2.0 * T * D * Hd;
    f.gen = f.enc + f.keys + f.query + f.scores + f.context + f.dec + f.out;
    f.disc = 2 * (2.0 * T * 4 * Hs * (D + Hs)) + 2.0 * 2 * Hs * (d->N + 2);
    /* A training step per window: G forward once (the G step reuses the D
     * step's pass); D forward + backward with dW on real and on fake (the D
     * step); D forward + backward for dx only, and G backward with dW (the G
     * step).  A backward with dW and dx is 2x its forward's products; D's
     * backward for dx alone is 1x. */
    f.train_window = f.gen + 2 * (f.disc + 2 * f.disc) + (f.disc + f.disc) + 2 * f.gen;
    return f;
}

static void print_flops(const rg_dims *d)
{
    flops f = count_flops(d, T_FRAMES, 0), fc = count_flops(d, T_FRAMES, 1);
    head("flops", 1, load1());
    printf(", \"T\": %d, \"he\": %d, \"ha\": %d, \"hd\": %d, \"hdisc\": %d, \"E\": %d, \"D\": %d, "
           "\"gen_forward_mflop\": %.3f, \"enc\": %.3f, \"keys\": %.3f, \"query\": %.3f, "
           "\"scores\": %.3f, \"context\": %.3f, \"dec\": %.3f, \"out\": %.3f, "
           "\"att_tanh_k\": %.1f, \"gen_forward_causal_mflop\": %.3f, \"disc_forward_mflop\": "
           "%.3f, \"train_window_mflop\": %.3f, \"unit\": \"MFLOP\"}\n",
           T_FRAMES, d->he, d->ha, d->hd, d->hdisc, d->E, d->D, f.gen / 1e6, f.enc / 1e6,
           f.keys / 1e6, f.query / 1e6, f.scores / 1e6, f.context / 1e6, f.dec / 1e6,
           f.out / 1e6, f.tanh_att / 1e3, fc.gen / 1e6, f.disc / 1e6, f.train_window / 1e6);
}

/* ---- practical peak: a large SGEMM ------------------------------------ */

static double peak_gflops(int threads)
{
    const int n = 1024;
    float *a = malloc(sizeof(float) * n * n), *b = malloc(sizeof(float) * n * n),
          *c = malloc(sizeof(float) * n * n);
    for (int i = 0; i < n * n; i++)
        a[i] = (float)(i % 7) * 0.1f, b[i] = (float)(i % 5) * 0.1f;
    openblas_set_num_threads(threads);
    double v[7];
    for (int r = 0; r < 7; r++) {
        double t0 = now();
        cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasTrans, n, n, n, 1, a, n, b, n, 0, c, n);
        v[r] = 2.0 * n * n * n / (now() - t0) / 1e9;
    }
    openblas_set_num_threads(1);
    free(a), free(b), free(c);
    return quantile(v, 7, 0.5);
}

static double g_peak1 = 0, g_peakn = 0, g_gemv_gbs = 0;

/* Practical bandwidth for a B = 1 step: SGEMV over a 3.3 MB matrix (the
 * size of the weights one decoder step reads, larger than L2), GB/s. */
static double gemv_gbs(void)
{
    const int N = 4096, K = 200;
    float *W = malloc(sizeof(float) * N * K), *x = malloc(sizeof(float) * K),
          *y = calloc(N, sizeof(float));
    for (int i = 0; i < N * K; i++)
        W[i] = (float)(i % 13) * 0.01f;
    for (int i = 0; i < K; i++)
        x[i] = 0.001f * i;
    double v[31];
    for (int r = 0; r < 31; r++) {
        double t0 = now();
        for (int i = 0; i < 20; i++)
            cblas_sgemv(CblasRowMajor, CblasNoTrans, N, K, 1, W, K, x, 1, 1, y, 1);
        v[r] = 20.0 * N * K * sizeof(float) / (now() - t0) / 1e9;
    }
    free(W), free(x), free(y);
    return quantile(v, 31, 0.5);
}

/* Bytes of weights one decoder step reads at B = 1 (decoder LSTM, W_d,
 * output layer); per sequence add the encoder's and W_h once. */
/* Weight bytes one streaming frame's decoder step reads: W_ih, W_hh, W_d, W_out. */
static double step_bytes(const rg_dims *d)
{
    double Hd = d->hd;
    return sizeof(rg_real) * (4 * Hd * (d->D + d->E + Hd) + (double)d->ha * Hd + d->D * Hd);
}

/* What the T steps of one whole sequence read (generator.c, B <= 4): the r
 * part of W_ih once (one product gives W_ih,r h_s for every frame), then at
 * each step the x part of W_ih, the S x 4Hd block of those products
 * (S = T offline, t causal), W_hh, W_d and W_out. */
static double seq_decoder_bytes(const rg_dims *d, int T, int causal)
{
    double Hd = d->hd, G = 4 * Hd, rows = causal ? T * (T + 1) / 2.0 : (double)T * T;
    return sizeof(rg_real) * (G * d->E + T * (G * d->D + G * Hd + (double)d->ha * Hd + d->D * Hd) +
                              rows * G);
}

static double seq_once_bytes(const rg_dims *d)
{
    double n = (double)d->ha * d->E;
    for (int k = 0; k < d->K; k++)
        n += 4.0 * d->he * (d->part_in[k] + d->he);
    return sizeof(rg_real) * n;
}

static void fig_peak(void)
{
    double l = load1();
    g_peak1 = peak_gflops(1);
    head("peak_sgemm", 1, l);
    printf(", \"n\": 1024, \"gflops\": %.1f, \"unit\": \"GFLOP/s\"}\n", g_peak1);
    l = load1();
    g_peakn = peak_gflops(n_cores);
    head("peak_sgemm", n_cores, l);
    printf(", \"n\": 1024, \"gflops\": %.1f, \"unit\": \"GFLOP/s\"}\n", g_peakn);
    l = load1();
    g_gemv_gbs = gemv_gbs();
    head("peak_gemv_bandwidth", 1, l);
    printf(", \"N\": 4096, \"K\": 200, \"gbytes_per_s\": %.1f, \"unit\": \"GB/s\"}\n", g_gemv_gbs);
    fflush(stdout);
}

/* ---- inputs ------------------------------------------------------------ */

/* An hh8 actor sequence of T frames in metres (synthetic, class 0). */
static rg_real *actor_sequence(const rg_model *m, int T, rg_real **start)
{
    rg_sequence s;
    char err[256];
    if (rg_synth_sequence(rg_model_skeleton(m)->name, 0, 7, &s, err, sizeof err) < 0) {
        fprintf(stderr, "bench: %s\n", err);
        exit(1);
    }
    int J = s.joints, n = s.frames;
    rg_real *a = malloc((size_t)T * J * 3 * sizeof *a);
    for (int t = 0; t < T; t++) /* loop the recording if it is short */
        memcpy(a + (size_t)t * J * 3, s.a + (size_t)(t % n) * J * 3, (size_t)J * 3 * sizeof *a);
    if (start) {
        *start = malloc((size_t)J * 3 * sizeof **start);
        memcpy(*start, s.b, (size_t)J * 3 * sizeof **start);
    }
    rg_sequence_free(&s);
    return a;
}

/* ---- offline: rg_react, one sequence, one thread ---------------------- */

static void fig_offline(const rg_model *m, int want, const char *name)
{
    rg_real *start = NULL;
    rg_real *actor = actor_sequence(m, T_FRAMES, &start);
    const rg_real *rs = rg_model_config(m)->start == RG_START_SEEDED ? start : NULL;
    rg_workspace *ws = bench_workspace(m);
    char err[256];
    rg_reaction r;
    for (int i = 0; i < 20; i++) { /* warm up */
        if (rg_react(m, ws, T_FRAMES, actor, rs, -1, want, &r, err, sizeof err) < 0) {
            fprintf(stderr, "bench: %s\n", err);
            exit(1);
        }
        rg_reaction_free(&r);
    }
    enum { MAXN = 20000 };
    static double wall[MAXN], cpu[MAXN];
    int n = 0;
    double l = load1(), t_end = now() + max_seconds, p0 = proc_cpu_now();
    while (n < MAXN && (n < 50 || now() < t_end)) {
        double t0 = now(), c0 = cpu_now();
        rg_react(m, ws, T_FRAMES, actor, rs, -1, want, &r, err, sizeof err);
        cpu[n] = (cpu_now() - c0) * 1e3;
        wall[n] = (now() - t0) * 1e3;
        rg_reaction_free(&r);
        n++;
    }
    double med = quantile(wall, n, 0.5), p99 = quantile(wall, n, 0.99);
    double pmean = (proc_cpu_now() - p0) * 1e3 / n;
    double cmed = quantile(cpu, n, 0.5);
    flops f = count_flops(&m->lay.d, T_FRAMES, rg_model_config(m)->attention == RG_ATT_CAUSAL);
    double fl = f.gen + ((want & RG_WANT_CLASSES) ? f.disc : 0);
    double bytes = seq_decoder_bytes(&m->lay.d, T_FRAMES,
                                     rg_model_config(m)->attention == RG_ATT_CAUSAL) +
                   seq_once_bytes(&m->lay.d);
    head(name, 1, l);
    printf(", \"T\": %d, \"intra_threads\": %d, \"runs\": %d, \"median_ms\": %.4f, \"p99_ms\": "
           "%.4f, \"cpu_median_ms\": %.4f, \"proc_cpu_mean_ms\": %.4f, \"mflop\": %.2f, \"gflops_at_median\": %.2f, \"bound_ms_at_peak\": %.4f, "
           "\"weight_mbytes_read\": %.1f, \"bound_ms_at_gemv_bandwidth\": %.4f, "
           "\"unit\": \"ms\"}\n",
           T_FRAMES, intra_threads, n, med, p99, cmed, pmean, fl / 1e6, fl / (med * 1e-3) / 1e9,
           g_peak1 > 0 ? fl / (g_peak1 * 1e9) * 1e3 : -1.0, bytes / 1e6,
           g_gemv_gbs > 0 ? bytes / (g_gemv_gbs * 1e9) * 1e3 : -1.0);
    fflush(stdout);
    rg_workspace_free(ws);
    free(actor);
    free(start);
}

/* ---- streaming: rg_stream_step, per frame ----------------------------- */

static void fig_stream(const rg_model *m)
{
    rg_real *start = NULL;
    rg_real *actor = actor_sequence(m, T_FRAMES, &start);
    const rg_real *rs = rg_model_config(m)->start == RG_START_SEEDED ? start : NULL;
    int J = rg_model_skeleton(m)->n_joints;
    rg_real pose[RG_MAX_JOINTS * 3];
    char err[256];
    enum { MAXS = 4000 };
    static double seq_wall[MAXS], seq_cpu[MAXS], frame_wall[MAXS * T_FRAMES];
    int n = 0, nf = 0;
    double l = load1(), t_end = now() + max_seconds;
    for (int warm = 5; n < MAXS && (n < 30 || now() < t_end); warm = warm ? warm - 1 : 0) {
        rg_stream *st = rg_stream_new(m, T_FRAMES, rs, err, sizeof err);
        if (!st) {
            fprintf(stderr, "bench: %s\n", err);
            exit(1);
        }
        double t0 = now(), c0 = cpu_now();
        for (int t = 0; t < T_FRAMES; t++) {
            double f0 = now();
            if (rg_stream_step(st, actor + (size_t)t * J * 3, pose, NULL, err, sizeof err) < 0) {
                fprintf(stderr, "bench: %s\n", err);
                exit(1);
            }
            if (!warm)
                frame_wall[nf++] = (now() - f0) * 1e6;
        }
        double w = (now() - t0) * 1e6 / T_FRAMES, c = (cpu_now() - c0) * 1e6 / T_FRAMES;
        rg_stream_free(st);
        if (!warm)
            seq_wall[n] = w, seq_cpu[n] = c, n++;
    }
    double med = quantile(seq_wall, n, 0.5), cmed = quantile(seq_cpu, n, 0.5);
    double fmed = quantile(frame_wall, nf, 0.5), fp99 = quantile(frame_wall, nf, 0.99);
    /* per frame of a 40-frame session: G causal + D's forward LSTM */
    flops f = count_flops(&m->lay.d, T_FRAMES, 1);
    double fl = (f.gen + f.disc / 2) / T_FRAMES;
    const rg_dims *dd = &m->lay.d;
    double bytes = step_bytes(dd) + seq_once_bytes(dd) +
                   sizeof(rg_real) * 4.0 * dd->hdisc * (dd->D + dd->hdisc);
    head("stream_step", 1, l);
    printf(", \"T\": %d, \"sessions\": %d, \"us_per_frame_median\": %.2f, \"cpu_us_per_frame_median\": "
           "%.2f, \"frame_median_us\": %.2f, \"frame_p99_us\": %.2f, \"kflop_per_frame\": %.1f, "
           "\"bound_us_at_peak\": %.2f, \"weight_mbytes_per_frame\": %.2f, "
           "\"bound_us_at_gemv_bandwidth\": %.2f, \"unit\": \"us/frame\"}\n",
           T_FRAMES, n, med, cmed, fmed, fp99, fl / 1e3,
           g_peak1 > 0 ? fl / (g_peak1 * 1e9) * 1e6 : -1.0, bytes / 1e6,
           g_gemv_gbs > 0 ? bytes / (g_gemv_gbs * 1e9) * 1e6 : -1.0);
    fflush(stdout);
    free(actor);
    free(start);
}

/* ---- throughput: gen_forward with B > 1 on every core ----------------- */

/* The first member of every threaded job: the barrier its thread waits at
 * once warmed up, and the seconds its timed part took. */
typedef struct timed_job {
    pthread_barrier_t *bar;
    double secs;
} timed_job;

/* Runs fn on nt jobs (size bytes apart, each starting with a timed_job) at
 * once, their timed parts started together; returns the slowest's seconds. */
static double run_together(int nt, void *(*fn)(void *), void *jobs, size_t size)
{
    pthread_t th[16];
    pthread_barrier_t bar;
    if (nt < 1 || nt > 16 || pthread_barrier_init(&bar, NULL, (unsigned)nt) != 0) {
        fprintf(stderr, "bench: cannot run %d threads\n", nt);
        exit(1);
    }
    for (int i = 0; i < nt; i++) {
        timed_job *t = (timed_job *)((char *)jobs + (size_t)i * size);
        t->bar = &bar;
        if (pthread_create(&th[i], NULL, fn, t) != 0) {
            fprintf(stderr, "bench: cannot start a thread\n");
            exit(1);
        }
    }
    double worst = 0;
    for (int i = 0; i < nt; i++) {
        pthread_join(th[i], NULL);
        const timed_job *t = (const timed_job *)((char *)jobs + (size_t)i * size);
        if (t->secs > worst)
            worst = t->secs;
    }
    pthread_barrier_destroy(&bar);
    return worst;
}

typedef struct batch_job {
    timed_job t;
    const rg_model *m;
    int B, reps;
    rg_real *xa;
    gen_acts a;
    rg_real *mem;
} batch_job;

static void *batch_run(void *p)
{
    batch_job *j = p;
    const rg_model *m = j->m;
    int causal = rg_model_config(m)->attention == RG_ATT_CAUSAL;
    gen_forward(&m->w, &m->lay.d, &j->a, j->B, T_FRAMES, j->xa, NULL, NULL, causal); /* warm */
    pthread_barrier_wait(j->t.bar);
    double t0 = now();
    for (int r = 0; r < j->reps; r++)
        gen_forward(&m->w, &m->lay.d, &j->a, j->B, T_FRAMES, j->xa, NULL, NULL, causal);
    j->t.secs = now() - t0;
    return NULL;
}

/* Sequences per second of nt threads each running batches of B; the median
 * of a few rounds. */
static double batch_rate(const rg_model *m, int nt, int B, double *per_round_secs)
{
    const rg_dims *d = &m->lay.d;
    batch_job jobs[16];
    size_t na = gen_acts_size(d, B, T_FRAMES), nx = (size_t)T_FRAMES * B * d->D;
    rg_rng rng = {12345};
    for (int i = 0; i < nt; i++) {
        jobs[i].m = m, jobs[i].B = B;
        jobs[i].mem = malloc((na + nx) * sizeof(rg_real));
        gen_acts_bind(&jobs[i].a, d, B, T_FRAMES, jobs[i].mem);
        /* --precision bf16: the model's copies, as rg_react reads them */
        jobs[i].a.bf16 = m->precision == RG_PRECISION_BF16 ? &m->bf16 : NULL;
        jobs[i].a.i8 = m->precision == RG_PRECISION_INT8 ? &m->i8 : NULL;
        jobs[i].xa = jobs[i].mem + na;
        for (size_t k = 0; k < nx; k++)
            jobs[i].xa[k] = (rg_real)(2 * rg_rng_uniform(&rng) - 1);
    }
    /* about 0.25 s per round */
    int reps = (int)(0.25 / (B * 1.5e-3 / 4)) / 1;
    if (reps < 1)
        reps = 1;
    double rates[5];
    int rounds = 5;
    for (int r = 0; r < rounds; r++) {
        for (int i = 0; i < nt; i++)
            jobs[i].reps = reps;
        double worst = run_together(nt, batch_run, jobs, sizeof *jobs);
        rates[r] = (double)nt * B * reps / worst;
        if (r == 0 && worst > 1.0) { /* slow machine: fewer reps */
            reps = reps / 2 > 0 ? reps / 2 : 1;
        }
    }
    for (int i = 0; i < nt; i++)
        free(jobs[i].mem);
    if (per_round_secs)
        *per_round_secs = (double)nt * B * reps / quantile(rates, rounds, 0.5);
    return quantile(rates, rounds, 0.5);
}

/* --batch-sizes LIST: the batch figure's sizes per thread (default all) */
static int g_bs[16] = {1, 2, 4, 8, 32, 64, 128}, g_nbs = 7;

static int parse_batch_sizes(const char *v)
{
    g_nbs = 0;
    for (const char *p = v; *p && g_nbs < 16;) {
        char *end;
        long b = strtol(p, &end, 10);
        if (end == p || b < 1 || b > 1024 || (*end && *end != ','))
            return -1;
        g_bs[g_nbs++] = (int)b;
        p = *end ? end + 1 : end;
    }
    return g_nbs > 0 ? 0 : -1;
}

static void fig_batch(const rg_model *m, int nt)
{
    const int *bs = g_bs;
    flops f = count_flops(&m->lay.d, T_FRAMES, rg_model_config(m)->attention == RG_ATT_CAUSAL);
    for (int i = 0; i < g_nbs; i++) {
        double l = load1();
        double rate = batch_rate(m, nt, bs[i], NULL);
        head("batch_throughput", nt, l);
        printf(", \"T\": %d, \"B_per_thread\": %d, \"seq_per_s\": %.1f, \"gflops\": %.2f, "
               "\"bound_seq_per_s_at_peak\": %.0f, \"unit\": \"seq/s\"}\n",
               T_FRAMES, bs[i], rate, rate * f.gen / 1e9,
               g_peakn > 0 ? g_peakn * 1e9 / f.gen : -1.0);
        fflush(stdout);
    }
}

/* ---- throughput: rg_react, one workspace per thread ------------------- */

typedef struct react_job {
    timed_job t;
    const rg_model *m;
    const rg_real *actor, *rs;
    int n;
} react_job;

static void *react_run(void *p)
{
    react_job *j = p;
    rg_workspace *ws = bench_workspace(j->m);
    rg_reaction r;
    char err[256];
    rg_react(j->m, ws, T_FRAMES, j->actor, j->rs, -1, 0, &r, err, sizeof err);
    rg_reaction_free(&r);
    pthread_barrier_wait(j->t.bar);
    double t0 = now();
    for (int i = 0; i < j->n; i++) {
        rg_react(j->m, ws, T_FRAMES, j->actor, j->rs, -1, 0, &r, err, sizeof err);
        rg_reaction_free(&r);
    }
    j->t.secs = now() - t0;
    rg_workspace_free(ws);
    return NULL;
}

static void fig_threads(const rg_model *m, int nt)
{
    rg_real *start = NULL;
    rg_real *actor = actor_sequence(m, T_FRAMES, &start);
    const rg_real *rs = rg_model_config(m)->start == RG_START_SEEDED ? start : NULL;
    react_job jobs[16];
    double rates[5], l = load1();
    for (int r = 0; r < 5; r++) {
        for (int i = 0; i < nt; i++)
            jobs[i] = (react_job){.m = m, .actor = actor, .rs = rs, .n = 150};
        rates[r] = nt * 150 / run_together(nt, react_run, jobs, sizeof *jobs);
    }
    head("react_threads_throughput", nt, l);
    printf(", \"T\": %d, \"B\": 1, \"intra_threads\": %d, \"seq_per_s\": %.1f, "
           "\"unit\": \"seq/s\"}\n",
           T_FRAMES, intra_threads, quantile(rates, 5, 0.5));
    fflush(stdout);
    free(actor);
    free(start);
}

/* ---- training: seconds per epoch on the hh data ----------------------- */

static void fig_train(const char *data, int nt, int n_batches)
{
    rg_dataset ds;
    rg_windows w;
    char err[512];
    if (rg_data_load(data, "hh", NULL, &ds, err, sizeof err) < 0) {
        head("train_epoch", nt, load1());
        printf(", \"skipped\": \"%s\"}\n", "no hh data (--data DIR)");
        return;
    }
    if (rg_windows_make(&ds, T_FRAMES, 5, NULL, NULL, &w, err, sizeof err) < 0) {
        fprintf(stderr, "bench: %s\n", err);
        exit(1);
    }
    const char *names[RG_MAX_CLASSES];
    for (int k = 0; k < ds.n_classes; k++)
        names[k] = ds.classes[k];
    rg_config c = {.n_classes = ds.n_classes, .he = 60, .ha = 300, .hd = 300, .hdisc = 64,
                   .fps = ds.fps};
    rg_model *m = rg_model_init(rg_skeleton_builtin(ds.skeleton), names, &c, 1, err, sizeof err);
    if (!m) {
        fprintf(stderr, "bench: %s\n", err);
        exit(1);
    }
    rg_windows_stats(&w, rg_model_skeleton(m), m);
    rg_windows_standardize(&w, m);
    const int B = 32, D = w.D;
    rg_train_opts o;
    rg_train_opts_default(&o);
    o.threads = nt;
    rg_trainer *tr = rg_trainer_new(m, B, T_FRAMES, &o, err, sizeof err);
    if (!tr) {
        fprintf(stderr, "bench: %s\n", err);
        exit(1);
    }
    size_t per = (size_t)T_FRAMES * D;
    rg_real *xa = malloc(B * per * sizeof *xa), *xb = malloc(B * per * sizeof *xb);
    int y[32];
    rg_rng rng = {99};
    double v[64], cv[64], l = load1();
    int nb = n_batches + 1 > 64 ? 63 : n_batches;
    for (int i = 0; i <= nb; i++) { /* batch 0 warms up */
        for (int b = 0; b < B; b++) {
            int k = (int)(rg_rng_uniform(&rng) * w.n);
            memcpy(xa + b * per, w.a + k * per, per * sizeof *xa);
            memcpy(xb + b * per, w.b + k * per, per * sizeof *xb);
            y[b] = w.label[k];
        }
        rg_batch bt = {B, T_FRAMES, xa, xb, NULL, y, NULL, NULL};
        rg_losses ls;
        double t0 = now(), c0 = proc_cpu_now();
        rg_trainer_step(tr, &bt, &ls);
        if (i)
            v[i - 1] = now() - t0, cv[i - 1] = proc_cpu_now() - c0;
    }
    int per_epoch = (w.n + B - 1) / B;
    double med = quantile(v, nb, 0.5), cmed = quantile(cv, nb, 0.5);
    flops f = count_flops(&m->lay.d, T_FRAMES, 0);
    double fl_epoch = f.train_window * w.n;
    head("train_epoch", nt, l);
    printf(", \"windows\": %d, \"batch\": %d, \"batches_timed\": %d, \"batch_median_s\": %.4f, "
           "\"s_per_epoch\": %.3f, \"cpu_core_s_per_epoch\": %.3f, \"gflop_per_epoch\": %.1f, "
           "\"gflops\": %.2f, \"bound_s_at_peak\": %.3f, \"unit\": \"s/epoch\"}\n",
           w.n, B, nb, med, med * per_epoch, cmed * per_epoch, fl_epoch / 1e9, fl_epoch / (med * per_epoch) / 1e9,
           g_peakn > 0 ? fl_epoch / (g_peakn * 1e9) : -1.0);
    fflush(stdout);
    free(xa), free(xb);
    rg_trainer_free(tr);
    rg_model_free(m);
    rg_windows_free(&w);
    rg_dataset_free(&ds);
}

static void fig_windows(const char *data)
{
    rg_dataset ds;
    rg_windows w;
    char err[512];
    int n = -1;
    if (rg_data_load(data, "hh", NULL, &ds, err, sizeof err) == 0) {
        if (rg_windows_make(&ds, T_FRAMES, 5, NULL, NULL, &w, err, sizeof err) == 0) {
            n = w.n;
            rg_windows_free(&w);
        }
        rg_dataset_free(&ds);
    }
    head("windows", 1, load1());
    printf(", \"T\": %d, \"stride\": 5, \"windows\": %d}\n", T_FRAMES, n);
}

/* ---- GEMV probe: OpenBLAS sgemm at M = 1 vs SGEMV vs plain AVX2 and AVX-512 loops (f32, bf16) */

/* Its own target: the rest of the build is for the baseline ISA (the
 * library's kernels are chosen at run time); run only where the CPU has it. */
#if defined(__x86_64__) && !defined(RG_DOUBLE)
#include <immintrin.h>
#define HAVE_GEMV_AVX2 1
__attribute__((target("avx2,fma"))) static void gemv_avx2(int N, int K, const float *x,
                                                         const float *W, float *y)
{
    for (int n = 0; n < N; n++) {
        const float *w = W + (size_t)n * K;
        __m256 acc = _mm256_setzero_ps();
        int k = 0;
        for (; k + 8 <= K; k += 8)
            acc = _mm256_fmadd_ps(_mm256_loadu_ps(w + k), _mm256_loadu_ps(x + k), acc);
        __m128 s = _mm_add_ps(_mm256_castps256_ps128(acc), _mm256_extractf128_ps(acc, 1));
        s = _mm_hadd_ps(s, s);
        s = _mm_hadd_ps(s, s);
        float r = _mm_cvtss_f32(s);
        for (; k < K; k++)
            r += w[k] * x[k];
        y[n] += r;
    }
}

/* The probe of issue #15's step 3 (not used by the library): the same
 * one-row-at-a-time GEMV in AVX-512, with W in f32 and in bf16 (the upper
 * 16 bits of the f32, widened by a shift), so that the two differ only in
 * the bytes read: 1200x300 is 1.44 MB in f32, 0.72 MB in bf16, and the
 * L2 of a core here is 1 MB. */
#define HAVE_GEMV_AVX512 1
/* Four rows at a time, four independent FMA chains (one chain is bound
 * by the FMA latency, not by the bytes); rows past a multiple of 4 one by
 * one.  LOADW(m, p) loads 16 weights of a row as floats. */
#define GEMV512(NAME, WT, TARGET, LOADW)                                                      \
    __attribute__((target(TARGET))) static void NAME(int N, int K, const float *x,           \
                                                     const WT *W, float *y)                   \
    {                                                                                        \
        int n = 0;                                                                           \
        for (; n + 4 <= N; n += 4) {                                                         \
            const WT *w0 = W + (size_t)n * K, *w1 = w0 + K, *w2 = w1 + K, *w3 = w2 + K;      \
            __m512 a0 = _mm512_setzero_ps(), a1 = a0, a2 = a0, a3 = a0;                      \
            for (int k = 0; k < K; k += 16) {                                                \
                __mmask16 m = K - k >= 16 ? (__mmask16)0xffff : (__mmask16)((1u << (K - k)) - 1); \
                __m512 xv = _mm512_maskz_loadu_ps(m, x + k);                                 \
                a0 = _mm512_fmadd_ps(LOADW(m, w0 + k), xv, a0);                              \
                a1 = _mm512_fmadd_ps(LOADW(m, w1 + k), xv, a1);                              \
                a2 = _mm512_fmadd_ps(LOADW(m, w2 + k), xv, a2);                              \
                a3 = _mm512_fmadd_ps(LOADW(m, w3 + k), xv, a3);                              \
            }                                                                                \
            y[n] += _mm512_reduce_add_ps(a0);                                                \
            y[n + 1] += _mm512_reduce_add_ps(a1);                                            \
            y[n + 2] += _mm512_reduce_add_ps(a2);                                            \
            y[n + 3] += _mm512_reduce_add_ps(a3);                                            \
        }                                                                                    \
        for (; n < N; n++) {                                                                 \
            const WT *w = W + (size_t)n * K;                                                 \
            __m512 acc = _mm512_setzero_ps();                                                \
            for (int k = 0; k < K; k += 16) {                                                \
                __mmask16 m = K - k >= 16 ? (__mmask16)0xffff : (__mmask16)((1u << (K - k)) - 1); \
                acc = _mm512_fmadd_ps(LOADW(m, w + k), _mm512_maskz_loadu_ps(m, x + k), acc); \
            }                                                                                \
            y[n] += _mm512_reduce_add_ps(acc);                                               \
        }                                                                                    \
    }
#define LOAD_F32(m, p) _mm512_maskz_loadu_ps(m, p)
#define LOAD_BF16(m, p) \
    _mm512_castsi512_ps(_mm512_slli_epi32(_mm512_cvtepu16_epi32(_mm256_maskz_loadu_epi16(m, p)), 16))
GEMV512(gemv_avx512_f32, float, "avx512f", LOAD_F32)
GEMV512(gemv_avx512_bf16, uint16_t, "avx512f,avx512bw,avx512vl", LOAD_BF16)
/* Step 9's option (a), weight-only int8: x stays f32, the signed bytes are
 * widened to f32 in registers and FMA'd (the per-row scale, one multiply a
 * row, left out of the probe); against the library's gemv_i8, option (b). */
#define LOAD_I8(m, p) _mm512_cvtepi32_ps(_mm512_cvtepi8_epi32(_mm_maskz_loadu_epi8(m, p)))
GEMV512(gemv_avx512_i8w, int8_t, "avx512f,avx512bw,avx512vl", LOAD_I8)
#endif

/* f32 -> bf16, round to nearest even (finite values only: the probe's) */
static uint16_t to_bf16(float f)
{
    uint32_t u;
    memcpy(&u, &f, sizeof u);
    return (uint16_t)((u + 0x7fffu + ((u >> 16) & 1u)) >> 16);
}

static void fig_gemv(void)
{
    static const int shapes[][2] = {{1200, 300}, {1200, 204}, {300, 300}, {240, 60}};
    for (size_t s = 0; s < sizeof shapes / sizeof shapes[0]; s++) {
        int N = shapes[s][0], K = shapes[s][1];
        float *W = malloc(sizeof(float) * N * K), *x = malloc(sizeof(float) * K),
              *y = calloc(N, sizeof(float));
        for (int i = 0; i < N * K; i++)
            W[i] = (float)((i * 37) % 101) * 0.01f;
        for (int i = 0; i < K; i++)
            x[i] = (float)i * 0.001f;
        uint16_t *W16 = malloc(sizeof(uint16_t) * N * K);
        for (int i = 0; i < N * K; i++)
            W16[i] = to_bf16(W[i]);
        int8_t *W8 = malloc((size_t)N * K);
        rg_q8 *Q8 = malloc((size_t)N * K);
        float *S8 = malloc(sizeof(float) * N);
        for (int n = 0; n < N; n++) { /* per-row scales, as rg_model_set_precision */
            float amax = 0;
            for (int k = 0; k < K; k++)
                amax = fmaxf(amax, fabsf(W[n * K + k]));
            S8[n] = amax / 127;
            for (int k = 0; k < K; k++) {
                int q = amax > 0 ? (int)lrintf(W[n * K + k] * 127 / amax) : 0;
                W8[n * K + k] = (int8_t)q, Q8[n * K + k] = (rg_q8)(q + 128);
            }
        }
        double a[41], b[41], c[41], e[41], f[41], g[41], kb[41], ki[41];
        int reps = 2000;
        for (int r = 0; r < 41; r++) {
            double t0 = now();
            for (int i = 0; i < reps; i++)
                cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasTrans, 1, N, K, 1, x, K, W, K, 1, y, N);
            a[r] = (now() - t0) / reps * 1e6;
            t0 = now();
            for (int i = 0; i < reps; i++)
                cblas_sgemv(CblasRowMajor, CblasNoTrans, N, K, 1, W, K, x, 1, 1, y, 1);
            b[r] = (now() - t0) / reps * 1e6;
            c[r] = -1;
#ifdef HAVE_GEMV_AVX2
            if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) {
                t0 = now();
                for (int i = 0; i < reps; i++)
                    gemv_avx2(N, K, x, W, y);
                c[r] = (now() - t0) / reps * 1e6;
            }
#endif
            e[r] = f[r] = -1;
#ifdef HAVE_GEMV_AVX512
            if (__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
                __builtin_cpu_supports("avx512vl")) {
                t0 = now();
                for (int i = 0; i < reps; i++)
                    gemv_avx512_f32(N, K, x, W, y);
                e[r] = (now() - t0) / reps * 1e6;
                t0 = now();
                for (int i = 0; i < reps; i++)
                    gemv_avx512_bf16(N, K, x, W16, y);
                f[r] = (now() - t0) / reps * 1e6;
            }
#endif
            g[r] = -1;
#ifdef HAVE_GEMV_AVX512
            if (__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
                __builtin_cpu_supports("avx512vl")) {
                t0 = now();
                for (int i = 0; i < reps; i++)
                    gemv_avx512_i8w(N, K, x, W8, y);
                g[r] = (now() - t0) / reps * 1e6;
            }
#endif
            t0 = now();
            for (int i = 0; i < reps; i++)
                rg_kern->gemv_bf16(N, K, W16, x, y);
            kb[r] = (now() - t0) / reps * 1e6;
            t0 = now();
            for (int i = 0; i < reps; i++)
                rg_kern->gemv_i8(N, K, Q8, K, S8, x, y);
            ki[r] = (now() - t0) / reps * 1e6;
        }
        head("gemv_probe", 1, load1());
        printf(", \"N\": %d, \"K\": %d, \"sgemm_m1_us\": %.2f, \"sgemv_us\": %.2f, "
               "\"avx2_loop_us\": %.2f, \"avx512_f32_loop_us\": %.2f, "
               "\"avx512_bf16_loop_us\": %.2f, \"avx512_i8_weight_only_loop_us\": %.2f, "
               "\"kern_bf16_us\": %.2f, \"kern_i8_us\": %.2f, \"bf16_isa\": \"%s\", "
               "\"i8_isa\": \"%s\", \"unit\": \"us\"}\n",
               N, K, quantile(a, 41, 0.5), quantile(b, 41, 0.5), quantile(c, 41, 0.5),
               quantile(e, 41, 0.5), quantile(f, 41, 0.5), quantile(g, 41, 0.5),
               quantile(kb, 41, 0.5), quantile(ki, 41, 0.5), rg_kern->bf16_isa, rg_kern->i8_isa);
        fflush(stdout);
        free(W), free(W16), free(W8), free(Q8), free(S8), free(x), free(y);
    }
}

/* ---- packed small-M product: kern.h's kernel vs SGEMM, one thread ----- */

/* W_hh's shape (1200 x 300) at the batch sizes of the batch figure: the
 * kernel in use (f32 over W packed once, bf16 over the model's packing)
 * against SGEMM, which packs W at every call, as a decoder step did.
 * GFLOP/s, medians of 21 timings. */
static void fig_pack(void)
{
#ifndef RG_DOUBLE
    static const int Ms[] = {8, 16, 32, 64};
    const int N = 1200, K = 300;
    float *W = malloc(sizeof *W * (size_t)N * K), *P = malloc(sizeof *P * rg_pack_len(N, K));
    rg_bf16 *P16 = malloc(sizeof *P16 * rg_pack16_len(N, K));
    float *x = malloc(sizeof *x * (size_t)64 * K), *y = malloc(sizeof *y * (size_t)64 * N);
    if (!W || !P || !P16 || !x || !y) {
        fprintf(stderr, "bench: out of memory\n");
        exit(1);
    }
    rg_rng r = {3};
    for (size_t i = 0; i < (size_t)N * K; i++)
        W[i] = (float)(rg_rng_uniform(&r) - 0.5);
    for (size_t i = 0; i < (size_t)64 * K; i++)
        x[i] = (float)(rg_rng_uniform(&r) - 0.5);
    rg_pack(N, K, W, K, P);
    rg_pack16(N, K, W, K, P16);
    for (size_t m = 0; m < sizeof Ms / sizeof *Ms; m++) {
        int M = Ms[m], reps = 20000 / M;
        double a[21], b[21], c[21], fl = 2.0 * M * N * K * reps;
        for (int t = 0; t < 21; t++) {
            double t0 = now();
            for (int i = 0; i < reps; i++)
                cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasTrans, M, N, K, 1, x, K, W, K, 1,
                            y, N);
            a[t] = fl / (now() - t0) / 1e9;
            t0 = now();
            for (int i = 0; i < reps; i++)
                rg_kern->xwt_packed(M, 0, N, K, x, K, P, 1, y, N);
            b[t] = fl / (now() - t0) / 1e9;
            t0 = now();
            for (int i = 0; i < reps; i++)
                rg_kern->xwt_packed16(M, 0, N, K, x, K, P16, 1, y, N);
            c[t] = fl / (now() - t0) / 1e9;
        }
        head("packed_gemm", 1, load1());
        printf(", \"M\": %d, \"N\": %d, \"K\": %d, \"kernels\": \"%s\", \"bf16_isa\": \"%s\", "
               "\"sgemm_gflops\": %.1f, \"packed_f32_gflops\": %.1f, \"packed_bf16_gflops\": %.1f, "
               "\"unit\": \"GFLOP/s\"}\n",
               M, N, K, rg_kern->name, rg_kern->bf16_isa, quantile(a, 21, 0.5),
               quantile(b, 21, 0.5), quantile(c, 21, 0.5));
        fflush(stdout);
    }
    free(W), free(P), free(P16), free(x), free(y);
#endif
}

/* ---- the weight gradients' product: kern.h's atb vs SGEMM, one thread -- */

/* dW[N][K] += dZ[M][N]^T X[M][K] at the training's shapes: W_hh's (1200 x
 * 300) and W_ih's, over M = T B rows at 2 workers (640) and at one (1280),
 * by the kernel in use (rg_kern->atb) against SGEMM as main called it.
 * GFLOP/s, medians of 11 timings. */
static void fig_wgrad(void)
{
#ifndef RG_DOUBLE
    static const int shapes[][3] = {{640, 1200, 300}, {1280, 1200, 300}, {640, 1200, 60},
                                    {640, 300, 300}};
    const size_t maxa = (size_t)1280 * 1200, maxb = (size_t)1280 * 300, maxc = (size_t)1200 * 300;
    float *A = malloc(sizeof *A * maxa), *Bm = malloc(sizeof *Bm * maxb);
    float *C = malloc(sizeof *C * maxc);
    if (!A || !Bm || !C) {
        fprintf(stderr, "bench: out of memory\n");
        exit(1);
    }
    rg_rng r = {5};
    for (size_t i = 0; i < maxa; i++)
        A[i] = (float)(rg_rng_uniform(&r) - 0.5);
    for (size_t i = 0; i < maxb; i++)
        Bm[i] = (float)(rg_rng_uniform(&r) - 0.5);
    memset(C, 0, sizeof *C * maxc);
    for (size_t s = 0; s < sizeof shapes / sizeof *shapes; s++) {
        int M = shapes[s][0], N = shapes[s][1], K = shapes[s][2];
        double a[11], b[11], fl = 2.0 * M * N * K;
        /* once each untimed: the first touch of A, B and C */
        cblas_sgemm(CblasRowMajor, CblasTrans, CblasNoTrans, N, K, M, 1, A, N, Bm, K, 1, C, K);
        rg_kern->atb(M, N, K, A, N, Bm, K, 1, C, K);
        for (int t = 0; t < 11; t++) {
            double t0 = now();
            cblas_sgemm(CblasRowMajor, CblasTrans, CblasNoTrans, N, K, M, 1, A, N, Bm, K, 1, C,
                        K);
            a[t] = fl / (now() - t0) / 1e9;
            t0 = now();
            rg_kern->atb(M, N, K, A, N, Bm, K, 1, C, K);
            b[t] = fl / (now() - t0) / 1e9;
        }
        head("wgrad_gemm", 1, load1());
        printf(", \"M\": %d, \"N\": %d, \"K\": %d, \"sgemm_gflops\": %.1f, \"atb_gflops\": %.1f, "
               "\"unit\": \"GFLOP/s\"}\n",
               M, N, K, quantile(a, 11, 0.5), quantile(b, 11, 0.5));
        fflush(stdout);
    }
    free(A), free(Bm), free(C);
#endif
}

/* ---- main -------------------------------------------------------------- */

static int want_fig(const char *list, const char *name)
{
    if (!list)
        return strcmp(name, "gemv") != 0 && strcmp(name, "windows") != 0 &&
               strcmp(name, "pack") != 0 && strcmp(name, "wgrad") != 0;
    size_t n = strlen(name);
    for (const char *p = list; (p = strstr(p, name)); p += n)
        if ((p == list || p[-1] == ',') && (p[n] == ',' || p[n] == 0))
            return 1;
    return 0;
}

int main(int argc, char **argv)
{
    const char *figs = NULL, *model_path = NULL, *data = "../shared/data/hh", *save = NULL;
    const char *precision = "f32";
    int nt = 0, train_batches = 10;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "--figures") && v)
            figs = v, i++;
        else if (!strcmp(a, "--model") && v)
            model_path = v, i++;
        else if (!strcmp(a, "--data") && v)
            data = v, i++;
        else if (!strcmp(a, "--save-model") && v)
            save = v, i++;
        else if (!strcmp(a, "--threads") && v)
            nt = atoi(v), i++;
        else if (!strcmp(a, "--seconds") && v)
            max_seconds = atof(v), i++;
        else if (!strcmp(a, "--train-batches") && v)
            train_batches = atoi(v), i++;
        else if (!strcmp(a, "--precision") && v)
            precision = v, i++;
        else if (!strcmp(a, "--batch-sizes") && v) {
            if (parse_batch_sizes(v) < 0) {
                fprintf(stderr, "bench: --batch-sizes: \"%s\", expected a comma list of 1..1024\n", v);
                return 2;
            }
            i++;
        }
        else if (!strcmp(a, "--intra-threads") && v) {
            char *end;
            long n = strtol(v, &end, 10);
            if (*v == 0 || *end != 0 || (n != 1 && n != 2)) {
                fprintf(stderr, "bench: --intra-threads: \"%s\", expected 1 or 2\n", v);
                return 2;
            }
            intra_threads = (int)n, i++;
        } else {
            fprintf(stderr,
                    "usage: bench [--figures peak,flops,offline,stream,batch,threads,train,gemv,"
                    "pack,wgrad,windows] "
                    "[--model FILE] [--data DIR] [--save-model FILE] [--threads N] [--seconds S] "
                    "[--train-batches N] [--precision f32|bf16|int8] [--intra-threads 1|2] "
                    "[--batch-sizes B,B,...]\n");
            return 2;
        }
    }
    read_cpu();
    if (nt <= 0)
        nt = n_cores > 16 ? 16 : n_cores;
    char err[512];
    rg_model *m;
    if (model_path)
        m = rg_model_load(model_path, err, sizeof err);
    else {
        const char *names[] = {"waving", "shaking", "rocket", "parachute"};
        rg_config c = {.n_classes = 4, .he = 60, .ha = 300, .hd = 300, .hdisc = 64, .fps = 30};
        m = rg_model_init(rg_skeleton_builtin("hh8"), names, &c, 1, err, sizeof err);
    }
    if (!m) {
        fprintf(stderr, "bench: %s\n", err);
        return 1;
    }
    if (save && rg_model_save(m, save, err, sizeof err) < 0) {
        fprintf(stderr, "bench: %s\n", err);
        return 1;
    }
    /* after --save-model, which writes the f32 weights either way; the
     * figures of the model (offline, stream, batch, threads) then run at it */
    rg_precision prec;
    if (rg_precision_parse(precision, &prec, err, sizeof err) < 0 ||
        rg_model_set_precision(m, prec, err, sizeof err) < 0) {
        fprintf(stderr, "bench: --precision: %s\n", err);
        rg_model_free(m);
        return 2;
    }
    openblas_set_num_threads(1);
    if (want_fig(figs, "windows")) /* for the peer: the epoch's window count */
        fig_windows(data);
    if (want_fig(figs, "peak"))
        fig_peak();
    if (want_fig(figs, "flops"))
        print_flops(&m->lay.d);
    if (want_fig(figs, "gemv"))
        fig_gemv();
    if (want_fig(figs, "pack"))
        fig_pack();
    if (want_fig(figs, "wgrad"))
        fig_wgrad();
    if (want_fig(figs, "offline")) {
        fig_offline(m, 0, "offline");
        fig_offline(m, RG_WANT_CLASSES | RG_WANT_ATTENTION, "offline_with_classes");
    }
    if (want_fig(figs, "stream"))
        fig_stream(m);
    if (want_fig(figs, "batch"))
        fig_batch(m, nt);
    if (want_fig(figs, "threads"))
        fig_threads(m, nt);
    if (want_fig(figs, "train"))
        fig_train(data, nt, train_batches);
    rg_model_free(m);
    return 0;
}
