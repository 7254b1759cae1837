/* discriminator.h -- D of docs/model.md §4: a BiLSTM over B's features and
 * two heads, Db (real/fake logit) and Dm (N+1 class logits). */
#ifndef RG_DISCRIMINATOR_H
#define RG_DISCRIMINATOR_H

#include "model.h"

typedef struct disc_acts {
    int max_b, max_t;
    const rg_real *x;              /* [T][B][D] the input, not owned */
    rg_real *v;                    /* [T][B][D] x_t - x_{t-1}, v_1 = 0; d->disc_vel only */
    rg_real *gates_f, *gates_b;    /* [T][B][4Hdisc] */
    rg_real *c_f, *c_b, *h_f, *h_b; /* [T][B][Hdisc] */
    rg_real *phi;                  /* [B][2Hdisc] h_fwd_T ⊕ h_bwd_1 */
    rg_real *logit_b;              /* [B] */
    rg_real *logit_m;              /* [B][N+1] */
    /* Each direction's W_hh packed for kern.h's small-M kernel, made at
     * every disc_forward with B > RG_GEMV_MAX_ROWS (generator.h's
     * pk_*); bound only when max_b > RG_GEMV_MAX_ROWS. */
    rg_real *pk_f, *pk_b;
} disc_acts;

size_t disc_acts_size(const rg_dims *d, int max_b, int max_t);
void disc_acts_bind(disc_acts *a, const rg_dims *d, int max_b, int max_t, rg_real *mem);

/* Runs D on x [T][B][D]; x must stay alive for the backward pass.  With
 * d->disc_vel each direction's gates also get W_vel v_t (docs/model.md §4.1). */
void disc_forward(const rg_weights *w, const rg_dims *d, disc_acts *a, int B, int T,
                  const rg_real *x);



typedef struct disc_grads {
    rg_real *dz_f, *dz_b; /* [T][B][4Hdisc] */
    rg_real *dh[2];       /* [B][Hdisc] ping-pong */
    rg_real *dc;          /* [B][Hdisc] */
    rg_real *dphi;        /* [B][2Hdisc] */
    rg_real *dv;          /* [T][B][D] the gradient reaching acts.v; d->disc_vel only */
    /* each direction's W_hh^T packed for the backward's dz W_hh, made at
     * every disc_backward with B > RG_GEMV_MAX_ROWS; likewise bound */
    rg_real *pk_f_t, *pk_b_t;
} disc_grads;

size_t disc_grads_size(const rg_dims *d, int max_b, int max_t);
void disc_grads_bind(disc_grads *g, const rg_dims *d, int max_b, int max_t, rg_real *mem);

/* Backward of disc_forward from the logit gradients dlb [B] and dlm
 * [B][N+1].  Accumulates parameter gradients into gw when gw is not NULL
 * (the D step) and writes dx [T][B][D] when dx is not NULL (the G step). */
void disc_backward(const rg_weights *w, rg_weights *gw, const rg_dims *d, const disc_acts *a,
                   disc_grads *g, int B, int T, const rg_real *dlb, const rg_real *dlm,
                   rg_real *dx);
#endif
