/* test_forward.c -- known-answer tests: every layer of the forward pass
 * against a plain scalar reference written here from docs/model.md, in
 * double precision, in both attention modes; batching; the world-frame
 * API; and the step API against the whole-sequence causal pass. */
#include "discriminator.h"
#include "generator.h"
#include "model.h"
#include "rng.h"
#include "test.h"

#include <stdlib.h>

static const char *hh_classes[] = {"waving", "shaking", "rocket", "parachute"};

static int small_noise;       /* the noise input size of the next small_model */
static int small_output = -1; /* its output layer; -1: by the seed's parity */

static rg_model *small_model(int attention, int start, unsigned seed)
{
    /* odd seeds make a residual-output model, so both output layers are checked */
    rg_config c = {.n_classes = 4, .he = 5, .ha = 6, .hd = 7, .hdisc = 4,
                   .attention = attention, .start = start, .fps = 30,
                   .output = small_output >= 0 ? small_output : (int)(seed & 1), .noise = small_noise};
    char err[256];
    rg_model *m = rg_model_init(rg_skeleton_builtin("hh8"), hh_classes, &c, seed, err, sizeof err);
    if (!m) {
        fprintf(stderr, "%s\n", err);
        exit(1);
    }
    /* non-trivial normalization, so that the world-frame path is exercised */
    rg_rng r = {seed * 7 + 1};
    /* a residual output layer starts at zero; give it weights to check */
    for (int i = 0; c.output != RG_OUTPUT_ABSOLUTE && i < m->lay.d.D * (m->lay.d.hd + 1); i++)
        m->w.out_w[i] = (rg_real)rg_rng_range(&r, -0.3, 0.3); /* out.bias follows out.weight */
    for (int i = 0; m->w.out_skip && i < m->lay.d.D * m->lay.d.D; i++) /* starts at zero */
        m->w.out_skip[i] = (rg_real)rg_rng_range(&r, -0.2, 0.2);
    for (int i = 0; i < m->lay.d.D; i++) {
        m->w.a_mean[i] = (rg_real)rg_rng_range(&r, -0.3, 0.3);
        m->w.a_std[i] = (rg_real)rg_rng_range(&r, 0.5, 1.5);
        m->w.b_mean[i] = (rg_real)rg_rng_range(&r, -0.3, 0.3);
        m->w.b_std[i] = (rg_real)rg_rng_range(&r, 0.5, 1.5);
    }
    return m;
}

/* ---- the scalar reference ---------------------------------------------- */

static double sig(double x) { return 1 / (1 + exp(-x)); }

/* One LSTM cell: W_ih [4H][in], W_hh [4H][H], b [4H]; h, c updated in place;
 * extra [4H] (or NULL) is added to the gates (the noise's W_z z). */
static void ref_cell_extra(const rg_lstm_w *w, int in, int H, const double *x, double *h,
                           double *c, const double *extra)
{
    double z[4 * RG_MAX_HIDDEN / 64];
    for (int r = 0; r < 4 * H; r++) {
        z[r] = w->b[r] + (extra ? extra[r] : 0);
        for (int i = 0; i < in; i++)
            z[r] += w->w_ih[r * in + i] * x[i];
        for (int i = 0; i < H; i++)
            z[r] += w->w_hh[r * H + i] * h[i];
    }
    for (int j = 0; j < H; j++) {
        double ig = sig(z[j]), fg = sig(z[H + j]), gg = tanh(z[2 * H + j]), og = sig(z[3 * H + j]);
        c[j] = fg * c[j] + ig * gg;
        h[j] = og * tanh(c[j]);
    }
}

static void ref_cell(const rg_lstm_w *w, int in, int H, const double *x, double *h, double *c)
{
    ref_cell_extra(w, in, H, x, h, c, NULL);
}

#define MAXT 48
#define MAXE 64

/* xa [T][D] standardized actor; x0 [D] or NULL; z [Z] the noise or NULL;
 * out xhat [T][D], alpha [T][T]. */

/* The skip's view of actor value j at frame t, written apart from the
 * library: a_t, or for an actor-median3 skip the middle one of a_{t-2},
 * a_{t-1}, a_t (frames before 0 read frame 0) after sorting the three. */
static double ref_skip_actor(const rg_model *m, const double *xa, int t, int j)
{
    const int D = m->lay.d.D;
    if (!(m->cfg.output & RG_OUTPUT_SKIP_MEDIAN))
        return xa[t * D + j];
    double v[3] = {xa[(t > 1 ? t - 2 : 0) * D + j], xa[(t > 0 ? t - 1 : 0) * D + j], xa[t * D + j]};
    for (int a = 1; a < 3; a++)
        for (int b = a; b > 0 && v[b] < v[b - 1]; b--) {
            double tmp = v[b];
            v[b] = v[b - 1];
            v[b - 1] = tmp;
        }
    return v[1];
}
static void ref_generate_z(const rg_model *m, int T, const double *xa, const double *x0,
                           const double *z, int causal, double *xhat, double *alpha)
{
    const rg_dims *d = &m->lay.d;
    const rg_weights *w = &m->w;
    int D = d->D, E = d->E, He = d->he, Ha = d->ha, Hd = d->hd;
    static double henc[MAXT][MAXE];
    for (int k = 0; k < d->K; k++) {
        double h[MAXE] = {0}, c[MAXE] = {0}, x[3 * RG_MAX_JOINTS];
        for (int t = 0; t < T; t++) {
            for (int i = 0; i < d->part_in[k] / 3; i++)
                for (int a = 0; a < 3; a++)
                    x[3 * i + a] = xa[t * D + 3 * m->skel.parts[k][i] + a];
            ref_cell(&w->enc[k], d->part_in[k], He, x, h, c);
            for (int j = 0; j < He; j++)
                henc[t][k * He + j] = h[j];
        }
    }
    double h[MAXE] = {0}, c[MAXE] = {0}, prev[3 * RG_MAX_JOINTS] = {0}, u[MAXE + 96];
    double zg[4 * MAXE] = {0};
    for (int r = 0; z && r < 4 * Hd; r++)
        for (int k = 0; k < d->nz; k++)
            zg[r] += w->dec_wz[r * d->nz + k] * z[k];
    if (x0)
        for (int i = 0; i < D; i++)
            prev[i] = x0[i];
    for (int t = 0; t < T; t++) {
        int S = causal ? t + 1 : T;
        double score[MAXT], mx = -1e300, sum = 0;
        for (int s = 0; s < S; s++) {
            score[s] = 0;
            for (int a = 0; a < Ha; a++) {
                double pre = w->att_b[a];
                for (int e = 0; e < E; e++)
                    pre += w->att_wh[a * E + e] * henc[s][e];
                for (int i = 0; i < Hd; i++)
                    pre += w->att_wd[a * Hd + i] * h[i];
                score[s] += w->att_v[a] * tanh(pre);
            }
            mx = fmax(mx, score[s]);
        }
        for (int s = 0; s < S; s++)
            sum += exp(score[s] - mx);
        for (int s = 0; s < T; s++)
            alpha[t * T + s] = s < S ? exp(score[s] - mx) / sum : 0;
        for (int i = 0; i < D; i++)
            u[i] = prev[i];
        for (int e = 0; e < E; e++) {
            u[D + e] = 0;
            for (int s = 0; s < S; s++)
                u[D + e] += alpha[t * T + s] * henc[s][e];
        }
        ref_cell_extra(&w->dec, D + E, Hd, u, h, c, z ? zg : NULL);
        for (int i = 0; i < D; i++) {
            double v = w->out_b[i];
            for (int j = 0; j < Hd; j++)
                v += w->out_w[i * Hd + j] * h[j];
            const int mode = RG_OUTPUT_MODE(m->cfg.output);
            double base = mode == RG_OUTPUT_RESIDUAL   ? prev[i]
                          : mode == RG_OUTPUT_ANCHORED ? (x0 ? x0[i] : 0)
                                                       : 0;
            /* the actor skip: S (ã_t - ã_{t-1}) residual, S (ã_t - a_1) otherwise */
            for (int j = 0; w->out_skip && j < D; j++) {
                double ref = mode == RG_OUTPUT_RESIDUAL && t ? ref_skip_actor(m, xa, t - 1, j) : xa[j];
                v += w->out_skip[i * D + j] * (ref_skip_actor(m, xa, t, j) - ref);
            }
            xhat[t * D + i] = v + base;
        }
        for (int i = 0; i < D; i++)
            prev[i] = xhat[t * D + i];
    }
}

static void ref_generate(const rg_model *m, int T, const double *xa, const double *x0, int causal,
                         double *xhat, double *alpha)
{
    ref_generate_z(m, T, xa, x0, NULL, causal, xhat, alpha);
}

/* D on x [T][D]: logit_b and logit_m [N+1]. */
/* e [4H] = W_vel (x_t - x_{t-1}), x_{-1} = x_0; nothing without W_vel. */
static void ref_disc_vel(const rg_dims *d, const rg_real *wv, const double *x, int t, double *e)
{
    for (int r = 0; wv && r < 4 * d->hdisc; r++) {
        e[r] = 0;
        for (int i = 0; t > 0 && i < d->D; i++)
            e[r] += wv[r * d->D + i] * (x[t * d->D + i] - x[(t - 1) * d->D + i]);
    }
}

static void ref_disc(const rg_model *m, int T, const double *x, double *lb, double *lm)
{
    const rg_dims *d = &m->lay.d;
    const rg_weights *w = &m->w;
    int H = d->hdisc;
    double hf[MAXE] = {0}, cf[MAXE] = {0}, hb[MAXE] = {0}, cb[MAXE] = {0};
    /* with the velocity input, W_vel (x_t - x_{t-1}) enters the gates too
     * (0 at the first frame) */
    double ef[4 * MAXE], eb[4 * MAXE];
    for (int t = 0; t < T; t++) {
        ref_disc_vel(d, w->disc_fwd_wv, x, t, ef);
        ref_cell_extra(&w->disc_fwd, d->D, H, x + t * d->D, hf, cf, w->disc_fwd_wv ? ef : NULL);
    }
    for (int t = T - 1; t >= 0; t--) {
        ref_disc_vel(d, w->disc_bwd_wv, x, t, eb);
        ref_cell_extra(&w->disc_bwd, d->D, H, x + t * d->D, hb, cb, w->disc_bwd_wv ? eb : NULL);
    }
    *lb = w->db_b[0];
    for (int j = 0; j < H; j++)
        *lb += w->db_w[j] * hf[j] + w->db_w[H + j] * hb[j];
    for (int k = 0; k <= d->N; k++) {
        lm[k] = w->dm_b[k];
        for (int j = 0; j < H; j++)
            lm[k] += w->dm_w[k * 2 * H + j] * hf[j] + w->dm_w[k * 2 * H + H + j] * hb[j];
    }
}

/* ---- tests ------------------------------------------------------------- */

static void check_stream(int seeded);

static void random_features(rg_rng *r, int n, double *x)
{
    for (int i = 0; i < n; i++)
        x[i] = rg_rng_normal(r);
}

/* gen_forward with B windows at once equals the reference for each window. */
static void check_generator(int causal, int seeded)
{
    rg_model *m = small_model(causal, seeded, 3 + causal + 2 * seeded);
    const rg_dims *d = &m->lay.d;
    enum { T = 11, B = 3 };
    int D = d->D;
    rg_rng r = {42};
    static double xa[B][T * 24], x0[B][24], xhat[T * 24], alpha[T * T];
    rg_real *fa = malloc(sizeof(rg_real) * T * B * D), *f0 = malloc(sizeof(rg_real) * B * D);
    for (int b = 0; b < B; b++) {
        random_features(&r, T * D, xa[b]);
        random_features(&r, D, x0[b]);
        for (int t = 0; t < T; t++)
            for (int i = 0; i < D; i++)
                fa[((size_t)t * B + b) * D + i] = (rg_real)xa[b][t * D + i];
        for (int i = 0; i < D; i++)
            f0[b * D + i] = (rg_real)x0[b][i];
    }
    gen_acts a;
    rg_real *mem = malloc(sizeof(rg_real) * gen_acts_size(d, B, T));
    gen_acts_bind(&a, d, B, T, mem);
    gen_forward(&m->w, d, &a, B, T, fa, seeded ? f0 : NULL, NULL, causal);
    for (int b = 0; b < B; b++) {
        ref_generate(m, T, xa[b], seeded ? x0[b] : NULL, causal, xhat, alpha);
        for (int t = 0; t < T; t++) {
            for (int i = 0; i < D; i++)
                CHECK_NEAR(a.xhat[((size_t)t * B + b) * D + i], xhat[t * D + i], 1e-5);
            for (int s = 0; s < T; s++)
                CHECK_NEAR(a.alpha[((size_t)t * B + b) * T + s], alpha[t * T + s], 1e-5);
        }
    }
    free(mem);
    free(fa);
    free(f0);
    rg_model_free(m);
}

/* The noise extension: gen_forward with z equals the reference that adds
 * W_z z to every decoder step's gates. */
static void check_generator_noise(int causal, int seeded)
{
    small_noise = 3;
    rg_model *m = small_model(causal, seeded, 5 + causal + 2 * seeded);
    small_noise = 0;
    const rg_dims *d = &m->lay.d;
    enum { T = 9, B = 2, Z = 3 };
    int D = d->D;
    rg_rng r = {43};
    static double xa[B][T * 24], x0[B][24], z[B][Z], xhat[T * 24], alpha[T * T];
    rg_real *fa = malloc(sizeof(rg_real) * T * B * D), *f0 = malloc(sizeof(rg_real) * B * D);
    rg_real fz[B * Z];
    for (int b = 0; b < B; b++) {
        random_features(&r, T * D, xa[b]);
        random_features(&r, D, x0[b]);
        random_features(&r, Z, z[b]);
        for (int t = 0; t < T; t++)
            for (int i = 0; i < D; i++)
                fa[((size_t)t * B + b) * D + i] = (rg_real)xa[b][t * D + i];
        for (int i = 0; i < D; i++)
            f0[b * D + i] = (rg_real)x0[b][i];
        for (int k = 0; k < Z; k++)
            fz[b * Z + k] = (rg_real)z[b][k];
    }
    gen_acts a;
    rg_real *mem = malloc(sizeof(rg_real) * gen_acts_size(d, B, T));
    gen_acts_bind(&a, d, B, T, mem);
    gen_forward(&m->w, d, &a, B, T, fa, seeded ? f0 : NULL, fz, causal);
    double moved = 0;
    for (int b = 0; b < B; b++) {
        ref_generate_z(m, T, xa[b], seeded ? x0[b] : NULL, z[b], causal, xhat, alpha);
        for (int t = 0; t < T; t++)
            for (int i = 0; i < D; i++)
                CHECK_NEAR(a.xhat[((size_t)t * B + b) * D + i], xhat[t * D + i], 1e-5);
        /* and the noise matters: without it the reference differs */
        static double plain[T * 24];
        ref_generate_z(m, T, xa[b], seeded ? x0[b] : NULL, NULL, causal, plain, alpha);
        for (int i = 0; i < T * D; i++)
            moved = fmax(moved, fabs(plain[i] - xhat[i]));
    }
    CHECK(moved > 1e-3, "the noise changed the output by only %g", moved);
    free(mem);
    free(fa);
    free(f0);
    rg_model_free(m);
}

static void test_generator_noise(void)
{
    check_generator_noise(0, 0);
    check_generator_noise(1, 1);
}

/* The anchored output layer: x̂_t = x̂_0 + W ĥ_t + b, whole sequence and stream. */
static void test_anchored_output(void)
{
    small_output = RG_OUTPUT_ANCHORED;
    check_generator(0, 1);
    check_generator(1, 1);
    check_generator(0, 0); /* zero start: the same as absolute */
    check_stream(1);
    small_output = -1;
}

static void check_batch(int causal_model, int seeded, int causal);

/* A skip (flags: RG_OUTPUT_ACTOR_SKIP, with or without RG_OUTPUT_SKIP_MEDIAN)
 * on each output layer, against the scalar reference, the stream and a
 * batch. */
static void check_skip_layers(int flags)
{
    small_output = RG_OUTPUT_RESIDUAL | flags;
    check_generator(0, 1);
    check_generator(1, 1);
    check_stream(1);
    check_batch(1, 1, -1);
    small_output = RG_OUTPUT_ANCHORED | flags;
    check_generator(0, 1);
    check_stream(1);
    small_output = RG_OUTPUT_ABSOLUTE | flags;
    check_generator(0, 0);
    check_stream(0);
    small_output = -1;
}

/* The actor skip (docs/model.md §3.5). */
static void test_actor_skip(void) { check_skip_layers(RG_OUTPUT_ACTOR_SKIP); }

static void make_pose(double px, double pz, double yaw, double phase, rg_real *p);

/* Largest change of the reaction (offline, and streamed) when one value of
 * one actor frame is moved 15 cm, for a model whose decoder adds nothing
 * (W_out = 0, b_out = 0): what passes through the skip alone. */
static double glitch_effect(int output)
{
    small_output = RG_OUTPUT_RESIDUAL | output;
    rg_model *m = small_model(0, 1, 41);
    small_output = -1;
    enum { T = 12, K = 6 };
    const int D = m->lay.d.D;
    memset(m->w.out_w, 0, (size_t)D * (m->lay.d.hd + 1) * sizeof *m->w.out_w); /* and out.bias */
    rg_real still[T * 24], glitch[T * 24], start[24], pose[24];
    for (int t = 0; t < T; t++)
        make_pose(-0.5, 2.0, -1.1, 0.0, still + t * D);
    memcpy(glitch, still, sizeof still);
    glitch[K * D + 3 * 7 + 1] += 0.15f; /* one joint, one frame: a tracking glitch */
    make_pose(0.4, 2.3, 2.0, 0.0, start);
    char err[256];
    rg_workspace *ws = rg_workspace_new(m, 1, T);
    rg_reaction a, b;
    CHECK(rg_react(m, ws, T, still, start, 0, 0, &a, err, sizeof err) == 0, "%s", err);
    CHECK(rg_react(m, ws, T, glitch, start, 0, 0, &b, err, sizeof err) == 0, "%s", err);
    double worst = 0;
    for (int i = 0; i < T * D; i++)
        worst = fmax(worst, fabs(a.reaction[i] - b.reaction[i]));
    rg_stream *st = rg_stream_new(m, T, start, err, sizeof err);
    CHECK(st != NULL, "%s", err);
    for (int t = 0; st && t < T; t++) {
        CHECK(rg_stream_step(st, glitch + t * D, pose, NULL, err, sizeof err) == 0, "%s", err);
        for (int i = 0; i < D; i++)
            worst = fmax(worst, fabs(pose[i] - a.reaction[t * D + i]));
    }
    rg_stream_free(st);
    rg_reaction_free(&a);
    rg_reaction_free(&b);
    rg_workspace_free(ws);
    rg_model_free(m);
    return worst;
}

/* The median drops a one-frame glitch of the actor: through the skip the
 * reaction does not move at all; the plain skip passes it on. */
static void test_skip_median_drops_a_glitch(void)
{
    double plain = glitch_effect(RG_OUTPUT_ACTOR_SKIP);
    double median = glitch_effect(RG_OUTPUT_ACTOR_SKIP | RG_OUTPUT_SKIP_MEDIAN);
    CHECK(plain > 1e-3, "the plain skip moved the reaction by only %g m", plain);
    CHECK(median < 1e-6, "the median skip moved the reaction by %g m", median);
}

/* The actor-median3 skip, likewise. */
static void test_actor_skip_median(void)
{
    check_skip_layers(RG_OUTPUT_ACTOR_SKIP | RG_OUTPUT_SKIP_MEDIAN);
}

static void test_generator_offline(void) { check_generator(0, 0); }
static void test_generator_causal(void) { check_generator(1, 0); }
static void test_generator_offline_seeded(void) { check_generator(0, 1); }
static void test_generator_causal_seeded(void) { check_generator(1, 1); }

static void check_discriminator(void)
{
    rg_model *m = small_model(0, 0, 9);
    const rg_dims *d = &m->lay.d;
    enum { T = 9, B = 2 };
    int D = d->D;
    rg_rng r = {5};
    static double x[B][T * 24];
    rg_real *fx = malloc(sizeof(rg_real) * T * B * D);
    for (int b = 0; b < B; b++) {
        random_features(&r, T * D, x[b]);
        for (int t = 0; t < T; t++)
            for (int i = 0; i < D; i++)
                fx[((size_t)t * B + b) * D + i] = (rg_real)x[b][t * D + i];
    }
    disc_acts a;
    rg_real *mem = malloc(sizeof(rg_real) * disc_acts_size(d, B, T));
    disc_acts_bind(&a, d, B, T, mem);
    disc_forward(&m->w, d, &a, B, T, fx);
    for (int b = 0; b < B; b++) {
        double lb, lm[RG_MAX_CLASSES];
        ref_disc(m, T, x[b], &lb, lm);
        CHECK_NEAR(a.logit_b[b], lb, 1e-5);
        for (int k = 0; k <= d->N; k++)
            CHECK_NEAR(a.logit_m[b * (d->N + 1) + k], lm[k], 1e-5);
    }
    free(mem);
    free(fx);
    rg_model_free(m);
}

/* D as the paper has it, and reading B's velocity too (--disc-input
 * pose+velocity), against the scalar reference */
static void test_discriminator(void)
{
    check_discriminator();
    small_output = RG_OUTPUT_ABSOLUTE | RG_OUTPUT_DISC_VELOCITY;
    check_discriminator();
    small_output = -1;
}

/* A standing hh8 figure at (px, pz) facing yaw radians from +z, arms moving. */
static void make_pose(double px, double pz, double yaw, double phase, rg_real *p)
{
    static const double body[8][3] = {{0, 1.2, 0},      {0, 1.65, 0},     {0.18, 1.45, 0},
                                      {-0.18, 1.45, 0}, {0.25, 1.2, 0.1}, {-0.25, 1.2, 0.1},
                                      {0.3, 1.0, 0.3},  {-0.3, 1.0, 0.3}};
    double cy = cos(yaw), sy = sin(yaw);
    for (int j = 0; j < 8; j++) {
        double x = body[j][0], y = body[j][1], z = body[j][2];
        if (j >= 4)
            y += 0.2 * sin(phase + j);
        p[3 * j] = (rg_real)(px + cy * x + sy * z);
        p[3 * j + 1] = (rg_real)y;
        p[3 * j + 2] = (rg_real)(pz - sy * x + cy * z);
    }
}

/* rg_react in world coordinates: the frame is computed here independently
 * (from the yaw the pose was built with), then the reference runs. */
static int react_preroll; /* the pre-roll of check_react's model */

static void check_react(int causal_model, int seeded)
{
    rg_model *m = small_model(causal_model, seeded, 21 + seeded);
    enum { T = 13 };
    const int D = 24, K = react_preroll, TK = T + K; /* the reference runs the pre-roll's frames */
    char err[256];
    CHECK(rg_model_set_preroll(m, K, err, sizeof err) == 0, "%s", err);
    rg_real actor[T * 24], start[24];
    double yaw = 0.7, px = 1.5, pz = -0.4;
    for (int t = 0; t < T; t++)
        make_pose(px + 0.01 * t, pz, yaw, 0.3 * t, actor + t * D);
    make_pose(px + 1.0, pz + 0.2, yaw + 3.0, 0.0, start);
    rg_workspace *ws = rg_workspace_new(m, 1, 64);
    rg_reaction out;
    int rc = rg_react(m, ws, T, actor, seeded ? start : NULL, -1,
                      RG_WANT_CLASSES | RG_WANT_ATTENTION, &out, err, sizeof err);
    CHECK(rc == 0, "%s", err);
    /* The shoulders (2 left, 3 right) of the body above: across = (0.36 cy, -0.36 sy),
     * forward = (-az, ax)/|.| = (sy, cy): the facing direction is the yaw. */
    double c = cos(-yaw), s = sin(-yaw); /* rotate by -yaw about y */
    double o[3] = {actor[0], actor[1], actor[2]};
    static double xa[MAXT * 24], x0[24], xhat_k[MAXT * 24], alpha_k[MAXT * MAXT];
    for (int t = 0; t < TK; t++)
        for (int j = 0; j < 8; j++) {
            const rg_real *p = actor + (t < K ? 0 : t - K) * D; /* the pre-roll: frame 0 */
            double x = p[3 * j] - o[0], y = p[3 * j + 1] - o[1], z = p[3 * j + 2] - o[2];
            double cx = c * x + s * z, cz = -s * x + c * z, cyv = y;
            double v[3] = {cx, cyv, cz};
            for (int a = 0; a < 3; a++)
                xa[t * D + 3 * j + a] =
                    (v[a] - m->w.a_mean[3 * j + a]) / m->w.a_std[3 * j + a];
        }
    for (int j = 0; j < 8; j++) {
        double x = start[3 * j] - o[0], y = start[3 * j + 1] - o[1], z = start[3 * j + 2] - o[2];
        double v[3] = {c * x + s * z, y, -s * x + c * z};
        for (int a = 0; a < 3; a++)
            x0[3 * j + a] = (v[a] - m->w.b_mean[3 * j + a]) / m->w.b_std[3 * j + a];
    }
    ref_generate(m, TK, xa, seeded ? x0 : NULL, causal_model, xhat_k, alpha_k);
    /* shown: frames K.. of the reference's pass; D judges those; the
     * attention on the pre-roll's copies of frame 0 counts for frame 0 */
    const double *xhat = xhat_k + K * D;
    static double alpha[T * T];
    for (int t = 0; t < T; t++)
        for (int s2 = 0; s2 < T; s2++) {
            const double *row = alpha_k + (t + K) * TK;
            alpha[t * T + s2] = s2 ? row[s2 + K] : 0;
            for (int k = 0; !s2 && k <= K; k++)
                alpha[t * T] += row[k];
        }
    double lb, lm[RG_MAX_CLASSES];
    ref_disc(m, T, xhat, &lb, lm);
    if (rc == 0) {
        for (int t = 0; t < T; t++)
            for (int j = 0; j < 8; j++) {
                double v[3];
                for (int a = 0; a < 3; a++)
                    v[a] = xhat[t * D + 3 * j + a] * m->w.b_std[3 * j + a] + m->w.b_mean[3 * j + a];
                double w[3] = {c * v[0] - s * v[2] + o[0], v[1] + o[1], s * v[0] + c * v[2] + o[2]};
                for (int a = 0; a < 3; a++)
                    CHECK_NEAR(out.reaction[t * D + 3 * j + a], w[a], 2e-5);
            }
        double mx = lm[0], sum = 0, rowsum;
        for (int k = 1; k <= 4; k++)
            mx = fmax(mx, lm[k]);
        for (int k = 0; k <= 4; k++)
            sum += exp(lm[k] - mx);
        for (int k = 0; k <= 4; k++)
            CHECK_NEAR(out.probabilities[k], exp(lm[k] - mx) / sum, 1e-5);
        CHECK_NEAR(out.realism, sig(lb), 1e-5);
        for (int t = 0; t < T; t++) {
            rowsum = 0;
            for (int s2 = 0; s2 < T; s2++) {
                CHECK_NEAR(out.attention[t * T + s2], alpha[t * T + s2], 1e-5);
                rowsum += out.attention[t * T + s2];
            }
            CHECK_NEAR(rowsum, 1.0, 1e-5);
        }
    }
    rg_reaction_free(&out);
    rg_workspace_free(ws);
    rg_model_free(m);
}

static void test_react_offline(void) { check_react(0, 0); }
static void test_react_causal_seeded(void) { check_react(1, 1); }
/* A pre-roll (rg_model_set_preroll) against the reference run on the actor
 * with K copies of frame 0 in front, offline and causal */
static void test_react_preroll(void)
{
    react_preroll = 3;
    check_react(0, 0);
    check_react(1, 0);
    react_preroll = 0;
}

/* Streaming frame by frame gives what the whole-sequence causal pass gives. */
static int stream_preroll; /* the pre-roll of check_stream's model */

static void check_stream(int seeded)
{
    rg_model *m = small_model(0, seeded, 31 + seeded);
    enum { T = 40 };
    const int D = 24;
    rg_real actor[T * 24], start[24], pose[24], attn[T];
    for (int t = 0; t < T; t++)
        make_pose(-0.5 + 0.02 * t, 2.0, -1.1, 0.25 * t, actor + t * D);
    make_pose(0.4, 2.3, 2.0, 0.0, start);
    char err[256];
    CHECK(rg_model_set_preroll(m, stream_preroll, err, sizeof err) == 0, "%s", err);
    rg_workspace *ws = rg_workspace_new(m, 1, T);
    rg_reaction whole;
    CHECK(rg_react(m, ws, T, actor, seeded ? start : NULL, 1,
                   RG_WANT_CLASSES | RG_WANT_ATTENTION, &whole, err, sizeof err) == 0,
          "%s", err);
    rg_stream *st = rg_stream_new(m, T, seeded ? start : NULL, err, sizeof err);
    CHECK(st != NULL, "%s", err);
    for (int t = 0; st && t < T; t++) {
        CHECK(rg_stream_step(st, actor + t * D, pose, attn, err, sizeof err) == 0, "%s", err);
        for (int i = 0; i < D; i++)
            CHECK_NEAR(pose[i], whole.reaction[t * D + i], 1e-5);
        for (int s = 0; s <= t; s++)
            CHECK_NEAR(attn[s], whole.attention[t * T + s], 1e-5);
    }
    rg_real p[RG_MAX_CLASSES], realism;
    CHECK(st && rg_stream_summary(st, p, &realism, err, sizeof err) == 0, "%s", err);
    for (int k = 0; k <= 4; k++)
        CHECK_NEAR(p[k], whole.probabilities[k], 1e-5);
    CHECK_NEAR(realism, whole.realism, 1e-5);
    CHECK(st && rg_stream_step(st, actor, pose, NULL, err, sizeof err) < 0 &&
              strstr(err, "limit of 40 frames"),
          "past the limit: %s", err);
    rg_stream_free(st);
    rg_reaction_free(&whole);
    rg_workspace_free(ws);
    rg_model_free(m);
}

/* A velocity D's summary: the stream's running D reads x̂_t - x̂_{t-1} as
 * disc_forward does, in both directions (zero start and seeded residual). */
static void test_stream_disc_velocity(void)
{
    small_output = RG_OUTPUT_ABSOLUTE | RG_OUTPUT_DISC_VELOCITY;
    check_stream(0);
    small_output = RG_OUTPUT_RESIDUAL | RG_OUTPUT_DISC_VELOCITY;
    check_stream(1);
    small_output = -1;
}

/* A pre-roll: the first step runs it, every step shows one frame, the
 * attention rows fold it into frame 0 and D judges the shown frames, as the
 * whole-sequence pass does (the velocity D too); the frame limit counts
 * the shown frames. */
static void test_stream_preroll(void)
{
    stream_preroll = 4;
    check_stream(0);
    small_output = RG_OUTPUT_RESIDUAL | RG_OUTPUT_DISC_VELOCITY;
    check_stream(0);
    small_output = -1;
    stream_preroll = 0;
}

/* A noise model: the stream of a seed gives the whole-sequence reaction of
 * that seed; another seed gives another reaction; seed 0 is rg_react. */
static void test_stream_noise(void)
{
    small_noise = 4;
    rg_model *m = small_model(1, 1, 33);
    small_noise = 0;
    enum { T = 20 };
    const int D = 24;
    rg_real actor[T * 24], start[24], pose[24];
    for (int t = 0; t < T; t++)
        make_pose(-0.5 + 0.02 * t, 2.0, -1.1, 0.25 * t, actor + t * D);
    make_pose(0.4, 2.3, 2.0, 0.0, start);
    char err[256];
    rg_workspace *ws = rg_workspace_new(m, 1, T);
    rg_reaction s5, s6, s0, plain;
    CHECK(rg_react_sampled(m, ws, T, actor, start, 1, 0, 5, &s5, err, sizeof err) == 0, "%s", err);
    CHECK(rg_react_sampled(m, ws, T, actor, start, 1, 0, 6, &s6, err, sizeof err) == 0, "%s", err);
    CHECK(rg_react_sampled(m, ws, T, actor, start, 1, 0, 0, &s0, err, sizeof err) == 0, "%s", err);
    CHECK(rg_react(m, ws, T, actor, start, 1, 0, &plain, err, sizeof err) == 0, "%s", err);
    double d56 = 0, d00 = 0;
    for (int i = 0; i < T * D; i++) {
        d56 = fmax(d56, fabs(s5.reaction[i] - s6.reaction[i]));
        d00 = fmax(d00, fabs(s0.reaction[i] - plain.reaction[i]));
    }
    CHECK(d56 > 1e-4, "seeds 5 and 6 gave the same reaction (%g)", d56);
    CHECK(d00 == 0, "seed 0 differs from rg_react by %g", d00);
    rg_stream *st = rg_stream_new_sampled(m, T, start, 5, err, sizeof err);
    CHECK(st != NULL, "%s", err);
    for (int t = 0; st && t < T; t++) {
        CHECK(rg_stream_step(st, actor + t * D, pose, NULL, err, sizeof err) == 0, "%s", err);
        for (int i = 0; i < D; i++)
            CHECK_NEAR(pose[i], s5.reaction[t * D + i], 1e-5);
    }
    rg_stream_free(st);
    rg_reaction_free(&s5);
    rg_reaction_free(&s6);
    rg_reaction_free(&s0);
    rg_reaction_free(&plain);
    rg_workspace_free(ws);
    rg_model_free(m);
}

static void test_stream_zero(void) { check_stream(0); }
static void test_stream_seeded(void) { check_stream(1); }

/* Bad inputs are refused with a message naming them. */
static void test_bad_inputs(void)
{
    rg_model *m = small_model(0, 0, 1), *ms = small_model(0, 1, 2);
    rg_workspace *ws = rg_workspace_new(m, 1, 8), *wss = rg_workspace_new(ms, 1, 8);
    rg_real actor[10 * 24];
    for (int t = 0; t < 10; t++)
        make_pose(0, 0, 0, t, actor + 24 * t);
    char err[256];
    rg_reaction out;
    CHECK(rg_react(m, ws, 10, actor, NULL, -1, 0, &out, err, sizeof err) < 0 &&
              strstr(err, "more than the workspace"),
          "%s", err);
    actor[3 * 24 + 5] = NAN;
    CHECK(rg_react(m, ws, 5, actor, NULL, -1, 0, &out, err, sizeof err) < 0 &&
              strstr(err, "actor[3][1][2]: not a finite number"),
          "%s", err);
    make_pose(0, 0, 0, 3, actor + 3 * 24);
    CHECK(rg_react(ms, wss, 5, actor, NULL, -1, 0, &out, err, sizeof err) < 0 &&
              strstr(err, "reactor_start: required"),
          "%s", err);
    CHECK(rg_react(m, ws, 5, actor, actor, -1, 0, &out, err, sizeof err) < 0 &&
              strstr(err, "reactor_start: not accepted"),
          "%s", err);
    CHECK(rg_react(m, wss, 5, actor, NULL, -1, 0, &out, err, sizeof err) < 0 &&
              strstr(err, "another model"),
          "%s", err);
    /* both shoulders at the same place seen from above */
    for (int a = 0; a < 3; a += 2)
        actor[3 * 3 + a] = actor[3 * 2 + a];
    CHECK(rg_react(m, ws, 5, actor, NULL, -1, 0, &out, err, sizeof err) < 0 &&
              strstr(err, "degenerate pose"),
          "%s", err);
    rg_workspace_free(ws);
    rg_workspace_free(wss);
    rg_model_free(m);
    rg_model_free(ms);
}

/* rg_react_batch of 5 different sequences (own positions, headings and
 * starts) equals rg_react of each alone: both attention modes, forced and
 * model modes, seeded and zero start; errors name the sequence. */
static void check_batch(int causal_model, int seeded, int causal)
{
    rg_model *m = small_model(causal_model, seeded, 31 + seeded);
    enum { N = 5, T = 11 };
    const int D = 24;
    rg_real actor[N][T * 24], start[N][24];
    const rg_real *actors[N], *starts[N];
    for (int i = 0; i < N; i++) {
        for (int t = 0; t < T; t++)
            make_pose(0.7 * i - 1 + 0.02 * t, 0.3 * i, 0.9 * i - 2, 0.4 * t + i, actor[i] + t * D);
        make_pose(1.0 - 0.2 * i, 0.5 + 0.1 * i, 2.0 + 0.5 * i, 0.3 * i, start[i]);
        actors[i] = actor[i];
        starts[i] = start[i];
    }
    char err[256];
    int want = RG_WANT_CLASSES | RG_WANT_ATTENTION;
    rg_workspace *ws = rg_workspace_new(m, N, 32), *ws1 = rg_workspace_new(m, 1, 32);
    rg_reaction out[N], alone;
    int rc = rg_react_batch(m, ws, N, T, actors, seeded ? starts : NULL, causal, want, out, err,
                            sizeof err);
    CHECK(rc == 0, "%s", err);
    for (int i = 0; rc == 0 && i < N; i++) {
        CHECK(rg_react(m, ws1, T, actor[i], seeded ? start[i] : NULL, causal, want, &alone, err,
                       sizeof err) == 0,
              "%s", err);
        CHECK(out[i].frames == T && out[i].joints == 8 && out[i].n_labels == 5, "shape %d",
              out[i].frames);
        for (int k = 0; k < T * D; k++)
            CHECK_NEAR(out[i].reaction[k], alone.reaction[k], 1e-5);
        for (int k = 0; k < 5; k++)
            CHECK_NEAR(out[i].probabilities[k], alone.probabilities[k], 1e-5);
        CHECK_NEAR(out[i].realism, alone.realism, 1e-5);
        for (int k = 0; k < T * T; k++)
            CHECK_NEAR(out[i].attention[k], alone.attention[k], 1e-5);
        rg_reaction_free(&alone);
        rg_reaction_free(&out[i]);
    }
    /* classes only, and nothing but the reaction */
    rc = rg_react_batch(m, ws, 3, T, actors + 2, seeded ? starts + 2 : NULL, causal, 0, out, err,
                        sizeof err);
    CHECK(rc == 0 && !out[0].probabilities && !out[2].attention, "%s", err);
    for (int i = 0; rc == 0 && i < 3; i++)
        rg_reaction_free(&out[i]);
    /* errors name the sequence, and leave nothing to free */
    actor[3][2 * D + 4] = NAN;
    CHECK(rg_react_batch(m, ws, N, T, actors, seeded ? starts : NULL, causal, want, out, err,
                         sizeof err) < 0 &&
              strstr(err, "actor 3[2][1][1]: not a finite number"),
          "%s", err);
    CHECK(out[0].reaction == NULL && out[4].reaction == NULL, "outputs left after failure");
    CHECK(rg_react_batch(m, ws1, 2, T, actors, seeded ? starts : NULL, causal, want, out, err,
                         sizeof err) < 0 &&
              strstr(err, "batch: 2 sequences, more than the workspace's 1"),
          "%s", err);
    if (seeded) {
        starts[1] = NULL;
        CHECK(rg_react_batch(m, ws, 2, T, actors, starts, causal, want, out, err, sizeof err) <
                      0 &&
                  strstr(err, "reactor_start 1: required"),
              "%s", err);
    } else {
        CHECK(rg_react_batch(m, ws, 2, T, actors, starts, causal, want, out, err, sizeof err) <
                      0 &&
                  strstr(err, "reactor_start 0: not accepted"),
              "%s", err);
    }
    /* a degenerate first pose: both shoulders at one place seen from above */
    for (int a = 0; a < 3; a += 2)
        actor[4][3 * 3 + a] = actor[4][3 * 2 + a];
    actor[3][2 * D + 4] = 0;
    CHECK(rg_react_batch(m, ws, N, T, actors, seeded ? starts : NULL, causal, want, out, err,
                         sizeof err) < 0 &&
              (seeded ? strstr(err, "reactor_start 1") : strstr(err, "actor 4[0]: ")),
          "%s", err);
    rg_workspace_free(ws);
    rg_workspace_free(ws1);
    rg_model_free(m);
}

static void test_batch_offline_zero(void) { check_batch(0, 0, -1); }
static void test_batch_causal_zero(void) { check_batch(1, 0, -1); }
static void test_batch_offline_seeded(void) { check_batch(0, 1, -1); }
static void test_batch_causal_seeded(void) { check_batch(1, 1, -1); }
static void test_batch_forced_modes(void)
{
    check_batch(0, 0, 1);
    check_batch(1, 1, 0);
}

/* The frame maps the actor's first root to the origin and its facing to +z;
 * invert undoes apply. */
static void test_frame(void)
{
    const rg_skeleton *s = rg_skeleton_builtin("hh8");
    rg_real p[24], q[24], back[24];
    make_pose(2.0, -1.0, 1.2, 0.4, p);
    rg_frame f;
    char err[128];
    CHECK(rg_frame_from_pose(s, p, &f, err, sizeof err) == 0, "%s", err);
    rg_frame_apply(&f, 8, p, q);
    for (int a = 0; a < 3; a++)
        CHECK_NEAR(q[a], 0.0, 1e-6);
    /* the body's +z (its front, where the hands reach) now points to +z */
    CHECK_NEAR(q[3 * 6 + 2] - q[3 * 4 + 2], 0.2, 1e-5);
    CHECK_NEAR(q[3 * 2 + 2], q[3 * 3 + 2], 1e-6); /* shoulders level across x */
    CHECK(q[3 * 2] > q[3 * 3], "left shoulder at +x: %g %g", q[6], q[9]);
    rg_frame_invert(&f, 8, q, back);
    for (int i = 0; i < 24; i++)
        CHECK_NEAR(back[i], p[i], 1e-5);
}

/* A new residual model holds the reactor's first pose: zero velocity. */
static void test_new_residual_model_holds_still(void)
{
    rg_config c = {.n_classes = 4, .he = 5, .ha = 6, .hd = 7, .hdisc = 4,
                   .start = RG_START_SEEDED, .fps = 30, .output = RG_OUTPUT_RESIDUAL};
    char err[256];
    rg_model *m = rg_model_init(rg_skeleton_builtin("hh8"), hh_classes, &c, 5, err, sizeof err);
    rg_real actor[6 * 24], start[24];
    for (int t = 0; t < 6; t++)
        make_pose(0.1 * t, 0, 0.3, t, actor + 24 * t);
    make_pose(1, 0.5, 2.5, 0, start);
    rg_workspace *ws = rg_workspace_new(m, 1, 6);
    rg_reaction r;
    CHECK(rg_react(m, ws, 6, actor, start, -1, 0, &r, err, sizeof err) == 0, "%s", err);
    for (int t = 0; t < 6; t++)
        for (int i = 0; i < 24; i++)
            CHECK_NEAR(r.reaction[24 * t + i], start[i], 1e-5);
    rg_reaction_free(&r);
    rg_workspace_free(ws);
    rg_model_free(m);
}

int main(void)
{
    RUN(test_new_residual_model_holds_still);
    RUN(test_generator_noise);
    RUN(test_anchored_output);
    RUN(test_actor_skip);
    RUN(test_actor_skip_median);
    RUN(test_skip_median_drops_a_glitch);
    RUN(test_stream_noise);
    RUN(test_react_preroll);
    RUN(test_stream_preroll);
    RUN(test_stream_disc_velocity);
    RUN(test_generator_offline);
    RUN(test_generator_causal);
    RUN(test_generator_offline_seeded);
    RUN(test_generator_causal_seeded);
    RUN(test_discriminator);
    RUN(test_react_offline);
    RUN(test_react_causal_seeded);
    RUN(test_stream_zero);
    RUN(test_stream_seeded);
    RUN(test_bad_inputs);
    RUN(test_frame);
    RUN(test_batch_offline_zero);
    RUN(test_batch_causal_zero);
    RUN(test_batch_offline_seeded);
    RUN(test_batch_causal_seeded);
    RUN(test_batch_forced_modes);
    TEST_END();
}
