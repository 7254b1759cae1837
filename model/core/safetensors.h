/* safetensors.h -- a strict reader and a writer of the safetensors format
 * (https://github.com/huggingface/safetensors), F32 tensors only.
 *
 * A file is an 8-byte little-endian header length N, N bytes of JSON header,
 * then the byte buffer.  The header maps each tensor name to
 * {"dtype", "shape", "data_offsets": [begin, end]} (offsets relative to the
 * byte buffer) and may hold "__metadata__", a map of string values.
 *
 * The reader trusts nothing: it checks what the reference implementation
 * checks (header size cap, valid UTF-8 JSON object, offsets that tile the
 * byte buffer exactly, sizes that match the shapes) and never reads outside
 * the buffer it is given.  Functions that can fail return 0 on success and
 * a negative rg_status (react.h) with a one-line message in err: RG_EINVAL
 * for a file that breaks the format, RG_ENOMEM, RG_EIO for a failed write. */
#ifndef RG_SAFETENSORS_H
#define RG_SAFETENSORS_H

#include <stddef.h>
#include <stdint.h>

#define ST_MAX_DIMS 4
/* The reference implementation's cap on the header size. */
#define ST_MAX_HEADER ((uint64_t)100000000)

typedef struct st_tensor {
    const char *name;
    int ndim; /* 0..ST_MAX_DIMS; 0 is a scalar of one value */
    uint64_t shape[ST_MAX_DIMS];
    uint64_t numel;
    uint64_t begin, end;       /* data_offsets, in the byte buffer */
    const unsigned char *data; /* numel little-endian F32 values, unaligned */
} st_tensor;

typedef struct st_meta {
    const char *key, *value;
} st_meta;

/* A parsed file.  Names, values and data point into the parsed header (owned
 * here) and into the caller's buffer, which must outlive the st_file. */
typedef struct st_file {
    int n_tensors;
    st_tensor *tensors; /* in header order */
    int n_meta;
    st_meta *meta;
    const unsigned char *data; /* the byte buffer */
    uint64_t data_len;
    void *json; /* the cJSON tree that owns the strings */
} st_file;

/* Parse and validate a whole file held in buf[0..len).  On failure *out is
 * left empty (st_free on it is harmless). */
int st_parse(const unsigned char *buf, size_t len, st_file *out, char *err, size_t errlen);
void st_free(st_file *f);
/* NULL when absent. */
const st_tensor *st_find(const st_file *f, const char *name);
const char *st_meta_get(const st_file *f, const char *key);
/* Value i of a tensor, decoded from its little-endian bytes. */
float st_f32_at(const st_tensor *t, uint64_t i);

/* A tensor to write: numel(shape) floats from data. */
typedef struct st_out_tensor {
    const char *name;
    int ndim;
    uint64_t shape[ST_MAX_DIMS];
    const float *data;
} st_out_tensor;

/* Serialize into a malloc'd buffer (*out, *outlen; caller frees).  meta is
 * n_meta key/value pairs; tensors are packed in the order given; the header
 * is padded with spaces to a multiple of 8 bytes. */
int st_build(const st_meta *meta, int n_meta, const st_out_tensor *t, int n_tensors,
             unsigned char **out, size_t *outlen, char *err, size_t errlen);
/* st_build, then write to path.tmp and rename it to path. */
int st_write(const char *path, const st_meta *meta, int n_meta, const st_out_tensor *t,
             int n_tensors, char *err, size_t errlen);

/* Copy s into out for an error message: at most 64 characters, anything
 * that is not printable ASCII as '?', so that a message stays one line. */
const char *st_printable(const char *s, char *out, size_t outlen);

#endif
