/* kern.c -- the portable kernels, and the choice of a variant (kern.h). */
#include "kern.h"
#include "base.h"
#include "blas.h"
#include "mathx.h"

#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---- portable C: libm's tanh and exp, one value at a time ------------ */

static void p_sigmoid_v(rg_real *x, int n)
{
    for (int i = 0; i < n; i++)
        x[i] = rg_sigmoid(x[i]);
}

static void p_tanh_v(rg_real *x, int n)
{
    for (int i = 0; i < n; i++)
        x[i] = rg_tanh(x[i]);
}

static rg_real p_att_score(int Ha, const rg_real *k, const rg_real *q, const rg_real *v)
{
    rg_real s = 0;
    for (int j = 0; j < Ha; j++)
        s += v[j] * rg_tanh(k[j] + q[j]);
    return s;
}

static void p_axpy(int n, rg_real a, const rg_real *x, rg_real *y)
{
    for (int i = 0; i < n; i++)
        y[i] += a * x[i];
}

static rg_real p_dot_axpy(int n, const rg_real *dr, const rg_real *h, rg_real al, rg_real *dh)
{
    rg_real s = 0;
    for (int e = 0; e < n; e++) {
        s += dr[e] * h[e];
        dh[e] += al * dr[e];
    }
    return s;
}

static void p_score_backward(int Ha, const rg_real *k, const rg_real *q, const rg_real *v,
                             rg_real ds, rg_real *dv, rg_real *dk, rg_real *dq)
{
    for (int j = 0; j < Ha; j++) {
        rg_real a = rg_tanh(k[j] + q[j]);
        rg_real dpre = ds * v[j] * (1 - a * a);
        dv[j] += ds * a;
        dk[j] += dpre;
        dq[j] += dpre;
    }
}

/* One chunk of x, rounded to bf16 and widened back, per pass over W's rows. */
static void p_gemv_bf16(int N, int K, const rg_bf16 *W, const float *x, float *y)
{
    float xr[RG_BF16_CHUNK];
    for (int k0 = 0; k0 < K; k0 += RG_BF16_CHUNK) {
        int kn = K - k0 < RG_BF16_CHUNK ? K - k0 : RG_BF16_CHUNK;
        rg_bf16_round_chunk(x + k0, kn, xr);
        for (int n = 0; n < N; n++) {
            const rg_bf16 *w = W + (size_t)n * K + k0;
            y[n] += rg_bf16_dot_tail(0, w, xr, 0, kn);
        }
    }
}

/* One chunk of x quantized, then each row's exact integer sum. */
static void p_gemv_i8(int N, int K, const rg_q8 *W, int ldw, const float *s, const float *x,
                      float *y)
{
    int8_t xq[RG_I8_CHUNK];
    for (int k0 = 0; k0 < K; k0 += RG_I8_CHUNK) {
        int kn = K - k0 < RG_I8_CHUNK ? K - k0 : RG_I8_CHUNK;
        int32_t sum;
        float sx = rg_i8_quantize_chunk(x + k0, kn, xq, &sum);
        for (int n = 0; n < N; n++)
            y[n] = rg_i8_apply(y[n], s[n], sx, rg_i8_dot_tail(0, W + (size_t)n * ldw + k0, xq, 0, kn));
    }
}

/* ---- the packed small-M product (kern.h) ----------------------------- */

void rg_i8_pack(const rg_q8 *q, int N, int ldq, int kn, rg_q8 *P)
{
    const int kg = (kn + 3) / 4, nb = (N + 15) / 16;
    for (int b = 0; b < nb; b++)
        for (int g = 0; g < kg; g++)
            for (int r = 0; r < 16; r++)
                for (int j = 0; j < 4; j++) {
                    int n = 16 * b + r, k = 4 * g + j;
                    P[(((size_t)b * kg + g) * 16 + r) * 4 + j] =
                        n < N && k < kn ? q[(size_t)n * ldq + k] : 128;
                }
}

void rg_pack(int N, int K, const rg_real *W, int ldw, rg_real *P)
{
    for (int p = 0; p < (N + RG_PACK_NR - 1) / RG_PACK_NR; p++)
        for (int k = 0; k < K; k++)
            for (int j = 0; j < RG_PACK_NR; j++) {
                int n = p * RG_PACK_NR + j;
                *P++ = n < N ? W[(size_t)n * ldw + k] : 0;
            }
}

/* A panel's k is RG_PACK_NR adjacent values of Wt's row k: one memcpy for
 * every full panel (the per-value test of n < N kept the compiler from
 * vectorizing the copy, and the training's backward packs W^T per batch
 * in every worker), the test only in the last, partial one. */
void rg_pack_t(int N, int K, const rg_real *Wt, int ldwt, rg_real *P)
{
    const int full = N / RG_PACK_NR;
    for (int p = 0; p < full; p++)
        for (int k = 0; k < K; k++, P += RG_PACK_NR)
            memcpy(P, Wt + (size_t)k * ldwt + (size_t)p * RG_PACK_NR,
                   RG_PACK_NR * sizeof *P);
    if (full * RG_PACK_NR == N)
        return;
    for (int k = 0; k < K; k++) {
        const rg_real *row = Wt + (size_t)k * ldwt;
        for (int j = 0; j < RG_PACK_NR; j++) {
            int n = full * RG_PACK_NR + j;
            *P++ = n < N ? row[n] : 0;
        }
    }
}

void rg_pack16(int N, int K, const rg_real *W, int ldw, rg_bf16 *P)
{
    for (int p = 0; p < (N + RG_PACK_NR - 1) / RG_PACK_NR; p++)
        for (int k = 0; k < K; k += 2)
            for (int j = 0; j < RG_PACK_NR; j++) {
                int n = p * RG_PACK_NR + j;
                const rg_real *w = W + (size_t)n * ldw + k;
                *P++ = n < N ? rg_bf16_from_f32((float)w[0]) : 0;
                *P++ = n < N && k + 1 < K ? rg_bf16_from_f32((float)w[1]) : 0;
            }
}

/* One output at a time, reading its weights out of the panel at stride
 * RG_PACK_NR: slow, but the order of the sums is the one every variant
 * keeps (kern.h). */
static void p_xwt_packed(int M, int n0, int n1, int K, const rg_real *X, int ldx,
                         const rg_real *P, int beta, rg_real *Y, int ldy)
{
    for (int n = n0; n < n1; n++) {
        const rg_real *w = P + (size_t)(n / RG_PACK_NR) * K * RG_PACK_NR + n % RG_PACK_NR;
        for (int m = 0; m < M; m++) {
            const rg_real *x = X + (size_t)m * ldx;
            rg_real s = 0;
            for (int k = 0; k < K; k++)
                s += x[k] * w[(size_t)k * RG_PACK_NR];
            rg_real *y = Y + (size_t)m * ldy + n;
            *y = beta ? *y + s : s;
        }
    }
}

static void p_xwt_packed16(int M, int n0, int n1, int K, const float *X, int ldx,
                           const rg_bf16 *P, int beta, float *Y, int ldy)
{
    const size_t K2 = (size_t)(K + 1) / 2;
    for (int n = n0; n < n1; n++) {
        const rg_bf16 *w = P + ((size_t)(n / RG_PACK_NR) * K2 * RG_PACK_NR + n % RG_PACK_NR) * 2;
        for (int m = 0; m < M; m++) {
            const float *x = X + (size_t)m * ldx;
            float *y = Y + (size_t)m * ldy + n;
            for (int k0 = 0; k0 < K; k0 += RG_PACK_KC) {
                int kn = K - k0 < RG_PACK_KC ? K - k0 : RG_PACK_KC;
                float s = 0;
                for (int k = k0; k < k0 + kn; k++)
                    s += rg_f32_from_bf16(w[(size_t)(k / 2) * 2 * RG_PACK_NR + (k & 1)]) *
                         rg_f32_from_bf16(rg_bf16_from_f32(x[k]));
                *y = beta || k0 ? *y + s : s;
            }
        }
    }
}

/* The portable and AVX2 variants leave the weight gradients to the BLAS
 * (kern.h, rg_atb_blas): plain C here ran at 6 GFLOP/s on this machine
 * against SGEMM's 100, and where the SIMD files are not built (another
 * architecture, `make portable`, the double build) OpenBLAS has kernels
 * of its own for it. */
void rg_atb_blas(int M, int N, int K, const rg_real *A, int lda, const rg_real *B, int ldb,
                 int beta, rg_real *C, int ldc)
{
    rg_gemm(1, 0, N, K, M, 1, A, lda, B, ldb, beta ? 1 : 0, C, ldc);
}

/* The same for xw (kern.h): SGEMM on the columns [n0, n1). */
void rg_xw_blas(int M, int n0, int n1, int K, const rg_real *X, int ldx, const rg_real *W,
                int ldw, int beta, rg_real *Y, int ldy)
{
    rg_gemm(0, 0, M, n1 - n0, K, 1, X, ldx, W + n0, ldw, beta ? 1 : 0, Y + n0, ldy);
}

void rg_lstm_cell_backward_c(int H, const rg_real *gates, const rg_real *c_prev, const rg_real *dh,
                             rg_real *dc, rg_real *dz)
{
    const rg_real *tcv = dz + 3 * H;
    for (int j = 0; j < H; j++) {
        rg_real i = gates[j], f = gates[H + j], gg = gates[2 * H + j], o = gates[3 * H + j];
        rg_real tc = tcv[j];
        rg_real dct = dc[j] + dh[j] * o * (1 - tc * tc);
        dz[j] = dct * gg * i * (1 - i);
        dz[H + j] = c_prev ? dct * c_prev[j] * f * (1 - f) : 0;
        dz[2 * H + j] = dct * i * (1 - gg * gg);
        dz[3 * H + j] = dh[j] * tc * o * (1 - o);
        dc[j] = dct * f;
    }
}

static const rg_kern_ops portable = {"portable", p_sigmoid_v,      p_tanh_v,   p_att_score,
                                     p_axpy,     p_dot_axpy,       p_score_backward,
                                     p_gemv_bf16, "portable", p_xwt_packed, p_xwt_packed16,
                                     rg_atb_blas, rg_xw_blas, p_gemv_i8, "portable", NULL,
                                     rg_lstm_cell_backward_c};

const rg_kern_ops *rg_kern_portable(void) { return &portable; }

const rg_kern_ops *rg_kern = &portable;

/* ---- the choice ------------------------------------------------------ */

static const char *const kern_names[RG_KERN_COUNT] = {"portable", "avx2", "avx512"};

static const rg_kern_ops *built(rg_kern_id id)
{
    switch (id) {
    case RG_KERN_PORTABLE:
        return rg_kern_portable();
    case RG_KERN_AVX2:
        return rg_kern_avx2();
    case RG_KERN_AVX512:
        return rg_kern_avx512();
    default:
        return NULL;
    }
}

/* What the CPU runs; the kernels' instructions are all the check needs
 * (the OS's saving of the wider registers is part of what
 * __builtin_cpu_supports reports on x86). */
static int cpu_has(rg_kern_id id)
{
    if (id == RG_KERN_PORTABLE)
        return 1;
#if (defined(__x86_64__) || defined(__i386__)) && (defined(__GNUC__) || defined(__clang__))
    __builtin_cpu_init();
    if (id == RG_KERN_AVX2)
        return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
    if (id == RG_KERN_AVX512)
        return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx2") &&
               __builtin_cpu_supports("fma");
#endif
    return 0;
}

int rg_kern_available(rg_kern_id id) { return built(id) && cpu_has(id); }

const rg_kern_ops *rg_kern_get(rg_kern_id id) { return rg_kern_available(id) ? built(id) : NULL; }

rg_status rg_kern_use(const char *name, char *err, size_t errlen)
{
    if (!name || !*name || strcmp(name, "auto") == 0) {
        for (int id = RG_KERN_COUNT - 1; id >= 0; id--)
            if (rg_kern_available((rg_kern_id)id)) {
                rg_kern = built((rg_kern_id)id);
                return RG_OK;
            }
        return rg_errorf(err, errlen, RG_EINTERNAL, "no kernel variant available");
    }
    for (int id = 0; id < RG_KERN_COUNT; id++) {
        if (strcmp(name, kern_names[id]) != 0)
            continue;
        if (!built((rg_kern_id)id))
            return rg_fail(err, errlen,
                           "%s is not in this build (compiled without its target "
                           "flags: not x86-64, `make portable` or the double build)", name);
        if (!cpu_has((rg_kern_id)id))
            return rg_fail(err, errlen, "%s is not supported by this CPU", name);
        rg_kern = built((rg_kern_id)id);
        return RG_OK;
    }
    return rg_fail(err, errlen, "unknown variant \"%.40s\", expected portable, avx2, "
                   "avx512 or auto", name);
}

static rg_status init_status = RG_OK;
static char init_err[256];

static void init_once(void)
{
    const char *v = getenv("REACTD_KERNELS");
    /* the message names the variable: it is what the person set */
    memcpy(init_err, "REACTD_KERNELS: ", 16);
    init_status = rg_kern_use(v, init_err + 16, sizeof init_err - 16);
}

rg_status rg_kernels_init(char *err, size_t errlen)
{
    static pthread_once_t once = PTHREAD_ONCE_INIT;
    pthread_once(&once, init_once);
    if (init_status < 0)
        return rg_errorf(err, errlen, init_status, "%s", init_err);
    return RG_OK;
}

const char *rg_kernels(void)
{
    rg_kernels_init(NULL, 0);
    return rg_kern->name;
}
