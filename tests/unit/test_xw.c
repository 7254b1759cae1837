/* test_xw.c -- the backward's unpacked product Y (+)= X W (kern.h: xw,
 * rg_xw).
 *
 * - Each variant this build and CPU run (portable, avx2, avx512; in the
 *   double build the portable one: DGEMM) against a double-precision sum
 *   (long double in the double build), beta 0 and 1, M around the register
 *   block's 8 rows (1 to 37) and the model's 16 and 640, N around the
 *   16-column vectors and pairs (1 to 47, 60, 300), K from 1 to 1200, row
 *   strides wider than the rows.  The bound is gamma(K + 1) times the sum
 *   of the terms' magnitudes (Y's included), provable for a sum in any
 *   order, fused or not.
 * - Only the columns [n0, n1) are written: a range cut inside a vector,
 *   the padding past N, the rest of the row.
 * - Bit for bit, what kern.h promises of the AVX-512 variant (the
 *   portable and AVX2 ones are the BLAS's GEMM, rg_xw_blas, checked
 *   against the reference only): the same bits as xwt_packed over
 *   rg_pack_t of the same W, for the whole range and for a cut one, and
 *   each row alone gives the whole product's bits. */
#include "kern.h"
#include "rng.h"
#include "test.h"
#include "ref_sum.h"

#include <stdint.h>
#include <stdlib.h>

typedef struct prob {
    int M, N, K, ldx, ldw, ldy;
    rg_real *x, *w, *y0, *y;
} prob;

static void prob_free(prob *p) { free(p->x), free(p->w), free(p->y0), free(p->y); }

static int prob_make(prob *p, int M, int N, int K, rg_rng *r)
{
    *p = (prob){M, N, K, K + PAD, N + PAD, N + PAD, NULL, NULL, NULL, NULL};
    size_t nx = (size_t)M * p->ldx, nw = (size_t)K * p->ldw, ny = (size_t)M * p->ldy;
    p->x = malloc(nx * sizeof *p->x), p->w = malloc(nw * sizeof *p->w);
    p->y0 = malloc(ny * sizeof *p->y0), p->y = malloc(ny * sizeof *p->y);
    if (!p->x || !p->w || !p->y0 || !p->y)
        return 0;
    for (size_t i = 0; i < nx; i++)
        p->x[i] = (rg_real)rg_rng_range(r, -1, 1);
    for (size_t i = 0; i < nw; i++)
        p->w[i] = (rg_real)rg_rng_range(r, -2, 2);
    for (size_t i = 0; i < ny; i++)
        p->y0[i] = (size_t)i % p->ldy < (size_t)N ? (rg_real)rg_rng_range(r, -4, 4) : SENTINEL;
    return 1;
}

static void run(const rg_kern_ops *v, const prob *p, int n0, int n1, int beta)
{
    memcpy(p->y, p->y0, (size_t)p->M * p->ldy * sizeof *p->y);
    v->xw(p->M, n0, n1, p->K, p->x, p->ldx, p->w, p->ldw, beta, p->y, p->ldy);
}

/* The worst error over the outputs [n0, n1), as a fraction of the bound;
 * -1 when anything outside them was written. */
static double prob_check(const prob *p, int n0, int n1, int beta)
{
    double worst = 0, g = gamma_n(p->K + 1);
    for (int m = 0; m < p->M; m++) {
        const rg_real *yr = p->y + (size_t)m * p->ldy, *y0r = p->y0 + (size_t)m * p->ldy;
        for (int n = 0; n < p->ldy; n++)
            if ((n < n0 || n >= n1) && memcmp(&yr[n], &y0r[n], sizeof yr[n]) != 0)
                return -1;
        for (int n = n0; n < n1; n++) {
            ref_t s = beta ? (ref_t)y0r[n] : 0, mag = beta ? fabsl((long double)y0r[n]) : 0;
            for (int k = 0; k < p->K; k++) {
                ref_t t = (ref_t)p->x[(size_t)m * p->ldx + k] * (ref_t)p->w[(size_t)k * p->ldw + n];
                s += t;
                mag += t < 0 ? -t : t;
            }
            double err = fabs((double)((ref_t)yr[n] - s)), bound = g * (double)mag;
            double f = bound > 0 ? err / bound : (err > 0 ? INFINITY : 0);
            if (f > worst)
                worst = f;
        }
    }
    return worst;
}

/* xw over [n0, n1) against xwt_packed over rg_pack_t of the same W, bit
 * for bit, every output of Y (those outside the range untouched by both). */
static int same_as_packed(const rg_kern_ops *v, const prob *p, int n0, int n1, int beta)
{
    size_t ny = (size_t)p->M * p->ldy;
    rg_real *pk = malloc(rg_pack_len(p->N, p->K) * sizeof *pk), *yp = malloc(ny * sizeof *yp);
    int same = 0;
    if (pk && yp) {
        rg_pack_t(p->N, p->K, p->w, p->ldw, pk);
        memcpy(yp, p->y0, ny * sizeof *yp);
        v->xwt_packed(p->M, n0, n1, p->K, p->x, p->ldx, pk, beta, yp, p->ldy);
        run(v, p, n0, n1, beta);
        same = memcmp(yp, p->y, ny * sizeof *yp) == 0;
    }
    free(pk), free(yp);
    return same;
}

/* Each row alone gives the whole product's bits. */
static int rows_alone_same(const rg_kern_ops *v, const prob *p)
{
    size_t ny = (size_t)p->M * p->ldy;
    rg_real *whole = malloc(ny * sizeof *whole);
    if (!whole)
        return 0;
    run(v, p, 0, p->N, 1);
    memcpy(whole, p->y, ny * sizeof *whole);
    memcpy(p->y, p->y0, ny * sizeof *p->y);
    for (int m = 0; m < p->M; m++)
        v->xw(1, 0, p->N, p->K, p->x + (size_t)m * p->ldx, p->ldx, p->w, p->ldw, 1,
              p->y + (size_t)m * p->ldy, p->ldy);
    int same = memcmp(whole, p->y, ny * sizeof *whole) == 0;
    free(whole);
    return same;
}

/* One shape: the reference at beta 0 and 1 over the whole range and a cut
 * one, then the bitwise checks; returns the worst fraction of the bound. */
static double check_shape(const rg_kern_ops *v, int M, int N, int K, rg_rng *r, int *cases)
{
    prob p;
    double worst = 0;
    if (!prob_make(&p, M, N, K, r)) {
        CHECK(0, "out of memory at %d x %d x %d", M, N, K);
        prob_free(&p);
        return 0;
    }
    const int ranges[2][2] = {{0, N}, {N / 3, N - N / 5}};
    for (int g = 0; g < 2; g++) {
        int n0 = ranges[g][0], n1 = ranges[g][1];
        for (int beta = 0; beta < 2 && n1 > n0; beta++) {
            run(v, &p, n0, n1, beta);
            double f = prob_check(&p, n0, n1, beta);
            CHECK(f >= 0 && f <= 1, "%s: M %d N %d K %d [%d, %d) beta %d: %.3g of the bound%s",
                  v->name, M, N, K, n0, n1, beta, f, f < 0 ? " (outside written)" : "");
            worst = f > worst ? f : worst;
            (*cases)++;
            if (v->xw != rg_xw_blas)
                CHECK(same_as_packed(v, &p, n0, n1, beta), "%s: M %d N %d K %d [%d, %d) beta "
                      "%d: bits differ from xwt_packed", v->name, M, N, K, n0, n1, beta);
        }
    }
    if (v->xw != rg_xw_blas)
        CHECK(rows_alone_same(v, &p), "%s: M %d N %d K %d: a row alone differs", v->name, M, N,
              K);
    prob_free(&p);
    return worst;
}

static void check_variant(const rg_kern_ops *v)
{
    static const int Ms[] = {1, 2, 3, 7, 8, 9, 16, 37};
    static const int Ns[] = {1, 5, 15, 16, 17, 31, 32, 33, 47};
    static const int Ks[] = {1, 2, 5, 17, 33};
    enum { NM = sizeof Ms / sizeof *Ms, NN = sizeof Ns / sizeof *Ns, NK = sizeof Ks / sizeof *Ks };
    /* the model's shapes: the per-step dh = dz W_hh at 16 sequences (the
     * decoder's, an encoder's, D's), dhenc += dkeys W_h and an encoder's dx
     * over T B = 640 rows */
    static const int big[][3] = {
        {16, 300, 1200}, {16, 60, 240}, {16, 64, 256}, {640, 60, 300}, {640, 72, 1200}};
    rg_rng r = {17};
    double worst = 0;
    int cases = 0;
    for (int i = 0; i < NM * NN * NK; i++) {
        double f = check_shape(v, Ms[i / (NN * NK)], Ns[i / NK % NN], Ks[i % NK], &r, &cases);
        worst = f > worst ? f : worst;
    }
    for (size_t i = 0; i < sizeof big / sizeof *big; i++) {
        double f = check_shape(v, big[i][0], big[i][1], big[i][2], &r, &cases);
        worst = f > worst ? f : worst;
    }
    printf("     %s%s: %d cases, worst error %.3g of the bound\n", v->name,
           v->xw != rg_xw_blas ? " (own kernel)" : "", cases, worst);
}

static void test_variants(void)
{
    int seen = 0;
    for (int id = 0; id < RG_KERN_COUNT; id++) {
        const rg_kern_ops *v = rg_kern_get((rg_kern_id)id);
        if (v) {
            check_variant(v);
            seen++;
        }
    }
    CHECK(seen >= 1, "no variant available");
}

/* rg_xw overwrites (beta 0) and accumulates (beta 1) through the kernels
 * in use, and writes nothing for an empty product. */
static void test_wrapper(void)
{
    enum { M = 7, N = 19, K = 5 };
    static rg_real x[M * K], w[K * N], y[M * N], ref[M * N];
    rg_rng r = {3};
    for (int i = 0; i < M * K; i++)
        x[i] = (rg_real)rg_rng_range(&r, -1, 1);
    for (int i = 0; i < K * N; i++)
        w[i] = (rg_real)rg_rng_range(&r, -1, 1);
    for (int i = 0; i < M * N; i++)
        ref[i] = y[i] = (rg_real)i;
    rg_xw(0, N, K, x, K, w, N, 0, y, N);
    rg_xw(M, 0, K, x, K, w, N, 0, y, N);
    CHECK(memcmp(y, ref, sizeof y) == 0, "an empty product changed Y");
    for (int beta = 0; beta < 2; beta++) {
        rg_kern->xw(M, 0, N, K, x, K, w, N, beta, ref, N);
        rg_xw(M, N, K, x, K, w, N, beta, y, N);
        CHECK(memcmp(y, ref, sizeof y) == 0, "rg_xw (beta %d) differs from the kernel in use "
              "(%s)", beta, rg_kern->name);
    }
}

int main(void)
{
    char err[256];
    CHECK(rg_kernels_init(err, sizeof err) == RG_OK, "%s", err);
    RUN(test_variants);
    RUN(test_wrapper);
    TEST_END();
}
