/* train.h -- the semi-supervised GAN training of docs/model.md §5:
 * losses L_D and L_G, their gradients, RMSprop, alternating D and G steps,
 * the batch split over threads (each thread a contiguous slice of windows,
 * gradients summed in thread order, so a run is reproducible for a given
 * thread count). */
#ifndef RG_TRAIN_H
#define RG_TRAIN_H

#include "losses.h"
#include "model.h"

enum {
    RG_TERM_ADV = 1,
    RG_TERM_CLS = 2,
    RG_TERM_SKL = 4,
    RG_TERM_CON = 8,
    RG_TERM_L1 = 16,
    RG_TERM_VEL = 32, /* extension: L1 on first differences, weight vel */
    RG_TERM_ATT = 64, /* extension: guided attention, weight guide */
    RG_TERM_SPD = 128 /* extension: L1 on joint speeds, weight speed */
};
#define RG_TERM_ALL 31 /* the paper's five terms */

typedef struct rg_train_opts {
    double lr, rho, eps; /* RMSprop: paper 0.01, 0.9, 1e-7 */
    double clip;         /* gradient-norm clipping per step; <= 0 off */
    double lr_d;         /* D's learning rate; <= 0: lr */
    double alpha, beta, gamma; /* weights of L_skl, L_con, L_1: paper 0.01, 0.01, 1 */
    double adv;          /* weight of L_adv and L_cls in L_G (D's loss unweighted): paper 1 */
    double vel;          /* weight of L_vel (RG_TERM_VEL) */
    double speed;        /* weight of L_spd (RG_TERM_SPD) */
    int speed_lag;       /* frames L_spd measures a speed over (>= 1) */
    int speed_window;    /* 1: L_spd compares each joint's speeds summed over the window
                          * (loss_speed_window), 0: frame by frame (loss_speed) */
    /* decoupled weight decay (Loshchilov & Hutter 2019) of the output layer
     * W_out, b_out alone: after each G step they shrink by 1 − lr·out_decay.
     * With an actor skip (docs/model.md §3.5) this is a prior on the
     * decoder's share of the pose: the network's correction of the linear
     * reaction stays small unless the data keep asking for it.  0: off */
    double out_decay;
    /* 1: the real windows D is shown go through a 3-frame median in time,
     * coordinate by coordinate, the first and last frames kept (as `reactgan
     * eval`'s "real B despiked" row): the recording's one-frame tracking
     * glitches are then no sign of a real reaction to D, and a generator
     * that wobbles frame to frame looks generated.  0: the recording as it is */
    int disc_real_despiked;
    /* guided attention (RG_TERM_ATT, Tachibana et al. 2017): Σ_t Σ_s α(s,t) W(s,t)
     * with W = 1 − exp(−((s − t)/T)² / (2 g²)), g = guide_width: attention
     * far from the concurrent actor frame costs, near it is free */
    double guide, guide_width;
    /* 0: every term summed over its window (docs/model.md §5); 1: each reconstruction
     * term divided by the number of values it sums (Keras' mean reduction), so
     * that α, β, γ weigh terms of about the size of the adversarial ones */
    int mean_terms;
    loss_con_cfg con;
    int terms;  /* RG_TERM_* in use: ADV and CLS also select L_D's terms */
    /* Data-parallel training over n_ranks processes (reactgan train built
     * with MPI, docs/training.md): this process computes the gradient of
     * its rank's slice of every batch only (rg_pool_slice of the batch over
     * the ranks, then over this rank's threads), and reduce sums the ranks'
     * gradients -- and the loss sums, `n_loss` doubles after the gradient --
     * in rank order, in place, before each update.  n_ranks <= 1: the whole
     * batch here, reduce unused.  reduce returns 0, or -1 when the job is
     * lost (the trainer then leaves the step undone). */
    int rank, n_ranks;
    int (*reduce)(void *ctx, rg_real *grad, size_t n, double *loss, int n_loss);
    void *reduce_ctx;
    int causal; /* attention mode of the generator during training */
    int threads;
} rg_train_opts;

void rg_train_opts_default(rg_train_opts *o);

/* One batch: B windows of T frames, window-major standardized canonical
 * features xa, xb [B][T][D], x0 [B][D] the seed (NULL for zero start),
 * labels y [B], z [B][Z] the noise when the model has a noise input. */
typedef struct rg_batch {
    int B, T;
    const rg_real *xa, *xb, *x0;
    const int *y;
    const rg_real *z; /* [B][Z] noise of a noise model (NULL: zero) */
    /* teacher forcing: force[b * T + t] set = step t + 1 of window b reads
     * B's true frame t, not x̂_t (NULL: the model's own output throughout,
     * model.md §3) */
    const unsigned char *force;
} rg_batch;

typedef struct rg_losses {
    double d_adv, d_cls;             /* L_D: BCE(real, .9) + BCE(fake, 0); CE(real, y) + CE(fake, N) */
    double g_adv, g_cls, skl, con, l1, vel, spd, att; /* L_G's terms, unweighted (as reduced) */
    double total_d, total_g;
} rg_losses;

typedef struct rg_trainer rg_trainer;

rg_trainer *rg_trainer_new(rg_model *m, int max_b, int T, const rg_train_opts *o, char *err,
                           size_t errlen);
void rg_trainer_free(rg_trainer *tr);

/* L_D or L_G of a batch (means over the batch).  With want_grad, the
 * gradient w.r.t. D's (resp. G's) parameters replaces the trainer's gradient
 * buffer in that range. */
double rg_trainer_loss_d(rg_trainer *tr, const rg_batch *b, int want_grad, rg_losses *out);
double rg_trainer_loss_g(rg_trainer *tr, const rg_batch *b, int want_grad, rg_losses *out);
/* The gradient buffer, in the model's parameter layout. */
rg_real *rg_trainer_grad(rg_trainer *tr);

/* The variety loss of noise models (the "best of K" of Social GAN, Gupta
 * et al. 2018): for each window of b, the one of K noise candidates cand
 * [K][B][Z] whose reaction reconstructs B best (γ L_1 + vel L_vel) goes to
 * z [B][Z]; the step that follows trains that draw only.  A regression loss
 * on every draw pulls all of them to the conditional mean -- a still pose
 * when the future is uncertain; judged on the best draw only, the draws are
 * free to spread over what the reactor might do.  K forward passes of G. */
void rg_trainer_pick_noise(rg_trainer *tr, const rg_batch *b, int K, const rg_real *cand,
                           rg_real *z);

/* Learning rates from now on (a schedule sets them every epoch); lr_d <= 0: lr. */
void rg_trainer_set_lr(rg_trainer *tr, double lr, double lr_d);

/* One D step then one G step; out gets the losses before the updates.
 * Returns 0, or -1 when a distributed reduce failed (the job is lost:
 * the weights are then no longer those of the other ranks). */
int rg_trainer_step(rg_trainer *tr, const rg_batch *b, rg_losses *out);

/* RMSprop state, for checkpoints: the mean squares over G and D, in layout. */
rg_real *rg_trainer_rms(rg_trainer *tr);
size_t rg_trainer_rms_len(const rg_trainer *tr);

#endif
