/* base.c -- the one error formatter of the library (base.h) and the names of
 * the statuses (react.h). */
#include "base.h"

#include <errno.h>
#include <stdio.h>

rg_status rg_verrorf(char *err, size_t errlen, rg_status code, const char *fmt, va_list ap)
{
    if (err && errlen)
        vsnprintf(err, errlen, fmt, ap);
    return code;
}

rg_status rg_errorf(char *err, size_t errlen, rg_status code, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    rg_verrorf(err, errlen, code, fmt, ap);
    va_end(ap);
    return code;
}

int rg_fail(char *err, size_t errlen, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    rg_verrorf(err, errlen, RG_EINVAL, fmt, ap);
    va_end(ap);
    return RG_EINVAL;
}

rg_status rg_status_of_errno(int e)
{
    if (e == ENOENT || e == ENOTDIR)
        return RG_ENOTFOUND;
    return e == ENOMEM ? RG_ENOMEM : RG_EIO;
}

const char *rg_status_str(rg_status s)
{
    switch (s) {
    case RG_OK: return "ok";
    case RG_EINVAL: return "invalid input";
    case RG_ENOMEM: return "out of memory";
    case RG_EIO: return "input/output error";
    case RG_ENOTFOUND: return "not found";
    case RG_ERANGE: return "over a limit";
    case RG_EINTERNAL: return "internal error";
    }
    return "unknown status";
}
