/* ref_sum.h -- what the kernel tests (test_wgrad.c, test_xw.c) share: a
 * reference type wider than rg_real, the unit roundoff of rg_real and the
 * γ_n = n u / (1 − n u) bound of a sum of n products (Higham), and the
 * padding and sentinel that show a kernel writing past a row's values. */
#ifndef RG_REF_SUM_H
#define RG_REF_SUM_H

#include "react.h"

#include <float.h>

#ifdef RG_DOUBLE
typedef long double ref_t;
#define UNIT_ROUNDOFF (DBL_EPSILON / 2)
#else
typedef double ref_t;
#define UNIT_ROUNDOFF (FLT_EPSILON / 2)
#endif

static inline double gamma_n(int n) { return n * UNIT_ROUNDOFF / (1 - n * UNIT_ROUNDOFF); }

/* Padding of each row past its values, filled with SENTINEL. */
enum { PAD = 3 };
static const rg_real SENTINEL = (rg_real)12345.0;

#endif
