/* test_blas.c -- the products of blas.h (row strides, the GEMV and SGEMM
 * paths of rg_matmul_xwt, beta) against sums written here in double
 * precision, over shapes with odd sizes and padded rows. */
#include "blas.h"
#include "test.h"

#include <stdlib.h>

static double uniform(unsigned *s)
{
    *s = *s * 1664525u + 1013904223u;
    return (double)(*s >> 8) / (1u << 24) - 0.5;
}

static rg_real *filled(size_t n, unsigned *s)
{
    rg_real *p = malloc(n * sizeof *p);
    for (size_t i = 0; i < n && p; i++)
        p[i] = (rg_real)uniform(s);
    return p;
}

/* y += A^T x for M rows of N (stride lda), against a double sum; the
 * padding between rows must not be read into the result. */
static void check_gemv_t(int M, int N, int pad)
{
    unsigned s = (unsigned)(M * 131 + N * 7 + pad);
    size_t lda = (size_t)N + (size_t)pad;
    rg_real *A = filled((size_t)M * lda, &s), *x = filled((size_t)M, &s);
    rg_real *y = filled((size_t)N, &s), *y0 = malloc((size_t)N * sizeof *y0);
    CHECK(A && x && y && y0, "out of memory");
    if (!(A && x && y && y0))
        goto out;
    for (int r = 0; r < M; r++)
        for (int p = N; p < (int)lda; p++)
            A[(size_t)r * lda + p] = (rg_real)1e30; /* would show if read */
    memcpy(y0, y, (size_t)N * sizeof *y0);
    rg_gemv_t(M, N, A, lda, x, y);
    for (int j = 0; j < N; j++) {
        double want = y0[j];
        for (int r = 0; r < M; r++)
            want += (double)x[r] * A[(size_t)r * lda + j];
        CHECK_NEAR(y[j], want, 1e-5);
    }
out:
    free(A), free(x), free(y), free(y0);
}

static void test_gemv_t_shapes(void)
{
    static const int Ms[] = {0, 1, 3, 24, 40};
    static const int Ns[] = {1, 7, 8, 9, 63, 64, 65, 130, 1200};
    for (size_t i = 0; i < sizeof Ms / sizeof *Ms; i++)
        for (size_t j = 0; j < sizeof Ns / sizeof *Ns; j++) {
            check_gemv_t(Ms[i], Ns[j], 0);
            check_gemv_t(Ms[i], Ns[j], 5);
        }
}

/* Y (+)= X W^T through both paths of rg_matmul_xwt (GEMV rows and SGEMM). */
static void test_matmul_xwt(void)
{
    unsigned s = 9;
    const int N = 37, K = 29;
    for (int M = 1; M <= RG_GEMV_MAX_ROWS + 3; M += 2) {
        for (int beta = 0; beta <= 1; beta++) {
            rg_real *X = filled((size_t)M * K, &s), *W = filled((size_t)N * K, &s);
            rg_real *Y = filled((size_t)M * N, &s), *Y0 = malloc((size_t)M * N * sizeof *Y0);
            CHECK(X && W && Y && Y0, "out of memory");
            if (X && W && Y && Y0) {
                memcpy(Y0, Y, (size_t)M * N * sizeof *Y0);
                rg_matmul_xwt(M, N, K, X, K, W, (rg_real)beta, Y, N);
                for (int m = 0; m < M; m++)
                    for (int n = 0; n < N; n++) {
                        double want = beta ? Y0[m * N + n] : 0;
                        for (int k = 0; k < K; k++)
                            want += (double)X[m * K + k] * W[n * K + k];
                        CHECK_NEAR(Y[m * N + n], want, 1e-5);
                    }
            }
            free(X), free(W), free(Y), free(Y0);
        }
    }
}

int main(void)
{
    RUN(test_gemv_t_shapes);
    RUN(test_matmul_xwt);
    TEST_END();
}
