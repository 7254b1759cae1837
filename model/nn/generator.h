/* generator.h -- G of docs/model.md §3: part-based LSTM encoder, additive
 * attention, attentive LSTM decoder that feeds back its own output, and the
 * output layer.  Batched and time-major: every [T][B][n] buffer holds frame
 * t of window b at row t * B + b. */
#ifndef RG_GENERATOR_H
#define RG_GENERATOR_H

#include "mathx.h"
#include "model.h"
#include "par.h"

/* The actor skip's view of value i of actor frame t (docs/model.md §3.5):
 * a_t itself, or with RG_OUTPUT_SKIP_MEDIAN the median of a_{t-2},
 * a_{t-1}, a_t (indices clamped at 0, so frames 0 and 1 read a_0).  at(k)
 * is frame k's value: rows of one window `stride` apart.  A median, not
 * a mean: a one-frame outlier is dropped, not spread over three frames. */
static inline rg_real gen_skip_actor(const rg_dims *d, const rg_real *a, size_t stride, int t)
{
    if (!d->skip_median)
        return a[(size_t)t * stride];
    return rg_median3(a[(size_t)(t > 1 ? t - 2 : 0) * stride], a[(size_t)(t > 0 ? t - 1 : 0) * stride],
                      a[(size_t)t * stride]);
}

/* Activations of one forward pass, kept for the backward pass. */
typedef struct gen_acts {
    int max_b, max_t;
    rg_real *part_x[RG_MAX_PARTS];    /* [T][B][3|P_k|] actor features of part k */
    rg_real *enc_gates[RG_MAX_PARTS]; /* [T][B][4He] activated gates */
    rg_real *enc_c[RG_MAX_PARTS];     /* [T][B][He] */
    rg_real *henc;                    /* [T][B][E] encoder states, parts concatenated */
    rg_real *keys;                    /* [T][B][Ha] W_h h_s + b_a */
    rg_real *q;                       /* [T][B][Ha] W_d ĥ_{t-1} */
    rg_real *alpha;                   /* [T][B][T] alpha(s, t) at row t * B + b */
    rg_real *u;                       /* [T][B][D+E] decoder inputs [x̂_{t-1} ; r_t] */
    rg_real *enc_proj;                /* [T][B][4Hd] W_ih[:, D:] h_s, for B <= RG_GEMV_MAX_ROWS */
    rg_real *wx_t;                    /* [D][4Hd] W_ih[:, :D] transposed, likewise */
    rg_real *dec_gates;               /* [T][B][4Hd] */
    rg_real *dec_c, *dec_h;           /* [T][B][Hd] */
    rg_real *xhat;                    /* [T][B][D] generated, standardized */
    rg_real *x0;                      /* [B][D] x̂_0 */
    rg_real *z;                       /* [B][Z] the noise (noise models only) */
    rg_real *zg;                      /* [B][4Hd] W_z z, added to every decoder step's gates */
    /* Teacher forcing (training only): when force is not NULL, step t of
     * window b reads teacher's frame t-1 instead of x̂_{t-1} where
     * force[(t-1) * B + b] is set.  The caller sets both before gen_forward
     * and leaves them for gen_backward; gen_acts_bind clears them. */
    const rg_real *teacher;           /* [T][B][D] */
    const unsigned char *force;       /* [T][B] */
    /* Inference at bf16 (react.c sets it from the model): when not NULL
     * the decoder's W_hh and W_d products read these copies.  Bound as
     * NULL, which training never changes. */
    const rg_bf16_weights *bf16;
    /* Inference at int8, likewise: the W_d, W_ih and W_hh products from
     * these copies by the int8 GEMV at every batch size (generator.c's
     * i8_gates; no enc_proj); W_out stays f32.  Every product of a window
     * then makes the same sums whatever the batch (win_xwt, xwt_rows), so
     * the int8 rounding of the inputs cannot amplify a batch's float
     * differences. */
    const rg_i8_weights *i8;
    /* Inference over two threads (react.c sets it from the workspace,
     * rg_workspace_set_intra_threads): when not NULL, the encoders' parts
     * and each decoder step's W_d and W_hh products are split between the
     * caller and par's helper, by output rows, so results are bit for bit
     * those of one thread.  Bound as NULL, which training never changes. */
    rg_par *par;
    rg_real *xin;                     /* [B][D] this step's decoder input pose */
    /* The decoder's per-step weights packed for kern.h's small-M kernel
     * (W_hh, W_ih, W_d, W_out, rg_pack), made at the start of every
     * gen_forward with B > RG_GEMV_MAX_ROWS: once per forward pass, not
     * per step as SGEMM does, and never stale when training changes the
     * weights.  Bound only when max_b > RG_GEMV_MAX_ROWS (NULL otherwise). */
    rg_real *pk_whh, *pk_wih, *pk_wd, *pk_out;
    rg_real *pk_enc[RG_MAX_PARTS];    /* each encoder part's W_hh, likewise */
    rg_real *adelta;                  /* [T][B][D] the actor skip's input (skip models only) */
} gen_acts;

/* Sizes of a gen_acts for one model and batch shape, in the order of the
 * struct, for the workspace's single allocation. */
size_t gen_acts_size(const rg_dims *d, int max_b, int max_t);
void gen_acts_bind(gen_acts *a, const rg_dims *d, int max_b, int max_t, rg_real *mem);

/* x̂ = G(xa): xa [T][B][D] standardized canonical actor features, x0 [B][D]
 * the seeded start (NULL: zero start), z [B][Z] the noise of a model with a
 * noise input (NULL: zero, the mean sample; ignored when Z = 0).  causal
 * selects the attention range. */
void gen_forward(const rg_weights *w, const rg_dims *d, gen_acts *a, int B, int T,
                 const rg_real *xa, const rg_real *x0, const rg_real *z, int causal);



/* Gradient buffers of one backward pass (same batch shape as gen_acts). */
typedef struct gen_grads {
    rg_real *dxhat;                 /* [T][B][D] dL/dx̂, plus the feedback into u */
    rg_real *dz_dec;                /* [T][B][4Hd] */
    rg_real *du;                    /* [B][D+E] */
    rg_real *dh[2];                 /* [B][Hd] ping-pong */
    rg_real *dc_dec;                /* [B][Hd] */
    rg_real *dq;                    /* [T][B][Ha] */
    rg_real *dkeys;                 /* [T][B][Ha] */
    rg_real *dhenc;                 /* [T][B][E] */
    rg_real *dz_enc[RG_MAX_PARTS];  /* [T][B][4He] */
    rg_real *dc_enc;                /* [B][He] */
    rg_real *dalpha;                /* [T] */
    rg_real *dzsum;                 /* [B][4Hd] Σ_t of the decoder's gate gradients (noise) */
    /* The transposes of the decoder's per-step weights (W_hh, W_ih, W_d,
     * W_out: rg_pack_t) for the backward's per-step products dz W etc.
     * by kern.h's small-M kernel, made at the start of every gen_backward
     * with B > RG_GEMV_MAX_ROWS; bound only when max_b > RG_GEMV_MAX_ROWS. */
    rg_real *pk_whh_t, *pk_wih_t, *pk_wd_t, *pk_out_t;
    rg_real *pk_enc_t[RG_MAX_PARTS];  /* each encoder part's W_hh^T, likewise */
} gen_grads;

size_t gen_grads_size(const rg_dims *d, int max_b, int max_t);
void gen_grads_bind(gen_grads *g, const rg_dims *d, int max_b, int max_t, rg_real *mem);

/* Backward of gen_forward (same a, B, T, causal).  dxhat [T][B][D] is the
 * loss gradient on the output; it is copied, not changed.  dalpha [T][T]
 * (or NULL) is a loss gradient on the attention weights themselves, row t
 * for step t, the same for every window (the guided-attention term).
 * Parameter gradients are accumulated into gw. */
void gen_backward(const rg_weights *w, rg_weights *gw, const rg_dims *d, const gen_acts *a,
                  gen_grads *g, int B, int T, const rg_real *dxhat, const rg_real *dalpha,
                  int causal);
#endif
