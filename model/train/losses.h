/* losses.h -- the loss terms of docs/model.md §5 and their gradients.
 *
 * Every term is summed over the frames (and joints or values) of a window;
 * callers average over the batch.  Functions that take dx add scale times
 * the gradient of the term into dx, so weights and the 1/B of the batch
 * mean fold into scale.  Poses are time-major [T][B][D] standardized
 * features, as the generator produces them. */
#ifndef RG_LOSSES_H
#define RG_LOSSES_H

#include "params.h"

/* Binary cross-entropy of sigmoid(z) against target y; *dz = sigmoid(z) - y. */
double loss_bce_logits(rg_real z, rg_real y, rg_real *dz);
/* Cross-entropy of softmax(logits[n]) against class y; dlogits = p - onehot. */
double loss_ce(const rg_real *logits, int n, int y, rg_real *dlogits);

/* L_skl: Σ_t Σ_bones | ‖q[c] − q[p]‖ − bone_ref |, q de-standardized with
 * b_mean / b_std.  Returns the sum over all B windows. */
double loss_bone(const rg_dims *d, const rg_weights *w, int B, int T, const rg_real *x,
                 rg_real scale, rg_real *dx);

typedef struct loss_con_cfg {
    int delta, k;  /* Δ and k of eq. 11: defaults 1 and 5 */
    double lambda; /* default 0.1 */
} loss_con_cfg;

/* L_con: Σ_t | ‖x_{t+Δ} − x_t‖² − ‖x_{t+kΔ} − x_t‖² + λ | over t + kΔ < T. */
double loss_continuity(const rg_dims *d, const loss_con_cfg *c, int B, int T, const rg_real *x,
                       rg_real scale, rg_real *dx);

/* L_1: Σ | x − target |. */
double loss_l1(const rg_dims *d, int B, int T, const rg_real *x, const rg_real *target,
               rg_real scale, rg_real *dx);

/* L_vel (a project extension, docs/model.md §5): L1 on first differences,
 * Σ_{t>=1} Σ_d | (x_t − x_{t−1}) − (y_t − y_{t−1}) |, so that a reaction
 * that holds still pays for every frame the real reactor moved. */
double loss_velocity(const rg_dims *d, int B, int T, const rg_real *x, const rg_real *target,
                     rg_real scale, rg_real *dx);

/* L_spd (a project extension, docs/model.md §5): L1 on each joint's speed
 * over `lag` frames, Σ_{t>=lag} Σ_j | ‖x_t,j − x_{t−lag},j‖ − ‖y_t,j − y_{t−lag},j‖ |
 * in the model's standardized coordinates.  L_1 and L_vel pull a motion
 * whose direction is uncertain towards zero (their median); this term
 * only sees how fast each joint moves, so a reaction that holds still pays
 * for the real reactor's speed whichever way it went. */
double loss_speed(const rg_dims *d, int B, int T, int lag, const rg_real *x,
                  const rg_real *target, rg_real scale, rg_real *dx);

/* L_spd pooled over the window (--speed-pool window): each joint's speeds
 * summed over the window before they are compared,
 * Σ_j | Σ_{t>=lag} (‖x_t,j − x_{t−lag},j‖ − ‖y_t,j − y_{t−lag},j‖) |.
 * The reaction pays for moving less (or more) in the window than the real
 * reactor did, not for moving at other frames than it: when the timing of
 * a motion is uncertain (a wave's phase), the frame-by-frame term's best
 * answer is a slower motion at every frame; this one's is the real amount
 * of motion.  It is at most loss_speed's value (the triangle inequality),
 * so a weight means about as much in both. */
double loss_speed_window(const rg_dims *d, int B, int T, int lag, const rg_real *x,
                         const rg_real *target, rg_real scale, rg_real *dx);

#endif
