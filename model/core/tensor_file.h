/* tensor_file.h -- what the two file formats of the library (a model,
 * docs/model.md §7, and a recognition classifier, §6) share on top of
 * safetensors.h: reading a whole file, the metadata and tensors a file must
 * have, every tensor of a spec table (params.h) present with its shape, the
 * values loaded into and written from a buffer of that table's layout.
 * Prefix rg_tf_ ("tensor file").
 *
 * Every function that can fail returns 0 (or a pointer) on success and a
 * negative rg_status (or NULL) with a one-line message naming the key or
 * tensor, as base.h describes. */
#ifndef RG_TENSOR_FILE_H
#define RG_TENSOR_FILE_H

#include "params.h"
#include "safetensors.h"

/* The whole of a file of at most max bytes, malloc'd (its length in *len):
 * a regular file, so that a device or a FIFO given by mistake cannot hold
 * the reader.  NULL with the reason in *status (RG_ENOTFOUND, RG_EIO,
 * RG_EINVAL for what is not a regular file, RG_ERANGE past max, RG_ENOMEM)
 * and the message ("No such file or directory"; the caller names the path). */
unsigned char *rg_tf_read(const char *path, size_t max, size_t *len, rg_status *status,
                          char *err, size_t errlen);

/* Metadata key that must be present; NULL with "metadata: missing KEY". */
const char *rg_tf_meta_need(const st_file *f, const char *key, char *err, size_t errlen);
/* Tensor that must be present; NULL with "missing tensor NAME". */
const st_tensor *rg_tf_tensor_need(const st_file *f, const char *name, char *err,
                                   size_t errlen);
/* "[4, 3]" into buf (n bytes); returns buf. */
const char *rg_tf_shape_str(int ndim, const uint64_t *shape, char *buf, size_t n);

enum {
    RG_TF_EXACT = 1,        /* rg_tf_check: a tensor of the file not in the table is an error */
    RG_TF_STD_POSITIVE = 2, /* rg_tf_load: values of tensors named *_std must be > 0 */
};

/* Every tensor of the table t[0..n) in f with exactly its shape ("tensor
 * att.v: shape [3], expected [300]"): where sizes that disagree with each
 * other are caught.  With RG_TF_EXACT also nothing else ("unexpected tensor
 * cls.extra"). */
int rg_tf_check(const st_file *f, const rg_tensor_spec *t, int n, int flags, char *err,
                size_t errlen);
/* The values of every tensor of the table into buf at its offset, refusing
 * non-finite ones (and with RG_TF_STD_POSITIVE a std that is not
 * positive), after rg_tf_check.  Value by value: rg_real may be double, and
 * the file's bytes are neither aligned nor necessarily in the host's order. */
int rg_tf_load(const st_file *f, const rg_tensor_spec *t, int n, rg_real *buf, int flags,
               char *err, size_t errlen);
/* The buffer (total values in the table's layout) as F32 in *v, malloc'd,
 * refusing what a loader would refuse: a value not finite as F32
 * (RG_EINVAL; RG_ENOMEM).  out[i] is filled to write tensor i from *v. */
int rg_tf_to_f32(const rg_tensor_spec *t, int n, size_t total, const rg_real *buf, float **v,
                 st_out_tensor *out, char *err, size_t errlen);

#endif
