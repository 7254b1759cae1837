/* kern_avx2.c -- the kernels of kern.h in AVX2 + FMA, 8 floats at a time.
 * The Makefile compiles this file alone with -mavx2 -mfma; without those
 * flags (another architecture, `make portable`) or in the double build it
 * has no table and rg_kern_avx2() is NULL.  mathx.h's rg_exp8, rg_tanh8 and
 * rg_sigmoid8 are the math. */
#include "kern.h"
#include "mathx.h"

#if defined(__AVX2__) && defined(__FMA__) && !defined(RG_DOUBLE)
#include "kern_i8_avx2.h"

static void a_sigmoid_v(float *x, int n)
{
    int i = 0;
    for (; i + 8 <= n; i += 8)
        _mm256_storeu_ps(x + i, rg_sigmoid8(_mm256_loadu_ps(x + i)));
    for (; i < n; i++)
        x[i] = rg_sigmoid(x[i]);
}

static void a_tanh_v(float *x, int n)
{
    int i = 0;
    for (; i + 8 <= n; i += 8)
        _mm256_storeu_ps(x + i, rg_tanh8(_mm256_loadu_ps(x + i)));
    for (; i < n; i++)
        x[i] = rg_tanh(x[i]);
}

static float hsum8(__m256 x)
{
    __m128 s = _mm_add_ps(_mm256_castps256_ps128(x), _mm256_extractf128_ps(x, 1));
    s = _mm_add_ps(s, _mm_movehl_ps(s, s));
    s = _mm_add_ss(s, _mm_shuffle_ps(s, s, 1));
    return _mm_cvtss_f32(s);
}

/* v · tanh(k + q) in one pass, 16 values at a time in two chains; the
 * Ha % 8 tail is zero-padded into one more vector (tanh 0 = 0 and v's pad is
 * 0, so it adds nothing). */
static float a_att_score(int Ha, const float *k, const float *q, const float *v)
{
    __m256 acc0 = _mm256_setzero_ps(), acc1 = _mm256_setzero_ps();
    int j = 0;
    for (; j + 16 <= Ha; j += 16) {
        __m256 a0 = rg_tanh8(_mm256_add_ps(_mm256_loadu_ps(k + j), _mm256_loadu_ps(q + j)));
        __m256 a1 = rg_tanh8(_mm256_add_ps(_mm256_loadu_ps(k + j + 8), _mm256_loadu_ps(q + j + 8)));
        acc0 = _mm256_fmadd_ps(_mm256_loadu_ps(v + j), a0, acc0);
        acc1 = _mm256_fmadd_ps(_mm256_loadu_ps(v + j + 8), a1, acc1);
    }
    for (; j + 8 <= Ha; j += 8) {
        __m256 a0 = rg_tanh8(_mm256_add_ps(_mm256_loadu_ps(k + j), _mm256_loadu_ps(q + j)));
        acc0 = _mm256_fmadd_ps(_mm256_loadu_ps(v + j), a0, acc0);
    }
    if (j < Ha) {
        float pk[8] = {0}, pv[8] = {0};
        for (int i = 0; j + i < Ha; i++) {
            pk[i] = k[j + i] + q[j + i];
            pv[i] = v[j + i];
        }
        acc1 = _mm256_fmadd_ps(_mm256_loadu_ps(pv), rg_tanh8(_mm256_loadu_ps(pk)), acc1);
    }
    return hsum8(_mm256_add_ps(acc0, acc1));
}

static void a_axpy(int n, float a, const float *x, float *y)
{
    __m256 va = _mm256_set1_ps(a);
    int e = 0;
    for (; e + 8 <= n; e += 8)
        _mm256_storeu_ps(y + e, _mm256_fmadd_ps(va, _mm256_loadu_ps(x + e), _mm256_loadu_ps(y + e)));
    for (; e < n; e++)
        y[e] += a * x[e];
}

static float a_dot_axpy(int n, const float *dr, const float *h, float al, float *dh)
{
    __m256 acc = _mm256_setzero_ps(), va = _mm256_set1_ps(al);
    int e = 0;
    for (; e + 8 <= n; e += 8) {
        __m256 d = _mm256_loadu_ps(dr + e);
        acc = _mm256_fmadd_ps(d, _mm256_loadu_ps(h + e), acc);
        _mm256_storeu_ps(dh + e, _mm256_fmadd_ps(va, d, _mm256_loadu_ps(dh + e)));
    }
    float s = hsum8(acc);
    for (; e < n; e++) {
        s += dr[e] * h[e];
        dh[e] += al * dr[e];
    }
    return s;
}

/* The Ha % 8 tail goes through one zero-padded vector, as in a_att_score. */
static void a_score_backward(int Ha, const float *k, const float *q, const float *v, float ds,
                             float *dv, float *dk, float *dq)
{
    const __m256 vds = _mm256_set1_ps(ds), one = _mm256_set1_ps(1.0f);
    int j = 0;
    for (; j + 8 <= Ha; j += 8) {
        __m256 a = rg_tanh8(_mm256_add_ps(_mm256_loadu_ps(k + j), _mm256_loadu_ps(q + j)));
        __m256 g = _mm256_mul_ps(_mm256_mul_ps(vds, _mm256_loadu_ps(v + j)),
                                 _mm256_fnmadd_ps(a, a, one));
        _mm256_storeu_ps(dv + j, _mm256_fmadd_ps(vds, a, _mm256_loadu_ps(dv + j)));
        _mm256_storeu_ps(dk + j, _mm256_add_ps(_mm256_loadu_ps(dk + j), g));
        _mm256_storeu_ps(dq + j, _mm256_add_ps(_mm256_loadu_ps(dq + j), g));
    }
    if (j < Ha) {
        float pk[8] = {0}, a[8];
        int n = Ha - j;
        for (int i = 0; i < n; i++)
            pk[i] = k[j + i] + q[j + i];
        _mm256_storeu_ps(a, rg_tanh8(_mm256_loadu_ps(pk)));
        for (int i = 0; i < n; i++) {
            float g = ds * v[j + i] * (1 - a[i] * a[i]);
            dv[j + i] += ds * a[i];
            dk[j + i] += g;
            dq[j + i] += g;
        }
    }
}

/* 8 bf16 weights widened to f32: a bf16 is the upper half of its f32. */
static inline __m256 a_bf16x8(const rg_bf16 *w)
{
    __m128i h = _mm_loadu_si128((const __m128i *)w);
    return _mm256_castsi256_ps(_mm256_slli_epi32(_mm256_cvtepu16_epi32(h), 16));
}

static inline float a_hsum(__m256 v)
{
    __m128 s = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
    s = _mm_add_ps(s, _mm_movehl_ps(s, s));
    s = _mm_add_ss(s, _mm_movehdup_ps(s));
    return _mm_cvtss_f32(s);
}

/* Four rows at a time (four FMA chains, x loaded once for all four); the
 * k tail of each row and the last rows one value at a time. */
static void a_gemv_bf16(int N, int K, const rg_bf16 *W, const float *x, float *y)
{
    float xr[RG_BF16_CHUNK];
    for (int k0 = 0; k0 < K; k0 += RG_BF16_CHUNK) {
        int kn = K - k0 < RG_BF16_CHUNK ? K - k0 : RG_BF16_CHUNK, kv = kn & ~7;
        rg_bf16_round_chunk(x + k0, kn, xr);
        int n = 0;
        for (; n + 4 <= N; n += 4) {
            const rg_bf16 *w0 = W + (size_t)n * K + k0, *w1 = w0 + K, *w2 = w1 + K, *w3 = w2 + K;
            __m256 s0 = _mm256_setzero_ps(), s1 = s0, s2 = s0, s3 = s0;
            for (int k = 0; k < kv; k += 8) {
                __m256 xv = _mm256_loadu_ps(xr + k);
                s0 = _mm256_fmadd_ps(a_bf16x8(w0 + k), xv, s0);
                s1 = _mm256_fmadd_ps(a_bf16x8(w1 + k), xv, s1);
                s2 = _mm256_fmadd_ps(a_bf16x8(w2 + k), xv, s2);
                s3 = _mm256_fmadd_ps(a_bf16x8(w3 + k), xv, s3);
            }
            float r0 = a_hsum(s0), r1 = a_hsum(s1), r2 = a_hsum(s2), r3 = a_hsum(s3);
            y[n] += rg_bf16_dot_tail(r0, w0, xr, kv, kn);
            y[n + 1] += rg_bf16_dot_tail(r1, w1, xr, kv, kn);
            y[n + 2] += rg_bf16_dot_tail(r2, w2, xr, kv, kn);
            y[n + 3] += rg_bf16_dot_tail(r3, w3, xr, kv, kn);
        }
        for (; n < N; n++) {
            const rg_bf16 *w0 = W + (size_t)n * K + k0;
            __m256 s0 = _mm256_setzero_ps();
            for (int k = 0; k < kv; k += 8)
                s0 = _mm256_fmadd_ps(a_bf16x8(w0 + k), _mm256_loadu_ps(xr + k), s0);
            float r0 = a_hsum(s0);
            y[n] += rg_bf16_dot_tail(r0, w0, xr, kv, kn);
        }
    }
}

/* The int8 GEMV: kern_i8_avx2.h's, shared with the AVX-512 table. */
static void a_gemv_i8(int N, int K, const rg_q8 *W, int ldw, const float *s, const float *x,
                      float *y)
{
    ai8_gemv(N, K, W, ldw, s, x, y);
}

/* ---- the packed small-M product (kern.h) ----------------------------- */

/* Lanes c .. c + 7 inside [n0, n1), as maskload / maskstore want them. */
static inline __m256i ap_mask(int c, int n0, int n1)
{
    __m256i i = _mm256_add_epi32(_mm256_set1_epi32(c), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
    __m256i ge = _mm256_cmpgt_epi32(i, _mm256_set1_epi32(n0 - 1));
    return _mm256_and_si256(ge, _mm256_cmpgt_epi32(_mm256_set1_epi32(n1), i));
}

/* y (+)= acc on the lanes of m.  A whole lane group (every panel but the
 * edges) is a plain load and store; the edges go lane by lane.  No
 * vmaskmovps: valgrind's memcheck runs out of translation space on a
 * block of them (the AVX2 kernels are the ones it runs). */
static inline void ap_store(float *y, __m256i m, __m256 acc, int beta)
{
    int bits = _mm256_movemask_ps(_mm256_castsi256_ps(m));
    if (bits == 0xff) {
        if (beta)
            acc = _mm256_add_ps(_mm256_loadu_ps(y), acc);
        _mm256_storeu_ps(y, acc);
        return;
    }
    float v[8];
    _mm256_storeu_ps(v, acc);
    for (int i = 0; i < 8; i++)
        if (bits >> i & 1)
            y[i] = beta ? y[i] + v[i] : v[i];
}

/* One panel of 16 outputs (two ymm) x MR rows: 12 accumulators at MR 6 for
 * f32, 8 at MR 4 for bf16 (whose widened weights take four more). */
#define AP_MR 6
#define AB_MR 4

static inline __attribute__((always_inline)) void
ap_block(const int MR, int K, const float *X, int ldx, const float *P, int c, const __m256i *mk,
         int beta, float *Y, int ldy)
{
    __m256 acc[AP_MR][2];
#pragma GCC unroll 6
    for (int r = 0; r < MR; r++)
        acc[r][0] = acc[r][1] = _mm256_setzero_ps();
    for (int k = 0; k < K; k++) {
        __m256 w0 = _mm256_loadu_ps(P + (size_t)k * 16), w1 = _mm256_loadu_ps(P + (size_t)k * 16 + 8);
#pragma GCC unroll 6
        for (int r = 0; r < MR; r++) {
            __m256 xv = _mm256_broadcast_ss(X + (size_t)r * ldx + k);
            acc[r][0] = _mm256_fmadd_ps(w0, xv, acc[r][0]);
            acc[r][1] = _mm256_fmadd_ps(w1, xv, acc[r][1]);
        }
    }
#pragma GCC unroll 6
    for (int r = 0; r < MR; r++) {
        ap_store(Y + (size_t)r * ldy + c, mk[0], acc[r][0], beta);
        ap_store(Y + (size_t)r * ldy + c + 8, mk[1], acc[r][1], beta);
    }
}

typedef void (*ap_fn)(int K, const float *X, int ldx, const float *P, int c, const __m256i *mk,
                      int beta, float *Y, int ldy);
#define AP_INST(mr)                                                                            \
    static void ap_##mr(int K, const float *X, int ldx, const float *P, int c,                 \
                        const __m256i *mk, int beta, float *Y, int ldy)                        \
    {                                                                                          \
        ap_block(mr, K, X, ldx, P, c, mk, beta, Y, ldy);                                       \
    }
AP_INST(1) AP_INST(2) AP_INST(3) AP_INST(4) AP_INST(5) AP_INST(6)
static const ap_fn ap_fns[AP_MR] = {ap_1, ap_2, ap_3, ap_4, ap_5, ap_6};

static void a_xwt_packed(int M, int n0, int n1, int K, const float *X, int ldx, const float *P,
                         int beta, float *Y, int ldy)
{
    if (n1 <= n0 || M < 1)
        return;
    for (int p = n0 / 16; p <= (n1 - 1) / 16; p++) {
        int c = 16 * p;
        __m256i mk[2] = {ap_mask(c, n0, n1), ap_mask(c + 8, n0, n1)};
        for (int m = 0; m < M; m += AP_MR) {
            int mr = M - m < AP_MR ? M - m : AP_MR;
            ap_fns[mr - 1](K, X + (size_t)m * ldx, ldx, P + (size_t)p * K * 16, c, mk, beta,
                           Y + (size_t)m * ldy, ldy);
        }
    }
}

/* bf16: a block of AB_MR rows is rounded into bf16 pairs, RG_PACK_KC values
 * of k at a time, then passes over the panels; even k by a shift, odd k by
 * a mask, two FMAs in the order of k. */
static inline __attribute__((always_inline)) void
ab_block(const int MR, int kp, const uint32_t *xb, const rg_bf16 *P, int c, const __m256i *mk,
         int beta, float *Y, int ldy)
{
    const __m256i hi = _mm256_set1_epi32((int)0xffff0000u);
    __m256 acc[AB_MR][2];
#pragma GCC unroll 4
    for (int r = 0; r < MR; r++)
        acc[r][0] = acc[r][1] = _mm256_setzero_ps();
    for (int kk = 0; kk < kp; kk++) {
        __m256i v0 = _mm256_loadu_si256((const __m256i *)(P + (size_t)kk * 32));
        __m256i v1 = _mm256_loadu_si256((const __m256i *)(P + (size_t)kk * 32 + 16));
        __m256 e0 = _mm256_castsi256_ps(_mm256_slli_epi32(v0, 16));
        __m256 o0 = _mm256_castsi256_ps(_mm256_and_si256(v0, hi));
        __m256 e1 = _mm256_castsi256_ps(_mm256_slli_epi32(v1, 16));
        __m256 o1 = _mm256_castsi256_ps(_mm256_and_si256(v1, hi));
#pragma GCC unroll 4
        for (int r = 0; r < MR; r++) {
            uint32_t pr = xb[(size_t)r * (RG_PACK_KC / 2) + kk];
            __m256 xe = _mm256_castsi256_ps(_mm256_set1_epi32((int)(pr << 16)));
            __m256 xo = _mm256_castsi256_ps(_mm256_set1_epi32((int)(pr & 0xffff0000u)));
            acc[r][0] = _mm256_fmadd_ps(o0, xo, _mm256_fmadd_ps(e0, xe, acc[r][0]));
            acc[r][1] = _mm256_fmadd_ps(o1, xo, _mm256_fmadd_ps(e1, xe, acc[r][1]));
        }
    }
#pragma GCC unroll 4
    for (int r = 0; r < MR; r++) {
        ap_store(Y + (size_t)r * ldy + c, mk[0], acc[r][0], beta);
        ap_store(Y + (size_t)r * ldy + c + 8, mk[1], acc[r][1], beta);
    }
}

typedef void (*ab_fn)(int kp, const uint32_t *xb, const rg_bf16 *P, int c, const __m256i *mk,
                      int beta, float *Y, int ldy);
#define AB_INST(mr)                                                                            \
    static void ab_##mr(int kp, const uint32_t *xb, const rg_bf16 *P, int c, const __m256i *mk, \
                        int beta, float *Y, int ldy)                                           \
    {                                                                                          \
        ab_block(mr, kp, xb, P, c, mk, beta, Y, ldy);                                          \
    }
AB_INST(1) AB_INST(2) AB_INST(3) AB_INST(4)
static const ab_fn ab_fns[AB_MR] = {ab_1, ab_2, ab_3, ab_4};

static void a_xwt_packed16(int M, int n0, int n1, int K, const float *X, int ldx,
                           const rg_bf16 *P, int beta, float *Y, int ldy)
{
    uint32_t xb[AB_MR * (RG_PACK_KC / 2)];
    const size_t pstride = (size_t)(K + 1) / 2 * 32;
    if (n1 <= n0)
        return;
    for (int m = 0; m < M; m += AB_MR) {
        int mr = M - m < AB_MR ? M - m : AB_MR;
        for (int k0 = 0; k0 < K; k0 += RG_PACK_KC) {
            int kn = K - k0 < RG_PACK_KC ? K - k0 : RG_PACK_KC, kp = (kn + 1) / 2;
            for (int r = 0; r < mr; r++) {
                const float *x = X + (size_t)(m + r) * ldx + k0;
                for (int kk = 0; kk < kp; kk++) {
                    uint32_t lo = rg_bf16_from_f32(x[2 * kk]);
                    uint32_t h = 2 * kk + 1 < kn ? rg_bf16_from_f32(x[2 * kk + 1]) : 0;
                    xb[(size_t)r * (RG_PACK_KC / 2) + kk] = lo | h << 16;
                }
            }
            for (int p = n0 / 16; p <= (n1 - 1) / 16; p++) {
                int c = 16 * p;
                __m256i mk[2] = {ap_mask(c, n0, n1), ap_mask(c + 8, n0, n1)};
                ab_fns[mr - 1](kp, xb, P + (size_t)p * pstride + (size_t)k0 / 2 * 32, c, mk,
                               beta || k0, Y + (size_t)m * ldy, ldy);
            }
        }
    }
}

/* The weight gradients' product (atb) is the BLAS's here, as in the
 * portable table: an AVX2 register block of 6 x 16 (the packed kernel's)
 * measured 1-22% slower than OpenBLAS's Haswell SGEMM, the same ISA, and
 * training 11% slower with it (docs/performance.md, step 7). */
static const rg_kern_ops avx2 = {"avx2",       a_sigmoid_v,  a_tanh_v,        a_att_score,
                                 a_axpy,       a_dot_axpy,   a_score_backward, a_gemv_bf16,
                                 "avx2",       a_xwt_packed, a_xwt_packed16, rg_atb_blas,
                                 rg_xw_blas,   a_gemv_i8,    "avx2",          NULL,
                                 rg_lstm_cell_backward_c};

const rg_kern_ops *rg_kern_avx2(void) { return &avx2; }

#else

const rg_kern_ops *rg_kern_avx2(void) { return NULL; }

#endif
