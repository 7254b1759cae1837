/* lstm.h -- the LSTM cell of docs/model.md §3 (gate order i, f, g, o),
 * batched: B rows advance one step together. */
#ifndef RG_LSTM_H
#define RG_LSTM_H

#include "kern.h"
#include "params.h"

/* z[n][4H] = x[n][in] W_ih^T + b: the input half of the gates, for n rows
 * at once (all frames of a sequence when the input is known in advance). */
void lstm_input_forward(const rg_lstm_w *w, int in, int H, int n, const rg_real *x, int ldx,
                        rg_real *z);

/* One step for B rows.  z [B][4H] holds the input half of the gates and is
 * turned into the activated gates i, f, g, o in place.  h_prev / c_prev may
 * be NULL for the zero state.  Writes c [B][H] and h (row stride ldh). */
void lstm_step_forward(const rg_lstm_w *w, int H, int B, rg_real *z, const rg_real *h_prev,
                       int ldh_prev, const rg_real *c_prev, rg_real *c, rg_real *h, int ldh);
/* The same with the recurrent product from bf16 copy w_hh [4H][H] of W_hh
 * (inference at --precision bf16, kern.h's bf16 GEMV). */
void lstm_step_forward_bf16(const rg_bf16 *w_hh, int H, int B, rg_real *z, const rg_real *h_prev,
                            int ldh_prev, const rg_real *c_prev, rg_real *c, rg_real *h, int ldh);
/* The same with the recurrent product from int8 copy w_hh (--precision
 * int8, kern.h's int8 GEMV). */
void lstm_step_forward_i8(const rg_i8_mat *w_hh, int H, int B, rg_real *z, const rg_real *h_prev,
                          int ldh_prev, const rg_real *c_prev, rg_real *c, rg_real *h, int ldh);

/* Backward of lstm_step_forward.  dh [B][H] (stride ldh) and dc [B][H] are
 * the gradients reaching h and c of this step; dc is overwritten with the
 * gradient reaching c_prev.  dz [B][4H] receives the gradient of the
 * pre-activation gates.  Accumulates dW_hh (when g is not NULL), and dh_prev (stride ldh_prev)
 * when h_prev is not NULL.  gates and c are the forward's outputs; dz must
 * not overlap them (its last H columns are scratch for tanh(c) first). */
void lstm_step_backward(const rg_lstm_w *w, rg_lstm_w *g, int H, int B, const rg_real *gates,
                        const rg_real *c_prev, const rg_real *c, const rg_real *h_prev,
                        int ldh_prev, const rg_real *dh, int ldh, rg_real *dc, rg_real *dz,
                        rg_real *dh_prev);

/* dW_hh += dz^T h_prev over n rows: the recurrent weights' gradient of a
 * whole sequence in one product, after the steps (each step's share is a
 * rank-B update of the whole matrix, which is memory-bound at small B). */
void lstm_hh_backward(rg_lstm_w *g, int H, int n, const rg_real *dz, const rg_real *h_prev,
                      int ldh_prev);

/* Backward of lstm_input_forward: dW_ih += dz^T x, db += sum dz, and
 * dx (+)= dz W_ih when dx is not NULL (beta 0 overwrites, 1 accumulates). */
void lstm_input_backward(const rg_lstm_w *w, rg_lstm_w *g, int in, int H, int n,
                         const rg_real *x, int ldx, const rg_real *dz, rg_real *dx, int lddx,
                         rg_real beta);

#endif
