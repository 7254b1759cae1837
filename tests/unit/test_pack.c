/* test_pack.c -- the packed small-M product (kern.h: rg_pack, rg_pack16,
 * rg_pack_t, xwt_packed, xwt_packed16).
 *
 * - Each variant this CPU runs (portable, avx2, avx512, and avx512 without
 *   AVX512_BF16) against a double-precision sum, at M 1..9, N 1..50 with
 *   N no multiple of the panel (and the model's 300 and 1200), K odd and
 *   even, K past the bf16 chunk (RG_PACK_KC), beta 0 and 1.  The bound is
 *   gamma(K + 1) = (K + 1) u / (1 - (K + 1) u) (u = 2^-24) times the sum of
 *   the terms' magnitudes (y's included): a provable bound for f32 sums in
 *   any order.  For bf16 the reference sums the same bf16-rounded W and x,
 *   whose products are exact in f32, so the bound is the same; a second
 *   check against the unrounded product allows (2^-7 + 2^-16 + gamma(K + 1))
 *   times the magnitudes: bf16 keeps 8 significant bits, so each factor is
 *   off by up to 2^-8 relative.  (test_bf16.c's 2^-8 + 2^-18 takes 2^-9 per
 *   factor, which its long rows never reach; at K = 1 or 2 here it was
 *   exceeded, 1.77 times, by every variant, the portable one included.)
 * - Bit for bit, what kern.h promises: an output is the same computed in a
 *   batch of M rows or alone, and over any column range [n0, n1) (the
 *   intra-thread split's cuts are multiples of 4 columns, not of 16), and
 *   outputs outside [n0, n1) or past M are not written.
 * - rg_pack_t of W^T packs what rg_pack of W does.
 * - Through the model: gen_forward and gen_backward of a batch of 8 by the
 *   packed kernel (the decoder's and the encoders' per-step products; D's
 *   BiLSTM likewise)
 *   against the same batch by the old path (f32: SGEMM, the packed buffers
 *   of gen_acts and gen_grads unbound; bf16: the GEMV, the packed copies
 *   unset), outputs and parameter gradients; and rg_react_batch of 8
 *   against each sequence alone (the GEMV path, which a batch of 1 keeps).
 *   In the double build too, where the portable kernel runs in double (as
 *   the gradient checks' builds do), at 1e-10. */
#include "discriminator.h"
#include "generator.h"
#include "kern.h"
#include "model.h"
#include "rng.h"
#include "test.h"

#include <stdint.h>
#include <stdlib.h>

#ifndef RG_DOUBLE /* the kernels under test are float's (main) */
static double gamma_n(int n) { return n * 0x1p-24 / (1 - n * 0x1p-24); }

typedef struct shape {
    int M, N, K;
} shape;

/* The buffers of one shape: W, its packings, X, Y0 (beta's y), Y. */
typedef struct bufs {
    float *w, *p32, *x, *y0, *y, *y2;
    rg_bf16 *p16;
} bufs;

static void bufs_free(bufs *b)
{
    free(b->w), free(b->p32), free(b->x), free(b->y0), free(b->y), free(b->y2), free(b->p16);
}

static int bufs_make(bufs *b, shape s, rg_rng *r)
{
    size_t nw = (size_t)s.N * s.K, nx = (size_t)s.M * s.K, ny = (size_t)s.M * s.N;
    b->w = malloc(nw * sizeof *b->w), b->x = malloc(nx * sizeof *b->x);
    b->y0 = malloc(ny * sizeof *b->y0), b->y = malloc(ny * sizeof *b->y);
    b->y2 = malloc(ny * sizeof *b->y2);
    b->p32 = malloc(rg_pack_len(s.N, s.K) * sizeof *b->p32);
    b->p16 = malloc(rg_pack16_len(s.N, s.K) * sizeof *b->p16);
    if (!b->w || !b->x || !b->y0 || !b->y || !b->y2 || !b->p32 || !b->p16)
        return 0;
    for (size_t i = 0; i < nw; i++)
        b->w[i] = (float)rg_rng_range(r, -0.5, 0.5);
    for (size_t i = 0; i < nx; i++)
        b->x[i] = (float)rg_rng_range(r, -2, 2);
    for (size_t i = 0; i < ny; i++)
        b->y0[i] = (float)rg_rng_range(r, -1, 1);
    rg_pack(s.N, s.K, b->w, s.K, b->p32);
    rg_pack16(s.N, s.K, b->w, s.K, b->p16);
    return 1;
}

static float bf(float v) { return rg_f32_from_bf16(rg_bf16_from_f32(v)); }

/* Output (m, n) against the double sums: worst[0] the tight bound's ratio,
 * worst[1] (bf16 only) the unrounded product's. */
static void check_out(const bufs *b, shape s, int m, int n, int beta, int is16, double *worst)
{
    double y0 = beta ? b->y0[(size_t)m * s.N + n] : 0;
    double ref = y0, mag = fabs(y0), ref32 = y0, mag32 = fabs(y0);
    for (int k = 0; k < s.K; k++) {
        double w = b->w[(size_t)n * s.K + k], x = b->x[(size_t)m * s.K + k];
        double p = is16 ? (double)bf((float)w) * (double)bf((float)x) : w * x;
        ref += p, mag += fabs(p), ref32 += w * x, mag32 += fabs(w * x);
    }
    double got = b->y[(size_t)m * s.N + n];
    double bound = gamma_n(s.K + 1) * mag, e = fabs(got - ref);
    if (e / (bound > 0 ? bound : 1e-30) > worst[0])
        worst[0] = e / (bound > 0 ? bound : 1e-30);
    if (is16) {
        /* bf16 keeps 8 significant bits: each factor is off by at most
         * 2^-8 relative, each product by 2^-7 + 2^-16 */
        double b32 = (0x1p-7 + 0x1p-16 + gamma_n(s.K + 1)) * mag32, e32 = fabs(got - ref32);
        if (e32 / b32 > worst[1])
            worst[1] = e32 / b32;
    }
}

static void run(const rg_kern_ops *v, int is16, shape s, const bufs *b, int M, int n0, int n1,
                int beta, const float *x, float *y)
{
    if (is16)
        v->xwt_packed16(M, n0, n1, s.K, x, s.K, b->p16, beta, y, s.N);
    else
        v->xwt_packed(M, n0, n1, s.K, x, s.K, b->p32, beta, y, s.N);
}

/* One variant, one shape, one precision, one beta. */
static void check_case(const rg_kern_ops *v, const char *vname, int is16, shape s, bufs *b,
                       int beta, double *worst)
{
    size_t ny = (size_t)s.M * s.N;
    memcpy(b->y, b->y0, ny * sizeof *b->y);
    run(v, is16, s, b, s.M, 0, s.N, beta, b->x, b->y);
    double w[2] = {0, 0};
    for (int m = 0; m < s.M; m++)
        for (int n = 0; n < s.N; n++)
            check_out(b, s, m, n, beta, is16, w);
    CHECK(w[0] <= 1 && w[1] <= 1, "%s %s M %d N %d K %d beta %d: error %.3g / %.3g of the bound",
          vname, is16 ? "bf16" : "f32", s.M, s.N, s.K, beta, w[0], w[1]);
    for (int i = 0; i < 2; i++)
        worst[i] = w[i] > worst[i] ? w[i] : worst[i];
    /* each row alone, and the columns in two ranges cut at a multiple of 4
     * (no multiple of 16): the same bits; nothing outside written */
    int cut = (s.N / 2) & ~3;
    for (size_t i = 0; i < ny; i++)
        b->y2[i] = b->y0[i];
    for (int m = 0; m < s.M; m++) {
        const float *xm = b->x + (size_t)m * s.K;
        float *ym = b->y2 + (size_t)m * s.N;
        run(v, is16, s, b, 1, 0, cut, beta, xm, ym);
        run(v, is16, s, b, 1, cut, cut, beta, xm, ym); /* an empty range writes nothing */
        run(v, is16, s, b, 1, cut, s.N, beta, xm, ym);
    }
    CHECK(memcmp(b->y, b->y2, ny * sizeof *b->y) == 0,
          "%s %s M %d N %d K %d beta %d: a row alone or a column split changes bits", vname,
          is16 ? "bf16" : "f32", s.M, s.N, s.K, beta);
    if (s.N >= 3) { /* a middle range only: its neighbours keep y0 */
        memcpy(b->y2, b->y0, ny * sizeof *b->y2);
        run(v, is16, s, b, s.M, 1, s.N - 1, beta, b->x, b->y2);
        int bad = 0;
        for (int m = 0; m < s.M; m++)
            for (int n = 0; n < s.N; n++) {
                size_t i = (size_t)m * s.N + n;
                float want = n >= 1 && n < s.N - 1 ? b->y[i] : b->y0[i];
                bad += memcmp(&want, &b->y2[i], sizeof want) != 0;
            }
        CHECK(bad == 0, "%s %s M %d N %d K %d: range [1, N-1): %d outputs wrong", vname,
              is16 ? "bf16" : "f32", s.M, s.N, s.K, bad);
    }
}

static void check_variant(const rg_kern_ops *v, const char *vname)
{
    static const int Ns[] = {1, 5, 16, 17, 31, 33, 50, 300};
    static const int Ks[] = {1, 2, 7, 33, 300, 301};
    rg_rng r = {77};
    double worst[2] = {0, 0};
    for (int M = 1; M <= 9; M++)
        for (size_t i = 0; i < sizeof Ns / sizeof *Ns; i++)
            for (size_t j = 0; j < sizeof Ks / sizeof *Ks; j++) {
                shape s = {M, Ns[i], Ks[j]};
                bufs b = {0};
                if (!bufs_make(&b, s, &r)) {
                    CHECK(0, "out of memory");
                    bufs_free(&b);
                    return;
                }
                for (int is16 = 0; is16 < 2; is16++)
                    for (int beta = 0; beta < 2; beta++)
                        check_case(v, vname, is16, s, &b, beta, worst);
                bufs_free(&b);
            }
    /* K past the bf16 chunk, the model's widest N, a batch past one group
     * of rows (32 in the AVX-512 bf16 kernel) */
    static const shape big[] = {{3, 40, 1100}, {9, 1200, 300}, {37, 70, 204}, {64, 24, 300}};
    for (size_t i = 0; i < sizeof big / sizeof *big; i++) {
        bufs b = {0};
        if (!bufs_make(&b, big[i], &r)) {
            CHECK(0, "out of memory");
            bufs_free(&b);
            return;
        }
        for (int is16 = 0; is16 < 2; is16++)
            for (int beta = 0; beta < 2; beta++)
                check_case(v, vname, is16, big[i], &b, beta, worst);
        bufs_free(&b);
    }
    printf("     %s: worst error %.3g of the f32 bound, bf16 %.3g of the rounding bound\n", vname,
           worst[0], worst[1]);
}

static void test_variants(void)
{
    for (int id = 0; id < RG_KERN_COUNT; id++) {
        const rg_kern_ops *v = rg_kern_get((rg_kern_id)id);
        if (v)
            check_variant(v, v->name);
    }
    const rg_kern_ops *nb = rg_kern_avx512_nobf16();
    if (nb && rg_kern_available(RG_KERN_AVX512) && nb != rg_kern_get(RG_KERN_AVX512))
        check_variant(nb, "avx512 without AVX512_BF16");
}

static void test_pack_t(void)
{
    enum { N = 37, K = 21 };
    static float w[N * K], wt[K * N], p[(N + 15) / 16 * 16 * K], pt[(N + 15) / 16 * 16 * K];
    rg_rng r = {5};
    for (int n = 0; n < N; n++)
        for (int k = 0; k < K; k++)
            wt[k * N + n] = w[n * K + k] = (float)rg_rng_range(&r, -1, 1);
    CHECK(rg_pack_len(N, K) == sizeof p / sizeof *p, "rg_pack_len %zu", rg_pack_len(N, K));
    rg_pack(N, K, w, K, p);
    rg_pack_t(N, K, wt, N, pt);
    CHECK(memcmp(p, pt, sizeof p) == 0, "rg_pack_t differs from rg_pack");
    CHECK(rg_pack16_len(N, K) == (size_t)48 * 22, "rg_pack16_len %zu", rg_pack16_len(N, K));
}

#endif /* the kernels under test */

/* ---- through the model (both builds: the double one runs the portable
 * kernel in double, the one the gradient checks use) ---------------------- */

static const char *classes[] = {"waving", "shaking", "rocket", "parachute"};
enum { T = 17, J = 8, NB = 8 };
/* bf16 rounds h to 8 bits at every step, so a different order of the f32
 * sums moves the next step's bf16 inputs and the random model (weights up
 * to 0.3, outputs up to 38) amplifies it: measured 0.0129 at the paper's
 * sizes, 3.4e-4 of the outputs' scale; a wrong row or weight moves them by
 * their scale.  f32: measured 1.7e-5. */
#define BF16_TOL 1.5e-3
/* W_ih in bf16 too (a batch's input product at bf16, as the stream's):
 * measured 0.12 at the paper's sizes, 3.1e-3 of the scale */
#define WIH16_TOL 1.5e-2
#ifdef RG_DOUBLE
#define F32_TOL 1e-10
#define GRAD_TOL 1e-10
#define RG_REAL_NAME "double"
#else
#define F32_TOL 1e-4
#define GRAD_TOL 1e-4
#define RG_REAL_NAME "f32"
#endif

static rg_model *model(int hd, int ha, unsigned seed)
{
    rg_config c = {.n_classes = 4, .he = 12, .ha = ha, .hd = hd, .hdisc = 8,
                   .attention = RG_ATT_CAUSAL, .start = RG_START_SEEDED, .fps = 30,
                   .output = RG_OUTPUT_RESIDUAL};
    char err[256];
    rg_model *m = rg_model_init(rg_skeleton_builtin("hh8"), classes, &c, seed, err, sizeof err);
    CHECK(m != NULL, "%s", err);
    if (!m)
        return NULL;
    rg_rng r = {seed * 7 + 1}; /* weights large enough that a wrong output shows */
    for (int i = 0; i < 4 * hd * hd; i++)
        m->w.dec.w_hh[i] = (rg_real)rg_rng_range(&r, -0.3, 0.3);
    for (int i = 0; i < m->lay.d.D * (hd + 1); i++)
        m->w.out_w[i] = (rg_real)rg_rng_range(&r, -0.3, 0.3);
    return m;
}

static void react_batch_vs_alone(rg_model *m, const char *what)
{
    static rg_real actor[NB][T * J * 3], start[NB][J * 3];
    const rg_real *ap[NB], *sp[NB];
    rg_rng r = {99};
    for (int i = 0; i < NB; i++) {
        for (int k = 0; k < T * J * 3; k++)
            actor[i][k] = (rg_real)rg_rng_range(&r, -1, 1);
        for (int k = 0; k < J * 3; k++)
            start[i][k] = (rg_real)rg_rng_range(&r, -1, 1);
        ap[i] = actor[i], sp[i] = start[i];
    }
    char err[256];
    rg_workspace *ws = rg_workspace_new(m, NB, T);
    CHECK(ws != NULL, "no workspace");
    if (!ws)
        return;
    rg_reaction batch[NB], one;
    rg_status rc = rg_react_batch(m, ws, NB, T, ap, sp, -1, 0, batch, err, sizeof err);
    CHECK(rc == RG_OK, "%s: %s", what, err);
    double worst = 0;
    int done = 0;
    for (int i = 0; rc == RG_OK && i < NB; i++, done++) {
        rc = rg_react(m, ws, T, ap[i], sp[i], -1, 0, &one, err, sizeof err);
        CHECK(rc == RG_OK, "%s: %s", what, err);
        if (rc != RG_OK)
            break;
        for (size_t k = 0; k < (size_t)T * J * 3; k++) {
            double d = fabs((double)batch[i].reaction[k] - (double)one.reaction[k]);
            worst = d > worst ? d : worst;
        }
        rg_reaction_free(&one);
    }
    for (int i = 0; i < NB && (done == NB || i < done); i++)
        rg_reaction_free(&batch[i]);
    printf("     %s: rg_react_batch of %d vs each alone, max |difference| %.3g m\n", what, NB,
           worst);
    /* measured 1.9e-5 (paper sizes) and 3.8e-6 (odd); SGEMM gave 1.1e-5 */
    CHECK(worst <= 2e-4, "%s: batch vs alone %g", what, worst);
    rg_workspace_free(ws);
}

/* max |a - b| over n values, and the largest |b| in *scale */
static double max_diff(const rg_real *a, const rg_real *b, size_t n, double *scale)
{
    double worst = 0;
    *scale = 0;
    for (size_t i = 0; i < n; i++) {
        double e = fabs((double)a[i] - (double)b[i]);
        worst = e > worst ? e : worst;
        *scale = fabs((double)b[i]) > *scale ? fabs((double)b[i]) : *scale;
    }
    return worst;
}

/* One batch through gen_forward and gen_backward twice: the packed kernel,
 * and the path it replaced.  Returns the max |difference| of the outputs
 * (standardized), and of the parameter gradients in *gdiff (relative to
 * the largest gradient; f32 models only, -1 otherwise). */
static double forward_new_old(const rg_model *m, int wih16, double *scale, double *gdiff)
{
    const rg_dims *d = &m->lay.d;
    size_t na = gen_acts_size(d, NB, T), nx = (size_t)T * NB * d->D;
    size_t ng = gen_grads_size(d, NB, T), nw = m->lay.total;
    rg_real *mn = malloc(na * sizeof *mn), *mo = malloc(na * sizeof *mo);
    rg_real *xa = malloc(nx * sizeof *xa), *x0 = malloc((size_t)NB * d->D * sizeof *x0);
    rg_real *gn = malloc(ng * sizeof *gn), *go = malloc(ng * sizeof *go);
    rg_real *wn = calloc(nw, sizeof *wn), *wo = calloc(nw, sizeof *wo);
    rg_real *dx = malloc(nx * sizeof *dx);
    double worst = -1;
    *scale = 0;
    *gdiff = -1;
    if (!mn || !mo || !xa || !x0 || !gn || !go || !wn || !wo || !dx) {
        CHECK(0, "out of memory");
        goto out;
    }
    rg_rng r = {31};
    for (size_t i = 0; i < nx; i++)
        xa[i] = (rg_real)rg_rng_range(&r, -1.5, 1.5);
    for (int i = 0; i < NB * d->D; i++)
        x0[i] = (rg_real)rg_rng_range(&r, -1, 1);
    gen_acts an, ao;
    gen_acts_bind(&an, d, NB, T, mn);
    gen_acts_bind(&ao, d, NB, T, mo);
    CHECK(an.pk_whh != NULL, "a workspace for %d sequences has no packed buffers", NB);
    CHECK(an.pk_enc[0] != NULL, "no packed buffers for the encoder");
    ao.pk_whh = ao.pk_wih = ao.pk_wd = ao.pk_out = NULL; /* SGEMM, as before */
    memset(ao.pk_enc, 0, sizeof ao.pk_enc);
    rg_bf16_weights old16, new16;
    if (m->precision == RG_PRECISION_BF16) {
        new16 = m->bf16;
        if (!wih16) /* W_ih's product in f32 in both: only the kernel differs */
            new16.dec_wih_p = NULL;
        an.bf16 = &new16;
        old16 = m->bf16;
        old16.dec_whh_p = old16.att_wd_p = old16.dec_wih_p = NULL; /* GEMV, SGEMM: as before */
        ao.bf16 = &old16;
    }
    int causal = m->cfg.attention == RG_ATT_CAUSAL;
    gen_forward(&m->w, d, &an, NB, T, xa, x0, NULL, causal);
    gen_forward(&m->w, d, &ao, NB, T, xa, x0, NULL, causal);
    worst = max_diff(an.xhat, ao.xhat, nx, scale);
    if (m->precision == RG_PRECISION_BF16)
        goto out;
    /* the backward: the same dL/dx̂ into both, the old one's packed
     * transposes unbound (SGEMM) */
    for (size_t i = 0; i < nx; i++)
        dx[i] = (rg_real)rg_rng_range(&r, -1, 1);
    gen_grads ggn, ggo;
    gen_grads_bind(&ggn, d, NB, T, gn);
    gen_grads_bind(&ggo, d, NB, T, go);
    CHECK(ggn.pk_whh_t != NULL, "gen_grads for %d sequences has no packed buffers", NB);
    ggo.pk_whh_t = ggo.pk_wih_t = ggo.pk_wd_t = ggo.pk_out_t = NULL;
    memset(ggo.pk_enc_t, 0, sizeof ggo.pk_enc_t);
    rg_weights gwn, gwo;
    rg_weights_bind(&m->lay, wn, &gwn);
    rg_weights_bind(&m->lay, wo, &gwo);
    gen_backward(&m->w, &gwn, d, &an, &ggn, NB, T, dx, NULL, causal);
    gen_backward(&m->w, &gwo, d, &ao, &ggo, NB, T, dx, NULL, causal);
    double gs, ge = max_diff(wn, wo, nw, &gs);
    *gdiff = gs > 0 ? ge / gs : -1;
out:
    free(mn), free(mo), free(xa), free(x0), free(gn), free(go), free(wn), free(wo), free(dx);
    return worst;
}

/* D forward and backward on a batch of 8, packed against SGEMM: the max
 * |difference| of the logits, and of the parameter gradients and dL/dx
 * relative to their largest (in *gdiff). */
static double disc_new_old(const rg_model *m, double *gdiff)
{
    const rg_dims *d = &m->lay.d;
    size_t na = disc_acts_size(d, NB, T), ng = disc_grads_size(d, NB, T), nw = m->lay.total;
    size_t nx = (size_t)T * NB * d->D, nl = (size_t)NB * (d->N + 1);
    rg_real *an_m = malloc(na * sizeof(rg_real)), *ao_m = malloc(na * sizeof(rg_real));
    rg_real *gn_m = malloc(ng * sizeof(rg_real)), *go_m = malloc(ng * sizeof(rg_real));
    rg_real *wn = calloc(nw, sizeof(rg_real)), *wo = calloc(nw, sizeof(rg_real));
    rg_real *x = malloc(nx * sizeof *x), *dxn = calloc(nx, sizeof *dxn), *dxo = calloc(nx, sizeof *dxo);
    rg_real *dlb = malloc(NB * sizeof *dlb), *dlm = malloc(nl * sizeof *dlm);
    double worst = -1;
    *gdiff = -1;
    if (!an_m || !ao_m || !gn_m || !go_m || !wn || !wo || !x || !dxn || !dxo || !dlb || !dlm) {
        CHECK(0, "out of memory");
        goto out;
    }
    rg_rng r = {41};
    for (size_t i = 0; i < nx; i++)
        x[i] = (rg_real)rg_rng_range(&r, -1.5, 1.5);
    for (int i = 0; i < NB; i++)
        dlb[i] = (rg_real)rg_rng_range(&r, -1, 1);
    for (size_t i = 0; i < nl; i++)
        dlm[i] = (rg_real)rg_rng_range(&r, -1, 1);
    disc_acts an, ao;
    disc_grads gn, go;
    disc_acts_bind(&an, d, NB, T, an_m);
    disc_acts_bind(&ao, d, NB, T, ao_m);
    disc_grads_bind(&gn, d, NB, T, gn_m);
    disc_grads_bind(&go, d, NB, T, go_m);
    CHECK(an.pk_f && gn.pk_f_t, "D's buffers for %d sequences have no packed room", NB);
    ao.pk_f = ao.pk_b = NULL; /* SGEMM, as before */
    go.pk_f_t = go.pk_b_t = NULL;
    disc_forward(&m->w, d, &an, NB, T, x);
    disc_forward(&m->w, d, &ao, NB, T, x);
    double s1, s2, s3;
    worst = fmax(max_diff(an.logit_m, ao.logit_m, nl, &s1), max_diff(an.logit_b, ao.logit_b, NB, &s2));
    rg_weights gwn, gwo;
    rg_weights_bind(&m->lay, wn, &gwn);
    rg_weights_bind(&m->lay, wo, &gwo);
    disc_backward(&m->w, &gwn, d, &an, &gn, NB, T, dlb, dlm, dxn);
    disc_backward(&m->w, &gwo, d, &ao, &go, NB, T, dlb, dlm, dxo);
    double ge = max_diff(wn, wo, nw, &s1), gx = max_diff(dxn, dxo, nx, &s3);
    *gdiff = s1 > 0 && s3 > 0 ? fmax(ge / s1, gx / s3) : -1;
out:
    free(an_m), free(ao_m), free(gn_m), free(go_m), free(wn), free(wo);
    free(x), free(dxn), free(dxo), free(dlb), free(dlm);
    return worst;
}

static void test_model(void)
{
    static const int hds[][2] = {{300, 300}, {37, 19}};
    for (size_t i = 0; i < sizeof hds / sizeof *hds; i++) {
        rg_model *m = model(hds[i][0], hds[i][1], 3 + (unsigned)i);
        if (!m)
            return;
        const char *size = hds[i][0] == 300 ? "paper sizes" : "odd sizes";
        double scale, gd, e = forward_new_old(m, 0, &scale, &gd);
        printf("     %s, %s: packed vs SGEMM, batch of %d: outputs max |difference| %.3g (up "
               "to %.3g), gradients %.3g of the largest\n", RG_REAL_NAME, size, NB, e, scale, gd);
        /* e > 0: the packed path ran (its sums are in another order) */
        CHECK(e > 0 && e <= F32_TOL && scale > 0.1, "%s: packed vs SGEMM %g", size, e);
        CHECK(gd > 0 && gd <= GRAD_TOL, "%s: gradients packed vs SGEMM %g", size, gd);
        e = disc_new_old(m, &gd);
        printf("     %s, %s: D packed vs SGEMM: logits %.3g, gradients and dL/dx %.3g of the "
               "largest\n", RG_REAL_NAME, size, e, gd);
        CHECK(e > 0 && e <= F32_TOL && gd > 0 && gd <= GRAD_TOL, "%s: D packed vs SGEMM %g %g",
              size, e, gd);
        react_batch_vs_alone(m, size);
#ifndef RG_DOUBLE
        char err[256];
        CHECK(rg_model_set_precision(m, RG_PRECISION_BF16, err, sizeof err) == RG_OK, "%s", err);
        e = forward_new_old(m, 0, &scale, &gd);
        printf("     bf16, %s: packed vs GEMV, batch of %d: max |difference| %.3g (outputs up "
               "to %.3g)\n", size, NB, e, scale);
        CHECK(e > 0 && e <= BF16_TOL * scale, "bf16 %s: packed vs GEMV %g", size, e);
        e = forward_new_old(m, 1, &scale, &gd);
        printf("     bf16, %s: the same with W_ih in bf16 (a batch's path): %.3g\n", size, e);
        CHECK(e > 0 && e <= WIH16_TOL * scale, "bf16 %s: W_ih in bf16 %g", size, e);
#endif
        rg_model_free(m);
    }
}

int main(void)
{
    char err[256];
    CHECK(rg_kernels_init(err, sizeof err) == RG_OK, "%s", err);
#ifndef RG_DOUBLE /* the SIMD kernels are float's */
    RUN(test_pack_t);
    RUN(test_variants);
#endif
    RUN(test_model);
    TEST_END();
}
