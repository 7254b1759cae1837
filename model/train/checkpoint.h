/* checkpoint.h -- a training checkpoint: a model file (docs/model.md §7)
 * with the optimizer state added as one more tensor, "optim.rms", and the
 * run's position as metadata "train.epoch" and "train.shuffle".  Any model
 * loader reads a checkpoint as the model it holds. */
#ifndef RG_CHECKPOINT_H
#define RG_CHECKPOINT_H

#include "model.h"

typedef struct rg_ckpt {
    int epoch;                  /* epochs completed */
    unsigned long long shuffle; /* state of the shuffling rng */
    rg_real *rms;               /* RMSprop mean squares, in the model's layout */
    size_t n_rms;
    /* optional (metadata "train.augment", "train.best_epoch", "train.best_score";
     * 0 when an older checkpoint lacks them) */
    unsigned long long augment; /* state of the augmentation rng */
    int best_epoch;             /* epoch of the model kept so far; 0: none */
    double best_score;          /* its validation score */
} rg_ckpt;

int rg_ckpt_save(const rg_model *m, const rg_ckpt *ck, const char *path, char *err,
                 size_t errlen);
/* The model, and in ck the state (ck->rms malloc'd: rg_ckpt_free). */
rg_model *rg_ckpt_load(const char *path, rg_ckpt *ck, char *err, size_t errlen);
void rg_ckpt_free(rg_ckpt *ck);

#endif
