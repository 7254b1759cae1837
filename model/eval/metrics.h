/* metrics.h -- the measures of docs/model.md §6 on canonical poses. */
#ifndef RG_METRICS_H
#define RG_METRICS_H

#include "windows.h"

typedef struct rg_metrics {
    double afd;   /* (1/T) Σ_t ‖x̂_t − x_t‖ over the pose vector, metres, averaged over windows */
    double mpjpe; /* mean per-joint position error, millimetres */
    int n;        /* windows measured */
} rg_metrics;

/* Accumulate one window: pred and truth [T][D] canonical metres. */
void rg_metrics_add(rg_metrics *acc, int T, int J, const rg_real *pred, const rg_real *truth);
/* Turn sums into means. */
void rg_metrics_finish(rg_metrics *acc);
/* AFD of one window with B's placement given: pred [T][J][3] is first moved
 * by the translation that puts its window-mean root joint on the truth's,
 * then measured as rg_metrics_add's afd.  A reactor that is only standing
 * in the wrong place scores 0.  Why: a zero-start model sees A alone, and
 * where B stands relative to A is not in A's motion; on hh it is half of
 * the mean pose's AFD (docs/results.md).  This separates that share from
 * the pose and the motion, as root-aligned errors do in pose estimation. */
double rg_afd_placed(int T, int J, int root, const rg_real *pred, const rg_real *truth);
/* The same with the translation that puts the first frame's root on the
 * truth's: what a client that knows where its reactor stands now (and
 * nothing of its pose) can do to a zero-start reaction, without any later
 * frame. */
double rg_afd_start_placed(int T, int J, int root, const rg_real *pred, const rg_real *truth);

/* Generate every window of w (standardized with m's statistics) into pred
 * [n][T][D], canonical metres; seeded models take B's first frame. */
int rg_generate_windows(const rg_model *m, const rg_windows *w, int causal, rg_real *pred,
                        char *err, size_t errlen);
/* The same, and when attn is not NULL the attention maps [n][T][T] (row t
 * of window i at (i * T + t) * T: the weights over actor frames). */
int rg_generate_windows_ex(const rg_model *m, const rg_windows *w, int causal, rg_real *pred,
                           rg_real *attn, char *err, size_t errlen);
/* The same for sample `seed` of a noise model: window i's noise is
 * rg_noise_from_seed(seed * 1000003 + i), seed 0 the zero noise of the
 * others.  A model without noise ignores the seed. */
int rg_generate_windows_sampled(const rg_model *m, const rg_windows *w, int causal,
                                unsigned long long seed, rg_real *pred, rg_real *attn, char *err,
                                size_t errlen);
/* Mean |bone length − ref| over the frames and bones of pose [T][J][3], metres. */
double rg_bone_error(const rg_skeleton *s, int T, const rg_real *pose, const rg_real *ref);
/* Jitter: mean acceleration magnitude ‖p_{t+1} − 2 p_t + p_{t−1}‖ per joint, metres/frame². */
double rg_jitter(int T, int J, const rg_real *pose);

/* Generate every window of w (standardized) with m and measure against B;
 * causal as in gen_forward; seeded models take B's first frame.  per_class
 * (may be NULL) receives one rg_metrics per class label. */
int rg_eval_windows(const rg_model *m, const rg_windows *w, int causal, rg_metrics *all,
                    rg_metrics *per_class, char *err, size_t errlen);
/* The mean-pose baseline: B's training mean (norm.b_mean) at every frame. */
int rg_eval_mean_pose(const rg_model *m, const rg_windows *w, rg_metrics *all,
                      rg_metrics *per_class, char *err, size_t errlen);
/* The zero-velocity baseline of seeded models: B's first pose held still. */
int rg_eval_zero_velocity(const rg_model *m, const rg_windows *w, rg_metrics *all,
                          rg_metrics *per_class, char *err, size_t errlen);

#endif
