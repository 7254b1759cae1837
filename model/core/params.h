/* params.h -- the parameter table: every tensor of docs/model.md §7, its
 * shape, and where it lives in the model's one contiguous buffer.
 *
 * The buffer is ordered generator tensors, then discriminator tensors, then
 * the normalization tensors, so that the trainable parts of G and D are each
 * one contiguous range (gradients and optimizer state reuse the layout). */
#ifndef RG_PARAMS_H
#define RG_PARAMS_H

#include "base.h"

enum { RG_GROUP_G = 0, RG_GROUP_D = 1, RG_GROUP_NORM = 2 };

typedef struct rg_tensor_spec {
    char name[64];
    int rows, cols; /* cols == 0: a vector of rows values */
    size_t offset;  /* in rg_real values */
    int group;      /* RG_GROUP_* */
} rg_tensor_spec;

/* Dimensions derived from a skeleton and a config. */
typedef struct rg_dims {
    int J, D, K, E, N, n_bones;
    int he, ha, hd, hdisc;
    int residual; /* RG_OUTPUT_RESIDUAL */
    int anchored; /* RG_OUTPUT_ANCHORED */
    int nz;       /* noise input size Z (docs/model.md §3.7); 0: none, the paper's generator */
    int skip;     /* RG_OUTPUT_ACTOR_SKIP: the actor's motion into the pose (§3.5) */
    int skip_median; /* RG_OUTPUT_SKIP_MEDIAN: the skip reads a causal 3-frame median */
    int disc_vel; /* RG_OUTPUT_DISC_VELOCITY: D also reads x_t - x_{t-1} (§4.1) */
    int part_in[RG_MAX_PARTS]; /* 3 |P_k| */
    int part_joint[RG_MAX_PARTS][RG_MAX_JOINTS];
    int bones[RG_MAX_BONES][2];
} rg_dims;

/* Pointers into the parameter buffer (or into a gradient buffer of the
 * same layout). */
typedef struct rg_lstm_w {
    rg_real *w_ih, *w_hh, *b; /* [4H][in], [4H][H], [4H] */
} rg_lstm_w;

typedef struct rg_weights {
    rg_lstm_w enc[RG_MAX_PARTS];
    rg_real *att_wh, *att_wd, *att_b, *att_v; /* [Ha][E], [Ha][Hd], [Ha], [Ha] */
    rg_lstm_w dec;                            /* input D+E: [x_prev ; r] */
    rg_real *out_w, *out_b;                   /* [D][Hd], [D] */
    rg_real *dec_wz;                          /* [4Hd][Z] noise into the decoder gates; NULL: Z = 0 */
    rg_real *out_skip;                        /* [D][D] actor motion into the pose; NULL: no skip */
    rg_lstm_w disc_fwd, disc_bwd;
    rg_real *disc_fwd_wv, *disc_bwd_wv; /* [4Hdisc][D] B's velocity into D's gates; NULL: none */
    rg_real *db_w, *db_b; /* [1][2Hdisc], [1] */
    rg_real *dm_w, *dm_b; /* [N+1][2Hdisc], [N+1] */
    rg_real *a_mean, *a_std, *b_mean, *b_std; /* [D] */
    rg_real *bone_ref;                        /* [n_bones] */
} rg_weights;

typedef struct rg_layout {
    rg_dims d;
    int n_tensors;
    rg_tensor_spec t[RG_MAX_TENSORS];
    size_t g_begin, g_end, d_begin, d_end, norm_begin, total; /* ranges in values */
} rg_layout;

/* ---- tensor tables ---------------------------------------------------------
 * Tensors laid out one after another in one buffer, as a table of specs:
 * a model's layout below and a classifier's (classifier.h) are both made,
 * searched and bound with these. */

/* Append NAME [rows][cols] (cols 0: a vector) at offset *total to t[*n]. */
void rg_spec_add(rg_tensor_spec *t, int *n, size_t *total, const char *name, int rows, int cols,
                 int group);
/* An LSTM's PREFIX.weight_ih [4H][in], PREFIX.weight_hh [4H][H], PREFIX.bias [4H]. */
void rg_spec_add_lstm(rg_tensor_spec *t, int *n, size_t *total, const char *prefix, int in,
                      int H, int group);
/* NULL when the table has no tensor of that name. */
const rg_tensor_spec *rg_spec_find(const rg_tensor_spec *t, int n, const char *name);
/* Values of one tensor: rows x max(cols, 1). */
size_t rg_spec_numel(const rg_tensor_spec *s);
/* buf + the tensor's offset; NULL when the table has no such tensor. */
rg_real *rg_spec_at(const rg_tensor_spec *t, int n, rg_real *buf, const char *name);
/* The three tensors of rg_spec_add_lstm's PREFIX in buf. */
rg_lstm_w rg_spec_lstm(const rg_tensor_spec *t, int n, rg_real *buf, const char *prefix);

/* ---- the model's layout ---------------------------------------------------- */

/* Fill dims from a skeleton and config; RG_EINVAL when sizes are out of range. */
int rg_dims_make(const rg_skeleton *s, const rg_config *c, rg_dims *d, char *err, size_t errlen);
void rg_layout_make(const rg_dims *d, rg_layout *l);
/* Point w at the tensors of buf, a buffer of l->total values. */
void rg_weights_bind(const rg_layout *l, rg_real *buf, rg_weights *w);
const rg_tensor_spec *rg_layout_find(const rg_layout *l, const char *name);

#endif
