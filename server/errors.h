/* errors.h -- the kinds of error reactd answers with, and the one table
 * (errors.c) that gives each its HTTP status and the "type" of the error
 * JSON of docs/api.md, as the llama.cpp server maps its error types: no
 * call site pairs a status with a type by hand.  Prefix rd_err / RD_E_.
 *
 * A kind is an int.  The library's and the codecs' rg_status (react.h;
 * what rg_react returns, what a pj_error holds) are kinds as they come,
 * below 0, so a failure of the library or of a codec reaches the client
 * without any translation in between; the daemon's own kinds, those
 * about HTTP and about the server, are above 0. */
#ifndef RD_ERRORS_H
#define RD_ERRORS_H

#include <stddef.h>

#include "react.h"

enum {
    /* the library's statuses under the names the daemon uses for them */
    RD_E_INVALID = RG_EINVAL,     /* 400 invalid_request: bad input */
    RD_E_TOO_LARGE = RG_ERANGE,   /* 413 too_large: a body or a sequence over a limit */
    RD_E_NOT_FOUND = RG_ENOTFOUND, /* 404 not_found: an unknown model, path, example */
    RD_E_INTERNAL = RG_EINTERNAL, /* 500 internal_error (so are RG_ENOMEM and RG_EIO) */
    /* the daemon's own */
    RD_E_UNAUTHORIZED = 1,  /* 401 unauthorized: the API key is missing or wrong */
    RD_E_FORBIDDEN,         /* 403 forbidden: an origin not in --cors-origin */
    RD_E_METHOD,            /* 405 method_not_allowed */
    RD_E_TIMEOUT,           /* 408 timeout: headers or body slower than their deadline */
    RD_E_URI_TOO_LONG,      /* 414 too_large */
    RD_E_UPGRADE,           /* 426 upgrade_required: a WebSocket version other than 13 */
    RD_E_HEADERS_TOO_LARGE, /* 431 too_large */
    RD_E_NOT_IMPLEMENTED,   /* 501 unsupported: a transfer encoding other than chunked */
    RD_E_OVERLOADED,        /* 503 overloaded: a limit of the server reached; retry later */
    RD_E_HTTP_VERSION,      /* 505 unsupported */
};

/* The HTTP status of a kind: 500 for a kind the table does not have. */
int rd_err_status(int kind);
/* The error JSON's "type" of a kind: "internal_error" for one it does not have. */
const char *rd_err_type(int kind);
/* The kind of an HTTP status decided elsewhere (by libmicrohttpd, or the
 * WebSocket handshake's checks): the table's first row with that status;
 * for a status it does not have, RD_E_INVALID (4xx) or RD_E_INTERNAL. */
int rd_err_of_status(int status);
/* The error JSON of docs/api.md for a kind, {"error":{"code","type",
 * "message"}}, malloc'd (length in *len); NULL when out of memory.  For
 * answers written outside a handler too (the guard's, a session's). */
char *rd_err_json(int kind, const char *message, size_t *len);
/* Row i of the table (0, 1, ...): 0 with kind, status and type, -1 past
 * the end.  For the tests that hold docs/api.md to it. */
int rd_err_row(int i, int *kind, int *status, const char **type);

#endif
