/* kern.h -- the vector kernels, one table per instruction set, chosen once
 * at run time (kern.c).
 *
 * The hot elementwise and attention loops exist three times: portable C
 * (kern.c, any CPU and the double build), AVX2 + FMA (kern_avx2.c) and
 * AVX-512F (kern_avx512.c), each variant file compiled with its own target
 * flags by the Makefile, so that the rest of the library is built for the
 * architecture's baseline and one binary runs on any x86-64.  rg_kern points
 * at the table in use: the best one the CPU has (__builtin_cpu_supports), or
 * the one REACTD_KERNELS names (portable, avx2, avx512; auto or empty: the
 * best).  Every table gives the same results as the portable one up to float
 * rounding (tests/unit/test_kernels.c). */
#ifndef RG_KERN_H
#define RG_KERN_H

#include "react.h"

#include <stddef.h>
#include <stdint.h>

/* bfloat16: the upper 16 bits of an IEEE binary32 (8 exponent bits, 7
 * mantissa bits), the weight format of --precision bf16 (react.h,
 * rg_model_set_precision).  A product of two bf16 values is exact in f32
 * (8 + 8 significant bits), so the bf16 GEMV's only roundings are the two
 * conversions and the f32 sums. */
typedef uint16_t rg_bf16;

/* f32 -> bf16, round to nearest even; a NaN stays a (quiet) NaN. */
static inline rg_bf16 rg_bf16_from_f32(float f)
{
    union { float f; uint32_t u; } v = {f};
    if ((v.u & 0x7fffffffu) > 0x7f800000u)
        return (rg_bf16)((v.u >> 16) | 0x40u);
    return (rg_bf16)((v.u + 0x7fffu + ((v.u >> 16) & 1u)) >> 16);
}

static inline float rg_f32_from_bf16(rg_bf16 h)
{
    union { uint32_t u; float f; } v = {(uint32_t)h << 16};
    return v.f;
}

/* The bf16 GEMV's x is converted in chunks of this many values (on the
 * stack); longer rows take several passes over y. */
#define RG_BF16_CHUNK 512

/* The pieces every variant's bf16 GEMV shares, so that they round and add
 * alike: x's chunk rounded to bf16 and widened back (xr[k] for k < kn) ... */
static inline void rg_bf16_round_chunk(const float *x, int kn, float *xr)
{
    for (int k = 0; k < kn; k++)
        xr[k] = rg_f32_from_bf16(rg_bf16_from_f32(x[k]));
}

/* ... and s plus w[k] xr[k] for k in [k0, kn), added in order (the part of
 * a row the vectors leave, or all of it). */
static inline float rg_bf16_dot_tail(float s, const rg_bf16 *w, const float *xr, int k0, int kn)
{
    for (int k = k0; k < kn; k++)
        s += rg_f32_from_bf16(w[k]) * xr[k];
    return s;
}

/* ---- int8 weights (--precision int8, docs/performance.md step 9) -------
 * A row n of W [N][K] is kept as q[n][k] = nearest(W[n][k] / s[n]) in
 * [-127, 127] (ties to even) with one f32 scale s[n] = max_k |W[n][k]| / 127
 * (0 for a zero row, every q 0), stored offset-binary: the byte q + 128, the
 * unsigned operand vpdpbusd takes.  The GEMV quantizes x the same way, per
 * chunk of RG_I8_CHUNK values with one scale sx = max |x| / 127, and sums
 * the integer products q_w q_x exactly in int32: a chunk's sum is at most
 * 1024 * 127 * 127 < 2^24 in magnitude, so its conversion to f32 is exact
 * too.  Every variant quantizes x with the one function below and applies
 * each chunk's sum with rg_i8_apply, so the variants give the same bits
 * (their integer sums are exact in any order). */
typedef uint8_t rg_q8;
#define RG_I8_CHUNK 1024

/* One int8 copy of a matrix [N][K]: q [N][K] offset binary, s [N] the rows'
 * scales (rg_model_set_precision makes them).  p holds the same bytes in
 * the layout of the kernels' gemm_i8p (rg_i8_pack, below), for each of two
 * column segments [0, split) and [split, k) in turn (split = k: one
 * segment), the ranges a product may take (the decoder's W_ih multiplies
 * its pose and context columns apart, each x quantized on its own). */
typedef struct rg_i8_mat {
    rg_q8 *q;
    float *s;
    rg_q8 *p;
    int n, k, split;
} rg_i8_mat;

/* gemm_i8p's layout of rows [0, N) and kn columns: blocks of 16 rows, each
 * ceil(kn / 4) groups of 64 bytes, lane r of a group holding row 16b + r's
 * four bytes at columns 4g .. 4g + 3 (128, the zero weight, past N and kn).
 * One vpdpbusd then adds four products into each of 16 rows' sums, with x's
 * four bytes broadcast: no horizontal sums at the end, and every load an
 * aligned 64 bytes.  Bytes, a multiple of 64. */
static inline size_t rg_i8_pack_len(int N, int kn)
{
    return (size_t)((N + 15) / 16) * (size_t)((kn + 3) / 4) * 64;
}
/* Rows [0, N) of q (row stride ldq, from the segment's first column), kn
 * columns, into P (rg_i8_pack_len bytes, 64-byte aligned). */
void rg_i8_pack(const rg_q8 *q, int N, int ldq, int kn, rg_q8 *P);

/* nearest(v) for |v| <= 2^22, ties to even, in f32 without libm: adding
 * 1.5 * 2^23 leaves no fraction bits (the default rounding mode does the
 * rounding), and without -ffast-math the compiler may not fold it away. */
static inline int rg_i8_round(float v)
{
    float r = (v + 0x1.8p23f) - 0x1.8p23f;
    return (int)r;
}

/* x's chunk of kn values as int8 xq[k] = nearest(x[k] / sx), sx = max|x| /
 * 127 (returned; 0 when the chunk is all zero), and *sum = sum_k xq[k]
 * (the offset's correction).  A NaN or infinity in the chunk gives xq all
 * zero and sx NaN, so the outputs become NaN as f32's would. */
static inline float rg_i8_quantize_chunk(const float *x, int kn, int8_t *xq, int32_t *sum)
{
    float amax = 0;
    int bad = 0;
    for (int k = 0; k < kn; k++) {
        float a = x[k] < 0 ? -x[k] : x[k];
        bad |= !(a <= 0x1.fffffep127f);
        amax = a > amax ? a : amax;
    }
    int32_t s = 0;
    if (bad || amax == 0) {
        for (int k = 0; k < kn; k++)
            xq[k] = 0;
        *sum = 0;
        return bad ? __builtin_nanf("") : 0.0f;
    }
    float inv = 127.0f / amax;
    for (int k = 0; k < kn; k++) {
        int q = rg_i8_round(x[k] * inv);
        q = q > 127 ? 127 : q < -127 ? -127 : q;
        xq[k] = (int8_t)q;
        s += q;
    }
    *sum = s;
    return amax / 127.0f;
}

/* y + s_row sx acc: one chunk's exact integer sum acc (already corrected
 * for the offset) applied to an output, the same f32 operations in every
 * variant.  Two statements: clang contracts a * b + c within one
 * expression into an FMA where the file has -mfma (its default
 * -ffp-contract=on), which would round the AVX2 variant differently. */
static inline float rg_i8_apply(float y, float s_row, float sx, int32_t acc)
{
    float t = (s_row * sx) * (float)acc;
    return y + t;
}

/* The integer sum of one row's chunk, one value at a time: the portable
 * variant's, and the SIMD ones' k tails (from k0). */
static inline int32_t rg_i8_dot_tail(int32_t acc, const rg_q8 *w, const int8_t *xq, int k0, int kn)
{
    for (int k = k0; k < kn; k++)
        acc += ((int32_t)w[k] - 128) * xq[k];
    return acc;
}

/* ---- the packed small-M product (docs/performance.md, "Packed small-M
 * GEMM") ----------------------------------------------------------------
 * Y[M][N] (+)= X[M][K] W[N][K]^T for the decoder's per-step products at
 * a batch of M > 1 rows.  OpenBLAS's SGEMM copies W into its own panels at
 * every call; here W is copied once (per model for bf16, per forward pass
 * for f32, whose weights training changes) into column panels of
 * RG_PACK_NR outputs, in which one k's weights of 16 outputs are one
 * contiguous vector, so a register block of rows x 16-32 outputs reads each
 * weight once per block of rows.
 *
 * f32 (rg_real) panel p: P[(p K + k) RG_PACK_NR + j] = W[p RG_PACK_NR + j][k],
 * zero past N.  bf16 panel p, for the pairs kk < K2 = ceil(K / 2):
 * P[((p K2 + kk) RG_PACK_NR + j) 2 + e] = bf16(W[p RG_PACK_NR + j][2 kk + e]),
 * zero past N and K: the order vdpbf16ps takes, one 32-bit pair per output.
 *
 * Every variant makes each output's sum in the order of k, from zero, in one
 * chain (fused in the SIMD ones), and adds it to Y (beta) at the end; bf16
 * in chunks of RG_PACK_KC values of k, each chunk's sum added to Y in turn.
 * An output's value is therefore the same whatever M, whatever the column
 * range [n0, n1) it was computed in, and wherever in its panel or block it
 * fell: a split by output columns (par.h) or rows, or another batch size,
 * changes no bit.  (The bf16 sums of the pairs are vdpbf16ps's where the CPU
 * has it, two FMAs otherwise: variants differ by rounding only.) */
#define RG_PACK_NR 16
#define RG_PACK_KC 512

/* The values a packed copy of an N x K matrix takes (f32, then bf16). */
static inline size_t rg_pack_len(int N, int K)
{
    return (size_t)((N + RG_PACK_NR - 1) / RG_PACK_NR) * RG_PACK_NR * (size_t)K;
}
static inline size_t rg_pack16_len(int N, int K)
{
    return (size_t)((N + RG_PACK_NR - 1) / RG_PACK_NR) * RG_PACK_NR * (size_t)(2 * ((K + 1) / 2));
}

/* W [N][K] with row stride ldw into P (rg_pack_len / rg_pack16_len values). */
void rg_pack(int N, int K, const rg_real *W, int ldw, rg_real *P);
void rg_pack16(int N, int K, const rg_real *W, int ldw, rg_bf16 *P);
/* The same from W^T: P packs the N x K matrix whose [n][k] is Wt[k][n]
 * (Wt [K][N] with row stride ldwt), for a backward product dx = dz W. */
void rg_pack_t(int N, int K, const rg_real *Wt, int ldwt, rg_real *P);

typedef enum rg_kern_id {
    RG_KERN_PORTABLE,
    RG_KERN_AVX2,
    RG_KERN_AVX512,
    RG_KERN_COUNT
} rg_kern_id;

typedef struct rg_kern_ops {
    const char *name; /* "portable", "avx2", "avx512": REACTD_KERNELS's values */
    /* x[i] = sigmoid(x[i]) / tanh(x[i]) in place over n values */
    void (*sigmoid_v)(rg_real *x, int n);
    void (*tanh_v)(rg_real *x, int n);
    /* attention's score of key row k against query q: v · tanh(k + q) */
    rg_real (*att_score)(int Ha, const rg_real *k, const rg_real *q, const rg_real *v);
    /* y[i] += a x[i] */
    void (*axpy)(int n, rg_real a, const rg_real *x, rg_real *y);
    /* returns dr · h over n values; dh += al dr */
    rg_real (*dot_axpy)(int n, const rg_real *dr, const rg_real *h, rg_real al, rg_real *dh);
    /* the score's backward for one key row, tanh recomputed:
     * a = tanh(k + q); dv += ds a; dpre = ds v (1 - a^2); dk += dpre; dq += dpre */
    void (*score_backward)(int Ha, const rg_real *k, const rg_real *q, const rg_real *v,
                           rg_real ds, rg_real *dv, rg_real *dk, rg_real *dq);
    /* y[n] += sum_k W[n][k] bf16(x[k]) for n < N, W [N][K] row-major bf16:
     * x rounded to bf16 (nearest even), the products exact, the sums in f32
     * in the variant's order.  Every variant rounds x the same way, so they
     * differ only by the order of the f32 sums (tests/unit/test_bf16.c). */
    void (*gemv_bf16)(int N, int K, const rg_bf16 *W, const float *x, float *y);
    /* how gemv_bf16 multiplies: "avx512bf16" (vdpbf16ps), "avx512f", "avx2"
     * (bf16 widened by a shift, then FMA) or "portable" */
    const char *bf16_isa;
    /* Y[m][n] = (beta ? Y[m][n] : 0) + sum_k X[m][k] W[n][k] for m < M and
     * n0 <= n < n1, W packed by rg_pack (P the whole packed matrix, K its
     * depth); Y [M][ldy] addressed from column 0.  The order of the sums
     * is the block comment's above. */
    void (*xwt_packed)(int M, int n0, int n1, int K, const rg_real *X, int ldx, const rg_real *P,
                       int beta, rg_real *Y, int ldy);
    /* The same with W packed by rg_pack16 and X rounded to bf16 (nearest
     * even, rg_bf16_from_f32), the products exact, the sums f32. */
    void (*xwt_packed16)(int M, int n0, int n1, int K, const float *X, int ldx,
                         const rg_bf16 *P, int beta, float *Y, int ldy);
    /* C[n][k] = (beta ? C[n][k] : 0) + sum_m A[m][n] B[m][k] for n < N,
     * k < K, m < M (A [M][lda], B [M][ldb], C [N][ldc]): a weight
     * gradient dW = dZ^T X over all T B rows of a batch (rg_wgrad below).
     * In the SIMD variants each output's sum runs over m in order, from
     * zero, in one fused chain, and is added to C at the end, so its value
     * depends on M and the data only, not on N, K or where in a register
     * block it fell.  The portable and AVX2 variants are the BLAS's GEMM
     * (rg_atb_blas), whose order is its own, fixed for a given shape. */
    void (*atb)(int M, int N, int K, const rg_real *A, int lda, const rg_real *B, int ldb,
                int beta, rg_real *C, int ldc);
    /* Y[m][n] = (beta ? Y[m][n] : 0) + sum_k X[m][k] W[k][n] for m < M and
     * n0 <= n < n1, W [K][ldw] as stored (not packed), Y [M][ldy]
     * addressed from column 0: the backward's dx = dz W (rg_xw below).  In
     * the AVX-512 variant each output's sum is xwt_packed's (k in order,
     * from zero, one fused chain, then added to Y), so it gives the bits of
     * xwt_packed over rg_pack_t of the same W.  The portable and AVX2
     * variants are the BLAS's GEMM (rg_xw_blas).  The per-step products
     * stay on rg_pack_t + xwt_packed: at 16 rows x 1200 deep (dz W_hh) this
     * kernel ran at 128-190 GFLOP/s against the packed one's 200-224, a
     * loss larger than the per-batch copy it would save. */
    void (*xw)(int M, int n0, int n1, int K, const rg_real *X, int ldx, const rg_real *W,
               int ldw, int beta, rg_real *Y, int ldy);
    /* y[n] += s[n] sx sum_k q_w[n][k] q_x[k] for n < N, chunk by chunk of
     * RG_I8_CHUNK values of k (the int8 block above): W [N][ldw] rg_q8
     * (offset binary), s [N] the rows' scales, x quantized by
     * rg_i8_quantize_chunk.  The integer sums are exact, so every variant
     * gives the same bits (tests/unit/test_int8.c). */
    void (*gemv_i8)(int N, int K, const rg_q8 *W, int ldw, const float *s, const float *x,
                    float *y);
    /* how gemv_i8 multiplies: "avx512vnni" (vpdpbusd), "avx2" (the bytes
     * widened to 16 bits, then vpmaddwd; also the AVX-512 table's without
     * AVX512_VNNI) or "portable" */
    const char *i8_isa;
    /* gemv_i8 over rg_i8_pack's layout for M rows of X [M][ldx] at once:
     * Y[m][r] += ... for weight rows r in [r0, r1) (r0 a multiple of 16; s
     * and each Y row indexed by weight row from 0), P one column segment
     * of kn values.  Each X row quantized and summed as gemv_i8 does it, so
     * the same bits at every M; the weights are read once per few rows of
     * X instead of once per row.  NULL where a table has none (the
     * products then take q, one row at a time). */
    void (*gemm_i8p)(int M, const rg_q8 *P, int kn, int r0, int r1, const float *s,
                     const float *X, int ldx, float *Y, int ldy);
    /* The LSTM cell's backward for one row (lstm.c): gates [4H] (i, f, g, o
     * after their nonlinearities), c_prev [H] or NULL (the first step),
     * dh [H]; dc [H] in: dL/dc from the step after, out: dL/dc_prev; dz
     * [4H] out, the gates' pre-activation gradients, whose o part holds
     * tanh(c) on entry (each value read before it is overwritten).  Every
     * product in rg_lstm_cell_backward_c's order, no fused multiply-add,
     * so every variant gives the same bits. */
    void (*lstm_cell_backward)(int H, const rg_real *gates, const rg_real *c_prev,
                               const rg_real *dh, rg_real *dc, rg_real *dz);
} rg_kern_ops;

/* The table in use; the portable one until rg_kernels_init (react.h) runs.
 * Written only by rg_kernels_init (once) and rg_kern_use. */
extern const rg_kern_ops *rg_kern;

/* In place over n values, by the kernels in use: libm in the portable ones
 * (and always in the double build, for the gradient checks). */
static inline void rg_sigmoid_v(rg_real *x, int n) { rg_kern->sigmoid_v(x, n); }
static inline void rg_tanh_v(rg_real *x, int n) { rg_kern->tanh_v(x, n); }

/* Y[M][N] = (beta ? Y : 0) + X[M][K] bf16(W)[N][K]^T, one row of X at a
 * time through the bf16 GEMV.  Only a model set to bf16 calls it, which
 * the double build refuses (rg_model_set_precision), so there it is empty. */
static inline void rg_matmul_xwt_bf16(int M, int N, int K, const rg_real *X, int ldx,
                                      const rg_bf16 *W, int beta, rg_real *Y, int ldy)
{
#ifdef RG_DOUBLE
    (void)M, (void)N, (void)K, (void)X, (void)ldx, (void)W, (void)beta, (void)Y, (void)ldy;
#else
    for (int r = 0; r < M; r++) {
        float *y = Y + (size_t)r * ldy;
        if (!beta)
            for (int n = 0; n < N; n++)
                y[n] = 0;
        rg_kern->gemv_bf16(N, K, W, X + (size_t)r * ldx, y);
    }
#endif
}

/* Y[M][N] = (beta ? Y : 0) + X[M][K] W^T through the int8 GEMV, one row of
 * X at a time: W [N][ldw] rg_q8 and s [N] as gemv_i8 takes them.  Only a
 * model set to int8 calls it; empty in the double build, which refuses it. */
static inline void rg_matmul_xwt_i8(int M, int N, int K, const rg_real *X, int ldx,
                                    const rg_q8 *W, int ldw, const float *s, int beta,
                                    rg_real *Y, int ldy)
{
#ifdef RG_DOUBLE
    (void)M, (void)N, (void)K, (void)X, (void)ldx, (void)W, (void)ldw, (void)s, (void)beta,
        (void)Y, (void)ldy;
#else
    for (int r = 0; r < M; r++) {
        float *y = Y + (size_t)r * ldy;
        if (!beta)
            for (int n = 0; n < N; n++)
                y[n] = 0;
        rg_kern->gemv_i8(N, K, W, ldw, s, X + (size_t)r * ldx, y);
    }
#endif
}

/* Y[M][r0, r1) (+)= X W_seg^T for rows [r0, r1) of an int8 copy, over its
 * column segment seg (0: [0, split), 1: [split, k)); X [M][ldx] holds that
 * segment's inputs, Y the whole rows (written from column r0).  Through
 * gemm_i8p where the table has it and the rows start a block, else
 * gemv_i8 over q: the same bits either way. */
static inline void rg_i8_xwt(int M, int r0, int r1, int seg, const rg_real *X, int ldx,
                             const rg_i8_mat *w, int beta, rg_real *Y, int ldy)
{
#ifdef RG_DOUBLE
    (void)M, (void)r0, (void)r1, (void)seg, (void)X, (void)ldx, (void)w, (void)beta, (void)Y,
        (void)ldy;
#else
    const int k0 = seg ? w->split : 0, kn = seg ? w->k - w->split : w->split;
    if (r1 <= r0 || kn <= 0)
        return;
    if (!w->p || !rg_kern->gemm_i8p || r0 % 16) {
        rg_matmul_xwt_i8(M, r1 - r0, kn, X, ldx, w->q + (size_t)r0 * w->k + k0, w->k, w->s + r0,
                         beta, Y + r0, ldy);
        return;
    }
    const rg_q8 *P = w->p + (seg ? rg_i8_pack_len(w->n, w->split) : 0);
    if (!beta)
        for (int r = 0; r < M; r++)
            for (int n = r0; n < r1; n++)
                Y[(size_t)r * ldy + n] = 0;
    rg_kern->gemm_i8p(M, P, kn, r0, r1, w->s, X, ldx, Y, ldy);
#endif
}

/* atb by the BLAS's GEMM (kern.c): the portable and AVX2 tables' */
void rg_atb_blas(int M, int N, int K, const rg_real *A, int lda, const rg_real *B, int ldb,
                 int beta, rg_real *C, int ldc);
/* The portable lstm_cell_backward (kern.c): also the AVX2 table's. */
void rg_lstm_cell_backward_c(int H, const rg_real *gates, const rg_real *c_prev, const rg_real *dh,
                             rg_real *dc, rg_real *dz);

/* xw by the BLAS's GEMM (kern.c): the portable and AVX2 tables' */
void rg_xw_blas(int M, int n0, int n1, int K, const rg_real *X, int ldx, const rg_real *W,
                int ldw, int beta, rg_real *Y, int ldy);

/* Y[M][N] (+)= X[M][K] W[K][N] (beta 0 or 1), the backward's large dx
 * products over all T B rows (docs/performance.md, step 8): the AVX-512
 * kernel reads W as stored, where SGEMM copies it at every call. */
static inline void rg_xw(int M, int N, int K, const rg_real *X, int ldx, const rg_real *W,
                         int ldw, int beta, rg_real *Y, int ldy)
{
    if (M > 0 && N > 0)
        rg_kern->xw(M, 0, N, K, X, ldx, W, ldw, beta, Y, ldy);
}

/* dW[N][K] += dZ[M][N]^T X[M][K], the weight gradients' products (docs/
 * performance.md, step 7): through the kernels in use, whose AVX-512 block
 * runs at the FMA limit where SGEMM's Haswell kernels (OPENBLAS_CORETYPE)
 * reach half of it and copy both operands at every call; the portable and
 * AVX2 variants are SGEMM itself.  M < 1 adds nothing. */
static inline void rg_wgrad(int M, int N, int K, const rg_real *dZ, int ldz, const rg_real *X,
                            int ldx, rg_real *dW, int ldw)
{
    if (M > 0 && N > 0 && K > 0)
        rg_kern->atb(M, N, K, dZ, ldz, X, ldx, 1, dW, ldw);
}

/* The variants this build has: NULL where its file was compiled without
 * the target flags (a non-x86 machine, `make portable`, the double build). */
const rg_kern_ops *rg_kern_portable(void);
const rg_kern_ops *rg_kern_avx2(void);
const rg_kern_ops *rg_kern_avx512(void);
/* The AVX-512 table as a CPU without AVX512_BF16 gets it (gemv_bf16 by
 * widening and FMA): what rg_kern_avx512() is there, for the tests to reach
 * on a CPU that has the extension.  NULL where the AVX-512 file is not built. */
const rg_kern_ops *rg_kern_avx512_nobf16(void);
/* The AVX-512 table as a CPU without AVX512_VNNI gets it (gemv_i8 by
 * widening and vpmaddwd; gemv_bf16 as rg_kern_avx512's).  NULL likewise. */
const rg_kern_ops *rg_kern_avx512_novnni(void);

/* The variant named name ("portable", "avx2", "avx512", or "auto" for the
 * best the CPU has) as rg_kern: RG_EINVAL with a message for an unknown
 * name, one this build lacks, or one the CPU lacks.  For tests and for
 * rg_kernels_init; not for use while other threads run kernels. */
rg_status rg_kern_use(const char *name, char *err, size_t errlen);
/* Whether this build has variant id and the CPU runs it. */
int rg_kern_available(rg_kern_id id);
/* The table of variant id, or NULL when !rg_kern_available(id). */
const rg_kern_ops *rg_kern_get(rg_kern_id id);

#endif
