/* base.h -- what every file of the library shares and nothing more: the one
 * error formatter and the size limits beyond react.h's public ones.
 *
 * It includes only react.h, so a file that only fails or checks a size
 * needs nothing of the model (params.h, model.h), and none of those headers
 * has to include another to reach rg_fail: that is what kept model.h and
 * params.h on one include cycle.
 *
 * Errors.  A function that can fail takes (char *err, size_t errlen) last
 * and returns 0, or a negative rg_status (react.h) with a one-line message
 * in err that names what was wrong ("tensor att.v: shape [3], expected
 * [300]").  rg_errorf writes the message and returns the status, so a
 * failure is one statement: return rg_errorf(err, errlen, RG_ENOMEM, ...).
 * A caller passes the status of what it called on (rc = f(...); if (rc < 0)
 * return rc;) so that the kind survives however deep the failure was. */
#ifndef RG_BASE_H
#define RG_BASE_H

#include "react.h"

#include <stdarg.h>
#include <stddef.h>

/* ---- limits ----------------------------------------------------------------
 * Upper bounds that keep what a file or a caller asks for bounded: a model
 * file claims its sizes, and memory is allocated from them only within these. */
#define RG_MAX_HIDDEN 4096                     /* a hidden size: He, Ha, Hd, Hdisc, classifier H */
#define RG_MAX_TENSORS (3 * RG_MAX_PARTS + 40) /* tensors of one model's layout */
#define RG_MAX_FILE ((size_t)2 << 30)          /* bytes of a model or classifier file */
#define RG_MAX_THREADS 16                      /* workers of one training or scoring pool */

/* ---- errors ---------------------------------------------------------------- */

/* printf the message into err (when err is not NULL and errlen > 0) and
 * return code, a negative rg_status. */
rg_status rg_errorf(char *err, size_t errlen, rg_status code, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));
rg_status rg_verrorf(char *err, size_t errlen, rg_status code, const char *fmt, va_list ap)
    __attribute__((format(printf, 4, 0)));
/* rg_errorf with RG_EINVAL, the common failure (a bad argument, pose or
 * file content); returns -1, as it always has. */
int rg_fail(char *err, size_t errlen, const char *fmt, ...) __attribute__((format(printf, 3, 4)));
/* A status for errno after a failed open/read/write of a file: RG_ENOTFOUND
 * for a missing file or directory, RG_ENOMEM, else RG_EIO. */
rg_status rg_status_of_errno(int e);

#endif
