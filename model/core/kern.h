/* kern.h -- the vector kernels, one table per instruction set, chosen once
 * at run time (kern.c).
 *
 * The hot elementwise and attention loops exist three times: portable C
 * (kern.c, any CPU and the double build), AVX2 + FMA (kern_avx2.c) and
 * AVX-512F (kern_avx512.c), each variant file compiled with its own target
 * flags by the Makefile, so that the rest of the library is built for the
 * architecture's baseline and one binary runs on any x86-64.  rg_kern points
 * at the table in use: the best one the CPU has (__builtin_cpu_supports), or
 * the one REACTD_KERNELS names (portable, avx2, avx512; auto or empty: the
 * best).  Every table gives the same results as the portable one up to float
 * rounding (tests/unit/test_kernels.c). */
#ifndef RG_KERN_H
#define RG_KERN_H

#include "react.h"

#include <stddef.h>

typedef enum rg_kern_id {
    RG_KERN_PORTABLE,
    RG_KERN_AVX2,
    RG_KERN_AVX512,
    RG_KERN_COUNT
} rg_kern_id;

typedef struct rg_kern_ops {
    const char *name; /* "portable", "avx2", "avx512": REACTD_KERNELS's values */
    /* x[i] = sigmoid(x[i]) / tanh(x[i]) in place over n values */
    void (*sigmoid_v)(rg_real *x, int n);
    void (*tanh_v)(rg_real *x, int n);
    /* attention's score of key row k against query q: v · tanh(k + q) */
    rg_real (*att_score)(int Ha, const rg_real *k, const rg_real *q, const rg_real *v);
    /* y[i] += a x[i] */
    void (*axpy)(int n, rg_real a, const rg_real *x, rg_real *y);
    /* returns dr · h over n values; dh += al dr */
    rg_real (*dot_axpy)(int n, const rg_real *dr, const rg_real *h, rg_real al, rg_real *dh);
    /* the score's backward for one key row, tanh recomputed:
     * a = tanh(k + q); dv += ds a; dpre = ds v (1 - a^2); dk += dpre; dq += dpre */
    void (*score_backward)(int Ha, const rg_real *k, const rg_real *q, const rg_real *v,
                           rg_real ds, rg_real *dv, rg_real *dk, rg_real *dq);
} rg_kern_ops;

/* The table in use; the portable one until rg_kernels_init (react.h) runs.
 * Written only by rg_kernels_init (once) and rg_kern_use. */
extern const rg_kern_ops *rg_kern;

/* In place over n values, by the kernels in use: libm in the portable ones
 * (and always in the double build, for the gradient checks). */
static inline void rg_sigmoid_v(rg_real *x, int n) { rg_kern->sigmoid_v(x, n); }
static inline void rg_tanh_v(rg_real *x, int n) { rg_kern->tanh_v(x, n); }

/* The variants this build has: NULL where its file was compiled without
 * the target flags (a non-x86 machine, `make portable`, the double build). */
const rg_kern_ops *rg_kern_portable(void);
const rg_kern_ops *rg_kern_avx2(void);
const rg_kern_ops *rg_kern_avx512(void);

/* The variant named name ("portable", "avx2", "avx512", or "auto" for the
 * best the CPU has) as rg_kern: RG_EINVAL with a message for an unknown
 * name, one this build lacks, or one the CPU lacks.  For tests and for
 * rg_kernels_init; not for use while other threads run kernels. */
rg_status rg_kern_use(const char *name, char *err, size_t errlen);
/* Whether this build has variant id and the CPU runs it. */
int rg_kern_available(rg_kern_id id);
/* The table of variant id, or NULL when !rg_kern_available(id). */
const rg_kern_ops *rg_kern_get(rg_kern_id id);

#endif
