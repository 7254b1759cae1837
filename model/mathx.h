/* mathx.h -- elementwise nonlinearities in rg_real precision. */
#ifndef RG_MATHX_H
#define RG_MATHX_H

#include "react.h"

#include <math.h>

#ifdef RG_DOUBLE
#define rg_tanh tanh
#define rg_exp exp
#define rg_sqrt sqrt
#define rg_log log
#define rg_fabs fabs
#else
#define rg_tanh tanhf
#define rg_exp expf
#define rg_sqrt sqrtf
#define rg_log logf
#define rg_fabs fabsf
#endif

static inline rg_real rg_sigmoid(rg_real x) { return 1 / (1 + rg_exp(-x)); }

static inline void rg_sigmoid_v(rg_real *x, int n)
{
    for (int i = 0; i < n; i++)
        x[i] = rg_sigmoid(x[i]);
}

static inline void rg_tanh_v(rg_real *x, int n)
{
    for (int i = 0; i < n; i++)
        x[i] = rg_tanh(x[i]);
}

/* p = softmax(logits), n values; p may alias logits. */
static inline void rg_softmax(const rg_real *logits, int n, rg_real *p)
{
    rg_real mx = logits[0], sum = 0;
    for (int i = 1; i < n; i++)
        if (logits[i] > mx)
            mx = logits[i];
    for (int i = 0; i < n; i++)
        sum += (p[i] = rg_exp(logits[i] - mx));
    for (int i = 0; i < n; i++)
        p[i] /= sum;
}

#endif
