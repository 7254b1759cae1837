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
/* The same search with B's motion instead of its pose (for seeded models,
 * which are given B's first pose): the neighbour's reactor frame minus the
 * first frame of its own window, added to the test window's first B pose. */
int rg_baseline_nn_seeded(const rg_windows *train, const rg_windows *test, rg_real *pred,
                          char *err, size_t errlen);
/* Nearest neighbour sequence: for each test window, the training window
 * whose whole actor sequence is nearest (summed squared distance of the
 * standardized frames); its B window as it is, or (seeded) its B motion
 * relative to its first frame added to the test window's first B pose. */
int rg_baseline_nn_seq(const rg_windows *train, const rg_windows *test, int seeded,
                       rg_real *pred, char *err, size_t errlen);
/* Seeded linear (for seeded and online models): B's motion from its first
 * pose as a ridge regression, fitted on the training windows, of the
 * actor's motion at the same frame: b_t - b_1 = W (a_t - a_1), W
 * minimizing the squared error + lambda |W|^2.  It sees no frame after t,
 * so an online model can match it.  lambda in m^2. */
int rg_baseline_linear_seeded(const rg_windows *train, const rg_windows *test, double lambda,
                              rg_real *pred, char *err, size_t errlen);
/* Its fit alone: W [D][D] (row i: output value i), in the windows' units.
 * The warm start of an actor-skip model (reactgan train --skip-init). */
int rg_baseline_linear_fit(const rg_windows *train, double lambda, double *W, char *err,
                           size_t errlen);
/* The actor skip's warm start (docs/model.md §3.5): S of m set to that fit
 * on train (canonical metres, not standardized) in m's standardized units,
 * S_ij = W_ij a_std_j / b_std_i, so that with a zero output layer the model
 * answers as the seeded linear baseline.  For an actor-median3 skip the fit
 * reads the actor through the same median, so that the start is that
 * baseline on the skip's view of the actor.  m's normalization must be set;
 * RG_EINVAL when m has no skip. */
int rg_baseline_skip_init(const rg_windows *train, double lambda, rg_model *m, char *err,
                          size_t errlen);
/* Zero velocity (for seeded models): B's first pose held still. */
void rg_baseline_still(const rg_windows *test, rg_real *pred);
/* A reference, not a predictor: the real B of each test window low-passed
 * by a Gaussian of sigma frames (truncated at 3 sigma and at the window's
 * ends, renormalized).  It shows what a reactor that moved exactly like the
 * real one, but without the sensor's frame-to-frame noise, scores on the
 * speed and jitter measures. */
void rg_baseline_smoothed(const rg_windows *test, double sigma, rg_real *pred);
/* A reference, not a predictor: the real B of each test window through a
 * 3-frame median, coordinate by coordinate (the window's first and last
 * frames kept).  A one-frame tracking glitch goes and a hand's wave keeps
 * its shape, which the Gaussian above flattens: the speed its motion has
 * without the sensor's one-frame jumps. */
void rg_baseline_despiked(const rg_windows *test, rg_real *pred);

#endif
