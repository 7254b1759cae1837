/* baselines.h -- the simple predictors the generator is measured against
 * (reactgan eval): all take canonical windows in metres and write
 * predictions of B, [n][T][D] canonical metres, for every test window. */
#ifndef RG_BASELINES_H
#define RG_BASELINES_H

#include "windows.h"

/* B's mean pose over the training windows, at every frame. */
int rg_baseline_mean(const rg_windows *train, const rg_windows *test, rg_real *pred, char *err,
                     size_t errlen);
/* Nearest neighbour (the paper's NN baseline): for each actor frame, the
 * reactor frame paired with the nearest training actor frame, distances on
 * actor features standardized with the training statistics. */
int rg_baseline_nn(const rg_windows *train, const rg_windows *test, rg_real *pred, char *err,
                   size_t errlen);
/* Zero velocity (for seeded models): B's first pose held still. */
void rg_baseline_still(const rg_windows *test, rg_real *pred);

#endif
