/* test_bf16.c -- --precision bf16 (kern.h's bf16 GEMV, rg_model_set_precision).
 *
 * - The rounding f32 -> bf16: nearest, ties to even, NaN and infinities kept.
 * - Each variant's gemv_bf16 against a double-precision sum of the same
 *   bf16-rounded W and x.  Tight: the products of two bf16 are exact in
 *   f32, so the only error is the f32 summation's, which for K terms plus
 *   y is at most gamma(K + 1) = (K + 1) u / (1 - (K + 1) u) (u = 2^-24)
 *   times the sum of the terms' magnitudes, in any order of the sums.
 * - The same against the unrounded (f32) product: W and x each off by at
 *   most 2^-9 relative, so each product by (2^-8 + 2^-18): the documented
 *   bound is (2^-8 + 2^-18 + gamma(K + 1)) times the sum of magnitudes.
 * - Through rg_react and the stream: bf16 close to f32 (a random model, so
 *   only a loose bound: the real-data bound is tests/integration/
 *   test_precision.py's), f32 after bf16 bit for bit f32, bad values named. */
#include "kern.h"
#include "model.h"
#include "rng.h"
#include "test.h"
#include "precision_fixture.h"

#include <stdint.h>
#include <stdlib.h>

static double gamma_n(int n) { return n * 0x1p-24 / (1 - n * 0x1p-24); }

static void test_rounding(void)
{
    CHECK(rg_bf16_from_f32(1.0f) == 0x3f80, "1.0 -> %#x", rg_bf16_from_f32(1.0f));
    /* 1 + 2^-8 is halfway between 1 and 1 + 2^-7: to the even one, 1 */
    CHECK(rg_bf16_from_f32(1.0f + 0x1p-8f) == 0x3f80, "tie to even (down)");
    /* 1 + 3 2^-8 is halfway between 1 + 2^-7 and 1 + 2^-6: up, to the even one */
    CHECK(rg_bf16_from_f32(1.0f + 3 * 0x1p-8f) == 0x3f82, "tie to even (up)");
    CHECK(rg_bf16_from_f32(1.0f + 0x1p-8f + 0x1p-16f) == 0x3f81, "above the tie: up");
    CHECK(rg_bf16_from_f32(-2.5f) == 0xc020, "-2.5 -> %#x", rg_bf16_from_f32(-2.5f));
    CHECK(rg_f32_from_bf16(0x3f80) == 1.0f && rg_f32_from_bf16(0xc020) == -2.5f, "widening");
    CHECK(rg_bf16_from_f32(INFINITY) == 0x7f80 && rg_bf16_from_f32(-INFINITY) == 0xff80, "inf");
    CHECK(isnan(rg_f32_from_bf16(rg_bf16_from_f32(NAN))), "NaN must stay NaN");
    /* the largest finite f32 rounds up to infinity, as IEEE's nearest does */
    CHECK(rg_bf16_from_f32(0x1.fffffep127f) == 0x7f80, "FLT_MAX");
    /* every bf16 value survives the round trip */
    int bad = 0;
    for (uint32_t h = 0; h < 0x10000; h++) {
        float f = rg_f32_from_bf16((rg_bf16)h);
        if (!isnan(f) && rg_bf16_from_f32(f) != h)
            bad++;
    }
    CHECK(bad == 0, "%d bf16 values change on a round trip", bad);
}

/* One variant over one shape: y0 + W x against the double references. */
static void check_shape(const rg_kern_ops *v, int N, int K, rg_rng *r, double *worst_tight,
                        double *worst_f32)
{
    float *w = malloc(sizeof *w * (size_t)N * K), *x = malloc(sizeof *x * K);
    float *y = malloc(sizeof *y * N), *y0 = malloc(sizeof *y0 * N);
    rg_bf16 *wb = malloc(sizeof *wb * (size_t)N * K);
    if (!w || !x || !y || !y0 || !wb) {
        CHECK(0, "out of memory");
        goto out;
    }
    for (size_t i = 0; i < (size_t)N * K; i++) {
        w[i] = (float)rg_rng_range(r, -0.5, 0.5);
        wb[i] = rg_bf16_from_f32(w[i]);
    }
    for (int k = 0; k < K; k++)
        x[k] = (float)rg_rng_range(r, -2, 2);
    for (int n = 0; n < N; n++)
        y[n] = y0[n] = (float)rg_rng_range(r, -1, 1);
    v->gemv_bf16(N, K, wb, x, y);
    for (int n = 0; n < N; n++) {
        double ref = y0[n], ref32 = y0[n], mag = fabs(y0[n]), mag32 = fabs(y0[n]);
        for (int k = 0; k < K; k++) {
            double p = (double)rg_f32_from_bf16(wb[(size_t)n * K + k]) *
                       (double)rg_f32_from_bf16(rg_bf16_from_f32(x[k]));
            double p32 = (double)w[(size_t)n * K + k] * (double)x[k];
            ref += p;
            mag += fabs(p);
            ref32 += p32;
            mag32 += fabs(p32);
        }
        double e = fabs((double)y[n] - ref), e32 = fabs((double)y[n] - ref32);
        CHECK(e <= gamma_n(K + 1) * mag, "%s (%s) N %d K %d row %d: %.9g vs %.9g (bound %.3g)",
              v->name, v->bf16_isa, N, K, n, y[n], ref, gamma_n(K + 1) * mag);
        CHECK(e32 <= (0x1p-8 + 0x1p-18 + gamma_n(K + 1)) * mag32,
              "%s N %d K %d row %d vs f32: %.9g vs %.9g", v->name, N, K, n, y[n], ref32);
        if (e / mag > *worst_tight)
            *worst_tight = e / mag;
        if (e32 / mag32 > *worst_f32)
            *worst_f32 = e32 / mag32;
    }
out:
    free(w);
    free(x);
    free(y);
    free(y0);
    free(wb);
}

/* Every shape through one variant, its worst errors printed. */
static void check_variant(const rg_kern_ops *v, const int (*shapes)[2], size_t n)
{
    rg_rng r = {4242};
    double tight = 0, f32 = 0;
    for (size_t s = 0; s < n; s++)
        check_shape(v, shapes[s][0], shapes[s][1], &r, &tight, &f32);
    printf("  %s (%s): worst relative error %.3g vs the bf16 reference, %.3g vs f32\n", v->name,
           v->bf16_isa, tight, f32);
}

static void test_gemv_each_variant(void)
{
    /* every row tail (4 at a time), every k tail (8, 16, 32, 64 lanes), K
     * over RG_BF16_CHUNK, and the model's shapes (4Hd x Hd, Ha x Hd, 4Hd x
     * (D + E), Ha x E) */
    static const int shapes[][2] = {{1, 1},    {1, 7},     {2, 8},     {3, 15},   {4, 16},
                                    {5, 17},   {6, 31},    {7, 32},    {8, 33},   {9, 63},
                                    {10, 64},  {11, 65},   {12, 95},   {13, 96},  {14, 97},
                                    {3, 127},  {5, 129},   {4, 511},   {5, 512},  {6, 513},
                                    {3, 1100}, {1200, 300}, {300, 300}, {1200, 204}, {300, 180}};
    for (int id = 0; id < RG_KERN_COUNT; id++) {
        const rg_kern_ops *v = rg_kern_get((rg_kern_id)id);
        if (v)
            check_variant(v, shapes, sizeof shapes / sizeof *shapes);
    }
    /* AVX-512 without the extension, where the CPU has AVX-512 at all */
    const rg_kern_ops *v = rg_kern_avx512_nobf16();
    if (v && rg_kern_available(RG_KERN_AVX512) && v != rg_kern_get(RG_KERN_AVX512))
        check_variant(v, shapes, sizeof shapes / sizeof *shapes);
}

static void test_model_precision(void)
{
    /* sizes that leave tails at every width; causal, so that the stream
     * computes what rg_react does */
    rg_config c = {.n_classes = 4, .he = 13, .ha = 37, .hd = 45, .hdisc = 11,
                   .attention = RG_ATT_CAUSAL, .start = RG_START_ZERO, .fps = 30};
    char err[256];
    rg_model *m = rg_model_init(rg_skeleton_builtin("hh8"), classes, &c, 5, err, sizeof err);
    CHECK(m != NULL, "%s", err);
    if (!m)
        return;
    static rg_real actor[T * 24], f0[T * 24], s0[T * 24];
    actor_fill(actor);
    CHECK(rg_model_precision(m) == RG_PRECISION_F32, "a new model is f32");
    if (react(m, actor, f0) || stream(m, actor, s0))
        goto out;
    rg_status rc = rg_model_set_precision(m, RG_PRECISION_BF16, err, sizeof err);
#ifdef RG_DOUBLE
    CHECK(rc == RG_EINVAL && strstr(err, "float build"), "double build: %d %s", rc, err);
    CHECK(rg_model_precision(m) == RG_PRECISION_F32, "refused, still f32");
#else
    static rg_real b[T * 24], sb[T * 24];
    CHECK(rc == RG_OK, "%s", err);
    CHECK(rg_model_precision(m) == RG_PRECISION_BF16, "set to bf16");
    for (int id = 0; id < RG_KERN_COUNT; id++) {
        const rg_kern_ops *v = rg_kern_get((rg_kern_id)id);
        if (!v)
            continue;
        CHECK(rg_kern_use(v->name, err, sizeof err) == RG_OK, "%s", err);
        if (react(m, actor, b) || stream(m, actor, sb))
            break;
        double d = max_abs_diff(f0, b, T * 24), ds = max_abs_diff(s0, sb, T * 24);
        printf("  %s (%s): bf16 vs f32 on a random model: offline %.3g, stream %.3g\n", v->name,
               v->bf16_isa, d, ds);
        /* the random model's outputs are O(1); bf16 moved them by 7e-5 and 1.2e-4 */
        CHECK(d > 0 && d < 1e-3, "%s offline: %g", v->name, d);
        CHECK(ds > 0 && ds < 1e-3, "%s stream: %g", v->name, ds);
    }
    CHECK(rg_kern_use("auto", err, sizeof err) == RG_OK, "%s", err);
#endif
    check_f32_again(m, actor, f0, s0, "bf16");
out:
    rg_model_free(m);
}

static void test_names(void)
{
    char err[256];
    rg_precision p = RG_PRECISION_BF16;
    CHECK(rg_precision_parse("f32", &p, err, sizeof err) == RG_OK && p == RG_PRECISION_F32, "f32");
    CHECK(rg_precision_parse("bf16", &p, err, sizeof err) == RG_OK && p == RG_PRECISION_BF16,
          "bf16");
    CHECK(rg_precision_parse("fp8", &p, err, sizeof err) == RG_EINVAL, "fp8 accepted");
    CHECK(strstr(err, "unknown precision \"fp8\", expected f32, bf16 or int8") != NULL, "%s", err);
    CHECK(rg_precision_parse(NULL, &p, err, sizeof err) == RG_EINVAL, "NULL accepted");
    CHECK(strcmp(rg_precision_name(RG_PRECISION_F32), "f32") == 0 &&
              strcmp(rg_precision_name(RG_PRECISION_BF16), "bf16") == 0,
          "names");
}

int main(void)
{
    RUN(test_rounding);
    RUN(test_gemv_each_variant);
    RUN(test_model_precision);
    RUN(test_names);
    TEST_END();
}
