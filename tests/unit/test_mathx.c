/* test_mathx.c -- the vector exp/tanh/sigmoid of mathx.h against libm in
 * double precision, over a dense grid and the extremes, under every kernel
 * variant this build and CPU have (kern.h: AVX-512, AVX2, portable; the
 * double build has libm itself only). */
#include "kern.h"
#include "mathx.h"
#include "test.h"

#include <float.h>

#define N_GRID 200001

/* x over [-lo, lo], dense near 0 where tanh and sigmoid bend, plus the
 * values the clamps and overflows meet. */
static int grid(rg_real *x, double lo)
{
    int n = 0;
    for (int i = 0; i < N_GRID; i++) {
        double u = -1 + 2.0 * i / (N_GRID - 1);
        x[n++] = (rg_real)(lo * u * u * u);
    }
    static const double edge[] = {0, -0.0, 1e-30, -1e-30, 1e-7, -1e-7, 44, -44, 87, -87, 88,
                                  -88, 89, -89, 1e4, -1e4, FLT_MAX, -FLT_MAX};
    for (size_t i = 0; i < sizeof edge / sizeof *edge; i++)
        x[n++] = (rg_real)edge[i];
    return n;
}

static rg_real xs[N_GRID + 32], ys[N_GRID + 32];

static double tanh_err(double x, double y) { return fabs(y - tanh(x)); }

/* relative; where the true value underflows, 0 or near it is right */
static double sigmoid_err(double x, double y)
{
    double want = 1 / (1 + exp(-x));
    if (want < 1e-37)
        return fabs(y) < 1e-37 ? 0 : 1;
    return fabs(y - want) / want;
}

/* f over the grid: the largest err(x, f(x)), and every f(x) in [lo, hi]. */
static double worst_error(void (*f)(rg_real *, int), double (*err)(double, double), double lo,
                          double hi, double *at)
{
    int n = grid(xs, 100);
    memcpy(ys, xs, (size_t)n * sizeof *ys);
    f(ys, n);
    double worst = 0;
    for (int i = 0; i < n; i++) {
        double e = err((double)xs[i], (double)ys[i]);
        if (!(e <= worst)) {
            worst = e;
            *at = (double)xs[i];
        }
        CHECK(ys[i] >= lo && ys[i] <= hi, "f(%g) = %g", (double)xs[i], (double)ys[i]);
    }
    return worst;
}

static void test_tanh(void)
{
    double at = 0, worst = worst_error(rg_tanh_v, tanh_err, -1, 1, &at);
    CHECK(worst <= 5e-7, "max |tanh error| %.3g at x = %.9g", worst, at);
    /* odd: the sign follows x */
    int n = grid(xs, 100);
    memcpy(ys, xs, (size_t)n * sizeof *ys);
    rg_tanh_v(ys, n);
    for (int i = 0; i < n; i++)
        CHECK(!signbit(ys[i]) == !signbit(xs[i]) || ys[i] == 0, "tanh(%g) = %g has the wrong sign",
              (double)xs[i], (double)ys[i]);
}

static void test_sigmoid(void)
{
    double at = 0, worst = worst_error(rg_sigmoid_v, sigmoid_err, 0, 1, &at);
    CHECK(worst <= 3e-7, "max relative sigmoid error %.3g at x = %.9g", worst, at);
}

/* The LSTM cell relies on sigmoid(0) = 1/2 and tanh(0) = 0 being exact
 * enough that a zero state stays put. */
static void test_fixed_points(void)
{
    rg_real z[16] = {0};
    rg_tanh_v(z, 16);
    for (int i = 0; i < 16; i++)
        CHECK(fabs((double)z[i]) <= 1e-7, "tanh(0) = %g", (double)z[i]);
    for (int i = 0; i < 16; i++)
        z[i] = 0;
    rg_sigmoid_v(z, 16);
    for (int i = 0; i < 16; i++)
        CHECK(fabs((double)z[i] - 0.5) <= 1e-7, "sigmoid(0) = %g", (double)z[i]);
}

int main(void)
{
    for (int id = 0; id < RG_KERN_COUNT; id++) {
        const rg_kern_ops *k = rg_kern_get((rg_kern_id)id);
        if (!k)
            continue;
        rg_kern = k;
        printf("kernels %s\n", k->name);
        RUN(test_tanh);
        RUN(test_sigmoid);
        RUN(test_fixed_points);
    }
    TEST_END();
}
