/* test_wgrad.c -- the weight gradients' product C (+)= A^T B (kern.h: atb,
 * rg_wgrad).
 *
 * - Each variant this build and CPU run (portable, avx2, avx512; in the
 *   double build the portable one: DGEMM) against a double-precision
 *   sum (long double in the double build), beta 0 and 1, at M from 1 to
 *   2000 (640 is T B per worker; 2000 takes B in chunks in the AVX-512
 *   variant, kern_avx512.c's zg_kc), N
 *   and K around the register blocks' edges (1, 5, 7, 8, 9, 15, 16, 17,
 *   31, 33, 47) and the model's 60 and 300, with row strides wider than
 *   the rows.  The bound is gamma(M + 1) times the
 *   sum of the terms' magnitudes (C's included), provable for a sum in any
 *   order, fused or not.
 * - The padding of C past K on each row is never written.
 * - Bit for bit, what kern.h promises: two calls give the same bits, and
 *   in the AVX-512 variant an output is the same computed in the whole
 *   product or in any sub-block of rows and columns (a register block's
 *   edge, a masked column vector, a chunk's edge).  The portable and AVX2
 *   variants are the BLAS's GEMM (kern.c, rg_atb_blas), checked against
 *   the reference only. */
#include "kern.h"
#include "rng.h"
#include "test.h"
#include "ref_sum.h"

#include <stdint.h>
#include <stdlib.h>

typedef struct prob {
    int M, N, K, lda, ldb, ldc;
    rg_real *a, *b, *c0, *c;
} prob;

static void prob_free(prob *p) { free(p->a), free(p->b), free(p->c0), free(p->c); }

static int prob_make(prob *p, int M, int N, int K, rg_rng *r)
{
    *p = (prob){M, N, K, N + PAD, K + PAD, K + PAD, NULL, NULL, NULL, NULL};
    size_t na = (size_t)M * p->lda, nb = (size_t)M * p->ldb, nc = (size_t)N * p->ldc;
    p->a = malloc(na * sizeof *p->a), p->b = malloc(nb * sizeof *p->b);
    p->c0 = malloc(nc * sizeof *p->c0), p->c = malloc(nc * sizeof *p->c);
    if (!p->a || !p->b || !p->c0 || !p->c)
        return 0;
    for (size_t i = 0; i < na; i++)
        p->a[i] = (rg_real)rg_rng_range(r, -1, 1);
    for (size_t i = 0; i < nb; i++)
        p->b[i] = (rg_real)rg_rng_range(r, -2, 2);
    for (size_t i = 0; i < nc; i++)
        p->c0[i] = (size_t)i % p->ldc < (size_t)K ? (rg_real)rg_rng_range(r, -4, 4) : SENTINEL;
    return 1;
}

/* The worst error over the outputs, as a fraction of the bound; -1 when
 * the padding was written. */
static double prob_check(const prob *p, int beta)
{
    double worst = 0, g = gamma_n(p->M + 1);
    for (int n = 0; n < p->N; n++) {
        const rg_real *crow = p->c + (size_t)n * p->ldc, *c0row = p->c0 + (size_t)n * p->ldc;
        for (int k = p->K; k < p->ldc; k++)
            if (crow[k] != SENTINEL)
                return -1;
        for (int k = 0; k < p->K; k++) {
            ref_t s = beta ? (ref_t)c0row[k] : 0, mag = beta ? fabsl((long double)c0row[k]) : 0;
            for (int m = 0; m < p->M; m++) {
                ref_t t = (ref_t)p->a[(size_t)m * p->lda + n] * (ref_t)p->b[(size_t)m * p->ldb + k];
                s += t;
                mag += t < 0 ? -t : t;
            }
            double err = fabs((double)((ref_t)crow[k] - s)), bound = g * (double)mag;
            double f = bound > 0 ? err / bound : (err > 0 ? INFINITY : 0);
            if (f > worst)
                worst = f;
        }
    }
    return worst;
}

static void run(const rg_kern_ops *v, const prob *p, int beta)
{
    memcpy(p->c, p->c0, (size_t)p->N * p->ldc * sizeof *p->c);
    v->atb(p->M, p->N, p->K, p->a, p->lda, p->b, p->ldb, beta, p->c, p->ldc);
}

/* The sub-block [n0, n1) x [k0, k1) alone gives the whole product's bits
 * there and writes nothing else. */
static int sub_block_same(const rg_kern_ops *v, const prob *p, int n0, int n1, int k0, int k1)
{
    size_t nc = (size_t)p->N * p->ldc;
    rg_real *whole = malloc(nc * sizeof *whole);
    if (!whole)
        return 0;
    run(v, p, 1);
    memcpy(whole, p->c, nc * sizeof *whole);
    memcpy(p->c, p->c0, nc * sizeof *p->c);
    v->atb(p->M, n1 - n0, k1 - k0, p->a + n0, p->lda, p->b + k0, p->ldb, 1,
           p->c + (size_t)n0 * p->ldc + k0, p->ldc);
    int same = 1;
    for (int n = 0; n < p->N; n++)
        for (int k = 0; k < p->ldc; k++) {
            size_t i = (size_t)n * p->ldc + k;
            int inside = n >= n0 && n < n1 && k >= k0 && k < k1;
            if (memcmp(&p->c[i], inside ? &whole[i] : &p->c0[i], sizeof p->c[i]) != 0)
                same = 0;
        }
    free(whole);
    return same;
}

static void check_variant(const rg_kern_ops *v)
{
    static const int Ms[] = {1, 2, 3, 5, 9, 37};
    static const int NKs[] = {1, 5, 7, 8, 9, 15, 16, 17, 31, 33, 47};
    enum { NM = sizeof Ms / sizeof *Ms, NNK = sizeof NKs / sizeof *NKs };
    /* the model's shapes: W_hh's at 16 sequences x T = 40, and two more
     * around the 32-column pairs; at M = 2000 B is taken in chunks of 64
     * columns in the AVX-512 variant (zg_kc) */
    static const int big[][3] = {
        {640, 72, 300}, {640, 64, 300}, {640, 300, 60}, {100, 33, 65}, {2000, 9, 100}};
    rg_rng r = {11};
    double worst = 0;
    int cases = 0;
    for (int i = 0; i < NM * NNK * NNK + 5; i++) {
        int M, N, K;
        if (i < NM * NNK * NNK)
            M = Ms[i / (NNK * NNK)], N = NKs[i / NNK % NNK], K = NKs[i % NNK];
        else
            M = big[i - NM * NNK * NNK][0], N = big[i - NM * NNK * NNK][1],
            K = big[i - NM * NNK * NNK][2];
        prob p;
        if (!prob_make(&p, M, N, K, &r)) {
            CHECK(0, "out of memory at %d x %d x %d", M, N, K);
            prob_free(&p);
            return;
        }
        for (int beta = 0; beta < 2; beta++) {
            run(v, &p, beta);
            double f = prob_check(&p, beta);
            CHECK(f >= 0 && f <= 1, "%s: M %d N %d K %d beta %d: %.3g of the bound%s", v->name,
                  M, N, K, beta, f, f < 0 ? " (padding written)" : "");
            if (f > worst)
                worst = f;
            cases++;
        }
        size_t nc = (size_t)N * p.ldc;
        rg_real *again = malloc(nc * sizeof *again);
        CHECK(again != NULL, "out of memory");
        if (again) {
            memcpy(again, p.c, nc * sizeof *again);
            run(v, &p, 1);
            CHECK(memcmp(again, p.c, nc * sizeof *again) == 0, "%s: M %d N %d K %d: two calls "
                  "differ", v->name, M, N, K);
            free(again);
        }
        /* the portable and AVX2 variants are the BLAS's GEMM (kern.c),
         * which makes no promise about sub-blocks */
        if (v->atb != rg_atb_blas && N > 2 && K > 2 && (M < 100 || N < 16))
            CHECK(sub_block_same(v, &p, 1, N - 1, 1, K - 1) &&
                      sub_block_same(v, &p, N / 2, N, K / 3, K) &&
                      sub_block_same(v, &p, 0, 1, K - 1, K),
                  "%s: M %d N %d K %d: a sub-block's bits differ", v->name, M, N, K);
        prob_free(&p);
    }
    printf("     %s: %d cases, worst error %.3g of the bound\n", v->name, cases, worst);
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

/* rg_wgrad accumulates (beta 1) through the kernels in use, and adds
 * nothing for an empty product. */
static void test_wrapper(void)
{
    enum { M = 7, N = 5, K = 19 };
    static rg_real a[M * N], b[M * K], c[N * K], ref[N * K];
    rg_rng r = {3};
    for (int i = 0; i < M * N; i++)
        a[i] = (rg_real)rg_rng_range(&r, -1, 1);
    for (int i = 0; i < M * K; i++)
        b[i] = (rg_real)rg_rng_range(&r, -1, 1);
    for (int i = 0; i < N * K; i++)
        ref[i] = c[i] = (rg_real)i;
    rg_wgrad(0, N, K, a, N, b, K, c, K);
    CHECK(memcmp(c, ref, sizeof c) == 0, "M = 0 changed C");
    rg_kern->atb(M, N, K, a, N, b, K, 1, ref, K);
    rg_wgrad(M, N, K, a, N, b, K, c, K);
    CHECK(memcmp(c, ref, sizeof c) == 0, "rg_wgrad differs from the kernel in use (%s)",
          rg_kern->name);
}

int main(void)
{
    char err[256];
    CHECK(rg_kernels_init(err, sizeof err) == RG_OK, "%s", err);
    RUN(test_variants);
    RUN(test_wrapper);
    TEST_END();
}
