/* baselines.c -- mean pose, nearest neighbour, seeded linear and zero velocity. */
#include "baselines.h"
#include "blas.h"
#include "mathx.h"
#include "model.h"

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
        return rg_errorf(err, errlen, RG_ENOMEM, "out of memory");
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

void rg_baseline_smoothed(const rg_windows *test, double sigma, rg_real *pred)
{
    const int T = test->T, D = test->D, reach = (int)ceil(3 * sigma);
    const size_t per = (size_t)T * D;
    for (int w = 0; w < test->n; w++) {
        const rg_real *b = test->b + w * per;
        for (int t = 0; t < T; t++) {
            rg_real *out = pred + w * per + (size_t)t * D;
            double acc[3 * RG_MAX_JOINTS] = {0}, wsum = 0;
            for (int s = t - reach; s <= t + reach; s++) {
                if (s < 0 || s >= T)
                    continue;
                double g = exp(-(double)(s - t) * (s - t) / (2 * sigma * sigma));
                wsum += g;
                for (int i = 0; i < D; i++)
                    acc[i] += g * b[(size_t)s * D + i];
            }
            for (int i = 0; i < D; i++)
                out[i] = (rg_real)(acc[i] / wsum);
        }
    }
}

void rg_baseline_despiked(const rg_windows *test, rg_real *pred)
{
    const size_t per = (size_t)test->T * test->D;
    for (int w = 0; w < test->n; w++)
        rg_despike3(test->b + w * per, test->T, (size_t)test->D, pred + w * per);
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

/* Actor statistics of the training windows: per value mean and 1/std. */
static void actor_moments(const rg_windows *train, double *mean, double *inv_std)
{
    const int D = train->D;
    const size_t n = (size_t)train->n * train->T;
    for (int i = 0; i < D; i++) {
        double s = 0, s2 = 0;
        for (size_t r = 0; r < n; r++)
            s += train->a[r * D + i];
        mean[i] = s / n;
        for (size_t r = 0; r < n; r++)
            s2 += (train->a[r * D + i] - mean[i]) * (train->a[r * D + i] - mean[i]);
        inv_std[i] = 1.0 / fmax(sqrt(s2 / n), 1e-3);
    }
}

/* For each of q query rows of dim K (qa), the index of the nearest of the
 * n rows of xa (squared Euclidean distance), into best[q]. */
static int nearest_rows(const rg_real *xa, size_t n, const rg_real *qa, size_t q, int K,
                        size_t *best)
{
    enum { CHUNK = 128 };
    rg_real *xx = malloc(n * sizeof *xx), *dots = malloc(CHUNK * n * sizeof *dots);
    if (!xx || !dots) {
        free(xx);
        free(dots);
        return -1;
    }
    for (size_t r = 0; r < n; r++) {
        double s = 0;
        for (int i = 0; i < K; i++)
            s += (double)xa[r * K + i] * xa[r * K + i];
        xx[r] = (rg_real)s;
    }
    /* ‖q − x‖² = ‖q‖² + ‖x‖² − 2 q·x; ‖q‖² does not change the argmin. */
    for (size_t first = 0; first < q; first += CHUNK) {
        int m = q - first < CHUNK ? (int)(q - first) : CHUNK;
        rg_gemm(0, 1, m, (int)n, K, 1, qa + first * K, K, xa, K, 0, dots, (int)n);
        for (int i = 0; i < m; i++) {
            size_t b = 0;
            rg_real bd = FLT_MAX;
            for (size_t r = 0; r < n; r++) {
                rg_real dist = xx[r] - 2 * dots[(size_t)i * n + r];
                if (dist < bd) {
                    bd = dist;
                    b = r;
                }
            }
            best[first + i] = b;
        }
    }
    free(xx);
    free(dots);
    return 0;
}

/* The frame search of rg_baseline_nn; seeded: motion relative to the
 * neighbour's window start, added to the test window's first B pose. */
static int nn_frames(const rg_windows *train, const rg_windows *test, int seeded, rg_real *pred,
                     char *err, size_t errlen)
{
    const int D = train->D, T = train->T;
    const size_t n = (size_t)train->n * train->T, q = (size_t)test->n * test->T;
    double *mean = calloc(2 * (size_t)D, sizeof *mean), *inv_std = mean ? mean + D : NULL;
    rg_real *xa = malloc(n * D * sizeof *xa), *qa = malloc(q * D * sizeof *qa);
    size_t *best = malloc(q * sizeof *best);
    int rc = -1;
    if (!mean || !xa || !qa || !best) {
        rg_errorf(err, errlen, RG_ENOMEM,
                  "out of memory for the nearest-neighbour search (%zu frames)", n);
        goto done;
    }
    actor_moments(train, mean, inv_std);
    standardize_a(train, mean, inv_std, xa);
    standardize_a(test, mean, inv_std, qa);
    if (nearest_rows(xa, n, qa, q, D, best) < 0) {
        rg_errorf(err, errlen, RG_ENOMEM,
                  "out of memory for the nearest-neighbour search (%zu frames)", n);
        goto done;
    }
    for (size_t r = 0; r < q; r++) {
        rg_real *p = pred + r * D;
        memcpy(p, train->b + best[r] * D, D * sizeof *pred);
        if (!seeded)
            continue;
        const rg_real *own0 = train->b + (best[r] / T) * T * D,
                      *seed = test->b + (r / test->T) * test->T * D;
        for (int i = 0; i < D; i++)
            p[i] += seed[i] - own0[i];
    }
    rc = 0;
done:
    free(mean);
    free(xa);
    free(qa);
    free(best);
    return rc;
}

int rg_baseline_nn(const rg_windows *train, const rg_windows *test, rg_real *pred, char *err,
                   size_t errlen)
{
    return nn_frames(train, test, 0, pred, err, errlen);
}

int rg_baseline_nn_seeded(const rg_windows *train, const rg_windows *test, rg_real *pred,
                          char *err, size_t errlen)
{
    return nn_frames(train, test, 1, pred, err, errlen);
}

int rg_baseline_nn_seq(const rg_windows *train, const rg_windows *test, int seeded,
                       rg_real *pred, char *err, size_t errlen)
{
    const int D = train->D, T = train->T;
    const size_t per = (size_t)T * D;
    if (test->T != T)
        return rg_fail(err, errlen, "nearest neighbour sequence: windows of %d and %d frames", T,
                       test->T);
    double *mean = calloc(2 * (size_t)D, sizeof *mean), *inv_std = mean ? mean + D : NULL;
    rg_real *xa = malloc(train->n * per * sizeof *xa), *qa = malloc(test->n * per * sizeof *qa);
    size_t *best = malloc((size_t)test->n * sizeof *best);
    int rc = -1;
    if (!mean || !xa || !qa || !best) {
        rg_errorf(err, errlen, RG_ENOMEM,
                  "out of memory for the nearest-sequence search (%d windows)", train->n);
        goto done;
    }
    actor_moments(train, mean, inv_std);
    standardize_a(train, mean, inv_std, xa);
    standardize_a(test, mean, inv_std, qa);
    /* a window is one row of T·D values: the sum over its frames */
    if (nearest_rows(xa, (size_t)train->n, qa, (size_t)test->n, (int)per, best) < 0) {
        rg_errorf(err, errlen, RG_ENOMEM,
                  "out of memory for the nearest-sequence search (%d windows)", train->n);
        goto done;
    }
    for (int w = 0; w < test->n; w++) {
        const rg_real *src = train->b + best[w] * per, *seed = test->b + (size_t)w * per;
        rg_real *p = pred + (size_t)w * per;
        for (int t = 0; t < T; t++)
            for (int i = 0; i < D; i++)
                p[(size_t)t * D + i] = seeded ? src[(size_t)t * D + i] - src[i] + seed[i]
                                              : src[(size_t)t * D + i];
    }
    rc = 0;
done:
    free(mean);
    free(xa);
    free(qa);
    free(best);
    return rc;
}

/* LAPACK's Cholesky solve, from OpenBLAS (already linked for CBLAS; its
 * bundled LAPACK exports the Fortran symbols, Debian ships no lapacke.h
 * for it).  The trailing length is gfortran's hidden CHARACTER argument. */
void dposv_(const char *uplo, const int *n, const int *nrhs, double *a, const int *lda, double *b,
            const int *ldb, int *info, size_t uplo_len);

/* The regression's inputs at frame t of window i: the actor's motion
 * a_t - a_1.  (Adding a_t and a constant, which a frame-1 residual of zero
 * mostly cancels, scored 0.221 against 0.216 m on hh.)  With median, a_t is
 * the median of a_{t-2}, a_{t-1}, a_t (indices clamped at 0), as an
 * actor-median3 skip reads the actor (docs/model.md §3.5). */
static void linear_features(const rg_windows *w, int i, int t, int median, double *f)
{
    const int D = w->D;
    const rg_real *a = w->a + (size_t)i * w->T * D;
    const rg_real *a2 = a + (size_t)(t > 1 ? t - 2 : 0) * D, *a1 = a + (size_t)(t > 0 ? t - 1 : 0) * D,
                  *a0 = a + (size_t)t * D;
    for (int k = 0; k < D; k++)
        f[k] = (double)(median ? rg_median3(a2[k], a1[k], a0[k]) : a0[k]) - a[k];
}

/* The normal equations (X'X + lambda I) W = X'Y over every training frame,
 * solved in place: xtx [F][F] becomes its factor, xty [F][D] (column-major
 * for LAPACK: D right-hand sides of F values) becomes W. */
static int linear_fit(const rg_windows *train, double lambda, int median, double *xtx,
                      double *xty)
{
    const int D = train->D, F = D;
    double f[RG_MAX_JOINTS * 3];
    for (int i = 0; i < train->n; i++)
        for (int t = 0; t < train->T; t++) {
            const rg_real *b = train->b + (size_t)i * train->T * D;
            linear_features(train, i, t, median, f);
            for (int r = 0; r < F; r++) {
                for (int c = 0; c <= r; c++)
                    xtx[(size_t)c * F + r] += f[r] * f[c]; /* lower triangle */
                for (int k = 0; k < D; k++)
                    xty[(size_t)k * F + r] += f[r] * ((double)b[(size_t)t * D + k] - b[k]);
            }
        }
    for (int r = 0; r < F; r++)
        xtx[(size_t)r * F + r] += lambda;
    int info = 0;
    dposv_("L", &F, &D, xtx, &F, xty, &F, &info, 1);
    return info;
}

static int fit(const rg_windows *train, double lambda, int median, double *W, char *err,
               size_t errlen)
{
    const int D = train->D, F = D;
    if (D > 3 * RG_MAX_JOINTS)
        return rg_fail(err, errlen, "seeded linear: poses of %d values", D);
    if (!(lambda > 0))
        return rg_fail(err, errlen, "seeded linear: lambda %g is not positive", lambda);
    double *xtx = calloc((size_t)F * F, sizeof *xtx);
    if (!xtx)
        return rg_errorf(err, errlen, RG_ENOMEM, "out of memory for the linear baseline");
    memset(W, 0, (size_t)D * F * sizeof *W);
    int info = linear_fit(train, lambda, median, xtx, W);
    free(xtx);
    if (info != 0)
        return rg_fail(err, errlen, "seeded linear: the normal equations failed (LAPACK info %d)",
                       info);
    return 0;
}

int rg_baseline_linear_fit(const rg_windows *train, double lambda, double *W, char *err,
                           size_t errlen)
{
    return fit(train, lambda, 0, W, err, errlen);
}

int rg_baseline_linear_seeded(const rg_windows *train, const rg_windows *test, double lambda,
                              rg_real *pred, char *err, size_t errlen)
{
    const int D = train->D, F = D;
    if (test->D != D)
        return rg_fail(err, errlen, "seeded linear: poses of %d and %d values", D, test->D);
    double *w = malloc((size_t)F * D * sizeof *w), f[RG_MAX_JOINTS * 3];
    if (!w)
        return rg_errorf(err, errlen, RG_ENOMEM, "out of memory for the linear baseline");
    if (rg_baseline_linear_fit(train, lambda, w, err, errlen) < 0) {
        free(w);
        return -1;
    }
    for (int i = 0; i < test->n; i++) {
        const rg_real *seed = test->b + (size_t)i * test->T * D;
        for (int t = 0; t < test->T; t++) {
            linear_features(test, i, t, 0, f);
            rg_real *p = pred + ((size_t)i * test->T + t) * D;
            for (int k = 0; k < D; k++) {
                double s = seed[k];
                for (int r = 0; r < F; r++)
                    s += w[(size_t)k * F + r] * f[r];
                p[k] = (rg_real)s;
            }
        }
    }
    free(w);
    return 0;
}

int rg_baseline_skip_init(const rg_windows *train, double lambda, rg_model *m, char *err,
                          size_t errlen)
{
    const int D = m->lay.d.D;
    if (!m->w.out_skip)
        return rg_errorf(err, errlen, RG_EINVAL, "--skip-init: the model has no actor skip");
    if (train->D != D)
        return rg_fail(err, errlen, "--skip-init: poses of %d values, the model's %d", train->D, D);
    double *W = malloc((size_t)D * D * sizeof *W);
    if (!W)
        return rg_errorf(err, errlen, RG_ENOMEM, "out of memory for the skip's fit");
    if (fit(train, lambda, m->lay.d.skip_median, W, err, errlen) < 0) {
        free(W);
        return -1;
    }
    for (int i = 0; i < D; i++)
        for (int j = 0; j < D; j++)
            m->w.out_skip[(size_t)i * D + j] =
                (rg_real)(W[(size_t)i * D + j] * m->w.a_std[j] / m->w.b_std[i]);
    free(W);
    return 0;
}
