/* test_kernels.c -- every kernel variant this build and CPU have (kern.h)
 * against the portable one, forced one after another with rg_kern_use: each
 * kernel over lengths that hit every tail, then a whole rg_react at sizes
 * that are no multiple of 8 or 16.  The differences allowed are float
 * rounding: the vector tanh / sigmoid are within 5e-7 / 3e-7 of libm
 * (test_mathx.c), FMA and a different order of the sums change the last
 * bits.  Also REACTD_KERNELS's named errors. */
#include "kern.h"
#include "model.h"
#include "rng.h"
#include "test.h"

#include <stdlib.h>

#define NMAX 700

static rg_real in_k[NMAX], in_q[NMAX], in_v[NMAX], out_p[4][NMAX], out_x[4][NMAX];

static void fill(rg_rng *r, rg_real *x, int n, double lo, double hi)
{
    for (int i = 0; i < n; i++)
        x[i] = (rg_real)rg_rng_range(r, lo, hi);
}

static double max_abs_diff(const rg_real *a, const rg_real *b, int n)
{
    double w = 0;
    for (int i = 0; i < n; i++)
        w = fmax(w, fabs((double)a[i] - (double)b[i]));
    return w;
}

static void test_names(void)
{
    char err[256];
    CHECK(rg_kern_use("portable", err, sizeof err) == RG_OK, "%s", err);
    CHECK(rg_kern == rg_kern_portable(), "portable not in use");
    CHECK(rg_kern_use("sse9", err, sizeof err) == RG_EINVAL, "sse9 accepted");
    CHECK(strstr(err, "unknown variant \"sse9\"") != NULL, "message: %s", err);
    CHECK(rg_kern == rg_kern_portable(), "a refused name changed the kernels");
    for (int id = RG_KERN_AVX2; id < RG_KERN_COUNT; id++) {
        const char *name = id == RG_KERN_AVX2 ? "avx2" : "avx512";
        rg_status rc = rg_kern_use(name, err, sizeof err);
        if (rg_kern_available((rg_kern_id)id)) {
            CHECK(rc == RG_OK && strcmp(rg_kern->name, name) == 0, "%s: %s", name, err);
        } else {
            CHECK(rc == RG_EINVAL, "%s accepted where it is not available", name);
            CHECK(strstr(err, "not in this build") || strstr(err, "not supported by this CPU"),
                  "message: %s", err);
        }
    }
    CHECK(rg_kern_use("auto", err, sizeof err) == RG_OK, "%s", err);
    for (int id = RG_KERN_COUNT - 1; id >= 0; id--)
        if (rg_kern_available((rg_kern_id)id)) {
            CHECK(rg_kern == rg_kern_get((rg_kern_id)id), "auto chose %s", rg_kern->name);
            break;
        }
    printf("  kernels here: portable%s%s; auto: %s\n",
           rg_kern_available(RG_KERN_AVX2) ? ", avx2" : "",
           rg_kern_available(RG_KERN_AVX512) ? ", avx512" : "", rg_kern->name);
}

/* Each kernel of variant v against the portable one on the same inputs. */
static void check_variant(const rg_kern_ops *v)
{
    const rg_kern_ops *p = rg_kern_portable();
    static const int lens[] = {1, 3, 7, 8, 9, 15, 16, 17, 24, 31, 32, 33, 60, 180, 300, 301, 650};
    rg_rng r = {12345};
    for (size_t li = 0; li < sizeof lens / sizeof *lens; li++) {
        int n = lens[li];
        fill(&r, in_k, n, -6, 6);
        fill(&r, in_q, n, -2, 2);
        fill(&r, in_v, n, -1, 1);
        /* sigmoid and tanh, the values one past n untouched */
        for (int f = 0; f < 2; f++) {
            memcpy(out_p[0], in_k, sizeof in_k);
            memcpy(out_x[0], in_k, sizeof in_k);
            (f ? p->tanh_v : p->sigmoid_v)(out_p[0], n);
            (f ? v->tanh_v : v->sigmoid_v)(out_x[0], n);
            double d = max_abs_diff(out_p[0], out_x[0], n);
            CHECK(d <= 1e-6, "%s %s n %d: max difference %g", v->name, f ? "tanh" : "sigmoid", n, d);
            CHECK(out_x[0][n] == in_k[n], "%s wrote past n = %d", v->name, n);
        }
        /* the score: the sum of n terms of size <= 1 */
        double sp = (double)p->att_score(n, in_k, in_q, in_v);
        double sx = (double)v->att_score(n, in_k, in_q, in_v);
        CHECK(fabs(sp - sx) <= 1e-6 * n, "%s att_score n %d: %.9g vs %.9g", v->name, n, sp, sx);
        /* axpy and dot_axpy */
        memcpy(out_p[0], in_v, sizeof in_v);
        memcpy(out_x[0], in_v, sizeof in_v);
        p->axpy(n, (rg_real)0.37, in_k, out_p[0]);
        v->axpy(n, (rg_real)0.37, in_k, out_x[0]);
        CHECK(max_abs_diff(out_p[0], out_x[0], n + 1) <= 1e-6, "%s axpy n %d", v->name, n);
        double dp = (double)p->dot_axpy(n, in_q, in_k, (rg_real)-0.8, out_p[0]);
        double dx = (double)v->dot_axpy(n, in_q, in_k, (rg_real)-0.8, out_x[0]);
        CHECK(fabs(dp - dx) <= 2e-6 * n, "%s dot_axpy n %d: %.9g vs %.9g", v->name, n, dp, dx);
        CHECK(max_abs_diff(out_p[0], out_x[0], n + 1) <= 1e-5, "%s dot_axpy's axpy n %d",
              v->name, n);
        /* the score's backward: dv, dk, dq accumulate */
        for (int a = 1; a < 4; a++) {
            fill(&r, out_p[a], n + 1, -1, 1);
            memcpy(out_x[a], out_p[a], sizeof out_p[a]);
        }
        p->score_backward(n, in_k, in_q, in_v, (rg_real)0.6, out_p[1], out_p[2], out_p[3]);
        v->score_backward(n, in_k, in_q, in_v, (rg_real)0.6, out_x[1], out_x[2], out_x[3]);
        for (int a = 1; a < 4; a++) {
            double d = max_abs_diff(out_p[a], out_x[a], n + 1);
            CHECK(d <= 2e-6, "%s score_backward output %d n %d: %g", v->name, a, n, d);
        }
    }
}

/* The LSTM cell's backward: the same bits as the portable one (no sum, no
 * FMA: every value is the same products in the same order), with and
 * without c_prev, and nothing written past each part of 4H. */
static void check_cell_backward(const rg_kern_ops *v)
{
    const rg_kern_ops *p = rg_kern_portable();
    static const int hs[] = {1, 5, 15, 16, 17, 33, 60, 128, 150, 300};
    static rg_real gates[4 * NMAX], cp[NMAX], dh[NMAX], dc[2][NMAX], dz[2][4 * NMAX];
    rg_rng r = {777};
    for (size_t hi = 0; hi < sizeof hs / sizeof *hs; hi++) {
        int H = hs[hi];
        for (int first = 0; first < 2; first++) {
            fill(&r, gates, 4 * H, 0.01, 0.99);        /* i, f, o sigmoids */
            fill(&r, gates + 2 * H, H, -0.99, 0.99);   /* g a tanh */
            fill(&r, cp, H, -2, 2);
            fill(&r, dh, H, -1, 1);
            fill(&r, dc[0], H + 1, -1, 1);
            fill(&r, dz[0], 4 * H + 1, -0.99, 0.99);   /* the o part: tanh(c) */
            memcpy(dc[1], dc[0], sizeof dc[0]);
            memcpy(dz[1], dz[0], sizeof dz[0]);
            p->lstm_cell_backward(H, gates, first ? NULL : cp, dh, dc[0], dz[0]);
            v->lstm_cell_backward(H, gates, first ? NULL : cp, dh, dc[1], dz[1]);
            CHECK(memcmp(dc[0], dc[1], sizeof(rg_real) * (H + 1)) == 0,
                  "%s lstm_cell_backward dc H %d%s: not the portable bits", v->name, H,
                  first ? " (first step)" : "");
            CHECK(memcmp(dz[0], dz[1], sizeof(rg_real) * (4 * H + 1)) == 0,
                  "%s lstm_cell_backward dz H %d%s: not the portable bits", v->name, H,
                  first ? " (first step)" : "");
            if (first)
                for (int j = 0; j < H; j++)
                    CHECK(dz[1][H + j] == 0, "%s: the forget gate's gradient at the first step",
                          v->name);
        }
    }
}

/* One hand-worked value of the portable cell backward (docs/model.md §3):
 * i = 0.5, f = 0.25, g = 0.5, o = 0.5, tanh(c) = 0.5, c_prev = 2, dh = 1,
 * dc = 0.25: dct = 0.25 + 1 * 0.5 * 0.75 = 0.625; dz_i = 0.625 * 0.5 * 0.5
 * * 0.5 = 0.078125; dz_f = 0.625 * 2 * 0.25 * 0.75 = 0.234375; dz_g =
 * 0.625 * 0.5 * 0.75 = 0.234375; dz_o = 1 * 0.5 * 0.5 * 0.5 = 0.125; dc_prev
 * = 0.625 * 0.25 = 0.15625 (all exact in binary). */
static void test_cell_backward_value(void)
{
    rg_real gates[4] = {0.5, 0.25, 0.5, 0.5}, cp = 2, dh = 1, dc = 0.25;
    rg_real dz[4] = {0, 0, 0, 0.5};
    rg_kern_portable()->lstm_cell_backward(1, gates, &cp, &dh, &dc, dz);
    CHECK(dz[0] == (rg_real)0.078125 && dz[1] == (rg_real)0.234375 &&
              dz[2] == (rg_real)0.234375 && dz[3] == (rg_real)0.125 && dc == (rg_real)0.15625,
          "cell backward: dz %g %g %g %g dc %g", (double)dz[0], (double)dz[1], (double)dz[2],
          (double)dz[3], (double)dc);
}

static void test_each_kernel(void)
{
    int checked = 0;
    for (int id = RG_KERN_AVX2; id < RG_KERN_COUNT; id++)
        if (rg_kern_available((rg_kern_id)id)) {
            check_variant(rg_kern_get((rg_kern_id)id));
            check_cell_backward(rg_kern_get((rg_kern_id)id));
            checked++;
        }
    if (!checked)
        test_cur_skipped++; /* a portable-only build or CPU: nothing to compare */
}

/* rg_react of one random model under a variant; reaction and attention out. */
static void react_with(const char *variant, rg_model *m, int T, const rg_real *actor,
                       rg_real *reaction, rg_real *attention, rg_real *probs)
{
    char err[256];
    CHECK(rg_kern_use(variant, err, sizeof err) == RG_OK, "%s", err);
    rg_workspace *ws = rg_workspace_new(m, 1, T);
    rg_reaction out;
    int rc = rg_react(m, ws, T, actor, NULL, -1, RG_WANT_CLASSES | RG_WANT_ATTENTION, &out, err,
                      sizeof err);
    CHECK(rc == 0, "%s: %s", variant, err);
    if (rc == 0) {
        memcpy(reaction, out.reaction, sizeof(rg_real) * T * 24);
        memcpy(attention, out.attention, sizeof(rg_real) * T * T);
        memcpy(probs, out.probabilities, sizeof(rg_real) * 5);
        rg_reaction_free(&out);
    }
    rg_workspace_free(ws);
}

static void test_react_each_variant(void)
{
    static const char *classes[] = {"waving", "shaking", "rocket", "parachute"};
    /* sizes that leave tails at 8 and 16 lanes */
    rg_config c = {.n_classes = 4, .he = 13, .ha = 37, .hd = 45, .hdisc = 11,
                   .attention = RG_ATT_OFFLINE, .start = RG_START_ZERO, .fps = 30};
    char err[256];
    rg_model *m = rg_model_init(rg_skeleton_builtin("hh8"), classes, &c, 5, err, sizeof err);
    CHECK(m != NULL, "%s", err);
    if (!m)
        return;
    enum { T = 29 };
    static rg_real actor[T * 24], rp[T * 24], ap[T * T], pp[5], rx[T * 24], ax[T * T], px[5];
    rg_rng r = {99};
    for (int t = 0; t < T; t++)
        for (int j = 0; j < 24; j++)
            actor[t * 24 + j] = (rg_real)((j % 3 == 1 ? 1.0 : 0.0) + 0.2 * sin(0.3 * t + j) +
                                          rg_rng_range(&r, -0.05, 0.05));
    react_with("portable", m, T, actor, rp, ap, pp);
    int checked = 0;
    for (int id = RG_KERN_AVX2; id < RG_KERN_COUNT; id++) {
        const rg_kern_ops *v = rg_kern_get((rg_kern_id)id);
        if (!v)
            continue;
        react_with(v->name, m, T, actor, rx, ax, px);
        double dr = max_abs_diff(rp, rx, T * 24), da = max_abs_diff(ap, ax, T * T),
               dp = max_abs_diff(pp, px, 5);
        printf("  %s vs portable: reaction %.3g, attention %.3g, probabilities %.3g\n", v->name,
               dr, da, dp);
        CHECK(dr <= 1e-5 && da <= 1e-5 && dp <= 1e-5, "%s: reaction %g, attention %g, probs %g",
              v->name, dr, da, dp);
        checked++;
    }
    CHECK(rg_kern_use("auto", err, sizeof err) == RG_OK, "%s", err);
    rg_model_free(m);
    if (!checked)
        test_cur_skipped++;
}

int main(void)
{
    RUN(test_names);
    RUN(test_each_kernel);
    RUN(test_cell_backward_value);
    RUN(test_react_each_variant);
    TEST_END();
}
