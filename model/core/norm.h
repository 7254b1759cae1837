/* norm.h -- standardization helpers (the frame itself is in react.h). */
#ifndef RG_NORM_H
#define RG_NORM_H

#include "react.h"

/* n rows of D values: (x - mean) / std, and back.  In and out may alias. */
void rg_standardize(int n, int D, const rg_real *mean, const rg_real *std, const rg_real *in,
                    rg_real *out);
void rg_destandardize(int n, int D, const rg_real *mean, const rg_real *std, const rg_real *in,
                      rg_real *out);
/* Per value, the mean and the std (floored at 1e-3, so that standardizing
 * by it never divides by 0) over rows of D values x [rows][D]: the
 * normalization statistics of a model's and of a classifier's windows. */
void rg_moments(const rg_real *x, size_t rows, int D, rg_real *mean, rg_real *std);
/* -1 naming what[t][j][c] of the first non-finite value of n (poses of J joints). */
int rg_check_finite(const rg_real *x, size_t n, const char *what, int J, char *err,
                    size_t errlen);

#endif
