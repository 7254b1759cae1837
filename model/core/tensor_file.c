/* tensor_file.c -- the model and classifier files' common pieces (tensor_file.h). */
#include "tensor_file.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

unsigned char *rg_tf_read(const char *path, size_t max, size_t *len, rg_status *status,
                          char *err, size_t errlen)
{
    unsigned char *buf = NULL;
    struct stat sb;
    rg_status rc = RG_OK;
    FILE *f = path ? fopen(path, "rb") : NULL;
    *len = 0;
    if (!f) {
        rc = path ? rg_errorf(err, errlen, rg_status_of_errno(errno), "%s", strerror(errno))
                  : rg_fail(err, errlen, "no path");
        goto done;
    }
    if (fstat(fileno(f), &sb) != 0)
        rc = rg_errorf(err, errlen, rg_status_of_errno(errno), "%s", strerror(errno));
    else if (!S_ISREG(sb.st_mode) || sb.st_size < 0)
        rc = rg_fail(err, errlen, "not a regular file");
    else if ((unsigned long long)sb.st_size > max)
        rc = rg_errorf(err, errlen, RG_ERANGE, "%llu bytes, more than the limit of %zu",
                       (unsigned long long)sb.st_size, max);
    else if (!(buf = malloc((size_t)sb.st_size ? (size_t)sb.st_size : 1)))
        rc = rg_errorf(err, errlen, RG_ENOMEM, "out of memory for %zu bytes", (size_t)sb.st_size);
    else if (fread(buf, 1, (size_t)sb.st_size, f) != (size_t)sb.st_size || ferror(f))
        rc = rg_errorf(err, errlen, RG_EIO, "read failed (%zu bytes expected)",
                       (size_t)sb.st_size);
    else
        *len = (size_t)sb.st_size;
    fclose(f); /* read-only: nothing to lose on a failed close */
    if (rc < 0) {
        free(buf);
        buf = NULL;
    }
done:
    if (status)
        *status = rc;
    return buf;
}

const char *rg_tf_meta_need(const st_file *f, const char *key, char *err, size_t errlen)
{
    const char *v = st_meta_get(f, key);
    if (!v)
        rg_fail(err, errlen, "metadata: missing %s", key);
    return v;
}

const st_tensor *rg_tf_tensor_need(const st_file *f, const char *name, char *err,
                                   size_t errlen)
{
    const st_tensor *t = st_find(f, name);
    if (!t)
        rg_fail(err, errlen, "missing tensor %s", name);
    return t;
}

const char *rg_tf_shape_str(int ndim, const uint64_t *shape, char *buf, size_t n)
{
    size_t at = (size_t)snprintf(buf, n, "[");
    for (int i = 0; i < ndim && at < n; i++)
        at += (size_t)snprintf(buf + at, n - at, "%s%llu", i ? ", " : "",
                               (unsigned long long)shape[i]);
    if (at < n)
        snprintf(buf + at, n - at, "]");
    return buf;
}

int rg_tf_check(const st_file *f, const rg_tensor_spec *t, int n, int flags, char *err,
                size_t errlen)
{
    if (flags & RG_TF_EXACT)
        for (int i = 0; i < f->n_tensors; i++)
            if (!rg_spec_find(t, n, f->tensors[i].name)) {
                char buf[80];
                return rg_fail(err, errlen, "unexpected tensor %s",
                               st_printable(f->tensors[i].name, buf, sizeof buf));
            }
    for (int i = 0; i < n; i++) {
        const rg_tensor_spec *s = &t[i];
        const st_tensor *ft = rg_tf_tensor_need(f, s->name, err, errlen);
        if (!ft)
            return RG_EINVAL;
        int ndim = s->cols ? 2 : 1;
        uint64_t want[2] = {(uint64_t)s->rows, (uint64_t)s->cols};
        int same = ft->ndim == ndim;
        for (int k = 0; k < ndim && same; k++)
            same = ft->shape[k] == want[k];
        if (!same) {
            char a[96], b[96];
            return rg_fail(err, errlen, "tensor %s: shape %s, expected %s", s->name,
                           rg_tf_shape_str(ft->ndim, ft->shape, a, sizeof a),
                           rg_tf_shape_str(ndim, want, b, sizeof b));
        }
    }
    return 0;
}

int rg_tf_load(const st_file *f, const rg_tensor_spec *t, int n, rg_real *buf, int flags,
               char *err, size_t errlen)
{
    for (int i = 0; i < n; i++) {
        const rg_tensor_spec *s = &t[i];
        const st_tensor *ft = st_find(f, s->name);
        int is_std = (flags & RG_TF_STD_POSITIVE) && strstr(s->name, "_std") != NULL;
        rg_real *p = buf + s->offset;
        if (!ft || ft->numel != rg_spec_numel(s)) /* rg_tf_check first: a bug otherwise */
            return rg_errorf(err, errlen, RG_EINTERNAL, "tensor %s: not checked before loading",
                             s->name);
        for (uint64_t k = 0; k < ft->numel; k++) {
            float v = st_f32_at(ft, k);
            if (!isfinite(v))
                return rg_fail(err, errlen, "tensor %s: value %llu is not finite", s->name,
                               (unsigned long long)k);
            if (is_std && !(v > 0))
                return rg_fail(err, errlen, "tensor %s: value %llu is %g, expected a positive std",
                               s->name, (unsigned long long)k, v);
            p[k] = (rg_real)v;
        }
    }
    return 0;
}

int rg_tf_to_f32(const rg_tensor_spec *t, int n, size_t total, const rg_real *buf, float **vp,
                 st_out_tensor *out, char *err, size_t errlen)
{
    float *v = *vp = malloc((total ? total : 1) * sizeof *v);
    if (!v)
        return rg_errorf(err, errlen, RG_ENOMEM, "out of memory for %zu parameters", total);
    for (int i = 0; i < n; i++) {
        const rg_tensor_spec *s = &t[i];
        size_t count = rg_spec_numel(s);
        for (size_t k = 0; k < count; k++) {
            v[s->offset + k] = (float)buf[s->offset + k];
            if (!isfinite(v[s->offset + k])) {
                free(v);
                *vp = NULL;
                return rg_fail(err, errlen, "tensor %s: value %zu is not finite as F32", s->name,
                               k);
            }
        }
        out[i] = (st_out_tensor){.name = s->name,
                                 .ndim = s->cols ? 2 : 1,
                                 .shape = {(uint64_t)s->rows, (uint64_t)s->cols},
                                 .data = v + s->offset};
    }
    return 0;
}
