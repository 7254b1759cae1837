/* errors.c -- the one table of reactd's error kinds (errors.h). */
#include "errors.h"

#include <stddef.h>

#include "pose_json.h"

static const struct {
    int kind, status;
    const char *type;
} table[] = {
    /* first the row each status is known by (rd_err_of_status) */
    {RD_E_INVALID, 400, "invalid_request"},
    {RD_E_UNAUTHORIZED, 401, "unauthorized"},
    {RD_E_FORBIDDEN, 403, "forbidden"},
    {RD_E_NOT_FOUND, 404, "not_found"},
    {RD_E_METHOD, 405, "method_not_allowed"},
    {RD_E_TIMEOUT, 408, "timeout"},
    {RD_E_TOO_LARGE, 413, "too_large"},
    {RD_E_URI_TOO_LONG, 414, "too_large"},
    {RD_E_UPGRADE, 426, "upgrade_required"},
    {RD_E_HEADERS_TOO_LARGE, 431, "too_large"},
    {RD_E_INTERNAL, 500, "internal_error"},
    {RD_E_NOT_IMPLEMENTED, 501, "unsupported"},
    {RD_E_OVERLOADED, 503, "overloaded"},
    {RD_E_HTTP_VERSION, 505, "unsupported"},
    /* the library's other statuses: the server's fault, not the client's */
    {RG_ENOMEM, 500, "internal_error"},
    {RG_EIO, 500, "internal_error"},
};
#define N_ROWS (sizeof table / sizeof table[0])

static int row_of(int kind)
{
    for (size_t i = 0; i < N_ROWS; i++)
        if (table[i].kind == kind)
            return (int)i;
    return -1;
}

int rd_err_status(int kind)
{
    int i = row_of(kind);
    return i < 0 ? 500 : table[i].status;
}

const char *rd_err_type(int kind)
{
    int i = row_of(kind);
    return i < 0 ? "internal_error" : table[i].type;
}

int rd_err_of_status(int status)
{
    for (size_t i = 0; i < N_ROWS; i++)
        if (table[i].status == status)
            return table[i].kind;
    return status >= 400 && status < 500 ? RD_E_INVALID : RD_E_INTERNAL;
}

char *rd_err_json(int kind, const char *message, size_t *len)
{
    return pj_encode_error(rd_err_status(kind), rd_err_type(kind), message, len);
}

int rd_err_row(int i, int *kind, int *status, const char **type)
{
    if (i < 0 || (size_t)i >= N_ROWS)
        return -1;
    *kind = table[i].kind;
    *status = table[i].status;
    *type = table[i].type;
    return 0;
}
