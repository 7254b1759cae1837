/* motion.h -- measures of how a generated reactor moves, beside AFD/MPJPE.
 *
 * AFD cannot see a reaction that freezes: holding a plausible pose scores
 * well against a reactor who moves about it.  These measures compare the
 * motion itself with the real reactor's: mean joint speed, hand speed and
 * jitter (second difference), each as a ratio generated / real over pooled
 * windows; the start step (the jump out of the first frame); and how
 * sharp the attention is (normalized row entropy, and how far each row is
 * from the mean row -- a map of identical rows attends to the same actor
 * frames whatever it generates).  All poses are canonical
 * metres [T][J][3]. */
#ifndef RG_MOTION_H
#define RG_MOTION_H

#include "windows.h"

/* Mean over the frames t = 1..T-1 and the given joints of ‖p_t − p_{t−1}‖,
 * metres per frame. */
double rg_speed(int T, int J, const rg_real *pose, const int *joints, int n_joints);
/* The same over lag frames: mean ‖p_t − p_{t−lag}‖ / lag.  Frame-to-frame
 * speed counts sensor noise as motion (a Kinect joint trembles by several
 * mm a frame); over RG_SLOW_LAG frames (1/6 s at 30 Hz) it is mostly the
 * motion a viewer sees. */
double rg_speed_lag(int T, int J, const rg_real *pose, const int *joints, int n_joints, int lag);
#define RG_SLOW_LAG 5
/* The hand joints of a skeleton (names containing "hand"; failing that, the
 * last joint of every part of three or more joints); returns their count. */
int rg_hand_joints(const rg_skeleton *s, int *out);
/* The faster hand's step into frame t (1 <= t < T): the largest over the
 * given joints of ‖p_t − p_{t−1}‖, metres; 0 outside the window. */
double rg_hand_step(int T, int J, const rg_real *pose, const int *joints, int n_joints, int t);
/* The start step, rg_hand_step at t = 1: how far the reactor jumps out of
 * its first frame.  A zero-start decoder starts from a zero state with B's
 * mean pose as its input, and settles into place over its first frames
 * (docs/results.md); a large start step is the pop a viewer sees when the
 * reaction begins. */
double rg_start_step(int T, int J, const rg_real *pose, const int *joints, int n_joints);
/* The mean of rg_hand_step over t = 2..T−1, the window's later steps;
 * NAN when T < 3.  A mean, as the start step's is over windows: against a
 * median, a reactor whose steps are mostly small with rare big ones (the
 * frame nearest neighbour) would read as jumping at its start. */
double rg_later_step_mean(int T, int J, const rg_real *pose, const int *joints, int n_joints);

/* One attention map alpha [T][T] (row t = weights over actor frames s for
 * reaction frame t; causal rows span s <= t only).  entropy: the mean over
 * rows with two or more frames of H(row) / log(frames in the row), 1 for a
 * uniform row and 0 for one that picks a single frame.  variation: the mean
 * over rows of the total-variation distance ½ Σ_s |α(s,t) − ᾱ(s)| to the
 * mean row ᾱ, 0 when every row is the same. */
void rg_attention_sharpness(int T, int causal, const rg_real *alpha, double *entropy,
                            double *variation);

/* Sums over windows of the motion of generated and real reactors, pooled so
 * that ratios weigh every window's frames alike. */
typedef struct rg_motion {
    double speed_gen, speed_real; /* mean joint speed, m/frame */
    double hand_gen, hand_real;   /* mean hand speed, m/frame */
    double slow_gen, slow_real;   /* hand speed over RG_SLOW_LAG frames, m/frame */
    double jitter_gen, jitter_real; /* mean ‖p_{t+1} − 2p_t + p_{t−1}‖, m/frame² */
    /* rg_start_step and rg_later_step_mean, summed over the n_start
     * windows long enough for a later step */
    double start_gen, start_real, later_gen, later_real;
    double att_entropy, att_variation;
    long n, n_att, n_start;
} rg_motion;

/* Add one window: gen and real [T][J][3]; alpha [T][T] or NULL. */
void rg_motion_add(rg_motion *acc, const rg_skeleton *s, int T, const rg_real *gen,
                   const rg_real *real, const rg_real *alpha, int causal);
void rg_motion_merge(rg_motion *into, const rg_motion *from);
/* Ratios and means of an accumulator; NAN where nothing was measured. */
double rg_motion_speed_ratio(const rg_motion *m);
double rg_motion_hand_ratio(const rg_motion *m);
double rg_motion_jitter_ratio(const rg_motion *m);
double rg_motion_slow_ratio(const rg_motion *m); /* hand speed over RG_SLOW_LAG frames */
/* Start step generated / real, and the generated start step over the
 * same reactor's mean later step (1: the first step is a typical one). */
double rg_motion_start_ratio(const rg_motion *m);
double rg_motion_start_vs_later(const rg_motion *m);
double rg_motion_mean(double sum, long n);

/* Everything the training loop logs per epoch about a validation set. */
typedef struct rg_val_report {
    double afd, mpjpe;
    rg_motion motion;
} rg_val_report;

/* Generate every window of w (standardized with m's statistics) and measure
 * AFD, MPJPE and the motion against B, with attention.  A noise model is
 * measured on sample 1 (rg_generate_windows_sampled). */
int rg_validate(const rg_model *m, const rg_windows *w, int causal, rg_val_report *out,
                char *err, size_t errlen);

#endif
