/* windows.h -- training windows: fixed-length pieces of the sequences of a
 * dataset, each put in its own canonical frame (fixed by A's first pose in
 * the window, docs/model.md §2), and the normalization statistics of a set
 * of windows (means, stds floored at 1e-3, B's mean bone lengths). */
#ifndef RG_WINDOWS_H
#define RG_WINDOWS_H

#include "data.h"
#include "model.h"

typedef struct rg_windows {
    int n, T, D;
    rg_real *a, *b; /* [n][T][D] canonical metres, later standardized in place */
    int *label;     /* [n] */
    int *seq;       /* [n] index of the sequence in the dataset */
    int *start;     /* [n] first frame in that sequence */
} rg_windows;

/* Windows of T frames every stride frames from the sequences whose subject
 * passes keep(subject) (keep NULL: all).  Errors name the file: a sequence
 * shorter than the window, a degenerate first pose, a class with no window. */
int rg_windows_make(const rg_dataset *ds, int T, int stride, int (*keep)(int subject, void *ctx),
                    void *ctx, rg_windows *out, char *err, size_t errlen);
void rg_windows_free(rg_windows *w);

/* Set m's norm.* tensors from the (canonical, not yet standardized) windows. */
void rg_windows_stats(const rg_windows *w, const rg_skeleton *s, rg_model *m);
/* Standardize a and b in place with m's statistics. */
void rg_windows_standardize(rg_windows *w, const rg_model *m);
/* Window-major [.][T][D] windows first..first+n of src into time-major
 * [K + T][n][D] dst, the first K rows copies of each window's frame 0: the
 * generator's actor input with a pre-roll of K (rg_model_set_preroll; K = 0:
 * the plain reordering). */
void rg_windows_time_major(const rg_real *src, int first, int n, int T, int K, int D,
                           rg_real *dst);

#endif
