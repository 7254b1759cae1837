/* baselines.c -- mean pose, nearest neighbour and zero velocity. */
#include "baselines.h"
#include "blas.h"

#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

int rg_baseline_mean(const rg_windows *train, const rg_windows *test, rg_real *pred, char *err,
                     size_t errlen)
{
    const int D = train->D;
    size_t rows = (size_t)train->n * train->T;
    double *mean = calloc((size_t)D, sizeof *mean);
    if (!mean)
        return rg_fail(err, errlen, "out of memory");
    for (size_t r = 0; r < rows; r++)
        for (int i = 0; i < D; i++)
            mean[i] += train->b[r * D + i];
    size_t out = (size_t)test->n * test->T;
    for (size_t r = 0; r < out; r++)
        for (int i = 0; i < D; i++)
            pred[r * D + i] = (rg_real)(mean[i] / rows);
    free(mean);
    return 0;
}

void rg_baseline_still(const rg_windows *test, rg_real *pred)
{
    const size_t per = (size_t)test->T * test->D;
    for (int w = 0; w < test->n; w++)
        for (int t = 0; t < test->T; t++)
            memcpy(pred + w * per + (size_t)t * test->D, test->b + w * per,
                   test->D * sizeof *pred);
}

/* Actor features standardized with the training mean and std. */
static void standardize_a(const rg_windows *w, const double *mean, const double *inv_std,
                          rg_real *out)
{
    size_t rows = (size_t)w->n * w->T;
    for (size_t r = 0; r < rows; r++)
        for (int i = 0; i < w->D; i++)
            out[r * w->D + i] = (rg_real)((w->a[r * w->D + i] - mean[i]) * inv_std[i]);
}

int rg_baseline_nn(const rg_windows *train, const rg_windows *test, rg_real *pred, char *err,
                   size_t errlen)
{
    enum { CHUNK = 128 };
    const int D = train->D;
    const size_t n = (size_t)train->n * train->T, q = (size_t)test->n * test->T;
    double *mean = calloc(2 * (size_t)D, sizeof *mean), *inv_std = mean ? mean + D : NULL;
    rg_real *xa = malloc(n * D * sizeof *xa), *qa = malloc(q * D * sizeof *qa);
    rg_real *xx = malloc(n * sizeof *xx), *dots = malloc(CHUNK * n * sizeof *dots);
    int rc = -1;
    if (!mean || !xa || !qa || !xx || !dots) {
        rg_fail(err, errlen, "out of memory for the nearest-neighbour search (%zu frames)", n);
        goto done;
    }
    for (int i = 0; i < D; i++) {
        double s = 0, s2 = 0;
        for (size_t r = 0; r < n; r++)
            s += train->a[r * D + i];
        mean[i] = s / n;
        for (size_t r = 0; r < n; r++)
            s2 += (train->a[r * D + i] - mean[i]) * (train->a[r * D + i] - mean[i]);
        inv_std[i] = 1.0 / fmax(sqrt(s2 / n), 1e-3);
    }
    standardize_a(train, mean, inv_std, xa);
    standardize_a(test, mean, inv_std, qa);
    for (size_t r = 0; r < n; r++) {
        double s = 0;
        for (int i = 0; i < D; i++)
            s += (double)xa[r * D + i] * xa[r * D + i];
        xx[r] = (rg_real)s;
    }
    /* ‖q − x‖² = ‖q‖² + ‖x‖² − 2 q·x; ‖q‖² does not change the argmin. */
    for (size_t first = 0; first < q; first += CHUNK) {
        int m = q - first < CHUNK ? (int)(q - first) : CHUNK;
        rg_gemm(0, 1, m, (int)n, D, 1, qa + first * D, D, xa, D, 0, dots, (int)n);
        for (int i = 0; i < m; i++) {
            size_t best = 0;
            rg_real bd = FLT_MAX;
            for (size_t r = 0; r < n; r++) {
                rg_real dist = xx[r] - 2 * dots[(size_t)i * n + r];
                if (dist < bd) {
                    bd = dist;
                    best = r;
                }
            }
            memcpy(pred + (first + i) * D, train->b + best * D, D * sizeof *pred);
        }
    }
    rc = 0;
done:
    free(mean);
    free(xa);
    free(qa);
    free(xx);
    free(dots);
    return rc;
}
