/* blas.h -- matrix products through CBLAS, in rg_real precision.
 * All matrices are row-major. */
#ifndef RG_BLAS_H
#define RG_BLAS_H

#include "react.h"

#include <cblas.h>

/* OpenBLAS on the calling thread only, set once per process (blas.c): the
 * model's matrices are small, and OpenBLAS's own threads only spin and
 * yield around them.  Parallelism is the caller's (a batch split over
 * workers, one request per server thread).  Everything that makes a model
 * or a classifier calls it first. */
void rg_blas_single_thread(void);

/* C[M][N] = alpha * op(A) op(B) + beta * C, op chosen by ta / tb. */
static inline void rg_gemm(int ta, int tb, int M, int N, int K, rg_real alpha, const rg_real *A,
                           int lda, const rg_real *B, int ldb, rg_real beta, rg_real *C, int ldc)
{
#ifdef RG_DOUBLE
    cblas_dgemm(CblasRowMajor, ta ? CblasTrans : CblasNoTrans, tb ? CblasTrans : CblasNoTrans, M,
                N, K, alpha, A, lda, B, ldb, beta, C, ldc);
#else
    cblas_sgemm(CblasRowMajor, ta ? CblasTrans : CblasNoTrans, tb ? CblasTrans : CblasNoTrans, M,
                N, K, alpha, A, lda, B, ldb, beta, C, ldc);
#endif
}

/* Y[M][N] (+)= X[M][K] W[N][K]^T: the product of a batch of inputs with a
 * weight matrix stored [out][in], as every layer of the model does. */
/* A few rows (every decoder step of one or a few sequences, every
 * streaming frame) go through GEMV, one row at a time: OpenBLAS's SGEMM
 * packs W on every call, which at M = 1..4 costs more than reading W once
 * per row (docs/performance.md: B = 2 ran at 354 seq/s against 762 for
 * B = 1).  The sums are the same up to rounding. */
#define RG_GEMV_MAX_ROWS 4

static inline void rg_matmul_xwt(int M, int N, int K, const rg_real *X, int ldx,
                                 const rg_real *W, rg_real beta, rg_real *Y, int ldy)
{
    if (M > RG_GEMV_MAX_ROWS) {
        rg_gemm(0, 1, M, N, K, 1, X, ldx, W, K, beta, Y, ldy);
        return;
    }
    for (int r = 0; r < M; r++)
#ifdef RG_DOUBLE
        cblas_dgemv(CblasRowMajor, CblasNoTrans, N, K, 1, W, K, X + (size_t)r * ldx, 1, beta,
                    Y + (size_t)r * ldy, 1);
#else
        cblas_sgemv(CblasRowMajor, CblasNoTrans, N, K, 1, W, K, X + (size_t)r * ldx, 1, beta,
                    Y + (size_t)r * ldy, 1);
#endif
}

/* y[N] += A[M][N]^T x[M] (A with row stride lda): a weighted sum of rows. */
static inline void rg_gemv_t(int M, int N, const rg_real *A, size_t lda, const rg_real *x,
                             rg_real *y)
{
#ifdef RG_DOUBLE
    cblas_dgemv(CblasRowMajor, CblasTrans, M, N, 1, A, (int)lda, x, 1, 1, y, 1);
#else
    cblas_sgemv(CblasRowMajor, CblasTrans, M, N, 1, A, (int)lda, x, 1, 1, y, 1);
#endif
}

#endif
