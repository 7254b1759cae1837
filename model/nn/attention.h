/* attention.h -- additive attention of docs/model.md §3 (paper eq. 2-3),
 * one decoder step for B rows at once.
 *
 * keys[s][b] = W_h h_s + b_a is computed once per sequence; at step t the
 * query is q[b] = W_d ĥ_{t-1}.  score(s) = v · tanh(keys[s][b] + q[b]),
 * alpha = softmax over s < S (S = T offline, t + 1 causal), r = Σ alpha h_s. */
#ifndef RG_ATTENTION_H
#define RG_ATTENTION_H

#include "react.h"

typedef struct att_dims {
    int T, B, S, Ha, E;
} att_dims;

/* alpha [B][T] (zero for s >= S), r [B][E] with row stride ldr. */
void att_step_forward(const att_dims *d, const rg_real *keys, const rg_real *henc,
                      const rg_real *q, const rg_real *v, rg_real *alpha, rg_real *r, int ldr);

/* Given dr [B][E] (stride ldr): accumulates dkeys [T][B][Ha], dhenc
 * [T][B][E] and dv [Ha]; overwrites dq [B][Ha].  dalpha: scratch of T.
 * dalpha_direct [S] (or NULL): a loss gradient on alpha itself, the same
 * for every row b (the guided-attention term). */
void att_step_backward(const att_dims *d, const rg_real *keys, const rg_real *henc,
                       const rg_real *q, const rg_real *v, const rg_real *alpha,
                       const rg_real *dr, int ldr, rg_real *dkeys, rg_real *dhenc, rg_real *dq,
                       rg_real *dv, rg_real *dalpha, const rg_real *dalpha_direct);

/* One attention row over K + T frames, the first K of them a pre-roll of
 * copies of frame 0 (rg_model_set_preroll), as a row over the T shown
 * frames: out[0] = in[0] + ... + in[K], out[s] = in[K + s].  It still sums
 * to 1. */
void att_fold_preroll(int K, int T, const rg_real *in, rg_real *out);

#endif
