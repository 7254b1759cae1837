/* classifier.h -- the recognition classifier of docs/model.md §6 (paper
 * Tables 3-4): an independent network, trained on real (A, B) pairs of the
 * training folds, that names the interaction class of a window.  It is
 * scored on the test fold with real A and real B (the "prototype"
 * accuracy) and with real A and generated B.
 *
 * Network.  Per frame t the input is x_t = [a_t ; b_t] (2D values): A's and
 * B's canonical features (docs/model.md §2), standardized with the
 * classifier's own statistics (cls.norm.*, means and stds floored at 1e-3
 * over the training windows).  Two stacked LSTM layers of H units (the
 * paper's 512; gate order i, f, g, o, zero initial state) read x_1..x_T;
 * a linear layer on the second layer's final hidden state gives N logits:
 *
 *     h0_t = LSTM0(x_t, h0_{t-1})     h1_t = LSTM1(h0_t, h1_{t-1})
 *     logits = W_out h1_T + b_out
 *
 * The loss is the cross-entropy of softmax(logits) against the class,
 * averaged over the batch.  The optimizer is Adam (β1 0.9, β2 0.999,
 * ε 1e-8, bias-corrected), with optional clipping of the gradient norm.
 * A batch is split over threads in contiguous slices whose gradients are
 * summed in thread order, so a run is reproducible for a seed and a thread
 * count (as train.c does for the GAN).
 *
 * File.  A safetensors file (all F32, row-major):
 *
 *     cls.l0.weight_ih [4H, 2D]  cls.l0.weight_hh [4H, H]  cls.l0.bias [4H]
 *     cls.l1.weight_ih [4H, H]   cls.l1.weight_hh [4H, H]  cls.l1.bias [4H]
 *     cls.out.weight [N, H]      cls.out.bias [N]
 *     cls.norm.a_mean, cls.norm.a_std, cls.norm.b_mean, cls.norm.b_std [D]
 *
 * In cls.l0.weight_ih the first D columns multiply a_t, the last D b_t.
 * Metadata: "format" = "reactgan-classifier-1", "skeleton" = the skeleton's
 * name, "classes" = JSON list of the N class names, and optionally
 * "window" = the frames per window it was trained on.  The loader rejects
 * a file with a missing, unexpected, mis-shaped or non-finite tensor, a
 * std that is not positive, or sizes that disagree, naming the tensor.
 *
 * Functions that can fail return 0 (or a pointer) on success and -1 (or
 * NULL) with a one-line message in err. */
#ifndef RG_CLASSIFIER_H
#define RG_CLASSIFIER_H

#include "params.h"

#include <stddef.h>

#define RG_CLS_FORMAT "reactgan-classifier-1"
#define RG_CLS_N_TENSORS 12
#define RG_CLS_MAX_THREADS RG_MAX_THREADS

/* Pointers into the parameter buffer (or a gradient buffer of its layout). */
typedef struct rg_cls_weights {
    rg_lstm_w l0, l1;                         /* input 2D, then H */
    rg_real *out_w, *out_b;                   /* [N][H], [N] */
    rg_real *a_mean, *a_std, *b_mean, *b_std; /* [D] */
} rg_cls_weights;

/* A classifier.  Immutable once trained: share it between threads freely. */
typedef struct rg_classifier {
    char skeleton[RG_NAME_LEN];
    int D, H, N;
    int window; /* frames per window it was trained on; 0 when unknown */
    char classes[RG_MAX_CLASSES][RG_NAME_LEN];
    /* The size table: tensor names, shapes and offsets in buf.  The
     * trainable tensors come first ([0, n_params) values), then cls.norm.*;
     * spec.group is 0 for trainable tensors and RG_GROUP_NORM for the norm. */
    int n_tensors;
    rg_tensor_spec t[RG_CLS_N_TENSORS];
    size_t n_params, total;
    rg_real *buf;
    rg_cls_weights w;
} rg_classifier;

/* A classifier for windows of skeleton s (D = 3 J) and n_classes classes
 * (2..RG_MAX_CLASSES), hidden size 1..RG_MAX_HIDDEN, PyTorch's initialization
 * U(-1/sqrt(H), 1/sqrt(H)) from seed, identity normalization. */
rg_classifier *rg_cls_new(const rg_skeleton *s, const char *const *classes, int n_classes,
                          int hidden, unsigned long long seed, char *err, size_t errlen);
void rg_cls_free(rg_classifier *c);
const rg_tensor_spec *rg_cls_find(const rg_classifier *c, const char *name);
/* Point w at the tensors of buf (c->total values in c's layout). */
void rg_cls_bind(const rg_classifier *c, rg_real *buf, rg_cls_weights *w);

/* Set cls.norm.* from n canonical (not standardized) windows a, b
 * [n][T][D]: per value mean and std over all frames, std floored at 1e-3. */
void rg_cls_set_norm(rg_classifier *c, int n, int T, const rg_real *a, const rg_real *b);

int rg_cls_save(const rg_classifier *c, const char *path, char *err, size_t errlen);
rg_classifier *rg_cls_load(const char *path, char *err, size_t errlen);
rg_classifier *rg_cls_from_memory(const unsigned char *buf, size_t len, char *err,
                                  size_t errlen);

/* Score n windows of T frames: a and b [n][T][D] canonical metres (the
 * windows' own canonical frame, as rg_windows_make makes them; not
 * standardized).  pred[n] gets the argmax class of each window.  Real A
 * with real B gives the prototype accuracy, real A with generated B the
 * accuracy of the synthesized reactions.  Runs on the calling thread. */
int rg_cls_predict(const rg_classifier *c, int n, int T, const rg_real *a, const rg_real *b,
                   int *pred, char *err, size_t errlen);
/* The same with the logits [n][N] (either output may be NULL) and the
 * windows split over threads (1..RG_CLS_MAX_THREADS). */
int rg_cls_logits(const rg_classifier *c, int n, int T, const rg_real *a, const rg_real *b,
                  int threads, rg_real *logits, int *pred, char *err, size_t errlen);

/* ---- training --------------------------------------------------------- */

typedef struct rg_cls_train_opts {
    double lr, beta1, beta2, eps; /* Adam: 1e-3, 0.9, 0.999, 1e-8 */
    double clip;                  /* clip each step's gradient norm; <= 0 off */
    int threads;
} rg_cls_train_opts;

void rg_cls_train_opts_default(rg_cls_train_opts *o);

/* B windows of T frames.  Window i of the batch is window idx[i] (or i when
 * idx is NULL) of a, b [..][T][D] canonical metres and of the labels y. */
typedef struct rg_cls_batch {
    int B, T;
    const rg_real *a, *b;
    const int *idx;
    const int *y;
} rg_cls_batch;

typedef struct rg_cls_trainer rg_cls_trainer;

/* A trainer for batches of up to max_b windows of up to T frames. */
rg_cls_trainer *rg_cls_trainer_new(rg_classifier *c, int max_b, int T,
                                   const rg_cls_train_opts *o, char *err, size_t errlen);
void rg_cls_trainer_free(rg_cls_trainer *tr);
/* Mean cross-entropy over the batch; *correct (may be NULL) gets how many
 * windows the current weights classify right.  With want_grad the gradient
 * of the mean w.r.t. the trainable parameters replaces the gradient buffer. */
double rg_cls_loss(rg_cls_trainer *tr, const rg_cls_batch *b, int want_grad, int *correct);
/* The gradient buffer: c->total values in the classifier's layout (the norm
 * range stays zero). */
rg_real *rg_cls_grad(rg_cls_trainer *tr);
/* Loss and gradient, then one Adam step; returns the loss before the step. */
double rg_cls_step(rg_cls_trainer *tr, const rg_cls_batch *b, int *correct);
/* Adam steps taken so far. */
long rg_cls_steps(const rg_cls_trainer *tr);

#endif
