/* model_io.h -- saving a model with additions to the §7 layout (new
 * metadata keys and tensors, as docs/model.md allows), e.g. checkpoints. */
#ifndef RG_MODEL_IO_H
#define RG_MODEL_IO_H

#include "model.h"
#include "safetensors.h"

#define RG_SAVE_MAX_EXTRA 8

typedef struct rg_save_extra {
    const st_meta *meta;
    int n_meta;
    const st_out_tensor *tensors;
    int n_tensors;
} rg_save_extra;

/* The whole of a model file, malloc'd (its length in *len): a regular
 * file of at most RG_MAX_FILE bytes (rg_tf_read).  NULL with the reason in err. */
unsigned char *rg_model_file_read(const char *path, size_t *len, char *err, size_t errlen);

/* 1 when key is one a model file's reader keeps and its writer writes
 * (docs/model.md §7.3: the contract's keys, the extensions', provenance);
 * a checkpoint's and other tools' keys are not. */
int rg_model_meta_key(const char *key);

int rg_model_save_ex(const rg_model *m, const rg_save_extra *extra, const char *path, char *err,
                     size_t errlen);

#endif
