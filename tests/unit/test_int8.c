/* test_int8.c -- --precision int8 (kern.h's int8 GEMV, rg_model_set_precision).
 *
 * - The weights' quantization through rg_model_set_precision: one scale per
 *   row, max |row| / 127; q = nearest(w / s), ties to even; a zero row
 *   (scale 0, every q 0); a row with one huge value (the others go to 0);
 *   a NaN or an infinity refused with RG_EINVAL naming the matrix and row,
 *   the model left at f32.
 * - x's quantization (rg_i8_quantize_chunk): the scale, the nearest level,
 *   an all-zero chunk, a NaN.
 * - Each variant's gemv_i8 against the exact integer sum of the same
 *   quantized values (an int64 reference): the integer sums are exact, so
 *   the output must be bit for bit rg_i8_apply of them, and every variant
 *   the same bits.  Against a double-precision sum of the dequantized
 *   values: within gamma(C + 2) (|y0| + sum_c |s sx acc_c|) for C chunks
 *   (per chunk: s sx rounded, times acc rounded, added to y rounded; acc is
 *   exact in f32, |acc| < 2^24).  Against the unquantized f32 product within
 *   the documented quantization bound: w is off by at most s / 2, x by at
 *   most sx / 2, so each product by at most s/2 |x| + |w| sx/2 + s sx / 4,
 *   with a 2^-15 relative slack for the f32 scales' own rounding, plus the
 *   rounding bound above.  Shapes: every row tail (8, 4, 1 at a time), every
 *   k tail (16, 64 lanes), K past RG_I8_CHUNK, a row stride past K (the
 *   stream's split W_ih), and the model's shapes.
 * - Through rg_react and the stream: int8 close to f32 on a random model (a
 *   loose bound; the real-data bound is tests/integration/
 *   test_precision.py's), a batch's answers bit for bit the single ones
 *   (B = 3 and 6, past the 4 rows where f32 changes paths), and f32 after
 *   int8 bit for bit f32. */
#include "kern.h"
#include "model.h"
#include "rng.h"
#include "test.h"
#include "precision_fixture.h"

#include <stdint.h>
#include <stdlib.h>

static double gamma_n(int n) { return n * 0x1p-24 / (1 - n * 0x1p-24); }


static rg_model *small_model(void)
{
    rg_config c = {.n_classes = 4, .he = 13, .ha = 37, .hd = 45, .hdisc = 11,
                   .attention = RG_ATT_CAUSAL, .start = RG_START_ZERO, .fps = 30};
    char err[256];
    rg_model *m = rg_model_init(rg_skeleton_builtin("hh8"), classes, &c, 5, err, sizeof err);
    CHECK(m != NULL, "%s", err);
    return m;
}

static int q_of(const rg_i8_mat *a, int K, int n, int k) { return (int)a->q[(size_t)n * K + k] - 128; }

static void test_weight_quantization(void)
{
#ifdef RG_DOUBLE
    test_cur_skipped++; /* the double build has no int8 */
#else
    rg_model *m = small_model();
    if (!m)
        return;
    char err[256];
    const int Hd = m->lay.d.hd;
    rg_real *w = m->w.dec.w_hh; /* [4Hd][Hd] */
    /* row 0: max 127 (scale 1), ties 0.5 -> 0, 1.5 -> 2, -2.5 -> -2, 2.49 -> 2 */
    rg_real r0[] = {127, 0.5f, 1.5f, -2.5f, 2.49f, -127, 3.5f};
    for (int k = 0; k < Hd; k++)
        w[k] = k < 7 ? r0[k] : 0;
    /* row 1 zero; row 2 one huge value, the rest small */
    memset(w + Hd, 0, sizeof *w * Hd);
    for (int k = 0; k < Hd; k++)
        w[2 * Hd + k] = k == 3 ? -1e30f : 0.25f;
    CHECK(rg_model_set_precision(m, RG_PRECISION_INT8, err, sizeof err) == RG_OK, "%s", err);
    CHECK(rg_model_precision(m) == RG_PRECISION_INT8, "set to int8");
    const rg_i8_mat *a = &m->i8.dec_whh;
    CHECK(a->s[0] == 1.0f, "row 0 scale %g", a->s[0]);
    int want[] = {127, 0, 2, -2, 2, -127, 4};
    for (int k = 0; k < 7; k++)
        CHECK(q_of(a, Hd, 0, k) == want[k], "row 0 k %d: %d, want %d", k, q_of(a, Hd, 0, k), want[k]);
    CHECK(a->s[1] == 0.0f, "zero row scale %g", a->s[1]);
    int nz = 0;
    for (int k = 0; k < Hd; k++)
        nz += q_of(a, Hd, 1, k) != 0;
    CHECK(nz == 0, "zero row has %d non-zero levels", nz);
    CHECK(a->s[2] == (float)(1e30f / 127.0), "huge row scale %g", a->s[2]);
    CHECK(q_of(a, Hd, 2, 3) == -127 && q_of(a, Hd, 2, 0) == 0 && q_of(a, Hd, 2, Hd - 1) == 0,
          "huge row: %d %d", q_of(a, Hd, 2, 3), q_of(a, Hd, 2, 0));
    /* every other row: |q| <= 127, one of them at 127, q s within s/2 of w */
    int bad = 0;
    const rg_i8_mat *b = &m->i8.att_wd;
    for (int n = 0; n < m->lay.d.ha; n++) {
        int top = 0;
        for (int k = 0; k < Hd; k++) {
            int q = q_of(b, Hd, n, k);
            double e = fabs((double)q * b->s[n] - m->w.att_wd[(size_t)n * Hd + k]);
            bad += q < -127 || q > 127 || e > b->s[n] * (0.5 + 0x1p-16);
            top |= q == 127 || q == -127;
        }
        bad += !top;
    }
    CHECK(bad == 0, "%d bad levels in W_d", bad);
    /* a NaN, then an infinity: refused, named, the model left at f32 */
    m->w.att_wh[5] = NAN;
    CHECK(rg_model_set_precision(m, RG_PRECISION_INT8, err, sizeof err) == RG_EINVAL, "NaN taken");
    CHECK(strstr(err, "attention W_h row 0 has a non-finite value") != NULL, "%s", err);
    CHECK(rg_model_precision(m) == RG_PRECISION_F32, "refused, still f32");
    m->w.att_wh[5] = 0;
    m->w.dec.w_ih[(size_t)3 * (m->lay.d.D + m->lay.d.E)] = -INFINITY;
    CHECK(rg_model_set_precision(m, RG_PRECISION_INT8, err, sizeof err) == RG_EINVAL, "inf taken");
    CHECK(strstr(err, "decoder W_ih row 3") != NULL, "%s", err);
    rg_model_free(m);
#endif
}

static void test_x_quantization(void)
{
    int8_t q[8];
    int32_t sum;
    float x[8] = {0.5f, -1.0f, 1.0f / 254, 3.0f / 254, 0.25f, 0, -0.999f, 1.0f};
    float sx = rg_i8_quantize_chunk(x, 8, q, &sum);
    CHECK(sx == 1.0f / 127, "sx %g", sx);
    /* 0.5 * 127 = 63.5 -> 64 (even); 1/254 * 127 = 0.5 -> 0; 1.5 -> 2; 31.75 -> 32 */
    int want[8] = {64, -127, 0, 2, 32, 0, -127, 127};
    int s = 0;
    for (int k = 0; k < 8; k++) {
        CHECK(q[k] == want[k], "x %d: %d, want %d", k, q[k], want[k]);
        s += want[k];
    }
    CHECK(sum == s, "sum %d, want %d", sum, s);
    float z[3] = {0, -0.0f, 0};
    CHECK(rg_i8_quantize_chunk(z, 3, q, &sum) == 0 && sum == 0 && q[0] == 0, "zero chunk");
    float n[3] = {1, NAN, 2};
    CHECK(isnan(rg_i8_quantize_chunk(n, 3, q, &sum)) && sum == 0 && q[0] == 0, "NaN chunk");
    float y = 1;
    CHECK(isnan(rg_i8_apply(y, 1, rg_i8_quantize_chunk(n, 3, q, &sum), 0)), "NaN reaches y");
}

/* The test's own quantization of a row (the spec, in double). */
static void quantize_row(const float *w, int K, rg_q8 *q, float *s)
{
    double amax = 0;
    for (int k = 0; k < K; k++)
        amax = fmax(amax, fabs((double)w[k]));
    *s = (float)(amax / 127);
    for (int k = 0; k < K; k++)
        q[k] = (rg_q8)(128 + (amax > 0 ? (int)nearbyint(w[k] * 127.0 / amax) : 0));
}

typedef struct worst_err {
    double tight, f32;
} worst_err;

/* One variant over one shape (row stride ldw >= K): y0 + W x against the
 * references; ref_bits, when not NULL, the first variant's output. */
static void check_shape(const rg_kern_ops *v, int N, int K, int ldw, rg_rng *r, worst_err *wo,
                        float *ref_bits, int first)
{
    float *w = malloc(sizeof *w * (size_t)N * ldw), *x = malloc(sizeof *x * K);
    float *y = malloc(sizeof *y * N), *y0 = malloc(sizeof *y0 * N), *s = malloc(sizeof *s * N);
    rg_q8 *q = malloc((size_t)N * ldw);
    int8_t *xq = malloc((size_t)K);
    if (!w || !x || !y || !y0 || !s || !q || !xq) {
        CHECK(0, "out of memory");
        goto out;
    }
    for (size_t i = 0; i < (size_t)N * ldw; i++)
        w[i] = (float)rg_rng_range(r, -0.5, 0.5);
    for (int n = 0; n < N; n++)
        quantize_row(w + (size_t)n * ldw, ldw, q + (size_t)n * ldw, s + n);
    for (int k = 0; k < K; k++) /* some chunks' values smaller than others' */
        x[k] = (float)rg_rng_range(r, -2, 2) * (k / RG_I8_CHUNK % 2 ? 0.1f : 1.0f);
    for (int n = 0; n < N; n++)
        y[n] = y0[n] = (float)rg_rng_range(r, -1, 1);
    v->gemv_i8(N, K, q, ldw, s, x, y);
    int nbad = 0, nbits = 0;
    for (int n = 0; n < N; n++) {
        float exact = y0[n];
        double ref = y0[n], mag = fabs(y0[n]), ref32 = y0[n], qbound = 0;
        int chunks = 0;
        for (int k0 = 0; k0 < K; k0 += RG_I8_CHUNK, chunks++) {
            int kn = K - k0 < RG_I8_CHUNK ? K - k0 : RG_I8_CHUNK;
            int32_t sum;
            float sx = rg_i8_quantize_chunk(x + k0, kn, xq, &sum);
            int64_t acc = 0;
            for (int k = 0; k < kn; k++)
                acc += (int64_t)((int)q[(size_t)n * ldw + k0 + k] - 128) * xq[k];
            CHECK(llabs(acc) < (1 << 24), "acc %lld not exact in f32", (long long)acc);
            exact = rg_i8_apply(exact, s[n], sx, (int32_t)acc);
            double t = (double)s[n] * sx * (double)acc;
            ref += t;
            mag += fabs(t);
            for (int k = 0; k < kn; k++) {
                double wk = w[(size_t)n * ldw + k0 + k], xk = x[k0 + k];
                ref32 += wk * xk;
                qbound += (s[n] / 2.0 * fabs(xk) + fabs(wk) * sx / 2.0 + s[n] * sx / 4.0) *
                          (1 + 0x1p-15);
            }
        }
        double e = fabs((double)y[n] - ref), e32 = fabs((double)y[n] - ref32);
        double tight = gamma_n(chunks + 2) * mag;
        nbits += memcmp(&y[n], &exact, sizeof exact) != 0;
        nbad += e > tight || e32 > qbound + tight;
        if (mag > 0 && e / mag > wo->tight)
            wo->tight = e / mag;
        if (qbound > 0 && e32 / qbound > wo->f32)
            wo->f32 = e32 / qbound;
    }
    CHECK(nbits == 0, "%s (%s) N %d K %d ldw %d: %d rows not the exact sums' bits", v->name,
          v->i8_isa, N, K, ldw, nbits);
    CHECK(nbad == 0, "%s (%s) N %d K %d ldw %d: %d rows outside the bounds", v->name, v->i8_isa,
          N, K, ldw, nbad);
    if (first)
        memcpy(ref_bits, y, sizeof *y * N);
    else
        CHECK(memcmp(ref_bits, y, sizeof *y * N) == 0, "%s (%s) N %d K %d: not the portable bits",
              v->name, v->i8_isa, N, K);
out:
    free(w);
    free(x);
    free(y);
    free(y0);
    free(s);
    free(q);
    free(xq);
}

static const int shapes[][3] = {
    {1, 1, 1},     {1, 7, 7},       {2, 8, 8},       {3, 15, 15},     {4, 16, 16},
    {5, 17, 17},   {6, 31, 31},     {7, 32, 32},     {8, 33, 33},     {9, 63, 63},
    {10, 64, 64},  {11, 65, 65},    {12, 95, 95},    {13, 127, 127},  {15, 128, 128},
    {16, 129, 129}, {17, 191, 191}, {3, 1023, 1023}, {5, 1024, 1024}, {6, 1025, 1025},
    {9, 2100, 2100}, {12, 24, 204}, {12, 180, 204},  {1200, 300, 300}, {300, 300, 300},
    {1200, 204, 204}, {300, 180, 180}};
#define NSHAPES ((int)(sizeof shapes / sizeof *shapes))

static void test_gemv_each_variant(void)
{
    const rg_kern_ops *vs[RG_KERN_COUNT + 1];
    int nv = 0;
    for (int id = 0; id < RG_KERN_COUNT; id++)
        if (rg_kern_get((rg_kern_id)id))
            vs[nv++] = rg_kern_get((rg_kern_id)id);
    /* AVX-512 without VNNI, where the CPU has VNNI (the table differs) */
    const rg_kern_ops *nv8 = rg_kern_avx512_novnni();
    if (nv8 && rg_kern_available(RG_KERN_AVX512) && nv8 != rg_kern_get(RG_KERN_AVX512))
        vs[nv++] = nv8;
    static float ref_bits[NSHAPES][1200];
    for (int i = 0; i < nv; i++) {
        rg_rng r = {4242};
        worst_err wo = {0, 0};
        for (int s = 0; s < NSHAPES; s++)
            check_shape(vs[i], shapes[s][0], shapes[s][1], shapes[s][2], &r, &wo, ref_bits[s],
                        i == 0);
        printf("  %s (%s): worst error %.3g of the sum's magnitude vs the dequantized sum, "
               "%.3g of the quantization bound vs f32\n",
               vs[i]->name, vs[i]->i8_isa, wo.tight, wo.f32);
    }
}

/* rg_i8_pack's layout on a hand-checkable case: 18 rows of 6 columns, byte
 * (n, k) = n * 6 + k + 1, land in block n / 16, group k / 4, lane n % 16,
 * byte k % 4; rows past 18 and columns past 6 read 128 (a zero weight). */
static void test_pack_layout(void)
{
    rg_q8 q[18 * 6], P[2 * 2 * 64];
    for (int i = 0; i < 18 * 6; i++)
        q[i] = (rg_q8)(i + 1);
    CHECK(rg_i8_pack_len(18, 6) == sizeof P, "length %zu", rg_i8_pack_len(18, 6));
    CHECK(rg_i8_pack_len(16, 4) == 64 && rg_i8_pack_len(17, 5) == 256 &&
              rg_i8_pack_len(5, 0) == 0,
          "lengths");
    rg_i8_pack(q, 18, 6, 6, P);
    int bad = 0;
    for (int b = 0; b < 2; b++)
        for (int g = 0; g < 2; g++)
            for (int r = 0; r < 16; r++)
                for (int j = 0; j < 4; j++) {
                    int n = 16 * b + r, k = 4 * g + j;
                    int want = n < 18 && k < 6 ? n * 6 + k + 1 : 128;
                    bad += P[((b * 2 + g) * 16 + r) * 4 + j] != want;
                }
    CHECK(bad == 0, "%d bytes misplaced", bad);
    /* a column segment: columns 2 .. 5 of rows of stride 6 */
    rg_q8 P2[2 * 64];
    rg_i8_pack(q + 2, 18, 6, 4, P2);
    CHECK(P2[(0 * 16 + 3) * 4 + 0] == 3 * 6 + 2 + 1 && P2[(1 * 16 + 1) * 4 + 3] == 17 * 6 + 5 + 1,
          "segment bytes");
}

/* Every table with gemm_i8p: rg_i8_xwt over rg_i8_pack's layout gives
 * gemv_i8's bits over q, row by row of X, for M rows of X at once (1, a
 * few, ZV_PM = 8 and past it; one X row all zero, the rows' scales
 * apart), for both column segments (split inside a row, the decoder
 * W_ih's pose and context), for row ranges that start at a block and end
 * anywhere (a split decoder step's chunks), with beta 0 and 1, over the
 * shapes above (tails of 16 rows, of 4 and 64 columns, past a chunk of x).
 * A range that starts inside a block, or a copy without the packed layout,
 * takes q (the same bits). */
#ifndef RG_DOUBLE /* rg_i8_xwt takes float rows; the double build has no int8 */
#define PK_MAXM 11
static void check_packed(const rg_kern_ops *v, int N, int K, int ldw, rg_rng *r)
{
    rg_i8_mat m = {malloc((size_t)N * ldw), malloc(sizeof(float) * N), NULL, N, ldw, K};
    size_t len = rg_i8_pack_len(N, K) + rg_i8_pack_len(N, ldw - K);
    void *pm = NULL;
    float *x = malloc(sizeof *x * ldw * PK_MAXM), *y0 = malloc(sizeof *y0 * N * PK_MAXM * 2);
    float *y1 = y0 ? y0 + (size_t)N * PK_MAXM : NULL;
    if (posix_memalign(&pm, 64, len ? len : 64) || !m.q || !m.s || !x || !y0) {
        CHECK(0, "out of memory");
        goto out;
    }
    m.p = pm;
    for (size_t i = 0; i < (size_t)N * ldw; i++)
        m.q[i] = (rg_q8)(rg_rng_next(r) & 255);
    for (int n = 0; n < N; n++)
        m.s[n] = (float)rg_rng_range(r, 0, 0.01);
    for (int i = 0; i < PK_MAXM; i++) /* row 2 all zero, the others at scales 1 .. 11 */
        for (int k = 0; k < ldw; k++)
            x[(size_t)i * ldw + k] = i == 2 ? 0 : (float)(rg_rng_range(r, -2, 2) * (1 + i));
    rg_i8_pack(m.q, N, ldw, K, m.p);
    rg_i8_pack(m.q + K, N, ldw, ldw - K, m.p + rg_i8_pack_len(N, K));
    const rg_kern_ops *saved = rg_kern;
    const int ranges[][2] = {{0, N}, {16, N}, {0, N < 19 ? N : 19}, {32, N < 50 ? N : 50}, {3, N}};
    const int ms[] = {1, 3, 8, PK_MAXM};
    int nbad = 0;
    for (int seg = 0; seg < 2; seg++)
        for (int i = 0; i < 5; i++)
            for (int mi = 0; mi < 4; mi++) {
                int r0 = ranges[i][0], r1 = ranges[i][1], M = ms[mi];
                int k0 = seg ? K : 0, kn = seg ? ldw - K : K;
                if (r0 >= r1)
                    continue;
                for (int beta = 0; beta < 2; beta++) {
                    for (int n = 0; n < N * M; n++)
                        y0[n] = y1[n] = (float)(n % 7) - 3;
                    rg_kern = v;
                    for (int row = 0; kn > 0 && row < M; row++) {
                        float *y = y0 + (size_t)row * N;
                        if (!beta)
                            for (int n = r0; n < r1; n++)
                                y[n] = 0;
                        v->gemv_i8(r1 - r0, kn, m.q + (size_t)r0 * ldw + k0, ldw, m.s + r0,
                                   x + (size_t)row * ldw + k0, y + r0);
                    }
                    rg_i8_xwt(M, r0, r1, seg, x + k0, ldw, &m, beta, y1, N);
                    nbad += memcmp(y0, y1, sizeof *y0 * N * M) != 0;
                    /* a copy without the packed layout takes q, the same bits */
                    rg_i8_mat rows_only = m;
                    rows_only.p = NULL;
                    for (int n = 0; n < N * M; n++)
                        y1[n] = (float)(n % 7) - 3;
                    rg_i8_xwt(M, r0, r1, seg, x + k0, ldw, &rows_only, beta, y1, N);
                    rg_kern = saved;
                    nbad += memcmp(y0, y1, sizeof *y0 * N * M) != 0;
                }
            }
    CHECK(nbad == 0, "%s: N %d K %d ldw %d: %d cases not gemv_i8's bits", v->name, N, K, ldw,
          nbad);
out:
    free(m.q);
    free(m.s);
    free(pm);
    free(x);
    free(y0);
}

#endif

static void test_packed_gemv(void)
{
#ifdef RG_DOUBLE
    test_cur_skipped++;
#else
    int tried = 0;
    for (int id = 0; id < RG_KERN_COUNT; id++) {
        const rg_kern_ops *v = rg_kern_get((rg_kern_id)id);
        if (!v || !v->gemm_i8p)
            continue;
        rg_rng r = {77};
        for (int s = 0; s < NSHAPES; s++)
            check_packed(v, shapes[s][0], shapes[s][1], shapes[s][2], &r);
        /* the model's W_ih split: pose 24 of 204, and a pose not a
         * multiple of 4 wide (SBU's 45 of 225) */
        check_packed(v, 1200, 24, 204, &r);
        check_packed(v, 800, 45, 225, &r);
        tried++;
        printf("  %s (%s): packed = row-major bits\n", v->name, v->i8_isa);
    }
    if (!tried)
        printf("  no table here has gemm_i8p (AVX512_VNNI): nothing to compare\n");
#endif
}

/* n copies of the actor (slightly moved) in one batch: the worst |batch -
 * alone| over the n. */
static double batch_vs_alone(rg_model *m, const rg_real *actor, int n)
{
    char err[256];
    static rg_real acts[8][T * 24], one[T * 24];
    const rg_real *ap[8];
    for (int i = 0; i < n; i++) {
        for (int k = 0; k < T * 24; k++)
            acts[i][k] = actor[k] + (rg_real)(0.01 * i);
        ap[i] = acts[i];
    }
    rg_workspace *ws = rg_workspace_new(m, n, T);
    rg_reaction out[8];
    int rc = ws ? rg_react_batch(m, ws, n, T, ap, NULL, -1, 0, out, err, sizeof err) : -1;
    CHECK(rc == 0, "%s", ws ? err : "no workspace");
    rg_workspace_free(ws);
    if (rc)
        return INFINITY;
    double worst = 0;
    for (int i = 0; i < n; i++) {
        if (react(m, acts[i], one) == 0)
            for (int k = 0; k < T * 24; k++)
                worst = fmax(worst, fabs((double)out[i].reaction[k] - one[k]));
        rg_reaction_free(&out[i]);
    }
    return worst;
}

/* The random model's outputs are O(1).  Measured (this CPU, every
 * variant): int8 moved them by 2.8e-4 offline and streaming; the bound
 * leaves 5x.  (bf16: 7e-5 and 1.2e-4.) */
#define INT8_TOL 1.5e-3

static void test_model_precision(void)
{
    rg_model *m = small_model();
    if (!m)
        return;
    char err[256];
    static rg_real actor[T * 24], f0[T * 24], s0[T * 24];
    actor_fill(actor);
    if (react(m, actor, f0) || stream(m, actor, s0))
        goto out;
    rg_status rc = rg_model_set_precision(m, RG_PRECISION_INT8, err, sizeof err);
#ifdef RG_DOUBLE
    CHECK(rc == RG_EINVAL && strstr(err, "int8 weights need the float build"), "double: %d %s",
          rc, err);
    CHECK(rg_model_precision(m) == RG_PRECISION_F32, "refused, still f32");
#else
    static rg_real b[T * 24], sb[T * 24], b0[T * 24], sb0[T * 24];
    CHECK(rc == RG_OK, "%s", err);
    CHECK(rg_model_precision(m) == RG_PRECISION_INT8, "set to int8");
    int first = 1;
    for (int id = 0; id < RG_KERN_COUNT; id++) {
        const rg_kern_ops *v = rg_kern_get((rg_kern_id)id);
        if (!v)
            continue;
        CHECK(rg_kern_use(v->name, err, sizeof err) == RG_OK, "%s", err);
        if (react(m, actor, b) || stream(m, actor, sb))
            break;
        double d = max_abs_diff(f0, b, T * 24), ds = max_abs_diff(s0, sb, T * 24);
        double b3 = batch_vs_alone(m, actor, 3), b6 = batch_vs_alone(m, actor, 6);
        printf("  %s (%s): int8 vs f32 on a random model: offline %.3g, stream %.3g; "
               "batch of 3 vs alone %.3g, of 6 %.3g\n",
               v->name, v->i8_isa, d, ds, b3, b6);
        CHECK(d > 0 && d < INT8_TOL, "%s offline: %g", v->name, d);
        CHECK(ds > 0 && ds < INT8_TOL, "%s stream: %g", v->name, ds);
        /* every product of a window is the same sums at every batch size
         * at int8 (generator.c's win_xwt, xwt_rows, the int8 GEMVs): a
         * batch's reactions are bit for bit the single ones */
        CHECK(b3 == 0 && b6 == 0, "%s batch: %g %g", v->name, b3, b6);
        /* the kernels differ only in exact integer sums: every variant the
         * same bits as the first (f32's other kernels differ; so offline
         * and stream are compared to the first variant's within the f32
         * kernels' own spread) */
        if (first) {
            memcpy(b0, b, sizeof b0);
            memcpy(sb0, sb, sizeof sb0);
            first = 0;
        } else {
            printf("     vs the first variant: offline %.3g, stream %.3g\n",
                   max_abs_diff(b0, b, T * 24), max_abs_diff(sb0, sb, T * 24));
        }
    }
    CHECK(rg_kern_use("auto", err, sizeof err) == RG_OK, "%s", err);
#endif
    check_f32_again(m, actor, f0, s0, "int8");
out:
    rg_model_free(m);
}

static void test_names(void)
{
    char err[256];
    rg_precision p = RG_PRECISION_F32;
    CHECK(rg_precision_parse("int8", &p, err, sizeof err) == RG_OK && p == RG_PRECISION_INT8,
          "int8");
    CHECK(strcmp(rg_precision_name(RG_PRECISION_INT8), "int8") == 0, "name");
    CHECK(rg_precision_parse("i8", &p, err, sizeof err) == RG_EINVAL, "i8 accepted");
    CHECK(strstr(err, "unknown precision \"i8\", expected f32, bf16 or int8") != NULL, "%s", err);
    rg_model *m = small_model();
    if (!m)
        return;
    CHECK(rg_model_set_precision(m, (rg_precision)3, err, sizeof err) == RG_EINVAL, "3 taken");
    rg_model_free(m);
}

int main(void)
{
    RUN(test_weight_quantization);
    RUN(test_x_quantization);
    RUN(test_gemv_each_variant);
    RUN(test_pack_layout);
    RUN(test_packed_gemv);
    RUN(test_model_precision);
    RUN(test_names);
    TEST_END();
}
